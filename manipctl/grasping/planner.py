"""Score and rank grasp candidates on the run's robot and collision world (seed 000's GraspPlanner).

A candidate is kept when its pre-grasp has a collision-free IK solution and the straight descent from there
to the grasp is collision-free (the fingers may touch the grasped object on the way down). Candidates out of
the arm's reach, or whose hand alone collides at the pre-grasp or the grasp, are rejected before any IK.
Its score in [0, 1] is a weighted sum of the top-down preference, the fit (face-aligned grasps of a box
are narrowest), the robot-world clearance at the grasp and how close the pre-grasp configuration is to the
current one.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from manipctl.failures import FailureReason
from manipctl.grasping.candidates import (
    BoxShape,
    CylinderShape,
    GripperGeometry,
    SamplingOptions,
    Shape,
    SphereShape,
    pre_grasp_pose,
    sample_grasps,
)
from manipctl.grasps import GraspCandidate
from manipctl.planning.cartesian import CartesianFailure
from manipctl.planning.sequence import LineSettings
from manipctl.robot.kinematics import IkFailure
from manipctl.runtime import StepError
from manipctl.spec.scene import BoxObject, CylinderObject, MeshObject, SceneObject, SphereObject

if TYPE_CHECKING:
    from manipctl.robot.model import Group
    from manipctl.runtime import RunContext

W_TOP = 0.35
"""Weight of the top-down preference."""
W_SNUG = 0.25
"""Weight of the fit: the narrowest sampled width / this candidate's width (1 for face-aligned box grasps)."""
W_CLEARANCE = 0.2
"""Weight of the robot-world clearance at the grasp."""
W_CLOSE = 0.2
"""Weight of the joint-space closeness of the pre-grasp to the current state."""
CLEARANCE_FULL = 0.05
"""Clearance [m] that earns the full clearance score."""
JOINT_SCALE = 2.0
"""Joint distance [rad] at which the closeness score falls to 1/e."""


@dataclass(frozen=True)
class RankedGrasp:
    """A feasible candidate with its IK solutions (full configurations)."""

    candidate: GraspCandidate
    q_pre: np.ndarray
    q_grasp: np.ndarray
    clearance: float
    """Smallest robot-world distance at the grasp [m] (the target object excluded)."""


@dataclass(frozen=True)
class GraspPlan:
    """Ranked feasible grasps (best first) and the candidates that were rejected, with why."""

    ranked: tuple[RankedGrasp, ...]
    rejected: tuple[tuple[GraspCandidate, str], ...]
    sampled: int
    """Number of geometric candidates sampled."""
    unchecked: tuple[GraspCandidate, ...] = ()
    """Sampled candidates never checked (enough feasible ones were found first, or the budget ran out)."""


def gripper_geometry(ctx: RunContext) -> GripperGeometry:
    """The sampler's view of the robot's TCP and gripper (robot.yaml `tcp` and `gripper`)."""
    cfg = ctx.resolved.robot.config
    if cfg.gripper is None:
        raise StepError("the robot has no gripper")
    widths = [row[1] for row in cfg.gripper.width.table]
    a, c = cfg.tcp.approach_axis, cfg.tcp.closing_axis
    return GripperGeometry(
        approach_axis=(float(a[0]), float(a[1]), float(a[2])),
        closing_axis=(float(c[0]), float(c[1]), float(c[2])),
        max_width=float(max(widths)),
        min_width=0.0,
        fixed_jaw=cfg.gripper.jaw_center == "fixed_jaw",
    )


def shape_of(obj: SceneObject, base_dir: Path) -> Shape:
    """The sampler's shape of a scene object; a mesh becomes its bounding box."""
    if isinstance(obj, BoxObject):
        return BoxShape((float(obj.size[0]), float(obj.size[1]), float(obj.size[2])))
    if isinstance(obj, CylinderObject):
        return CylinderShape(float(obj.radius), float(obj.length))
    if isinstance(obj, SphereObject):
        return SphereShape(float(obj.radius))
    assert isinstance(obj, MeshObject)
    import coal

    path = (base_dir / obj.file).resolve()
    if not path.is_file():
        raise StepError(f"mesh file not found: {path}")
    mesh = coal.MeshLoader().load(str(path), np.asarray(obj.scale, dtype=float))
    mesh.computeLocalAABB()
    lo = np.asarray(mesh.aabb_local.min_, dtype=float)
    hi = np.asarray(mesh.aabb_local.max_, dtype=float)
    size, center = hi - lo, 0.5 * (hi + lo)
    return BoxShape(
        (float(size[0]), float(size[1]), float(size[2])), (float(center[0]), float(center[1]), float(center[2]))
    )


