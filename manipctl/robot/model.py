"""The kinematic model of a robot: pinocchio model + coal collision geometry, built once from robot.yaml.

Configuration vectors `q` are pinocchio's (mimic joints folded away, so one value per actuated joint, in
`RobotModel.joint_names` order). A planning group is a subset of those joints; the others stay locked at the
values of a full configuration the caller passes in.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from manipctl.errors import UserError
from manipctl.robot.hulls import collision_hull_urdf
from manipctl.robot.se3 import se3_from_transform
from manipctl.spec.description import RobotDescription
from manipctl.spec.resources import share_dirs
from manipctl.spec.suggest import closest

FloatArray = np.ndarray


@dataclass(frozen=True)
class Group:
    """A planning group: a subset of the robot's joints, with limits."""

    name: str
    joint_names: tuple[str, ...]
    q_indices: np.ndarray
    """Indices of the group's joints in the full configuration vector."""
    v_indices: np.ndarray
    """Indices of the group's joints in the full velocity vector (columns of a Jacobian)."""
    lower: np.ndarray
    upper: np.ndarray
    max_velocity: np.ndarray
    """[rad/s] or [m/s]."""
    max_acceleration: np.ndarray
    """[rad/s^2] or [m/s^2]."""
    max_jerk: np.ndarray

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    @property
    def mid(self) -> np.ndarray:
        return np.asarray(0.5 * (self.lower + self.upper), dtype=float)

    def within_limits(self, qg: np.ndarray, tol: float = 1e-9) -> bool:
        return bool(np.all(qg >= self.lower - tol) and np.all(qg <= self.upper + tol))


