"""`manipctl robot init URDF`: a robot (robot.yaml + SRDF) for a URDF that has no MoveIt config, the core of
MoveIt Setup Assistant.

- Planning group `arm`: the chain from the base (the URDF's root, or `base`) to the tip (`tip`, else the link
  after the last arm joint of the longest chain, followed down single fixed joints: a flange or tool frame).
  Joints whose name or child link says finger / gripper / jaw / claw / hand are not arm joints.
- Gripper: the prismatic finger joints below the tip (one actuated, mimic joints following), with a group
  `gripper`, a width table from the joint limits and `open` / `close` states at the limits.
- Disabled collision pairs by sampling (`manipctl.robot.self_collision`, seeded).
- TCP at the tip; `home` at the URDF's zero, or mid-limits where zero is outside the limits.
"""

from __future__ import annotations

import re
import xml.etree.ElementTree as ET
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from manipctl.authoring.writer import WrittenRobot, home_values, relative, write_robot
from manipctl.errors import UserError
from manipctl.spec.description import JointInfo, parse_urdf, read_description, read_xml
from manipctl.spec.resources import PACKAGE_PREFIX, locate, robots_dir, share_dirs

_GRIPPER_WORDS = re.compile(r"finger|gripper|jaw|claw|hand|knuckle", re.IGNORECASE)
_NAME = re.compile(r"[^A-Za-z0-9_-]+")
_TOOL_WORDS = re.compile(r"tool|tcp|flange|ee|end_effector|eef", re.IGNORECASE)


def _is_gripper_joint(joint: JointInfo) -> bool:
    return bool(_GRIPPER_WORDS.search(joint.name) or _GRIPPER_WORDS.search(joint.child))


def _children(joints: dict[str, JointInfo]) -> dict[str, list[JointInfo]]:
    out: dict[str, list[JointInfo]] = {}
    for j in joints.values():
        out.setdefault(j.parent, []).append(j)
    return out


def _path(joints: dict[str, JointInfo], base: str, tip: str) -> list[JointInfo] | None:
    """The joints from `base` down to `tip`, or None when `tip` is not below `base`."""
    by_child = {j.child: j for j in joints.values()}
    out: list[JointInfo] = []
    link = tip
    while link != base:
        joint = by_child.get(link)
        if joint is None:
            return None
        out.append(joint)
        link = joint.parent
    return list(reversed(out))


def _arm_joint(joint: JointInfo) -> bool:
    return joint.movable and joint.mimic is None and not _is_gripper_joint(joint)


def _auto_tip(joints: dict[str, JointInfo], base: str) -> str:
    """The link after the last arm joint of the chain with the most arm joints, then down single fixed joints
    that are not gripper parts (a flange, `tool0`, an end-effector frame)."""
    children = _children(joints)
    best: tuple[int, str] = (0, base)

    def walk(link: str, count: int, last: str) -> None:
        nonlocal best
        if count > best[0]:
            best = (count, last)
        for j in children.get(link, []):
            arm = _arm_joint(j)
            walk(j.child, count + arm, j.child if arm else last)

    walk(base, 0, base)
    tip = best[1]
    while True:
        fixed = [j for j in children.get(tip, []) if j.type == "fixed" and not _is_gripper_joint(j)]
        if any(j.movable for j in children.get(tip, [])) or not fixed:
            return tip
        if len(fixed) > 1:  # a flange and a frame beside it: the tool frame by its name, else stay
            named = [j for j in fixed if _TOOL_WORDS.search(j.child)]
            if not named:
                return tip
            fixed = sorted(named, key=lambda j: (not j.child.lower().startswith(("tool", "tcp")), j.child))
        tip = fixed[0].child


def _root(joints: dict[str, JointInfo], links: tuple[str, ...]) -> str:
    children = {j.child for j in joints.values()}
    roots = [link for link in links if link not in children]
    if len(roots) != 1:
        raise UserError(f"the URDF has {len(roots)} root links ({', '.join(roots)}); give --base")
    return roots[0]