def _se3(T: np.ndarray) -> pin.SE3:
    return pin.SE3(np.asarray(T[:3, :3], dtype=float), np.asarray(T[:3, 3], dtype=float))


def _orientation_distance(R_a: np.ndarray, R_b: np.ndarray) -> float:
    cos = 0.5 * (float(np.trace(R_a.T @ R_b)) - 1.0)
    return math.acos(max(-1.0, min(1.0, cos)))


def _why(failure: IkFailure) -> str:
    if failure.reason == FailureReason.COLLISION:
        return "in collision"
    return f"unreachable (IK: {failure.reason.value})"


PREFILTER_REASONS = ("pre-grasp out of reach", "grasp out of reach", "pre-grasp in collision (the hand alone",
                     "grasp in collision (the hand alone")
"""How the reasons of candidates rejected without IK begin."""


def _hand_message(where: str, pairs: str) -> str:
    return f"{where} in collision (the hand alone: {pairs})"


def _poses(ctx: RunContext, candidate: GraspCandidate) -> tuple[pin.SE3, pin.SE3]:
    """(T_pre, T_grasp) of a candidate, T_world_tcp."""
    approach = ctx.resolved.robot.config.tcp.approach_axis
    return _se3(pre_grasp_pose(candidate, approach)), _se3(candidate.T_world_tcp)


def prefilter(ctx: RunContext, name: str, candidates: Sequence[GraspCandidate], group: Group) -> list[str | None]:
    """Why each candidate fails without any IK (None: it may be feasible): the pre-grasp or the grasp out of
    the arm's reach from its shoulder, or the hand alone in collision there (every IK solution would collide).
    The fingers may touch the object at the grasp only; the world is left with them allowed."""
    solver = ctx.ik_solver(group)
    q_now = ctx.q()
    shoulder, reach = solver.shoulder(q_now), solver.reach(q_now)
    poses = [_poses(ctx, c) for c in candidates]
    out: list[str | None] = []
    for T_pre, T_grasp in poses:
        why = None
        for where, T in (("pre-grasp", T_pre), ("grasp", T_grasp)):
            p_base = ctx.T_world_base.actInv(T).translation
            if why is None and float(np.linalg.norm(p_base - shoulder)) > reach * 1.002 + 1e-4:
                why = f"{where} out of reach"
        out.append(why)
    # one world state per phase: every change of the allowed contacts rebuilds the collision model
    ctx.allow_fingers(name, False)
    for k, (T_pre, _) in enumerate(poses):
        if out[k] is None:
            pre = ctx.world.tool_collisions(q_now, T_pre)
            if pre.in_collision:
                out[k] = _hand_message("pre-grasp", ", ".join(p.describe() for p in pre.pairs[:2]))
    ctx.allow_fingers(name, True)
    for k, (_, T_grasp) in enumerate(poses):
        if out[k] is None:
            grasp = ctx.world.tool_collisions(q_now, T_grasp)
            if grasp.in_collision:
                out[k] = _hand_message("grasp", ", ".join(p.describe() for p in grasp.pairs[:2]))
    return out


