"""A robot's description without the heavy libraries: robot.yaml, plus the URDF and SRDF read as XML.

This is what `manipctl validate` needs for its semantic checks (groups, named states, links, joints, limits);
the pinocchio + coal model for planning is built in `manipctl.robot.model` from the same description.
"""

from __future__ import annotations

import math
import re
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from manipctl.errors import UserError
from manipctl.robot.resources import UnresolvedUri, available_robots, locate, package_roots, robots_dir
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, display_name
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.planning import merge_planning, rename_groups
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


def _float(el: ET.Element | None, attr: str, default: float) -> float:
    if el is None or el.get(attr) is None:
        return default
    try:
        return float(el.get(attr, default))
    except ValueError:
        return default


def _xml_error(path: Path, exc: ET.ParseError) -> DiagnosticError:
    line, col = exc.position
    return DiagnosticError([Diagnostic(display_name(path), line, col + 1, "", f"XML error: {exc}")])


def collision_meshes(path: Path) -> dict[str, tuple[str, ...]]:
    """Collision mesh file names (basenames) of each link of a URDF."""
    root = ET.parse(path).getroot()
    out: dict[str, tuple[str, ...]] = {}
    for link in root.findall("link"):
        names = [Path(m.get("filename", "")).name for m in link.findall("collision/geometry/mesh") if m.get("filename")]
        out[link.get("name", "")] = tuple(names)
    return out


def parse_urdf(path: Path) -> tuple[dict[str, JointInfo], tuple[str, ...]]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise _xml_error(path, exc) from None
    links = tuple(el.get("name", "") for el in root.findall("link"))
    joints: dict[str, JointInfo] = {}
    for el in root.findall("joint"):
        jtype = el.get("type", "fixed")
        limit = el.find("limit")
        mimic = el.find("mimic")
        if jtype == "continuous":
            lower, upper = -math.pi, math.pi
        else:
            lower, upper = _float(limit, "lower", 0.0), _float(limit, "upper", 0.0)
        parent = el.find("parent")
        child = el.find("child")
        joints[el.get("name", "")] = JointInfo(
            name=el.get("name", ""),
            type=jtype,
            parent=parent.get("link", "") if parent is not None else "",
            child=child.get("link", "") if child is not None else "",
            lower=lower,
            upper=upper,
            velocity=_float(limit, "velocity", 0.0),
            effort=_float(limit, "effort", 0.0),
            mimic=mimic.get("joint") if mimic is not None else None,
            mimic_multiplier=_float(mimic, "multiplier", 1.0),
            mimic_offset=_float(mimic, "offset", 0.0),
        )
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
    path: Path, joints: dict[str, JointInfo]
) -> tuple[dict[str, tuple[str, ...]], dict[str, NamedState], tuple[tuple[str, str], ...]]:
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise _xml_error(path, exc) from None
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
    for el in root.findall("group_state"):
        values = {j.get("name", ""): float(j.get("value", "0")) for j in el.findall("joint")}
        values = {k: v for k, v in values.items() if k in joints}
        if values:
            states[el.get("name", "")] = NamedState(group=el.get("group", ""), joints=values)
    disabled = tuple((el.get("link1", ""), el.get("link2", "")) for el in root.findall("disable_collisions"))
    return groups, states, disabled


def robot_yaml_path(ref: str, relative_to: Path | None = None) -> Path:
    """`panda` -> robots/panda/robot.yaml; a path to a robot.yaml or its directory stays a path."""
    as_path = Path(ref)
    if relative_to is not None and not as_path.is_absolute() and ("/" in ref or ref.endswith(".yaml")):
        as_path = (relative_to / as_path).resolve()
    if as_path.suffix in (".yaml", ".yml"):
        return as_path
    if as_path.is_dir() and (as_path / "robot.yaml").exists():
        return as_path / "robot.yaml"
    return robots_dir() / ref / "robot.yaml"


class RobotNotFound(UserError):
    def __init__(self, ref: str) -> None:
        names = available_robots()
        hint = closest(ref, names)
        did = f" (did you mean '{hint}'?)" if hint else ""
        super().__init__(f"unknown robot '{ref}'{did}; robots: {', '.join(names) or '(none)'}")


_MESH_TAG = re.compile(r"""<mesh\b[^>]*?\bfilename\s*=\s*(["'])(.*?)\1""", re.DOTALL)
_COMMENT = re.compile(r"<!--.*?-->", re.DOTALL)


def mesh_references(urdf: Path) -> list[tuple[str, int, int]]:
    """Every mesh file a URDF refers to (visual and collision), with its line and column (1-based)."""
    text = urdf.read_text(encoding="utf-8", errors="replace")
    # blank out comments, keeping offsets, so that a commented-out mesh is not reported
    text = _COMMENT.sub(lambda m: re.sub(r"[^\n]", " ", m.group(0)), text)
    out: list[tuple[str, int, int]] = []
    for match in _MESH_TAG.finditer(text):
        start = match.start(2)
        line = text.count("\n", 0, start) + 1
        out.append((match.group(2), line, start - (text.rfind("\n", 0, start) + 1) + 1))
    return out


def missing_files(urdf: Path, roots: tuple[Path, ...]) -> list[Diagnostic]:
    """A diagnostic at its URDF line for every mesh that does not resolve to a file."""
    lines = urdf.read_text(encoding="utf-8", errors="replace").splitlines()
    out: list[Diagnostic] = []
    for uri, line, col in mesh_references(urdf):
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
    errors = []
    found: dict[str, Path] = {}
    for key, uri in (("urdf", config.urdf), ("srdf", config.srdf)):
        where = locate(uri, directory, roots)
        if isinstance(where, UnresolvedUri):
            errors.append(loaded.diagnostic((key,), where.describe()))
        elif not where.is_file():
            errors.append(loaded.diagnostic((key,), f"file not found: {where}"))
        else:
            found[key] = where
    if errors:
        raise DiagnosticError(errors)
    urdf, srdf = found["urdf"], found["srdf"]
    joints, links = parse_urdf(urdf)
    meshes = missing_files(urdf, roots)
    if meshes:
        raise DiagnosticError(meshes)
    groups, states, disabled = parse_srdf(srdf, joints)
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
        collision_meshes=collision_meshes(urdf),
        source=loaded,
        package_roots=roots,
    )


def load_description(ref: str, relative_to: Path | None = None) -> RobotDescription:
    """Load a robot by name (under robots/) or path. Raises RobotNotFound or DiagnosticError."""
    path = robot_yaml_path(ref, relative_to)
    if not path.exists():
        raise RobotNotFound(ref)
    return _load_description(path.resolve(), package_roots())


def read_description(path: Path) -> RobotDescription:
    """Load a robot.yaml from disk, bypassing the cache (for a file just written)."""
    return _load_description.__wrapped__(path.resolve(), package_roots())


def clear_description_cache() -> None:
    """Forget every loaded robot (after a robot.yaml was rewritten in place)."""
    _load_description.cache_clear()
