"""A robot's description without the heavy libraries: robot.yaml, plus the URDF and SRDF read as XML.

This is what `manipctl validate` needs for its semantic checks (groups, named states, links, joints, limits);
the pinocchio + coal model for planning is built in `manipctl.robot.model` from the same description.
"""

from __future__ import annotations

import math
import os
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any
from xml.parsers import expat

from manipctl.errors import UserError
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, Mark, SourceText, display_name, printable
from manipctl.spec.files import UnreadableFile, path_problem, read_regular, regular_file_problem
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.planning import merge_planning, rename_groups
from manipctl.spec.resources import UnresolvedUri, available_robots, locate, package_roots, robots_dir
from manipctl.spec.robot import NamedState, RobotConfig
from manipctl.spec.suggest import closest
from manipctl.spec.validation import validate_model


@dataclass(frozen=True, slots=True)
class JointInfo:
    """A URDF joint."""

    name: str
    type: str
    parent: str
    child: str
    lower: float
    upper: float
    velocity: float
    effort: float
    mimic: str | None = None
    mimic_multiplier: float = 1.0
    mimic_offset: float = 0.0

    @property
    def movable(self) -> bool:
        return self.type in ("revolute", "continuous", "prismatic")


@dataclass(frozen=True)
class RobotDescription:
    """Everything about a robot that can be known without pinocchio."""

    config: RobotConfig
    directory: Path
    urdf_path: Path
    srdf_path: Path
    joints: dict[str, JointInfo]
    links: tuple[str, ...]
    groups: dict[str, tuple[str, ...]]
    named_states: dict[str, NamedState]
    disabled_collisions: tuple[tuple[str, str], ...]
    collision_meshes: dict[str, tuple[str, ...]] = field(default_factory=dict)
    """Collision mesh file names (basenames) per link, in URDF order."""
    source: LoadedYaml | None = field(default=None, compare=False)
    package_roots: tuple[Path, ...] = ()
    """Where this robot's `package://` URIs are looked up (robot.yaml `package_paths` first)."""

    @property
    def name(self) -> str:
        return self.config.name

    @property
    def group_aliases(self) -> dict[str, str]:
        """MoveIt group name -> the robot's group (robot.yaml `group_aliases`)."""
        return dict(self.config.group_aliases)

    def group_name(self, name: str) -> str:
        """The robot's name of a group given by its own or its MoveIt name (unknown names stay as they are)."""
        return name if name in self.groups else self.config.group_aliases.get(name, name)

    def group_names(self) -> list[str]:
        """Every name a group may be given by: the SRDF's groups and their MoveIt aliases."""
        return [*self.groups, *(a for a in self.config.group_aliases if a not in self.groups)]

    @property
    def planning(self) -> dict[str, Any]:
        """The robot's raw planning config with MoveIt group names renamed to the robot's groups, and
        joint_limits.yaml's default scaling factors as the request defaults they are."""
        raw = rename_groups(dict(self.config.planning), self.group_aliases)
        defaults = {
            k: v
            for k, v in (
                ("max_velocity_scaling_factor", self.config.default_velocity_scaling_factor),
                ("max_acceleration_scaling_factor", self.config.default_acceleration_scaling_factor),
            )
            if v is not None
        }
        if defaults:
            request = raw.get("plan_request_params")
            raw["plan_request_params"] = merge_planning(defaults, request if isinstance(request, dict) else {})
        return raw

    def task_planning(self, task_planning: dict[str, Any] | None) -> dict[str, Any]:
        """A task's planning overrides merged over the robot's, both with group aliases resolved."""
        return merge_planning(self.planning, rename_groups(dict(task_planning or {}), self.group_aliases))

    def movable_joints(self) -> list[str]:
        return [j.name for j in self.joints.values() if j.movable and j.mimic is None]

    def group_joints(self, group: str) -> tuple[str, ...]:
        return self.groups[group]

    def frames(self) -> tuple[str, ...]:
        return self.links


