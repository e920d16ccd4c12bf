"""`manipctl robot import MOVEIT_CONFIG_DIR`: a robot.yaml from a MoveIt config package.

What MoveIt's Setup Assistant wrote is taken as it stands: the URDF (`.setup_assistant`'s package and path,
else a `.urdf` in `config/`), the SRDF (groups, group states, end effectors, disabled collisions; read from the
package in place), and `config/`'s kinematics.yaml, joint_limits.yaml, ompl_planning.yaml,
pilz_industrial_motion_planner_planning.yaml, chomp/stomp_planning.yaml, pilz_cartesian_limits.yaml and
initial_positions.yaml, each pasted where robot.yaml takes it. The URDF and SRDF are referred to by
`package://` URIs, with the package roots that hold them in `package_paths`.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manipctl.authoring.writer import WrittenRobot, home_values, relative, write_robot
from manipctl.errors import UserError
from manipctl.spec.description import JointInfo, parse_srdf, parse_urdf, read_xml
from manipctl.spec.loader import load_file
from manipctl.spec.resources import find_package, package_roots, robots_dir

PLANNING_FILES: dict[str, str] = {
    "ompl_planning.yaml": "ompl",
    "pilz_industrial_motion_planner_planning.yaml": "pilz",
    "chomp_planning.yaml": "chomp",
    "stomp_planning.yaml": "stomp",
}
"""config/ files that are planning pipelines, and the key robot.yaml's `planning` takes each under."""

_HOME_NAMES = ("home", "ready", "zero", "all-zeros", "initial")


@dataclass(frozen=True, slots=True)
class _Source:
    """Where one of the robot's files is: the package that holds it and the path inside."""

    package: str
    root: Path
    """The package's directory."""
    inner: str

    @property
    def path(self) -> Path:
        return self.root / self.inner

    @property
    def uri(self) -> str:
        return f"package://{self.package}/{self.inner}"


def _package_name(directory: Path) -> str | None:
    try:
        root = ET.parse(directory / "package.xml").getroot()
    except (OSError, ET.ParseError):
        return None
    name = root.findtext("name")
    return name.strip() if name else None


def _yaml(path: Path) -> Any:
    """A config file's data, through the strict loader (its errors name the file and line)."""
    return load_file(path).data


def _setup_assistant(config_dir: Path) -> dict[str, Any]:
    path = config_dir / ".setup_assistant"
    if not path.is_file():
        return {}
    data = _yaml(path)
    inner = data.get("moveit_setup_assistant_config") if isinstance(data, dict) else None
    return inner if isinstance(inner, dict) else {}


def _xacro_error(path: Path) -> UserError:
    return UserError(
        f"{path}: a xacro file; manipctl reads URDF and SRDF files only. Expand it first "
        f"(`xacro {path.name} > {path.name.removesuffix('.xacro')}`) and point the package at the result"
    )


def _locate_urdf(config_dir: Path, setup: dict[str, Any], roots: tuple[Path, ...]) -> _Source:
    urdf = setup.get("URDF")
    if isinstance(urdf, dict) and isinstance(urdf.get("package"), str) and isinstance(urdf.get("relative_path"), str):
        package, inner = urdf["package"], urdf["relative_path"]
        root = find_package(package, roots)
        if root is None:
            searched = ", ".join(str(r) for r in roots)
            raise UserError(
                f"{config_dir / '.setup_assistant'}: the URDF's package '{package}' was not found; searched: "
                f"{searched}. Give its directory (or the one holding it) with --package-path"
            )
        source = _Source(package, root, inner)
        if not source.path.is_file():
            raise UserError(f"{config_dir / '.setup_assistant'}: {source.path} does not exist")
        if source.path.name.endswith(".xacro"):
            raise _xacro_error(source.path)
        return source
    found = sorted((config_dir / "config").glob("*.urdf")) + sorted(config_dir.glob("*.urdf"))
    if not found:
        xacros = sorted((config_dir / "config").glob("*.urdf.xacro"))
        if xacros:
            raise _xacro_error(xacros[0])
        raise UserError(f"{config_dir}: no .setup_assistant naming the URDF and no .urdf in config/")
    return _Source(_package_name(config_dir) or config_dir.name, config_dir, relative(found[0], config_dir))


