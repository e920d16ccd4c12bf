"""Force-controlled closing and hold verification (seed 000's ForceGrasp and its production notes).

`close_to_force` closes the jaws with an actuator effort limit and corrects that limit from the measured finger
contact force until the force is within `tolerance` of the target (a stalled position servo squeezes with its
effort limit, but friction and the finger coupling make the contact force differ from it on some grippers).
`hold_state` measures how the object sits in the hand: its pose relative to the TCP (slip detection compares
two of them) and its weight from the contact forces the fingers exert on it.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np

from manipctl.robot.se3 import se3
from manipctl.runtime import RunContext, StepError

FULLY_CLOSED = "gripper fully closed: object missed or too small"
CLOSED_WIDTH = 1e-3
"""Jaw gap below which the gripper counts as fully closed [m]."""


@dataclass(frozen=True)
class ForceGraspResult:
    """How a force-controlled close ended."""

    force: float
    """Measured sum of the finger normal forces on the object (on anything, without an object) [N]."""
    width: float
    """Jaw gap [m]."""
    effort: float
    """Final actuator effort limit [N or N m]."""
    fully_closed: bool
    """The jaws closed completely: nothing (or something thinner than CLOSED_WIDTH) between them."""
    duration: float
    """Simulated time spent [s]."""


@dataclass(frozen=True)
class HoldState:
    """The object in the hand, measured in the simulation."""

    held: bool
    """Both jaws touch the object."""
    T_tcp_object: np.ndarray
    """4x4 pose of the object in the TCP frame [m]."""
    grip_force: float
    """Sum of the finger normal forces on the object [N]."""
    supported_weight: float
    """Upward force the fingers exert on the object [N]: its weight when it hangs still in the hand."""

    @property
    def mass_estimate(self) -> float:
        """Object mass estimated from the supported weight [kg] (g = 9.81 m/s^2)."""
        return self.supported_weight / 9.81


def close_to_force(
    ctx: RunContext,
    obj: str | None,
    target: float,
    max_effort: float,
    *,
    tolerance: float = 0.1,
    iterations: int = 4,
    settle: float = 0.2,
) -> ForceGraspResult:
    """Close until the finger contact force on `obj` (or on anything) is `target` [N] +- `tolerance` (fraction).

    The effort limit starts at the target and is rescaled by target / measured after each settle [s], never above
    `max_effort`. Stops early when the jaws close completely.
    """
    if target > max_effort:
        raise StepError(f"target force {target:.1f} N exceeds max_effort {max_effort:.1f} N")
    effort = target
    duration = 0.0
    force = 0.0
    for _ in range(iterations):
        result = ctx.sim.move_gripper(0.0, effort)
        ctx.sim.step(settle)
        duration += result.duration + settle
        width = ctx.sim.gripper_width() or 0.0
        force = ctx.sim.gripper_force(obj) or 0.0
        if width < CLOSED_WIDTH:
            return ForceGraspResult(force, width, effort, True, duration)
        if force > 0.0 and abs(force - target) <= tolerance * target:
            break
        new_effort = min(max_effort, effort * target / force) if force > 0.0 else min(max_effort, 2.0 * effort)
        if abs(new_effort - effort) < 1e-6:
            break
        effort = new_effort
    width = ctx.sim.gripper_width() or 0.0
    return ForceGraspResult(force, width, effort, width < CLOSED_WIDTH, duration)


def hold_state(ctx: RunContext, obj: str) -> HoldState:
    """Measure object `obj` in the hand now (contacts and forces computed on a copy of the simulation state)."""
    sim = ctx.sim
    scene = sim.scene
    if scene.gripper is None:
        raise StepError("the robot has no gripper")
    if obj not in scene.objects:
        raise StepError(f"unknown object '{obj}'")
    model = sim.model
    data = mujoco.MjData(model)
    mujoco.mj_copyData(data, model, sim.data)
    mujoco.mj_forward(model, data)
    fingers = scene.gripper.finger_geom_ids
    mine = set(scene.objects[obj].geom_ids)
    f_obj = np.zeros(3)
    wrench = np.zeros(6)
    for c in range(data.ncon):
        con = data.contact[c]
        g1, g2 = int(con.geom1), int(con.geom2)
        if g1 in fingers and g2 in mine:
            sign = 1.0
        elif g2 in fingers and g1 in mine:
            sign = -1.0
        else:
            continue
        mujoco.mj_contactForce(model, data, c, wrench)
        # contact frame rows are its axes (normal first); the force acts from geom1 on geom2
        f_world = np.asarray(con.frame, dtype=float).reshape(3, 3).T @ wrench[:3]
        f_obj += sign * f_world
    T_world_tcp = ctx.tcp_world()
    T_tcp_obj = T_world_tcp.actInv(se3(sim.object_pose(obj))).homogeneous
    return HoldState(
        held=obj in sim.held_objects(),
        T_tcp_object=np.asarray(T_tcp_obj, dtype=float),
        grip_force=sim.gripper_force(obj) or 0.0,
        supported_weight=float(f_obj[2]),
    )


def slip(before: HoldState, after: HoldState) -> tuple[float, float]:
    """How far the object moved in the hand between two measurements: (translation [m], rotation [rad])."""
    d = float(np.linalg.norm(after.T_tcp_object[:3, 3] - before.T_tcp_object[:3, 3]))
    R = before.T_tcp_object[:3, :3].T @ after.T_tcp_object[:3, :3]
    angle = float(np.arccos(np.clip(0.5 * (np.trace(R) - 1.0), -1.0, 1.0)))
    return d, angle


HELD_SLIP_TOLERANCE = 0.01
"""The `held` check: an object that moved more than this in the hand since the grasp [m] is not held firmly."""


def held_check(ctx: RunContext, obj: str) -> tuple[bool, str]:
    """The `held` condition: both jaws touch `obj` and it has not slipped in the hand since it was attached.

    The detail reports the grip force, the slip since the grasp and the weight the fingers carry (as a mass).
    """
    if ctx.sim.scene.gripper is None or obj not in ctx.sim.scene.objects:
        return False, "not held"
    state = hold_state(ctx, obj)
    if not state.held:
        return False, "not held"
    detail = f"held: grip force {state.grip_force:.1f} N, estimated mass {state.mass_estimate * 1e3:.0f} g"
    reference = ctx.state.grasped_at.get(obj)
    if reference is None:
        return True, detail
    T_ref = HoldState(True, reference, 0.0, 0.0)
    moved, _ = slip(T_ref, state)
    if moved > HELD_SLIP_TOLERANCE:
        return False, f"slipped {moved * 1e3:.1f} mm in the hand since the grasp (grip force {state.grip_force:.1f} N)"
    return True, f"{detail}, slip {moved * 1e3:.1f} mm since the grasp"


__all__ = [
    "CLOSED_WIDTH",
    "FULLY_CLOSED",
    "HELD_SLIP_TOLERANCE",
    "ForceGraspResult",
    "HoldState",
    "close_to_force",
    "held_check",
    "hold_state",
    "slip",
]