class RobotModel:
    """A robot built from its description: kinematics, limits, groups, TCP and collision geometry."""

    def __init__(self, description: RobotDescription) -> None:
        self.description = description
        cfg = description.config
        urdf = str(description.urdf_path)
        try:
            self.model: pin.Model = pin.buildModelFromUrdf(urdf, mimic=True)
            # collision meshes as their convex hulls (what the collision world checks anyway), see robot/hulls.py
            self.collision_model: pin.GeometryModel = pin.buildGeomFromUrdfString(
                self.model, collision_hull_urdf(description.urdf_path, package_roots=description.package_roots),
                pin.COLLISION, package_dirs=[str(s) for s in share_dirs()],
            )
        except (ValueError, RuntimeError, OSError) as exc:  # pinocchio's URDF and mesh loaders
            raise UserError(f"{description.urdf_path}: pinocchio cannot load the robot: {exc}") from None
        self.joint_names: tuple[str, ...] = tuple(
            self.model.names[i] for i in range(1, self.model.njoints) if self.model.joints[i].nq > 0
        )
        self._joint_index = {n: i for i, n in enumerate(self.joint_names)}
        base = cfg.base_link
        if not self.model.existFrame(base):
            raise ValueError(f"base link '{base}' not in the URDF")
        tcp_parent = self.model.getFrameId(cfg.tcp.link)
        if tcp_parent >= self.model.nframes:
            hint = closest(cfg.tcp.link, self.link_names)
            raise ValueError(
                f"TCP link '{cfg.tcp.link}' not in the URDF" + (f" (did you mean '{hint}'?)" if hint else "")
            )
        off = cfg.tcp.offset
        parent_frame = self.model.frames[tcp_parent]
        placement = parent_frame.placement * se3_from_transform(off.xyz, off.quat_xyzw, off.rpy)
        self.tcp_frame_id: int = self.model.addFrame(
            pin.Frame("manipctl_tcp", parent_frame.parentJoint, tcp_parent, placement, pin.FrameType.OP_FRAME)
        )
        self.data: pin.Data = self.model.createData()

    # --- names and limits -------------------------------------------------------------------------------
    @cached_property
    def link_names(self) -> tuple[str, ...]:
        return tuple(f.name for f in self.model.frames if f.type == pin.FrameType.BODY)

    def joint_index(self, name: str) -> int:
        """Index of joint `name` in the configuration vector."""
        return self._joint_index[name]

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @cached_property
    def lower(self) -> np.ndarray:
        return np.array(self.model.lowerPositionLimit, dtype=float)

    @cached_property
    def upper(self) -> np.ndarray:
        return np.array(self.model.upperPositionLimit, dtype=float)

    @cached_property
    def max_velocity(self) -> np.ndarray:
        v = np.array(self.model.velocityLimit, dtype=float)
        for name, lim in self.description.config.joint_limits.items():
            if name in self._joint_index and lim.max_velocity is not None:
                v[self._joint_index[name]] = lim.max_velocity
        return v

    @cached_property
    def max_acceleration(self) -> np.ndarray:
        # URDF has no acceleration limits; without an override take 10x the velocity limit per second.
        a = 10.0 * self.max_velocity
        for name, lim in self.description.config.joint_limits.items():
            if name in self._joint_index and lim.max_acceleration is not None:
                a[self._joint_index[name]] = lim.max_acceleration
        return np.asarray(a, dtype=float)

    @cached_property
    def max_jerk(self) -> np.ndarray:
        j = 100.0 * self.max_acceleration
        for name, lim in self.description.config.joint_limits.items():
            if name in self._joint_index and lim.max_jerk is not None:
                j[self._joint_index[name]] = lim.max_jerk
        return np.asarray(j, dtype=float)

    def group(self, name: str | None = None) -> Group:
        """The planning group `name`, its own or its MoveIt name (default: the robot's arm group)."""
        gname = self.description.group_name(name or self.description.config.arm_group)
        return self._groups[gname] if gname in self._groups else self._make_group(gname)

    @cached_property
    def _groups(self) -> dict[str, Group]:
        return {}

    def _make_group(self, name: str) -> Group:
        groups = self.description.groups
        if name not in groups:
            hint = closest(name, list(groups))
            raise KeyError(
                f"unknown group '{name}'"
                + (f" (did you mean '{hint}'?)" if hint else "")
                + f"; groups: {', '.join(groups)}"
            )
        joints = tuple(j for j in groups[name] if j in self._joint_index)
        qi = np.array([self.model.joints[self.model.getJointId(j)].idx_q for j in joints], dtype=int)
        vi = np.array([self.model.joints[self.model.getJointId(j)].idx_v for j in joints], dtype=int)
        ji = np.array([self._joint_index[j] for j in joints], dtype=int)
        group = Group(
            name=name,
            joint_names=joints,
            q_indices=qi,
            v_indices=vi,
            lower=self.lower[qi].copy(),
            upper=self.upper[qi].copy(),
            max_velocity=self.max_velocity[ji].copy(),
            max_acceleration=self.max_acceleration[ji].copy(),
            max_jerk=self.max_jerk[ji].copy(),
        )
        self._groups[name] = group
        return group

    # --- configurations ---------------------------------------------------------------------------------
    def neutral(self) -> np.ndarray:
        """The home configuration clipped to limits (all joints; the home state overrides its group)."""
        q = np.clip(np.array(pin.neutral(self.model), dtype=float), self.lower, self.upper)
        home = self.description.config.home
        if home in self.description.named_states:
            q = self.configuration(self.description.named_states[home].joints, q)
        return np.asarray(q, dtype=float)

    def configuration(self, values: dict[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """A full configuration: `base` (default: neutral) with the named joints set."""
        q = (
            np.clip(np.array(pin.neutral(self.model), dtype=float), self.lower, self.upper)
            if base is None
            else np.array(base, dtype=float)
        )
        for name, value in values.items():
            if name not in self._joint_index:
                raise KeyError(f"unknown joint '{name}'; joints: {', '.join(self.joint_names)}")
            q[self.model.joints[self.model.getJointId(name)].idx_q] = value
        return q

    def named_configuration(self, name: str, base: np.ndarray | None = None) -> np.ndarray:
        states = self.description.named_states
        if name not in states:
            hint = closest(name, list(states))
            raise KeyError(
                f"unknown named state '{name}'"
                + (f" (did you mean '{hint}'?)" if hint else "")
                + f"; named states: {', '.join(states)}"
            )
        return self.configuration(states[name].joints, base if base is not None else self.neutral())

    def joint_values(self, q: np.ndarray, group: Group | None = None) -> dict[str, float]:
        names = group.joint_names if group is not None else self.joint_names
        return {n: float(q[self.model.joints[self.model.getJointId(n)].idx_q]) for n in names}

    # --- kinematics -------------------------------------------------------------------------------------
    def frame_id(self, name: str) -> int:
        if name in ("tcp", "manipctl_tcp"):
            return self.tcp_frame_id
        fid = self.model.getFrameId(name)
        if fid >= self.model.nframes:
            hint = closest(name, self.link_names)
            raise KeyError(f"unknown frame '{name}'" + (f" (did you mean '{hint}'?)" if hint else ""))
        return int(fid)

    def fk(self, q: np.ndarray, frame: int | str | None = None, data: pin.Data | None = None) -> pin.SE3:
        """Pose of `frame` (default: the TCP) in the robot base frame at configuration q."""
        fid = self.tcp_frame_id if frame is None else (frame if isinstance(frame, int) else self.frame_id(frame))
        d = data if data is not None else self.data
        pin.forwardKinematics(self.model, d, q)
        return pin.updateFramePlacement(self.model, d, fid).copy()

    @cached_property
    def reach(self) -> float:
        """An upper bound of the TCP's distance from the base [m]: the sum of the link offsets along the chain."""
        fid = self.tcp_frame_id
        frame = self.model.frames[fid]
        total = float(np.linalg.norm(frame.placement.translation))
        joint = frame.parentJoint
        while joint > 0:
            total += float(np.linalg.norm(self.model.jointPlacements[joint].translation))
            joint = self.model.parents[joint]
        return total


__all__ = ["Group", "RobotModel"]