def evaluate(
    ctx: RunContext, name: str, candidate: GraspCandidate, group: Group, *, filtered: bool = False
) -> RankedGrasp | str:
    """IK at the pre-grasp (collision-free) and the straight descent to the grasp, or why the candidate is
    infeasible (`filtered`: the caller already ran `prefilter` on it)."""
    if not filtered:
        why = prefilter(ctx, name, [candidate], group)[0]
        if why is not None:
            return why
    T_pre, T_grasp = _poses(ctx, candidate)
    # the fingers may touch the object at the grasp, not at the pre-grasp (nor on the way there)
    ctx.allow_fingers(name, False)
    pre = ctx.solve_ik(T_pre, group)
    ctx.allow_fingers(name, True)
    if isinstance(pre, IkFailure):
        return f"pre-grasp {_why(pre)}"
    # the pick descends from the pre-grasp in a straight line: that line is the check (and far cheaper than a
    # grasp IK that exhausts its restarts when the arm collides there)
    down = ctx.kin.line(pre.q, [T_grasp], group, LineSettings())
    if isinstance(down, CartesianFailure):
        return f"descent to the grasp {ctx.kin.line_message(down)}"
    q_grasp = np.array(pre.q, dtype=float)
    q_grasp[group.q_indices] = down.path.goal
    others = [n for n in ctx.world.object_names if n != name]
    report = ctx.world.distance_report(q_grasp, names=others) if others else None
    clearance = report.distance if report is not None else CLEARANCE_FULL
    return RankedGrasp(candidate, pre.q, q_grasp, clearance)


def plan_grasps(
    ctx: RunContext,
    name: str,
    group: Group,
    options: SamplingOptions,
    *,
    max_candidates: int,
    score_threshold: float = 0.0,
    max_evaluations: int | None = None,
) -> GraspPlan:
    """Sample grasps of object `name` at its simulated pose, check them on the robot, and rank them.

    Candidates are checked in order of a cheap prior (top-down preference, then orientation closeness to the
    current TCP) until `max_candidates` feasible ones are found or `max_evaluations` (default 4 x
    max_candidates) were checked. The fingers are allowed to touch the object afterwards.
    """
    if name not in ctx.resolved.objects:
        raise StepError(f"unknown object '{name}'")
    obj = ctx.resolved.objects[name]
    ctx.sync_world()
    ctx.allow_fingers(name)
    T_obj = ctx.frame_pose(name)
    shape = shape_of(obj, ctx.resolved.path.resolve().parent)
    sampled = sample_grasps(shape, T_obj.homogeneous, gripper_geometry(ctx), options)
    R_now = ctx.tcp_world().rotation
    narrowest = min((c.width for c in sampled), default=0.0)

    def snug(c: GraspCandidate) -> float:
        return narrowest / c.width if c.width > 0.0 else 1.0

    def prior(c: GraspCandidate) -> tuple[float, float]:
        # geometric part of the score first, then the rotation the wrist needs to get there
        return (-round(W_TOP * c.score + W_SNUG * snug(c), 6), _orientation_distance(R_now, c.rotation))

    ordered = sorted(sampled, key=prior)
    blocked = prefilter(ctx, name, ordered, group)
    budget = max_evaluations if max_evaluations is not None else 4 * max_candidates
    q_now = ctx.q()
    feasible: list[RankedGrasp] = []
    rejected: list[tuple[GraspCandidate, str]] = []
    for c, why in zip(ordered, blocked, strict=True):
        if len(feasible) >= max_candidates or len(feasible) + len(rejected) >= budget:
            break
        if why is not None:
            rejected.append((c, why))
            continue
        result = evaluate(ctx, name, c, group, filtered=True)
        if isinstance(result, str):
            rejected.append((c, result))
            continue
        dq = float(np.linalg.norm((result.q_pre - q_now)[group.q_indices]))
        score = (
            W_TOP * c.score
            + W_SNUG * snug(c)
            + W_CLEARANCE * min(1.0, max(0.0, result.clearance) / CLEARANCE_FULL)
            + W_CLOSE * math.exp(-dq / JOINT_SCALE)
        )
        scored = replace(c, score=min(1.0, max(0.0, score)))
        if scored.score < score_threshold:
            rejected.append((scored, f"score {scored.score:.2f} below threshold {score_threshold:.2f}"))
            continue
        feasible.append(replace(result, candidate=scored))
    feasible.sort(key=lambda g: -g.candidate.score)
    # the loop checks a prefix of `ordered`
    unchecked = tuple(ordered[len(feasible) + len(rejected):])
    return GraspPlan(tuple(feasible), tuple(rejected), len(sampled), unchecked)


__all__ = [
    "PREFILTER_REASONS",
    "GraspPlan",
    "RankedGrasp",
    "evaluate",
    "gripper_geometry",
    "plan_grasps",
    "shape_of",
]
