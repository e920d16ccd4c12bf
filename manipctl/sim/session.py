"""The one stateful simulator object: a MuJoCo model + data with stepping, control and sensing.

Everything runs on simulated time (no wall clock), so a session replays identically for the same calls.

Control: every robot joint has a position actuator (robot.yaml `simulation.actuators`). A trajectory is
tracked by updating the setpoints every `control_period` (a multiple of the physics step; MuJoCo steps
in blocks of `mj_step(nstep=k)` between updates) with

- velocity feed-forward: `ctrl = q_ref + (kv / kp) qd_ref`, so the servo force is
  `kp (q_ref - q) + kv (qd_ref - qd)` instead of lagging behind a moving setpoint;
- acceleration and bias feed-forward: `qfrc_applied = M(q) qdd_ref + c(q, qd)` on the robot's dofs, where
  c is the part of MuJoCo's bias force (Coriolis, centrifugal) that gravity compensation (`gravcomp`)
  does not already cancel.

The setpoint is held over a block of k physics steps; its reference is evaluated (k - 1) / 2 steps into
the block, the middle of the steps that use it (measured on the Panda: this offset gives the same
0.25-0.4 mm TCP error with a 4 ms period as per-step updates, against 0.8-1.6 mm when sampling at the
block start).

Sensing (poses, contacts, forces, recorder snapshots) runs `mj_forward` lazily on a copy of the data, so
reading never changes what the simulation does next, and returns copies (MuJoCo arrays are views into live
data). Simulated time only: the same calls give bit-identical states.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from enum import StrEnum

import mujoco
import numpy as np

from manipctl.geometry import RigidPose
from manipctl.sim.scene import (
    FLOOR_GEOM,
    GripperInfo,
    ObjectInfo,
    Scene,
    matrix_quat_wxyz,
)
from manipctl.trajectory import Trajectory

DEFAULT_CONTROL_PERIOD = 0.004
"""Setpoint update period [s] (rounded to a multiple of the physics time step)."""
DEFAULT_RECORD_PERIOD = 0.02
"""Recorder snapshot period [s] (rounded to a multiple of the physics time step)."""


# --- results ----------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Contact:
    """A contact between two geoms. Sides are named by body; geoms of the world body by geom name (`floor`)."""

    body1: str
    body2: str
    geom1: int
    geom2: int
    normal_force: float
    """[N], >= 0."""
    position: np.ndarray
    """Contact point in the world frame [m]."""
    distance: float
    """Signed distance [m] (negative: penetration)."""

    def to_json(self) -> dict[str, object]:
        return {"body1": self.body1, "body2": self.body2, "force": self.normal_force,
                "position": [float(v) for v in self.position]}


@dataclass(frozen=True)
class ContactEvent:
    """Contacts between one pair of bodies during a motion."""

    body1: str
    body2: str
    max_force: float
    """Largest normal force seen [N]."""
    first_time: float
    """Simulation time of the first contact [s]."""
    last_time: float
    """Simulation time of the last contact [s]."""


@dataclass(frozen=True)
class Snapshot:
    """The simulated state at one instant, as handed to a recorder (all arrays are copies)."""

    time: float
    """Simulation time [s]."""
    q: np.ndarray
    """Full robot configuration (Scene.joint_names order) [rad or m]."""
    qd: np.ndarray
    """Joint velocities [rad/s or m/s]."""
    T_world_tcp: RigidPose
    objects: dict[str, RigidPose]
    """Poses of the movable objects in the world frame."""
    gripper_width: float | None
    """Jaw gap [m]."""
    gripper_force: float | None
    """Sum of the normal forces between finger geoms and non-robot geoms [N]."""
    contacts: tuple[Contact, ...]


Recorder = Callable[[Snapshot], None]
"""Called with a Snapshot at a fixed rate of simulated time."""


class ExecutionFailureReason(StrEnum):
    """Why a trajectory was not executed."""

    START_MISMATCH = "start_mismatch"
    """The trajectory does not start at the simulated state."""
    INVALID_TRAJECTORY = "invalid_trajectory"
    """Times not increasing, shapes that do not match, non-finite values."""


@dataclass(frozen=True)
class ExecutionFailure:
    """A trajectory that was refused; the simulation did not move."""

    reason: ExecutionFailureReason
    message: str


@dataclass(frozen=True)
class ExecutionResult:
    """How well a trajectory was tracked: executed (MuJoCo) vs planned TCP and joints at the same times."""

    duration: float
    """Trajectory duration [s]."""
    settle_time: float
    """Simulated time spent holding the final setpoint afterwards [s]."""
    max_tcp_error: float
    """Largest TCP position error during the trajectory [m]."""
    mean_tcp_error: float
    """Mean TCP position error during the trajectory [m]."""
    max_tcp_angle_error: float
    """Largest TCP orientation error during the trajectory [rad]."""
    final_tcp_error: float
    """TCP position error after settling [m]."""
    max_joint_error: float
    """Largest joint error during the trajectory [rad or m]."""
    final_joint_error: float
    """Largest joint error after settling [rad or m]."""
    contacts: tuple[ContactEvent, ...]
    """Contacts involving a robot body during the motion (robot-world, robot-object and self contacts)."""
    samples: int
    """Number of control updates (error samples)."""

    def touched(self, body: str) -> bool:
        """Whether any robot body touched `body` (an object name, a link or `floor`)."""
        return any(body in (c.body1, c.body2) for c in self.contacts)


ExecutionOutcome = ExecutionResult | ExecutionFailure


@dataclass(frozen=True)
class GripperResult:
    """The end of a gripper motion."""

    target_width: float
    """Commanded jaw gap [m]."""
    width: float
    """Measured jaw gap [m]."""
    reached: bool
    """The width is within 1 mm of the target."""
    stalled: bool
    """The jaws stopped on contact before reaching the target."""
    force: float
    """Sum of normal forces between finger geoms and non-robot geoms [N]."""
    held: tuple[str, ...]
    """Objects touched by both jaws."""
    duration: float
    """Simulated time of the motion [s]."""


# --- trajectory sampling ------------------------------------------------------------------------------------------
def sample_trajectory(traj: Trajectory, times: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(q, qd, qdd) at `times` [s] (clipped to the trajectory): cubic Hermite q from the samples' q and qd,
    linear qd and qdd."""
    t = np.asarray(traj.t, dtype=float)
    tau = np.clip(np.asarray(times, dtype=float), t[0], t[-1])
    if len(t) == 1:
        n = len(tau)
        return np.repeat(traj.q[:1], n, 0), np.zeros((n, traj.q.shape[1])), np.zeros((n, traj.q.shape[1]))
    k = np.clip(np.searchsorted(t, tau, side="right") - 1, 0, len(t) - 2)
    h = (t[k + 1] - t[k])[:, None]
    s = (tau - t[k])[:, None] / h
    q0, q1, v0, v1 = traj.q[k], traj.q[k + 1], traj.qd[k], traj.qd[k + 1]
    s2, s3 = s * s, s * s * s
    q = (2 * s3 - 3 * s2 + 1) * q0 + (s3 - 2 * s2 + s) * h * v0 + (-2 * s3 + 3 * s2) * q1 + (s3 - s2) * h * v1
    qd = (1 - s) * v0 + s * v1
    qdd = (1 - s) * traj.qdd[k] + s * traj.qdd[k + 1]
    return q, qd, qdd