def _srdf(name: str, base: str, tip: str, gripper: list[str], states: dict[str, tuple[str, dict[str, float]]],
          disabled: Sequence[tuple[str, str, str]]) -> str:
    robot = ET.Element("robot", name=name)
    arm = ET.SubElement(robot, "group", name="arm")
    ET.SubElement(arm, "chain", base_link=base, tip_link=tip)
    if gripper:
        group = ET.SubElement(robot, "group", name="gripper")
        for joint in gripper:
            ET.SubElement(group, "joint", name=joint)
    for state, (group_name, values) in states.items():
        el = ET.SubElement(robot, "group_state", name=state, group=group_name)
        for joint, value in values.items():
            ET.SubElement(el, "joint", name=joint, value=repr(float(value)))
    if gripper:
        ET.SubElement(robot, "end_effector", name="gripper", parent_link=tip, group="gripper")
    for link1, link2, reason in disabled:
        ET.SubElement(robot, "disable_collisions", link1=link1, link2=link2, reason=reason)
    ET.indent(robot)
    return '<?xml version="1.0"?>\n<!-- written by manipctl robot init -->\n' + ET.tostring(robot, "unicode") + "\n"


def _urdf_reference(urdf: Path, directory: Path) -> str:
    """example-robot-data's URDFs by their package URI (they move with the installation), others relative."""
    for share in share_dirs():
        try:
            inner = urdf.resolve().relative_to(share.resolve())
        except ValueError:
            continue
        return PACKAGE_PREFIX + inner.as_posix()
    return relative(urdf, directory)


def init_robot(
    urdf: str, output: Path | None = None, *, base: str | None = None, tip: str | None = None,
    name: str | None = None, samples: int = 2000, seed: int = 0, package_paths: list[Path] | None = None,
) -> WrittenRobot:
    """Write robots/<name>/robot.yaml and <name>.srdf (or under `output`) for a bare URDF; see the module
    docstring. Raises UserError or DiagnosticError."""
    where = locate(urdf, Path.cwd())
    if not isinstance(where, Path):
        raise UserError(where.describe())
    if not where.is_file():
        raise UserError(f"{where}: no such URDF")
    joints, links = parse_urdf(read_xml(where))
    if not joints:
        raise UserError(f"{where}: the URDF has no joints")
    base_link = base or _root(joints, links)
    if base_link not in links:
        raise UserError(f"base link '{base_link}' is not in the URDF; links: {', '.join(links)}")
    tip_link = tip or _auto_tip(joints, base_link)
    chain = _path(joints, base_link, tip_link)
    if chain is None:
        raise UserError(f"tip link '{tip_link}' is not below base link '{base_link}'")
    arm_joints = [j.name for j in chain if j.movable and j.mimic is None]
    if not arm_joints:
        raise UserError(f"no movable joint between {base_link} and {tip_link}: give --base / --tip")
    try:
        robot_name = name or _NAME.sub("_", ET.parse(where).getroot().get("name") or where.stem).strip("_")
    except ET.ParseError as exc:
        raise UserError(f"{where}: XML error: {exc}") from None
    robot_name = robot_name or "robot"
    out = output.resolve() if output is not None else robots_dir() / robot_name / "robot.yaml"
    if out.suffix not in (".yaml", ".yml"):
        out = out / "robot.yaml"
    directory = out.parent
    directory.mkdir(parents=True, exist_ok=True)
    notes: list[str] = [f"arm: {len(arm_joints)} joints from {base_link} to {tip_link}"]

    below = {j.name for j in joints.values() if _path(joints, tip_link, j.child) is not None}
    fingers = [j for j in joints.values() if j.name in below and j.type == "prismatic" and j.mimic is None]
    states: dict[str, tuple[str, dict[str, float]]] = {"home": ("arm", home_values(joints, arm_joints))}
    gripper: dict[str, Any] | None = None
    if len(fingers) == 1:
        finger = fingers[0]
        followers = [j for j in joints.values() if j.mimic == finger.name]
        scale = 2.0 if followers else 1.0
        states["open"] = ("gripper", {finger.name: finger.upper})
        states["close"] = ("gripper", {finger.name: finger.lower})
        gripper = {
            "group": "gripper",
            "joints": [finger.name],
            "width": {"joint": finger.name, "table": [[finger.lower, round(scale * finger.lower, 6)],
                                                      [finger.upper, round(scale * finger.upper, 6)]]},
            "open_state": "open",
            "closed_state": "close",
            "max_effort": finger.effort if finger.effort > 0 else 20.0,
            "finger_links": sorted({finger.child, *(j.child for j in followers)}),
        }
        notes.append(f"gripper: {finger.name} ({len(followers)} mimic joint(s)), width table from its limits")
    else:
        notes.append("no prismatic finger joint below the tip: no gripper (motion-only tasks)")
    srdf_path = directory / f"{robot_name}.srdf"
    config: dict[str, Any] = {
        "name": robot_name,
        "description": f"set up by manipctl robot init from {where.name}",
        "urdf": _urdf_reference(where, directory),
        "srdf": srdf_path.name,
        **({"package_paths": [relative(p, directory) for p in package_paths]} if package_paths else {}),
        "base_link": base_link,
        "arm_group": "arm",
        "home": "home",
        "tcp": {"link": tip_link},
        **({"gripper": gripper} if gripper is not None else {}),
        "planning": {
            "planning_pipelines": {"pipeline_names": ["ompl", "pilz"]},
            "planner_configs": {"RRTConnect": {"type": "geometric::RRTConnect", "range": 0.0}},
            "arm": {"planner_configs": ["RRTConnect"], "default_planner_config": "RRTConnect",
                    "longest_valid_segment_fraction": 0.005},
            "kinematics": {"arm": {"kinematics_solver": "trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin",
                                   "kinematics_solver_timeout": 0.05, "kinematics_solver_attempts": 3}},
            "plan_request_params": {"planning_attempts": 1, "planning_pipeline": "ompl", "planning_time": 5.0,
                                    "max_velocity_scaling_factor": 0.5, "max_acceleration_scaling_factor": 0.5},
        },
    }
    gripper_joints = [gripper["joints"][0]] if gripper is not None else []
    # a first SRDF without disabled pairs gives the model the sampling runs on
    srdf_path.write_text(_srdf(robot_name, base_link, tip_link, gripper_joints, states, []), encoding="utf-8")
    out.write_text(yaml.safe_dump(config, sort_keys=False), encoding="utf-8")
    description = read_description(out)
    from manipctl.robot.model import RobotModel
    from manipctl.robot.self_collision import disabled_collisions

    model = RobotModel(description)
    pairs = disabled_collisions(model, model.neutral(), np.random.default_rng(seed), samples)
    counts = {r: sum(1 for p in pairs if p.reason == r) for r in ("Adjacent", "Default", "Always", "Never")}
    notes.append("disabled collision pairs (" + ", ".join(f"{n} {r}" for r, n in counts.items())
                 + f"; {samples} samples, seed {seed})")
    disabled = [(p.link1, p.link2, p.reason) for p in pairs]
    srdf_path.write_text(_srdf(robot_name, base_link, tip_link, gripper_joints, states, disabled), encoding="utf-8")
    home = _collision_free_home(out, arm_joints, [v for g, v in states.values() if g == "gripper"],
                                np.random.default_rng(seed))
    if home is None:
        notes.append("no collision-free home found near the zero / mid-limits configuration: 'home' collides")
    elif home != states["home"][1]:
        states["home"] = ("arm", home)
        notes.append("home: the zero / mid-limits configuration collides (with the robot or the floor), so home "
                     "is the nearest collision-free sample")
        srdf_path.write_text(_srdf(robot_name, base_link, tip_link, gripper_joints, states, disabled),
                             encoding="utf-8")
    return write_robot(config, out, notes=notes)


