"""A robot's description without the heavy libraries: robot.yaml, plus the URDF and SRDF read as XML.

This is what `manipctl validate` needs for its semantic checks (groups, named states, links, joints, limits);
the pinocchio + coal model for planning is built in `manipctl.robot.model` from the same description.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

from manipctl.errors import UserError
from manipctl.robot.resources import available_robots, resolve_uri, robots_dir
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, display_name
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


@lru_cache(maxsize=16)
def _load_description(path: Path) -> RobotDescription:
    loaded = load_file(path)
    config = validate_model(RobotConfig, loaded)
    directory = path.parent
    urdf = resolve_uri(config.urdf, directory)
    srdf = resolve_uri(config.srdf, directory)
    errors = []
    for key, p in (("urdf", urdf), ("srdf", srdf)):
        if not p.exists():
            errors.append(loaded.diagnostic((key,), f"file not found: {p}"))
    if errors:
        raise DiagnosticError(errors)
    joints, links = parse_urdf(urdf)
    groups, states, disabled = parse_srdf(srdf, joints)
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
        collision_meshes=collision_meshes(urdf),
        source=loaded,
    )


def load_description(ref: str, relative_to: Path | None = None) -> RobotDescription:
    """Load a robot by name (under robots/) or path. Raises RobotNotFound or DiagnosticError."""
    path = robot_yaml_path(ref, relative_to)
    if not path.exists():
        raise RobotNotFound(ref)
    return _load_description(path.resolve())
