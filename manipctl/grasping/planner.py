"""Score and rank grasp candidates on the run's robot and collision world (seed 000's GraspPlanner).

A candidate is kept when both its pre-grasp and its grasp have a collision-free IK solution (the fingers may
touch the grasped object; the grasp IK is seeded from the pre-grasp solution so the descent between them is
short). Its score in [0, 1] is a weighted sum of the top-down preference, the fit (face-aligned grasps of a box
are narrowest), the robot-world clearance at the grasp and how close the pre-grasp configuration is to the
current one.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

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
from manipctl.grasping.types import GraspCandidate
from manipctl.planning.types import FailureReason
from manipctl.robot.kinematics import IkFailure
from manipctl.spec.scene import BoxObject, CylinderObject, MeshObject, SceneObject, SphereObject
from manipctl.steps.base import StepError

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


def evaluate(ctx: RunContext, name: str, candidate: GraspCandidate, group: Group) -> RankedGrasp | str:
    """IK at the pre-grasp and the grasp (collision-free), or why the candidate is infeasible."""
    approach = ctx.resolved.robot.config.tcp.approach_axis
    T_pre = _se3(pre_grasp_pose(candidate, approach))
    T_grasp = _se3(candidate.T_world_tcp)
    p_base = ctx.T_world_base.actInv(T_pre).translation
    if float(np.linalg.norm(p_base)) > ctx.robot.reach:
        return "pre-grasp out of reach"
    # the fingers may touch the object at the grasp, not at the pre-grasp (nor on the way there)
    ctx.allow_fingers(name, False)
    pre = ctx.solve_ik(T_pre, group)
    ctx.allow_fingers(name, True)
    if isinstance(pre, IkFailure):
        return f"pre-grasp {_why(pre)}"
    grasp = ctx.solve_ik(T_grasp, group, seed=pre.q)
    if isinstance(grasp, IkFailure):
        return f"grasp {_why(grasp)}"
    others = [n for n in ctx.world.object_names if n != name]
    report = ctx.world.distance_report(grasp.q, names=others) if others else None
    clearance = report.distance if report is not None else CLEARANCE_FULL
    return RankedGrasp(candidate, pre.q, grasp.q, clearance)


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
    budget = max_evaluations if max_evaluations is not None else 4 * max_candidates
    q_now = ctx.q()
    feasible: list[RankedGrasp] = []
    rejected: list[tuple[GraspCandidate, str]] = []
    for c in ordered:
        if len(feasible) >= max_candidates or len(feasible) + len(rejected) >= budget:
            break
        result = evaluate(ctx, name, c, group)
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
    "GraspPlan",
    "RankedGrasp",
    "evaluate",
    "gripper_geometry",
    "plan_grasps",
    "shape_of",
]