def _locate_srdf(config_dir: Path, setup: dict[str, Any]) -> _Source:
    srdf = setup.get("SRDF")
    package = _package_name(config_dir) or config_dir.name
    if isinstance(srdf, dict) and isinstance(srdf.get("relative_path"), str):
        source = _Source(package, config_dir, srdf["relative_path"])
        if source.path.name.endswith(".xacro"):
            raise _xacro_error(source.path)
        if not source.path.is_file():
            raise UserError(f"{config_dir / '.setup_assistant'}: {source.path} does not exist")
        return source
    found = sorted((config_dir / "config").glob("*.srdf"))
    if not found:
        xacros = sorted((config_dir / "config").glob("*.srdf.xacro"))
        if xacros:
            raise _xacro_error(xacros[0])
        raise UserError(f"{config_dir}: no SRDF in config/")
    return _Source(package, config_dir, relative(found[0], config_dir))


def _srdf_semantics(path: Path) -> tuple[str | None, str | None, list[tuple[str, str, str]], dict[str, str]]:
    """The SRDF's robot name, virtual joint child link, end effectors (name, group, parent link) and the
    tip link of each chain group."""
    try:
        root = ET.parse(path).getroot()
    except ET.ParseError as exc:
        raise UserError(f"{path}: XML error: {exc}") from None
    virtual = root.find("virtual_joint")
    effectors = [
        (e.get("name", ""), e.get("group", ""), e.get("parent_link", "")) for e in root.findall("end_effector")
    ]
    tips: dict[str, str] = {}
    for group in root.findall("group"):
        chain = group.find("chain")
        if chain is not None and chain.get("tip_link"):
            tips[group.get("name", "")] = chain.get("tip_link", "")
    return root.get("name"), virtual.get("child_link") if virtual is not None else None, effectors, tips


def _root_link(joints: dict[str, JointInfo], links: tuple[str, ...]) -> str:
    children = {j.child for j in joints.values()}
    roots = [link for link in links if link not in children]
    return roots[0] if roots else links[0]


def _leaf_link(joints: dict[str, JointInfo], group_joints: tuple[str, ...]) -> str:
    """The link at the end of a group's last joint, followed down fixed joints while there is only one."""
    link = joints[group_joints[-1]].child
    while True:
        below = [j for j in joints.values() if j.parent == link]
        if len(below) != 1 or below[0].type != "fixed":
            return link
        link = below[0].child


def _gripper(
    joints: dict[str, JointInfo], groups: dict[str, tuple[str, ...]], states: dict[str, Any], group: str,
) -> tuple[dict[str, Any] | None, dict[str, Any], list[str]]:
    """A gripper from an end-effector group whose actuated joints are prismatic fingers; with its open and
    closed states (the SRDF's, or new ones at the limits)."""
    fingers = [j for j in groups.get(group, ()) if joints[j].type == "prismatic" and joints[j].mimic is None]
    if len(fingers) != 1:
        return None, {}, []
    joint = joints[fingers[0]]
    followers = [j for j in joints.values() if j.mimic == joint.name]
    # two jaws moving together open the gap twice as fast as one
    scale = 2.0 if followers else 1.0
    table = [[joint.lower, round(scale * joint.lower, 6)], [joint.upper, round(scale * joint.upper, 6)]]
    own = {n: s for n, s in states.items() if s.group == group}
    open_state = next((n for n in own if "open" in n.lower()), None)
    closed_state = next((n for n in own if "clos" in n.lower()), None)
    extra: dict[str, Any] = {}
    notes: list[str] = []
    if open_state is None:
        open_state = "open"
        extra[open_state] = {"group": group, "joints": {joint.name: joint.upper}}
        notes.append(f"gripper state 'open' added: {joint.name} at its upper limit {joint.upper}")
    if closed_state is None:
        closed_state = "close"
        extra[closed_state] = {"group": group, "joints": {joint.name: joint.lower}}
        notes.append(f"gripper state 'close' added: {joint.name} at its lower limit {joint.lower}")
    finger_links = [joint.child, *(j.child for j in followers)]
    gripper = {
        "group": group,
        "joints": [joint.name],
        "width": {"joint": joint.name, "table": table},
        "open_state": open_state,
        "closed_state": closed_state,
        "max_effort": joint.effort if joint.effort > 0 else 20.0,
        "finger_links": finger_links,
    }
    return gripper, extra, notes