def _check_trajectory(traj: Trajectory) -> str | None:
    n = len(traj.t)
    dof = len(traj.joint_names)
    if n == 0:
        return "the trajectory has no samples"
    for name, arr in (("q", traj.q), ("qd", traj.qd), ("qdd", traj.qdd)):
        if arr.shape != (n, dof):
            return f"{name} has shape {arr.shape}, expected {(n, dof)}"
        if not np.all(np.isfinite(arr)):
            return f"{name} has non-finite values"
    if not np.all(np.isfinite(traj.t)) or np.any(np.diff(traj.t) <= 0.0):
        return "sample times must be finite and strictly increasing"
    return None


def _index(indices: np.ndarray) -> slice | np.ndarray:
    """A slice for contiguous increasing indices (cheaper than fancy indexing in a hot loop), else the array."""
    if len(indices) and np.array_equal(indices, np.arange(indices[0], indices[0] + len(indices))):
        return slice(int(indices[0]), int(indices[0]) + len(indices))
    return indices


class Session:
    """A running simulation of a Scene. Not thread-safe; one session per scene (it owns the model).

    Configurations are full robot configurations in `scene.joint_names` order (pinocchio's order).
    """

    def __init__(self, scene: Scene, *, control_period: float = DEFAULT_CONTROL_PERIOD,
                 recorder: Recorder | None = None, record_period: float = DEFAULT_RECORD_PERIOD) -> None:
        self.scene = scene
        self.model: mujoco.MjModel = scene.model
        self.data: mujoco.MjData = mujoco.MjData(self.model)
        self._scratch = mujoco.MjData(self.model)
        self._sensor = mujoco.MjData(self.model)
        dt = scene.timestep
        self.substeps = max(1, round(control_period / dt))
        """Physics steps per control update."""
        self.control_period = self.substeps * dt
        """Control update period [s] (a multiple of the physics step)."""
        m = self.model
        act = scene.actuator_indices
        self._kp = np.array(m.actuator_gainprm[act, 0], dtype=float)
        self._kv = -np.array(m.actuator_biasprm[act, 2], dtype=float)
        self._qadr = scene.qpos_indices
        self._dadr = scene.dof_indices
        robot_dofs = [int(a) for a in scene.dof_indices] + [mm.dof_address for mm in scene.mimic]
        dofs = sorted(robot_dofs)
        self._robot_dofs = _index(np.array(dofs, dtype=int))
        self._robot_geoms = set(scene.robot_geom_ids)
        self._base_forcerange = np.array(m.actuator_forcerange, dtype=float)
        self._object_of_geom: dict[int, str] = {g: o.name for o in scene.objects.values() for g in o.geom_ids}
        self._movable = [o for o in scene.objects.values() if o.movable]
        gripper = scene.gripper
        self._jaw_of_geom: dict[int, int] = {}
        if gripper is not None:
            for g in range(m.ngeom):
                body = int(m.geom_bodyid[g])
                if body in gripper.jaw_body_ids:
                    self._jaw_of_geom[g] = gripper.jaw_body_ids.index(body)
        self._recorder = recorder
        self._record_every = max(1, round(record_period / dt))
        self._next_record_step = 0
        self._steps = 0
        self._dirty = True
        self.reset()

    # --- state ------------------------------------------------------------------------------------------------
    @property
    def time(self) -> float:
        """Simulation time [s]."""
        return float(self.data.time)

    @property
    def q(self) -> np.ndarray:
        """Full robot configuration [rad or m] (a copy)."""
        return np.array(self.data.qpos[self._qadr], dtype=float)

    @property
    def qd(self) -> np.ndarray:
        """Joint velocities [rad/s or m/s] (a copy)."""
        return np.array(self.data.qvel[self._dadr], dtype=float)

    def reset(self, q: np.ndarray | None = None) -> None:
        """Reset time, objects (to their scene poses) and the robot to `q` (default: the home configuration),
        at rest, with the setpoints at `q` and the gripper force limit at its robot.yaml value."""
        mujoco.mj_resetData(self.model, self.data)
        self.model.actuator_forcerange[:] = self._base_forcerange
        self._steps = 0
        self._next_record_step = 0
        self._set_robot(self.scene.home_configuration() if q is None else np.asarray(q, dtype=float))
        if self._recorder is not None:
            self._emit()

    def reset_named(self, name: str) -> None:
        """Reset to named state `name` (its group's joints; the others at home)."""
        self.reset(self.scene.named_configuration(name))

    def set_configuration(self, q: np.ndarray) -> None:
        """Teleport the robot to `q` at rest (objects stay), setpoints at `q`. For test setups."""
        self._set_robot(np.asarray(q, dtype=float))

    def _set_robot(self, q: np.ndarray) -> None:
        if q.shape != (len(self.scene.joint_names),):
            raise ValueError(f"configuration has shape {q.shape}, expected ({len(self.scene.joint_names)},)")
        d = self.data
        d.qpos[self._qadr] = q
        d.qvel[self._dadr] = 0.0
        qpos = self.scene.joint_qpos
        for mm in self.scene.mimic:
            d.qpos[mm.qpos_address] = mm.offset + mm.multiplier * d.qpos[qpos[mm.leader]]
            d.qvel[mm.dof_address] = 0.0
        d.ctrl[self.scene.actuator_indices] = q
        d.qfrc_applied[:] = 0.0
        # the first control update feeds forward the mass matrix and bias forces of this state
        mujoco.mj_forward(self.model, d)
        self._dirty = True

    def set_object_pose(self, name: str, pose: RigidPose) -> None:
        """Teleport a movable object (at rest) to `pose` in the world frame."""
        info = self._object(name)
        if info.qpos_address is None or info.dof_address is None:
            raise ValueError(f"object '{name}' is static")
        x, y, z, w = (float(c) for c in pose.quat_xyzw)
        a = info.qpos_address
        self.data.qpos[a:a + 3] = pose.xyz
        self.data.qpos[a + 3:a + 7] = [w, x, y, z]
        self.data.qvel[info.dof_address:info.dof_address + 6] = 0.0
        self._dirty = True

    def set_recorder(self, recorder: Recorder | None, period: float = DEFAULT_RECORD_PERIOD) -> None:
        """Attach (or detach) a recorder; it gets a snapshot now and then every `period` [s] of sim time."""
        self._recorder = recorder
        self._record_every = max(1, round(period / self.scene.timestep))
        self._next_record_step = self._steps
        if recorder is not None:
            self._emit()

    # --- stepping ---------------------------------------------------------------------------------------------
    def _sensed(self) -> mujoco.MjData:
        """MuJoCo's derived quantities (poses, contacts, forces) at the current state, computed on a copy.

        An mj_forward on the live data would replace the mass matrix and bias forces that the next control
        update feeds forward, so sensing (or recording) would perturb the simulation.
        """
        if self._dirty:
            mujoco.mj_copyData(self._sensor, self.model, self.data)
            mujoco.mj_forward(self.model, self._sensor)
            self._dirty = False
        return self._sensor

    def _emit(self) -> None:
        """Hand a snapshot to the recorder; the next is due at the next point of the fixed record grid."""
        if self._recorder is not None:
            self._recorder(self.snapshot())
            # a fixed grid of simulated time: a snapshot taken late (at the end of a control block) does not
            # shift the ones after it
            while self._next_record_step <= self._steps:
                self._next_record_step += self._record_every

    def _advance(self, nstep: int) -> None:
        mujoco.mj_step(self.model, self.data, nstep=nstep)
        self._steps += nstep
        self._dirty = True
        if self._recorder is not None and self._steps >= self._next_record_step:
            self._emit()

    def step(self, duration: float) -> None:
        """Hold the current setpoints for `duration` [s] of simulated time."""
        self.data.qfrc_applied[:] = 0.0
        remaining = max(0, round(duration / self.scene.timestep))
        while remaining > 0:
            n = remaining
            if self._recorder is not None:
                n = max(1, min(n, self._next_record_step - self._steps))
            self._advance(n)
            remaining -= n

    wait = step

    # --- trajectories -----------------------------------------------------------------------------------------
    def execute(self, trajectory: Trajectory, *, settle_timeout: float = 0.5, settle_velocity: float = 1e-3,
                settle_position: float = 1e-4, start_tolerance: float = 0.01) -> ExecutionOutcome:
        """Track `trajectory` (over some of the robot's joints) with feed-forward, then hold its last point.

        settle_timeout: longest hold after the trajectory [s]; the hold ends earlier once every trajectory
        joint is slower than `settle_velocity` [rad/s] and within `settle_position` [rad] of the goal.
        start_tolerance: largest accepted distance of the first sample from the simulated state [rad or m].
        Raises KeyError for a joint name the robot does not have.
        """
        problem = _check_trajectory(trajectory)
        if problem is not None:
            return ExecutionFailure(ExecutionFailureReason.INVALID_TRAJECTORY, problem)
        scene, m, d = self.scene, self.model, self.data
        idx = np.array([scene.joint_index(n) for n in trajectory.joint_names], dtype=int)
        qadr, dadr, act = scene.qpos_indices[idx], scene.dof_indices[idx], scene.actuator_indices[idx]
        deviation = float(np.max(np.abs(d.qpos[qadr] - trajectory.q[0])))
        if deviation > start_tolerance:
            return ExecutionFailure(
                ExecutionFailureReason.START_MISMATCH,
                f"trajectory starts {deviation:.4g} rad/m away from the simulated state (tolerance {start_tolerance})",
            )
        period = self.control_period
        t0 = float(trajectory.t[0])
        duration = float(trajectory.t[-1]) - t0
        n = math.ceil(duration / period - 1e-9) if duration > 0 else 0
        k = np.arange(n)
        offset = 0.5 * (self.substeps - 1) * scene.timestep
        q_mid, qd_mid, qdd_mid = sample_trajectory(trajectory, t0 + k * period + offset)
        ctrl_ref = q_mid + qd_mid * (self._kv[idx] / self._kp[idx])
        qdd_full = np.zeros((n, m.nv))
        qdd_full[:, dadr] = qdd_mid
        q_exec = np.empty((n, m.nq))
        robot_dofs = self._robot_dofs
        tau = np.zeros(m.nv)
        events: dict[tuple[str, str], list[float]] = {}
        robot_geoms = self._robot_geoms
        substeps = self.substeps
        dt = scene.timestep
        # MuJoCo's arrays are views into fixed buffers: fetch them once, outside the hot loop
        ctrl, qpos, applied = d.ctrl, d.qpos, d.qfrc_applied
        bias, gravcomp = d.qfrc_bias, d.qfrc_gravcomp
        act_index = _index(act)
        for i in range(n):
            ctrl[act_index] = ctrl_ref[i]
            mujoco.mj_mulM(m, d, tau, qdd_full[i])
            tau += bias
            tau -= gravcomp
            applied[robot_dofs] = tau[robot_dofs]
            mujoco.mj_step(m, d, nstep=substeps)
            self._steps += substeps
            q_exec[i] = qpos
            if d.ncon:
                for c, (g1, g2) in enumerate(d.contact.geom.tolist()):
                    if g1 in robot_geoms or g2 in robot_geoms:
                        self._note_contact(events, c, g1, g2)
            if self._recorder is not None and self._steps >= self._next_record_step:
                self._dirty = True
                self._emit()
        d.qfrc_applied[:] = 0.0
        self._dirty = True

        # planned vs executed, at the end of each block
        q_plan, _, _ = sample_trajectory(trajectory, t0 + (k + 1) * period)
        err, ang, jerr = self._tcp_errors(q_exec, qadr, q_plan)
        q_goal = trajectory.q[-1]
        ctrl[act] = q_goal
        settle_steps = 0
        max_settle = round(settle_timeout / dt)
        while settle_steps < max_settle:
            self._advance(substeps)
            settle_steps += substeps
            if (np.max(np.abs(d.qvel[dadr])) < settle_velocity
                    and np.max(np.abs(d.qpos[qadr] - q_goal)) < settle_position):
                break
        final = np.array(d.qpos, dtype=float)[None, :]
        ferr, _, fjerr = self._tcp_errors(final, qadr, q_goal[None, :])
        return ExecutionResult(
            duration=duration,
            settle_time=settle_steps * dt,
            max_tcp_error=float(err.max()) if n else 0.0,
            mean_tcp_error=float(err.mean()) if n else 0.0,
            max_tcp_angle_error=float(ang.max()) if n else 0.0,
            final_tcp_error=float(ferr[0]),
            max_joint_error=float(jerr.max()) if n else 0.0,
            final_joint_error=float(fjerr[0]),
            contacts=tuple(ContactEvent(a, b, v[0], v[1], v[2]) for (a, b), v in sorted(events.items())),
            samples=n,
        )

    def _note_contact(self, events: dict[tuple[str, str], list[float]], c: int, g1: int, g2: int) -> None:
        a, b = sorted((self._side_name(g1), self._side_name(g2)))
        force = self._contact_normal(self.data, c)
        now = float(self.data.time)
        entry = events.get((a, b))
        if entry is None:
            events[(a, b)] = [force, now, now]
        else:
            entry[0] = max(entry[0], force)
            entry[2] = now

    def _tcp_errors(self, q_exec: np.ndarray, qadr: np.ndarray,
                    q_plan: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Per-row TCP position error [m], orientation error [rad] and max joint error between executed full
        qpos rows and planned values of the joints at `qadr` (FK with MuJoCo on a scratch copy)."""
        m, s, site = self.model, self._scratch, self.scene.tcp_site_id
        n = len(q_exec)
        p = np.empty((2, n, 3))
        R = np.empty((2, n, 9))
        qpos, xpos, xmat = s.qpos, s.site_xpos, s.site_xmat
        for i in range(n):
            qpos[:] = q_exec[i]
            mujoco.mj_kinematics(m, s)
            p[0, i] = xpos[site]
            R[0, i] = xmat[site]
            qpos[qadr] = q_plan[i]
            mujoco.mj_kinematics(m, s)
            p[1, i] = xpos[site]
            R[1, i] = xmat[site]
        err = np.linalg.norm(p[0] - p[1], axis=1)
        # trace(R_exec^T R_plan) = sum of the element-wise product
        cos = np.clip(0.5 * (np.einsum("ij,ij->i", R[0], R[1]) - 1.0), -1.0, 1.0)
        jerr = np.max(np.abs(q_exec[:, qadr] - q_plan), axis=1) if n else np.zeros(0)
        return err, np.arccos(cos), jerr

    # --- gripper ----------------------------------------------------------------------------------------------
    def move_gripper(self, width: float, force: float | None = None, *, timeout: float = 3.0) -> GripperResult:
        """Move the jaws to gap `width` [m] with the joint's speed limit; stop early when they stall on contact.

        force: effort limit of the gripper joint's actuator [N or N m, as robot.yaml `gripper.max_effort`],
        clipped to max_effort. With a force, jaws blocked by an object squeeze it with exactly that effort
        (for the Panda, whose second finger is coupled by an equality, the sum of both jaws' normal forces
        equals it); without, the position servo squeezes with kp x the remaining distance, limited by the
        actuator's robot.yaml `force_limit`. The grip holds until the next gripper command or reset.
        timeout: longest motion [s].
        """
        gripper = self._gripper()
        return self._gripper_motion(gripper.width_to_joint(width), force, timeout)

    def gripper_to_state(self, state: str, force: float | None = None, *, timeout: float = 3.0) -> GripperResult:
        """Move the gripper to named state `state` (e.g. robot.yaml gripper.open_state)."""
        gripper = self._gripper()
        target = self.scene.named_configuration(state, self.q)[gripper.joint_index]
        return self._gripper_motion(float(target), force, timeout)

    def open_gripper(self, force: float | None = None, *, timeout: float = 3.0) -> GripperResult:
        cfg = self.scene.robot.config.gripper
        assert cfg is not None or self._gripper() is not None
        return self.gripper_to_state(cfg.open_state if cfg else "open", force, timeout=timeout)

    def close_gripper(self, force: float | None = None, *, timeout: float = 3.0) -> GripperResult:
        cfg = self.scene.robot.config.gripper
        assert cfg is not None or self._gripper() is not None
        return self.gripper_to_state(cfg.closed_state if cfg else "close", force, timeout=timeout)

    def _gripper(self) -> GripperInfo:
        if self.scene.gripper is None:
            raise ValueError(f"robot '{self.scene.robot.name}' has no gripper in robot.yaml")
        return self.scene.gripper

    def _gripper_motion(self, target: float, force: float | None, timeout: float) -> GripperResult:
        gripper = self._gripper()
        m, d = self.model, self.data
        a = gripper.actuator_id
        limit = float(self._base_forcerange[a, 1]) if force is None else min(float(force), gripper.max_effort)
        m.actuator_forcerange[a] = [-limit, limit]
        target = min(max(target, gripper.lower), gripper.upper)
        j = gripper.joint_index
        qadr, dadr = int(self.scene.qpos_indices[j]), int(self.scene.dof_indices[j])
        kp, kv = float(self._kp[j]), float(self._kv[j])
        setpoint = float(d.qpos[qadr])
        direction = 1.0 if target >= setpoint else -1.0
        step = gripper.max_velocity * self.control_period
        still = 0
        still_needed = max(1, round(0.05 / self.control_period))
        updates = 0
        max_updates = max(1, round(timeout / self.control_period))
        d.qfrc_applied[:] = 0.0
        stalled = False
        while updates < max_updates:
            remaining = target - setpoint
            ramping = abs(remaining) > step
            setpoint = setpoint + direction * step if ramping else target
            # ramp the setpoint at the speed limit, with velocity feed-forward while it moves
            d.ctrl[a] = setpoint + (direction * gripper.max_velocity * kv / kp if ramping else 0.0)
            self._advance(self.substeps)
            updates += 1
            still = still + 1 if abs(float(d.qvel[dadr])) < 1e-3 else 0
            if not ramping and still >= still_needed:
                stalled = abs(float(d.qpos[qadr]) - target) > 1e-4
                break
        d.ctrl[a] = target
        if stalled and force is not None:
            # blocked by an object: push the setpoint past the jaws so the servo saturates at the requested
            # force (a position servo alone squeezes with kp * remaining distance, whatever `force` says)
            d.ctrl[a] = float(d.qpos[qadr]) + direction * 2.0 * limit / kp
            settle = max(1, round(0.05 / self.control_period))
            for _ in range(settle):
                self._advance(self.substeps)
            updates += settle
        width = self.gripper_width()
        assert width is not None
        target_width = gripper.joint_to_width(target)
        return GripperResult(
            target_width=target_width,
            width=width,
            reached=abs(width - target_width) < 1e-3,
            stalled=stalled and abs(width - target_width) >= 1e-3,
            force=self.gripper_force() or 0.0,
            held=self.held_objects(),
            duration=updates * self.control_period,
        )

    def gripper_width(self) -> float | None:
        """Jaw gap [m] from the width joint (robot.yaml gripper.width table); None without a gripper."""
        gripper = self.scene.gripper
        if gripper is None:
            return None
        return gripper.joint_to_width(float(self.data.qpos[self.scene.qpos_indices[gripper.joint_index]]))

    def gripper_force(self, obj: str | None = None) -> float | None:
        """Sum of normal forces between finger geoms and non-robot geoms (or only `obj`'s) [N]."""
        gripper = self.scene.gripper
        if gripper is None:
            return None
        d = self._sensed()
        total = 0.0
        fingers = gripper.finger_geom_ids
        for c, (g1, g2) in enumerate(d.contact.geom[: d.ncon].tolist()):
            for mine, other in ((g1, g2), (g2, g1)):
                if mine in fingers and other not in self._robot_geoms and (
                        obj is None or self._object_of_geom.get(other) == obj):
                    total += self._contact_normal(d, c)
        return total

    def jaw_forces(self, obj: str) -> tuple[float, ...]:
        """Normal force of each jaw (GripperInfo.jaw_body_ids order) on object `obj` [N]."""
        gripper = self._gripper()
        self._object(obj)
        d = self._sensed()
        forces = [0.0] * len(gripper.jaw_body_ids)
        for c, (g1, g2) in enumerate(d.contact.geom[: d.ncon].tolist()):
            for mine, other in ((g1, g2), (g2, g1)):
                jaw = self._jaw_of_geom.get(mine)
                if jaw is not None and self._object_of_geom.get(other) == obj:
                    forces[jaw] += self._contact_normal(d, c)
        return tuple(forces)

    def held_objects(self) -> tuple[str, ...]:
        """Objects in contact with both jaws (sorted by name)."""
        if self.scene.gripper is None:
            return ()
        d = self._sensed()
        touching: dict[str, set[int]] = {}
        for g1, g2 in d.contact.geom[: d.ncon].tolist():
            for mine, other in ((g1, g2), (g2, g1)):
                jaw = self._jaw_of_geom.get(mine)
                name = self._object_of_geom.get(other)
                if jaw is not None and name is not None:
                    touching.setdefault(name, set()).add(jaw)
        return tuple(sorted(n for n, jaws in touching.items() if len(jaws) >= 2))

    # --- sensing ----------------------------------------------------------------------------------------------
    def _object(self, name: str) -> ObjectInfo:
        try:
            return self.scene.objects[name]
        except KeyError:
            raise KeyError(f"unknown object '{name}'; objects: {', '.join(self.scene.objects)}") from None

    def _contact_normal(self, d: mujoco.MjData, c: int) -> float:
        out = np.zeros(6)
        mujoco.mj_contactForce(self.model, d, c, out)
        return abs(float(out[0]))

    def _side_name(self, geom: int) -> str:
        body = int(self.model.geom_bodyid[geom])
        if body == 0:
            name = mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_GEOM, geom)
            return str(name) if name else FLOOR_GEOM
        return self.scene.body_name(body)

    def tcp_pose(self) -> RigidPose:
        """T_world_tcp: the TCP site's pose in the world frame."""
        d = self._sensed()
        site = self.scene.tcp_site_id
        wxyz = matrix_quat_wxyz(np.array(d.site_xmat[site]).reshape(3, 3))
        return RigidPose(np.array(d.site_xpos[site]), np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]]))

    def link_pose(self, link: str) -> RigidPose:
        """T_world_link of a robot link."""
        d = self._sensed()
        body = self.scene.links[link]
        return RigidPose.from_mujoco(d.xpos[body], d.xquat[body])

    def object_pose(self, name: str) -> RigidPose:
        """T_world_object of a world or task object."""
        info = self._object(name)
        d = self._sensed()
        return RigidPose.from_mujoco(d.xpos[info.body_id], d.xquat[info.body_id])

    def object_poses(self) -> dict[str, RigidPose]:
        """Poses of the movable objects."""
        d = self._sensed()
        return {o.name: RigidPose.from_mujoco(d.xpos[o.body_id], d.xquat[o.body_id]) for o in self._movable}

    def contacts(self) -> tuple[Contact, ...]:
        """All current contacts."""
        d = self._sensed()
        out: list[Contact] = []
        for c in range(d.ncon):
            con = d.contact[c]
            g1, g2 = int(con.geom1), int(con.geom2)
            out.append(Contact(self._side_name(g1), self._side_name(g2), g1, g2, self._contact_normal(d, c),
                               np.array(con.pos), float(con.dist)))
        return tuple(out)

    def robot_contacts(self, *, include_self: bool = False) -> tuple[Contact, ...]:
        """Contacts between a robot geom and a non-robot geom (and robot-robot ones with include_self)."""
        robot = self._robot_geoms
        out = []
        for c in self.contacts():
            r1, r2 = c.geom1 in robot, c.geom2 in robot
            if (r1 != r2) or (include_self and r1 and r2):
                out.append(c)
        return tuple(out)

    def robot_world_contacts(self) -> list[tuple[str, str, float]]:
        """(robot body, other body, normal force [N]) for every robot vs non-robot contact."""
        robot = self._robot_geoms
        out = []
        for c in self.robot_contacts():
            if c.geom1 in robot:
                out.append((c.body1, c.body2, c.normal_force))
            else:
                out.append((c.body2, c.body1, c.normal_force))
        return out

    def snapshot(self) -> Snapshot:
        """The current state (copies)."""
        return Snapshot(
            time=self.time,
            q=self.q,
            qd=self.qd,
            T_world_tcp=self.tcp_pose(),
            objects=self.object_poses(),
            gripper_width=self.gripper_width(),
            gripper_force=self.gripper_force(),
            contacts=self.contacts(),
        )

    def warnings(self) -> dict[str, int]:
        """MuJoCo warning counters that are non-zero (e.g. {'mjWARN_BADQACC': 3})."""
        out: dict[str, int] = {}
        for name, w in mujoco.mjtWarning.__members__.items():
            if w == mujoco.mjtWarning.mjNWARNING:
                continue
            count = int(self.data.warning[int(w)].number)
            if count:
                out[name] = count
        return out

    def tcp_pose_at(self, q: np.ndarray) -> RigidPose:
        """T_world_tcp at configuration `q` (MuJoCo kinematics on a scratch copy; the simulation is untouched)."""
        s = self._scratch
        s.qpos[:] = self.data.qpos
        s.qpos[self._qadr] = np.asarray(q, dtype=float)
        mujoco.mj_kinematics(self.model, s)
        site = self.scene.tcp_site_id
        wxyz = matrix_quat_wxyz(np.array(s.site_xmat[site]).reshape(3, 3))
        return RigidPose(np.array(s.site_xpos[site]), np.array([wxyz[1], wxyz[2], wxyz[3], wxyz[0]]))


__all__ = [
    "DEFAULT_CONTROL_PERIOD",
    "DEFAULT_RECORD_PERIOD",
    "Contact",
    "ContactEvent",
    "ExecutionFailure",
    "ExecutionFailureReason",
    "ExecutionOutcome",
    "ExecutionResult",
    "GripperResult",
    "Recorder",
    "Session",
    "Snapshot",
    "sample_trajectory",
]
