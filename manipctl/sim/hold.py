"""How an object sits in the hand, measured in the simulation (seed 000's hold verification).

`measure_hold` reads the finger contacts on an object: whether both jaws touch it, its pose relative to the TCP
(slip detection compares two of them) and its weight from the contact forces the fingers exert on it. It takes
plain values (the session, the object, the TCP pose), so that the run's `held` condition and the grasp code
both use it without knowing each other.
"""

from __future__ import annotations

from dataclasses import dataclass

import mujoco
import numpy as np
import pinocchio as pin

from manipctl.robot.se3 import se3
from manipctl.sim.session import Session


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


def measure_hold(sim: Session, obj: str, T_world_tcp: pin.SE3) -> HoldState:
    """Measure object `obj` in the hand now (contacts and forces computed on a copy of the simulation state);
    `T_world_tcp` is the TCP's pose now. Raises ValueError without a gripper or for an unknown object."""
    scene = sim.scene
    if scene.gripper is None:
        raise ValueError("the robot has no gripper")
    if obj not in scene.objects:
        raise ValueError(f"unknown object '{obj}'")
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


__all__ = ["HoldState", "measure_hold", "slip"]