def import_moveit_config(
    config_dir: Path, package_paths: list[Path] | None = None, output: Path | None = None
) -> WrittenRobot:
    """Write robots/<name>/robot.yaml (or `output`) for a MoveIt config package; see the module docstring.
    Raises UserError or DiagnosticError for a package it cannot read or a robot that does not validate."""
    config_dir = config_dir.resolve()
    if not config_dir.is_dir():
        raise UserError(f"{config_dir}: not a directory (give a MoveIt config package)")
    # the config package's siblings first: a source checkout keeps the description package next to it
    given = [p.resolve() for p in package_paths or []]
    roots = (*given, config_dir.parent, *package_roots())
    setup = _setup_assistant(config_dir)
    urdf = _locate_urdf(config_dir, setup, roots)
    srdf = _locate_srdf(config_dir, setup)
    joints, links = parse_urdf(read_xml(urdf.path))
    groups, states, _ = parse_srdf(read_xml(srdf.path), joints)
    name, virtual_child, effectors, tips = _srdf_semantics(srdf.path)
    effector_groups = {g for _, g, _ in effectors}
    arms = [g for g in groups if g not in effector_groups and groups[g]]
    if not arms:
        raise UserError(f"{srdf.path}: no planning group with joints")
    chains = [g for g in arms if g in tips]
    arm = max(chains or arms, key=lambda g: len(groups[g]))
    robot_name = name or config_dir.name
    out = output.resolve() if output is not None else robots_dir() / robot_name / "robot.yaml"
    if out.suffix not in (".yaml", ".yml"):
        out = out / "robot.yaml"
    notes: list[str] = []

    # the first end effector's parent link, else the chain's tip, else the link after the group's last joint
    tcp_link = next((p for _, _, p in effectors if p), None) or tips.get(arm) or _leaf_link(joints, groups[arm])
    gripper: dict[str, Any] | None = None
    gripper_states: dict[str, Any] = {}
    gripper_notes: list[str] = []
    for _, group, _ in effectors:
        gripper, gripper_states, gripper_notes = _gripper(joints, groups, states, group)
        if gripper is not None:
            break
    notes += gripper_notes
    if gripper is None:
        notes.append("no gripper found: the robot is for motion-only tasks")

    cfg = config_dir / "config"
    loaded: dict[str, Any] = {}
    for file in ("kinematics.yaml", "joint_limits.yaml", "pilz_cartesian_limits.yaml", "initial_positions.yaml",
                 *PLANNING_FILES):
        if (cfg / file).is_file():
            data = _yaml(cfg / file)
            if isinstance(data, dict):
                loaded[file] = data
    named_states: dict[str, Any] = dict(gripper_states)
    arm_states = [n for n, s in states.items() if s.group == arm]
    initial = loaded.get("initial_positions.yaml", {}).get("initial_positions")
    home = next((n for n in _HOME_NAMES if n in arm_states), None) or (arm_states[0] if arm_states else None)
    if home is None and isinstance(initial, dict):
        home = "initial_positions"
    if home is None:
        home = "home"
        named_states["home"] = {"group": arm, "joints": home_values(joints, list(groups[arm]))}
        notes.append("named state 'home' added: the URDF's zero, or mid-limits where zero is outside them")

    config: dict[str, Any] = {
        "name": robot_name,
        "description": f"imported from the MoveIt config package {_package_name(config_dir) or config_dir.name}",
        "urdf": urdf.uri,
        "srdf": srdf.uri,
        "package_paths": sorted({relative(urdf.root.parent, out.parent), relative(srdf.root.parent, out.parent)}),
        "base_link": virtual_child or _root_link(joints, links),
        "arm_group": arm,
        "home": home,
        "tcp": {"link": tcp_link},
    }
    if gripper is not None:
        config["gripper"] = gripper
    if named_states:
        config["named_states"] = named_states
    limits = loaded.get("joint_limits.yaml", {})
    if isinstance(limits.get("joint_limits"), dict):
        config["joint_limits"] = {j: v for j, v in limits["joint_limits"].items() if j in joints}
    for key in ("default_velocity_scaling_factor", "default_acceleration_scaling_factor"):
        if key in limits:
            config[key] = limits[key]
    cartesian = loaded.get("pilz_cartesian_limits.yaml", {}).get("cartesian_limits")
    if isinstance(cartesian, dict):
        config["cartesian_limits"] = cartesian
    if isinstance(initial, dict):
        config["initial_positions"] = {j: v for j, v in initial.items() if j in joints}
    planning: dict[str, Any] = {}
    runnable = [key for file, key in PLANNING_FILES.items() if file in loaded and key in ("ompl", "pilz")]
    if runnable:
        planning["planning_pipelines"] = {"pipeline_names": runnable}
    for file, key in PLANNING_FILES.items():
        if file in loaded:
            planning[key] = loaded[file]
    if "kinematics.yaml" in loaded:
        planning["kinematics"] = loaded["kinematics.yaml"]
    if planning:
        config["planning"] = planning
    return write_robot(config, out, notes=notes)


__all__ = ["PLANNING_FILES", "import_moveit_config"]