MAX_XML_BYTES = 16 << 20
"""Largest URDF or SRDF read [bytes]."""


@dataclass(frozen=True)
class XmlDocument:
    """A parsed URDF or SRDF, with the line and column of every element for diagnostics."""

    root: ET.Element
    source: SourceText
    marks: dict[int, Mark]
    """`id(element)` -> where its start tag is."""

    def error(self, el: ET.Element, path: str, message: str) -> Diagnostic:
        mark = self.marks.get(id(el), Mark(1, 1))
        return Diagnostic(self.source.name, mark.line, mark.column, path, message, self.source.line(mark.line))


def read_xml(path: Path) -> XmlDocument:
    """Parse an XML file (a regular file of at most MAX_XML_BYTES), remembering where each element starts.

    Raises DiagnosticError for an unreadable file or an XML syntax error, at its line.
    """
    name = display_name(path)
    try:
        raw = read_regular(path, MAX_XML_BYTES)
    except UnreadableFile as exc:
        raise DiagnosticError([Diagnostic(name, 1, 1, "", exc.reason)]) from None
    source = SourceText.from_text(name, raw.decode("utf-8", errors="replace"))
    parser = expat.ParserCreate()
    marks: dict[int, Mark] = {}
    stack: list[ET.Element] = []
    roots: list[ET.Element] = []

    def start(tag: str, attrs: dict[str, str]) -> None:
        el = ET.Element(tag, attrs)
        marks[id(el)] = Mark(parser.CurrentLineNumber, parser.CurrentColumnNumber + 1)
        (stack[-1].append(el) if stack else roots.append(el))
        stack.append(el)

    def end(tag: str) -> None:
        stack.pop()

    parser.StartElementHandler = start
    parser.EndElementHandler = end
    try:
        parser.Parse(raw, True)
    except expat.ExpatError as exc:
        message = f"XML error: {expat.ErrorString(exc.code)}: line {exc.lineno}, column {exc.offset + 1}"
        line = exc.lineno or 1
        raise DiagnosticError([Diagnostic(name, line, exc.offset + 1, "", message, source.line(line))]) from None
    if not roots:
        raise DiagnosticError([Diagnostic(name, 1, 1, "", "XML error: no root element")])
    return XmlDocument(roots[0], source, marks)


def _number(doc: XmlDocument, el: ET.Element | None, attr: str, default: float, what: str) -> float:
    """A finite number attribute of `el` (`default` when absent); a DiagnosticError at the element otherwise."""
    if el is None or el.get(attr) is None:
        return default
    text = el.get(attr, "")
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not math.isfinite(value):
        raise DiagnosticError(
            [doc.error(el, f"{what}.{attr}", f"{attr}=\"{text}\" is not a finite number: write a number such as 0.5")]
        )
    return value


def collision_meshes(doc: XmlDocument) -> dict[str, tuple[str, ...]]:
    """Collision mesh file names (basenames) of each link of a URDF."""
    out: dict[str, tuple[str, ...]] = {}
    for link in doc.root.findall("link"):
        names = [Path(m.get("filename", "")).name for m in link.findall("collision/geometry/mesh") if m.get("filename")]
        out[link.get("name", "")] = tuple(names)
    return out


