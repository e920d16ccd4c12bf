"""Position-servo gains for a robot that comes without them (`manipctl robot import` / `robot init`).

Each joint gets a critically damped servo: kp = I w^2, kv = 2 sqrt(kp I), with I the joint's diagonal
inertia at the URDF's zero configuration (MuJoCo's `dof_M0`, the bodies' inertias from the URDF or, where it
gives none, from the collision geometry at water's density) plus the armature, and w = `BANDWIDTH`. The run
feeds the planned acceleration and Coriolis terms forward and compensates gravity, so the servo corrects what
is left, mostly the URDF's joint friction (`<dynamics friction>`): kp is raised until that friction moves the
joint by at most `FRICTION_ERROR`, up to a bandwidth of `MAX_BANDWIDTH`. The URDF's viscous joint damping
(`<dynamics damping>`, for a simulator without a drive controller) is set to zero, as a drive's velocity loop
cancels it: left in, it lags the joint by damping x velocity / kp (xArm7: 10 N m s, ~1 cm at the TCP).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import mujoco

from manipctl.robot.hulls import collision_hull_urdf
from manipctl.spec.description import RobotDescription

BANDWIDTH = 40.0
"""Servo bandwidth w [rad/s] (the shipped Panda's proximal joints: sqrt(4500 / ~3 kg m^2) ~ 39)."""
ARMATURE = 0.1
"""Reflected rotor inertia given to every joint [kg m^2] (keeps light distal joints stable at 2 ms steps)."""
HOLD_ERROR = 0.2
"""The force limit holds at least this position error at full gain [rad or m]."""
FRICTION_ERROR = 1e-3
"""Largest steady error the joint friction may cause [rad or m]."""
MAX_BANDWIDTH = 150.0
"""The highest bandwidth the friction rule may raise a servo to [rad/s] (stable at 2 ms steps)."""


@dataclass(frozen=True, slots=True)
class ServoGains:
    """One joint's actuator, as robot.yaml `simulation.actuators` takes it."""

    kp: float
    kv: float
    force_limit: float
    armature: float
    damping: float | None = None
    """The joint damping to simulate instead of the URDF's [N m s/rad]; None: the URDF's (it gives none)."""

    def as_yaml(self) -> dict[str, float]:
        out = {"kp": self.kp, "kv": self.kv, "force_limit": self.force_limit, "armature": self.armature}
        return out if self.damping is None else {**out, "damping": self.damping}


def _round(value: float) -> float:
    """Three significant digits: the gains are a rule of thumb, not a measurement."""
    return float(f"{value:.3g}")


def servo_gains(description: RobotDescription, joints: list[str]) -> dict[str, ServoGains]:
    """Gains for the named joints of a robot (mimic joints follow their leader and get none)."""
    text = collision_hull_urdf(description.urdf_path, package_roots=description.package_roots)
    try:
        spec = mujoco.MjSpec.from_string(text)
        spec.compiler.fusestatic = False
        for joint in spec.joints:
            joint.armature = ARMATURE
        model = spec.compile()
    except Exception as exc:
        raise ValueError(f"MuJoCo cannot read {description.urdf_path}: {exc}") from exc
    out: dict[str, ServoGains] = {}
    for name in joints:
        jid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)
        if jid < 0:
            continue
        dof = model.jnt_dofadr[jid]
        inertia = float(model.dof_M0[dof])
        friction = float(model.dof_frictionloss[dof])
        kp = min(max(inertia * BANDWIDTH**2, friction / FRICTION_ERROR), inertia * MAX_BANDWIDTH**2)
        effort = description.joints[name].effort if name in description.joints else 0.0
        out[name] = ServoGains(
            kp=_round(kp),
            kv=_round(2.0 * math.sqrt(kp * inertia)),
            force_limit=_round(max(effort, kp * HOLD_ERROR)),
            armature=ARMATURE,
            damping=0.0 if float(model.dof_damping[dof]) > 0.0 else None,
        )
    return out


__all__ = ["ARMATURE", "BANDWIDTH", "FRICTION_ERROR", "HOLD_ERROR", "MAX_BANDWIDTH", "ServoGains", "servo_gains"]
