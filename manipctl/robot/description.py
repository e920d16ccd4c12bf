"""A robot's description without the heavy libraries: robot.yaml, plus the URDF and SRDF read as XML.

This is what `manipctl validate` needs for its semantic checks (groups, named states, links, joints, limits);
the pinocchio + coal model for planning is built in `manipctl.robot.model` from the same description.
"""

from __future__ import annotations

import math
import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from xml.parsers import expat

from manipctl.errors import UserError
from manipctl.robot.resources import available_robots, resolve_uri, robots_dir
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, Mark, SourceText, display_name, printable
from manipctl.spec.files import UnreadableFile, path_problem, read_regular, regular_file_problem
from manipctl.spec.loader import LoadedYaml, load_file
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

    @property
    def name(self) -> str:
        return self.config.name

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


@lru_cache(maxsize=16)
def _load_description(path: Path) -> RobotDescription:
    loaded = load_file(path)
    config = validate_model(RobotConfig, loaded)
    directory = path.parent
    refs = [(key, path_problem(ref)) for key, ref in (("urdf", config.urdf), ("srdf", config.srdf))]
    bad = [loaded.diagnostic((key,), f"{problem}: name the {key.upper()} file") for key, problem in refs if problem]
    if bad:
        raise DiagnosticError(bad)
    try:
        urdf = resolve_uri(config.urdf, directory)
        srdf = resolve_uri(config.srdf, directory)
    except (OSError, RuntimeError) as exc:  # a symlink loop on the way
        raise DiagnosticError([loaded.diagnostic(("urdf",), f"cannot resolve the robot's files: {exc}")]) from None
    errors = []
    for key, p in (("urdf", urdf), ("srdf", srdf)):
        problem = regular_file_problem(p)
        if problem == "file not found":
            errors.append(loaded.diagnostic((key,), f"file not found: {printable(str(p))}"))
        elif problem is not None:
            errors.append(loaded.diagnostic((key,), f"{printable(str(p))}: {problem}: name the {key.upper()} file"))
    if errors:
        raise DiagnosticError(errors)
    urdf_doc = read_xml(urdf)
    srdf_doc = read_xml(srdf)
    joints, links = parse_urdf(urdf_doc)
    groups, states, disabled = parse_srdf(srdf_doc, joints)
    named = dict(states)
    named.update(config.named_states)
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
    return _load_description(resolved)