def parse_urdf(doc: XmlDocument) -> tuple[dict[str, JointInfo], tuple[str, ...]]:
    root = doc.root
    links = tuple(el.get("name", "") for el in root.findall("link"))
    joints: dict[str, JointInfo] = {}
    errors: list[Diagnostic] = []
    for el in root.findall("joint"):
        jname = el.get("name", "")
        jtype = el.get("type", "fixed")
        limit = el.find("limit")
        mimic = el.find("mimic")
        what = f"joint[{jname}].limit"
        try:
            lower, upper = _number(doc, limit, "lower", 0.0, what), _number(doc, limit, "upper", 0.0, what)
            velocity, effort = _number(doc, limit, "velocity", 0.0, what), _number(doc, limit, "effort", 0.0, what)
            multiplier = _number(doc, mimic, "multiplier", 1.0, f"joint[{jname}].mimic")
            offset = _number(doc, mimic, "offset", 0.0, f"joint[{jname}].mimic")
        except DiagnosticError as exc:
            errors += exc.diagnostics
            continue
        if jtype == "continuous":
            lower, upper = -math.pi, math.pi
        elif jtype in ("revolute", "prismatic") and limit is not None and lower > upper:
            errors.append(doc.error(limit, what, f"lower {lower} is above upper {upper}: swap them"))
        parent = el.find("parent")
        child = el.find("child")
        joints[jname] = JointInfo(
            name=jname,
            type=jtype,
            parent=parent.get("link", "") if parent is not None else "",
            child=child.get("link", "") if child is not None else "",
            lower=lower,
            upper=upper,
            velocity=velocity,
            effort=effort,
            mimic=mimic.get("joint") if mimic is not None else None,
            mimic_multiplier=multiplier,
            mimic_offset=offset,
        )
    if errors:
        raise DiagnosticError(errors)
    return joints, links


def _chain(joints: dict[str, JointInfo], base: str, tip: str) -> list[str]:
    by_child = {j.child: j for j in joints.values()}
    out: list[str] = []
    link = tip
    while link != base:
        joint = by_child.get(link)
        if joint is None:
            return []
        out.append(joint.name)
        link = joint.parent
    return [j for j in reversed(out) if joints[j].movable]


def parse_srdf(
    doc: XmlDocument, joints: dict[str, JointInfo]
) -> tuple[dict[str, tuple[str, ...]], dict[str, NamedState], tuple[tuple[str, str], ...]]:
    root = doc.root
    raw: dict[str, ET.Element] = {g.get("name", ""): g for g in root.findall("group")}
    groups: dict[str, tuple[str, ...]] = {}

    def expand(name: str, depth: int = 0) -> tuple[str, ...]:
        if name in groups:
            return groups[name]
        el = raw.get(name)
        if el is None or depth > 16:
            return ()
        found: list[str] = []
        for child in el:
            if child.tag == "joint":
                jn = child.get("name", "")
                if jn in joints and joints[jn].movable and jn not in found:
                    found.append(jn)
            elif child.tag == "chain":
                found += [
                    j for j in _chain(joints, child.get("base_link", ""), child.get("tip_link", "")) if j not in found
                ]
            elif child.tag == "group":
                found += [j for j in expand(child.get("name", ""), depth + 1) if j not in found]
        groups[name] = tuple(found)
        return groups[name]

    for name in raw:
        expand(name)
    states: dict[str, NamedState] = {}
    errors: list[Diagnostic] = []
    for el in root.findall("group_state"):
        values: dict[str, float] = {}
        for j in el.findall("joint"):
            jn = j.get("name", "")
            what = f"group_state[{el.get('name', '')}].joint[{jn}]"
            try:
                value = _number(doc, j, "value", math.nan, what)
            except DiagnosticError as exc:
                errors += exc.diagnostics
                continue
            if math.isnan(value):
                errors.append(doc.error(j, what, "joint has no value attribute: add value=\"...\""))
            elif jn in joints:
                values[jn] = value
        if values:
            states[el.get("name", "")] = NamedState(group=el.get("group", ""), joints=values)
    if errors:
        raise DiagnosticError(errors)
    disabled = tuple((el.get("link1", ""), el.get("link2", "")) for el in root.findall("disable_collisions"))
    return groups, states, disabled


def robot_yaml_path(ref: str, relative_to: Path | None = None) -> Path:
    """`panda` -> robots/panda/robot.yaml; a path to a robot.yaml or its directory stays a path."""
    as_path = Path(ref)
    if relative_to is not None and not as_path.is_absolute() and ("/" in ref or ref.endswith(".yaml")):
        as_path = Path(os.path.normpath(relative_to / as_path))  # resolved once it is known to be a file
    if as_path.suffix in (".yaml", ".yml"):
        return as_path
    if as_path.is_dir() and (as_path / "robot.yaml").exists():
        return as_path / "robot.yaml"
    return robots_dir() / ref / "robot.yaml"