HOME_SAMPLES = 2000
"""Random configurations tried for a collision-free home when the zero / mid-limits one collides."""


def _collision_free_home(
    robot_yaml: Path, arm_joints: list[str], gripper_states: list[dict[str, float]], rng: np.random.Generator
) -> dict[str, float] | None:
    """`home` as written if it is free of collisions (self and floor, every gripper state), else the nearest
    free one of `HOME_SAMPLES` random arm configurations; None when none is free."""
    from manipctl.planning.collision import world_from_reference
    from manipctl.robot.model import RobotModel

    model = RobotModel(read_description(robot_yaml))
    world = world_from_reference(model, "empty")
    group = model.group("arm")
    base = model.neutral()
    fulls = [model.configuration(s, base) for s in gripper_states] or [base]
    q0 = base[group.q_indices]
    lower = np.clip(group.lower, -np.pi, np.pi)
    upper = np.clip(group.upper, -np.pi, np.pi)
    candidates = np.vstack([q0[None, :], rng.uniform(lower, upper, size=(HOME_SAMPLES, group.dof))])
    free = np.ones(len(candidates), dtype=bool)
    for full in fulls:
        Q = np.repeat(full[None, :], len(candidates), axis=0)
        Q[:, group.q_indices] = candidates
        free &= ~np.asarray(world.in_collision_batch(Q), dtype=bool)
    if not free.any():
        return None
    distance = np.where(free, np.linalg.norm(candidates - q0, axis=1), np.inf)
    best = candidates[int(np.argmin(distance))]
    return {name: round(float(v), 4) if int(np.argmin(distance)) else float(v) for name, v in zip(
        group.joint_names, best, strict=True)}


__all__ = ["init_robot"]