class RobotNotFound(UserError):
    def __init__(self, ref: str, reason: str | None = None) -> None:
        if reason is not None:
            super().__init__(f"robot '{printable(ref)}': {reason}")
            return
        names = available_robots()
        hint = closest(ref, names)
        did = f" (did you mean '{hint}'?)" if hint else ""
        super().__init__(f"unknown robot '{printable(ref)}'{did}; robots: {', '.join(names) or '(none)'}")


_MESH_TAG = re.compile(r"""<mesh\b[^>]*?\bfilename\s*=\s*(["'])(.*?)\1""", re.DOTALL)
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)


def mesh_references(text: str) -> list[tuple[str, int, int]]:
    """Every mesh file a URDF's text refers to (visual and collision), with its line and column (1-based)."""
    # blank out comments, keeping offsets, so that a commented-out mesh is not reported
    text = _COMMENT.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
    out: list[tuple[str, int, int]] = []
    for match in _MESH_TAG.finditer(text):
        start = match.start(2)
        line = text.count("\n", 0, start) + 1
        out.append((match.group(2), line, start - (text.rfind("\n", 0, start) + 1) + 1))
    return out


def missing_files(doc: XmlDocument, urdf: Path, roots: tuple[Path, ...]) -> list[Diagnostic]:
    """A diagnostic at its URDF line for every mesh that does not resolve to a file."""
    lines = doc.source.lines
    out: list[Diagnostic] = []
    for uri, line, col in mesh_references("\n".join(lines)):
        where = locate(uri, urdf.parent, roots)
        if isinstance(where, UnresolvedUri):
            message = f"mesh {where.describe()}"
        elif not where.is_file():
            message = f"mesh file not found: {where}"
        else:
            continue
        source = lines[line - 1] if 0 < line <= len(lines) else ""
        out.append(Diagnostic(display_name(urdf), line, col, "", message, source))
    return out


def _state_group(joints: dict[str, float], groups: dict[str, tuple[str, ...]], fallback: str) -> str:
    """The smallest group that holds every joint of a state (`fallback` when none does)."""
    holding = [g for g, js in groups.items() if set(joints) <= set(js)]
    return min(holding, key=lambda g: len(groups[g])) if holding else fallback


def fold_mimic_joints(
    joints: dict[str, JointInfo], values: dict[str, float], tolerance: float = 1e-3
) -> tuple[dict[str, float], list[str]]:
    """A joint state without its mimic joints, as MoveIt reads one: a mimic joint's value is implied by
    the joint it follows. Values that agree with it (within `tolerance` [rad or m]) are dropped, with a note;
    one that disagrees is a ValueError naming both."""
    out: dict[str, float] = {}
    notes: list[str] = []
    for name, value in values.items():
        info = joints.get(name)
        if info is None or info.mimic is None:
            out[name] = value
            continue
        if info.mimic not in values:
            notes.append(f"{name} follows {info.mimic}, which the state does not give: ignored")
            continue
        implied = info.mimic_multiplier * values[info.mimic] + info.mimic_offset
        if abs(implied - value) > tolerance:
            raise ValueError(
                f"{name} = {value} disagrees with {info.mimic} = {values[info.mimic]}, which it follows "
                f"(it implies {implied:.6g}; tolerance {tolerance})"
            )
        notes.append(f"{name} follows {info.mimic}: its value agrees and is implied")
    return out, notes


@lru_cache(maxsize=16)
def _load_description(path: Path, environment_roots: tuple[Path, ...]) -> RobotDescription:
    loaded = load_file(path)
    config = validate_model(RobotConfig, loaded)
    directory = path.parent
    own = [(directory / Path(p).expanduser()).resolve() for p in config.package_paths]
    roots = (*own, *(r for r in environment_roots if r not in own))
    refs = [(key, path_problem(ref)) for key, ref in (("urdf", config.urdf), ("srdf", config.srdf))]
    bad = [loaded.diagnostic((key,), f"{problem}: name the {key.upper()} file") for key, problem in refs if problem]
    if bad:
        raise DiagnosticError(bad)
    errors = []
    found: dict[str, Path] = {}
    for key, uri in (("urdf", config.urdf), ("srdf", config.srdf)):
        try:
            where = locate(uri, directory, roots)
        except (OSError, RuntimeError) as exc:  # a symlink loop on the way
            errors.append(loaded.diagnostic((key,), f"cannot resolve the robot's files: {exc}"))
            continue
        if isinstance(where, UnresolvedUri):
            errors.append(loaded.diagnostic((key,), where.describe()))
            continue
        problem = regular_file_problem(where)
        if problem == "file not found":
            errors.append(loaded.diagnostic((key,), f"file not found: {printable(str(where))}"))
        elif problem is not None:
            errors.append(loaded.diagnostic((key,), f"{printable(str(where))}: {problem}: name the {key.upper()} file"))
        else:
            found[key] = where
    if errors:
        raise DiagnosticError(errors)
    urdf, srdf = found["urdf"], found["srdf"]
    urdf_doc = read_xml(urdf)
    srdf_doc = read_xml(srdf)
    joints, links = parse_urdf(urdf_doc)
    meshes = missing_files(urdf_doc, urdf, roots)
    if meshes:
        raise DiagnosticError(meshes)
    groups, states, disabled = parse_srdf(srdf_doc, joints)
    aliases = config.group_aliases
    named: dict[str, NamedState] = {}
    # a state may list mimic joints (MoveIt's SRDFs do): their values are implied by the joints they follow
    for name, state in [*states.items(), *config.named_states.items()]:
        group = state.group if state.group in groups else aliases.get(state.group, state.group)
        values = {k: v for k, v in state.joints.items() if k not in joints or joints[k].mimic is None}
        if group != state.group or values != state.joints:
            state = state.model_copy(update={"group": group, "joints": values or state.joints})
        named[name] = state
    if config.initial_positions and "initial_positions" not in named:
        values = {k: v for k, v in config.initial_positions.items() if k in joints and joints[k].mimic is None}
        if values:
            group = _state_group(values, groups, config.arm_group)
            named["initial_positions"] = NamedState(group=group, joints=values)
    return RobotDescription(
        config=config,
        directory=directory,
        urdf_path=urdf,
        srdf_path=srdf,
        joints=joints,
        links=links,
        groups=groups,
        named_states=named,
        disabled_collisions=disabled,
        collision_meshes=collision_meshes(urdf_doc),
        source=loaded,
        package_roots=roots,
    )


def clear_description_cache() -> None:
    """Forget the robots loaded so far (they are cached by path, for processes that rewrite robot files)."""
    _load_description.cache_clear()


def load_description(ref: str, relative_to: Path | None = None) -> RobotDescription:
    """Load a robot by name (under robots/) or path. Raises RobotNotFound or DiagnosticError."""
    problem = path_problem(ref)
    if problem is not None:
        raise RobotNotFound(ref, problem)
    try:
        path = robot_yaml_path(ref, relative_to)
        problem = regular_file_problem(path)
        if problem == "file not found":
            raise RobotNotFound(ref)
        if problem is not None:
            raise RobotNotFound(ref, f"{printable(str(path))}: {problem}")
        resolved = path.resolve()
    except (OSError, RuntimeError) as exc:  # a symlink loop or a name too long on the way
        raise RobotNotFound(ref, f"cannot read: {exc}") from None
    return _load_description(resolved, package_roots())


def read_description(path: Path) -> RobotDescription:
    """Load a robot.yaml from disk, bypassing the cache (for a file just written)."""
    return _load_description.__wrapped__(path.resolve(), package_roots())
