"""Cartesian paths (MoveIt's computeCartesianPath) and Pilz-style LIN motions.

A Cartesian path moves the TCP along straight lines in SE(3) through a list of poses (in the robot base
frame): position interpolated linearly, orientation by slerp (the geodesic `R0 exp(u log(R0^T R1))`).
Each segment is cut into steps of at most `eef_step` [m] (and `rotation_step` [rad]); every step is solved
by a LOCAL IK seeded from the previous state (no random restarts: a restart would jump to another branch).
Between consecutive IK states the joint-space straight line is checked, like MoveIt's CartesianPrecision:
the TCP at 1/4, 1/2 and 3/4 of it must stay within `precision.translational` [m] / `.rotational` [rad] of
the corresponding point of the Cartesian line, otherwise the step is halved (a new IK state in the middle)
down to `precision.max_resolution` [m]; a step that cannot be made straight is a discontinuity (a branch
change), and the path stops there. Every state is checked by `is_valid` and the joint-space segment between
two states at a step of `collision_step` [rad].

The path stops at the first failure; `fraction` is the part of the requested motion achieved (MoveIt: the
ratio of completed steps). A result with `fraction < min_fraction` is a CartesianFailure that still carries
the partial path. MoveIt's `jump_threshold` (relative: a joint-space step larger than `jump_threshold` times
the mean step truncates the path; 0 disables) and an absolute joint jump threshold are applied afterwards.

IK modes (the 5-DoF SO-101 cannot hold an arbitrary orientation): `orientation="full"` (6-D),
`"axis"` (5-D: the rotation about the tool-frame `free_axis` is free, so only that axis' direction is
constrained) and `"none"` (position only). The precision check measures orientation the same way.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Literal, NamedTuple, Protocol

import numpy as np
import pinocchio as pin

from manipctl.failures import FailureReason
from manipctl.planning.bounds import (
    DEFAULT_START_STATE_MAX_BOUNDS_ERROR,
    JointClamp,
    StartOutOfBounds,
    check_start_bounds,
)
from manipctl.planning.timing import (
    DEFAULT_PATH_TOLERANCE,
    DEFAULT_SAMPLE_DT,
    TimingFailure,
    TimingReport,
    time_parameterize_report,
)
from manipctl.robot.model import Group, RobotModel
from manipctl.trajectory import JointPath, Trajectory

if TYPE_CHECKING:
    from manipctl.robot.kinematics import IkSolver

OrientationMode = Literal["full", "axis", "none"]
StateValidity = Callable[[np.ndarray], bool]
"""True when a full configuration is valid (collision free); joint limits are checked separately."""


class SupportsInCollision(Protocol):
    """What Cartesian planning needs of a collision world."""

    def in_collision(self, q_full: np.ndarray) -> bool: ...


def collision_free(world: SupportsInCollision) -> StateValidity:
    """A StateValidity from a collision world (`manipctl.planning.collision.CollisionWorld`)."""

    def valid(q_full: np.ndarray) -> bool:
        return not world.in_collision(q_full)

    return valid


@dataclass(frozen=True)
class CartesianPrecision:
    """MoveIt's CartesianPrecision: how straight the motion between two IK states must be."""

    translational: float = 1e-3
    """[m]"""
    rotational: float = 0.01
    """[rad]"""
    max_resolution: float = 1e-5
    """Smallest Cartesian step when subdividing [m] (or [rad] for pure rotations)."""


@dataclass(frozen=True)
class CartesianIkOptions:
    """Local IK used along a Cartesian path (damped least squares, seeded from the previous state)."""

    orientation: OrientationMode = "full"
    free_axis: tuple[float, float, float] = (0.0, 0.0, 1.0)
    """Tool-frame axis whose rotation is free when orientation == "axis" (the approach axis)."""
    tolerance: float = 1e-5
    """Convergence tolerance on the pose error [m, rad]."""
    max_iterations: int = 100
    damping: float = 1e-6
    """Damping of the least-squares step (lambda^2)."""
    max_step: float = 0.2
    """Largest joint-space step of one iteration [rad]: keeps the solver on the seed's branch."""

    @staticmethod
    def from_kinematics(position_only: bool = False, free_axis: Sequence[float] | None = None,
                        tolerance: float = 1e-5) -> CartesianIkOptions:
        """From kinematics.yaml's keys (`position_only_ik`, `free_axis`, `tolerance`)."""
        if position_only:
            return CartesianIkOptions(orientation="none", tolerance=tolerance)
        if free_axis is not None:
            a = np.asarray(free_axis, dtype=float)
            a = a / np.linalg.norm(a)
            return CartesianIkOptions(orientation="axis", free_axis=(float(a[0]), float(a[1]), float(a[2])),
                                      tolerance=tolerance)
        return CartesianIkOptions(tolerance=tolerance)


class IkOptionsLike(Protocol):
    """The fields of `manipctl.robot.kinematics.IkOptions` that a Cartesian path uses."""

    @property
    def position_only(self) -> bool: ...
    @property
    def free_axis(self) -> tuple[float, float, float] | None: ...
    @property
    def tolerance(self) -> float: ...


def as_cartesian_options(options: CartesianIkOptions | IkOptionsLike | None) -> CartesianIkOptions:
    """CartesianIkOptions from themselves, from the project's IkOptions (mode and tolerance), or defaults."""
    if options is None:
        return CartesianIkOptions()
    if isinstance(options, CartesianIkOptions):
        return options
    return CartesianIkOptions.from_kinematics(options.position_only, options.free_axis, options.tolerance)


class LocalIkResult(NamedTuple):
    """A local IK answer: the configuration reached (full vector) and whether it meets the tolerance."""

    q_full: np.ndarray
    converged: bool
    at_limit: bool
    """A group joint ended at a position limit (the likely cause when not converged)."""


class LocalIk(Protocol):
    """Solve IK for a TCP pose in the base frame, starting from (and staying near) a seed configuration."""

    def __call__(self, T_base_tcp: pin.SE3, q_seed_full: np.ndarray) -> LocalIkResult: ...


def pose_error(T_base_tcp: pin.SE3, T_base_target: pin.SE3, options: CartesianIkOptions) -> tuple[float, float]:
    """(translation error [m], orientation error [rad]) as the IK mode measures them."""
    trans = float(np.linalg.norm(T_base_tcp.translation - T_base_target.translation))
    if options.orientation == "none":
        return trans, 0.0
    if options.orientation == "axis":
        axis = np.asarray(options.free_axis, dtype=float)
        a_cur = T_base_tcp.rotation @ axis
        a_tgt = T_base_target.rotation @ axis
        return trans, float(math.atan2(np.linalg.norm(np.cross(a_cur, a_tgt)), float(a_cur @ a_tgt)))
    return trans, float(np.linalg.norm(pin.log3(T_base_tcp.rotation.T @ T_base_target.rotation)))


def _twist_aligned_target(R_cur: np.ndarray, R_tgt: np.ndarray, axis: np.ndarray) -> np.ndarray:
    """The rotation with R_tgt's free axis that is closest to R_cur (swing-twist decomposition)."""
    quat = pin.Quaternion(R_tgt.T @ R_cur)
    twist = 2.0 * math.atan2(float(np.dot([quat.x, quat.y, quat.z], axis)), float(quat.w))
    return np.asarray(R_tgt @ pin.exp3(twist * axis))


class DlsLocalIk:
    """Damped-least-squares IK on a group's joints (the others stay at the seed's values)."""

    def __init__(self, robot: RobotModel, group: Group, options: CartesianIkOptions | None = None) -> None:
        self.robot = robot
        self.group = group
        self.options = options or CartesianIkOptions()
        self._data = robot.model.createData()
        self._axis = np.asarray(self.options.free_axis, dtype=float)
        self._axis = self._axis / np.linalg.norm(self._axis)

    def _error_and_jacobian(self, q: np.ndarray, T_target: pin.SE3) -> tuple[np.ndarray, np.ndarray, float, float]:
        model, data, fid = self.robot.model, self._data, self.robot.tcp_frame_id
        pin.forwardKinematics(model, data, q)
        T_cur = pin.updateFramePlacement(model, data, fid)
        opts = self.options
        if opts.orientation == "none":
            J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, self.group.v_indices]
            err = T_target.translation - T_cur.translation
            return err, J, float(np.linalg.norm(err)), 0.0
        target = T_target
        if opts.orientation == "axis":
            target = pin.SE3(_twist_aligned_target(T_cur.rotation, T_target.rotation, self._axis),
                             T_target.translation)
        iMd = T_cur.actInv(target)
        err6 = np.asarray(pin.log6(iMd).vector)
        J_local = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL)[:, self.group.v_indices]
        # derivative of log6(T_cur^-1 T_target) w.r.t. a right perturbation of T_cur (pinocchio's CLIK form)
        J = -np.asarray(pin.Jlog6(iMd.inverse())) @ J_local
        if opts.orientation == "axis":
            proj = np.eye(6)
            proj[3:, 3:] -= np.outer(self._axis, self._axis)  # the twist about the free axis is not an error
            err6 = proj @ err6
            J = proj @ J
        return err6, J, float(np.linalg.norm(err6[:3])), float(np.linalg.norm(err6[3:]))

    def __call__(self, T_base_tcp: pin.SE3, q_seed_full: np.ndarray) -> LocalIkResult:
        opts = self.options
        g = self.group
        q = np.array(q_seed_full, dtype=float)
        qi = g.q_indices
        for _ in range(opts.max_iterations):
            err, J, e_pos, e_rot = self._error_and_jacobian(q, T_base_tcp)
            if e_pos < opts.tolerance and e_rot < opts.tolerance:
                return LocalIkResult(q, True, _at_limit(q[qi], g))
            if opts.orientation == "none":
                dq = J.T @ np.linalg.solve(J @ J.T + opts.damping * np.eye(len(err)), err)
            else:
                dq = -J.T @ np.linalg.solve(J @ J.T + opts.damping * np.eye(len(err)), err)
            norm = float(np.linalg.norm(dq))
            if norm > opts.max_step:
                dq *= opts.max_step / norm
            q_new = q.copy()
            q_new[qi] = np.clip(q[qi] + dq, g.lower, g.upper)
            if float(np.linalg.norm(q_new[qi] - q[qi])) < 1e-12:
                break  # stuck (at a limit or a singularity)
            q = q_new
        err, J, e_pos, e_rot = self._error_and_jacobian(q, T_base_tcp)
        ok = e_pos < opts.tolerance and e_rot < opts.tolerance
        return LocalIkResult(q, ok, _at_limit(q[qi], g))


class KinematicsLocalIk:
    """The project's IK (`manipctl.robot.kinematics.IkSolver`) run as a purely local solver.

    A Cartesian step must stay on the seed's branch: a random restart would make the path jump. The "dls"
    solver restarts only after `DLS_CHECK_EVERY` iterations without halving the error (or
    `DLS_RESTART_ITERATIONS` in all), so it is called in rounds of `DLS_CHECK_EVERY` iterations (no timeout),
    each from the previous round's best configuration, until it converges, stops halving the error over a
    round, or `max_iterations` are spent. No restart can happen, so the Generator it requires is never
    drawn from; a fresh one per call keeps every answer a function of (target, seed) alone.
    """

    def __init__(self, robot: RobotModel, group: Group, options: CartesianIkOptions | None = None,
                 solver: IkSolver | None = None) -> None:
        """`solver`: an IkSolver of this group and the TCP to reuse (it caches its reach between queries)."""
        from manipctl.robot.kinematics import DLS_CHECK_EVERY, IkOptions, IkSolver

        opts = options or CartesianIkOptions()
        self._solver = solver if solver is not None else IkSolver(robot, group)
        self._round = IkOptions(
            solver="dls", timeout=None, max_iterations=DLS_CHECK_EVERY, tolerance=opts.tolerance,
            position_only=opts.orientation == "none",
            free_axis=opts.free_axis if opts.orientation == "axis" else None,
            diagnose=False,
        )
        self._rounds = max(1, math.ceil(opts.max_iterations / DLS_CHECK_EVERY))
        self._group = group

    def __call__(self, T_base_tcp: pin.SE3, q_seed_full: np.ndarray) -> LocalIkResult:
        q = np.asarray(q_seed_full, dtype=float)
        previous = math.inf
        reason: FailureReason | None = None
        for _ in range(self._rounds):
            result = self._solver.solve(T_base_tcp, q, np.random.default_rng(0), options=self._round)
            if result.success:
                return LocalIkResult(np.asarray(result.q, dtype=float), True, False)
            reason = result.reason
            if result.best_q is None:
                break  # rejected before searching (out of reach)
            q = np.asarray(result.best_q, dtype=float)
            error = result.best_position_error**2 + result.best_rotation_error**2
            if error > 0.5 * previous:
                break  # no longer converging: a limit, a singularity or an unreachable pose
            previous = error
        at_limit = reason == FailureReason.JOINT_LIMITS or _at_limit(q[self._group.q_indices], self._group)
        return LocalIkResult(q, False, at_limit)


def default_local_ik(robot: RobotModel, group: Group, options: CartesianIkOptions | None = None) -> LocalIk:
    """The project's IK as a local solver (KinematicsLocalIk), or DlsLocalIk where that module is missing."""
    try:
        return KinematicsLocalIk(robot, group, options)
    except ImportError:
        return DlsLocalIk(robot, group, options)


def _at_limit(qg: np.ndarray, group: Group, eps: float = 1e-6) -> bool:
    return bool(np.any(qg <= group.lower + eps) or np.any(qg >= group.upper - eps))


@dataclass(frozen=True)
class CartesianSuccess:
    """A Cartesian path with at least `min_fraction` of the requested motion."""

    path: JointPath
    fraction: float
    """Achieved part of the requested motion, 0..1 (1.0: the whole path)."""
    stop_reason: FailureReason | None
    """Why the path stopped early (None when fraction == 1)."""
    message: str
    max_translation_error: float
    """Largest TCP distance from the line measured at and between the states [m]."""
    max_rotation_error: float
    """Largest orientation error measured at and between the states [rad]."""
    start_clamp: tuple[JointClamp, ...] = ()
    """Start joints that were a little outside their limits and clamped onto them."""


@dataclass(frozen=True)
class CartesianFailure:
    """Less than `min_fraction` of the path is feasible (or the start is invalid); `path` is the partial path."""

    reason: FailureReason
    fraction: float
    message: str
    path: JointPath


CartesianResult = CartesianSuccess | CartesianFailure


def interpolate_pose(T_a: pin.SE3, T_b: pin.SE3, u: float) -> pin.SE3:
    """The pose at fraction u of the straight line from T_a to T_b (linear position, slerp orientation)."""
    p = (1.0 - u) * T_a.translation + u * T_b.translation
    R = T_a.rotation @ pin.exp3(u * pin.log3(T_a.rotation.T @ T_b.rotation))
    return pin.SE3(np.asarray(R), np.asarray(p))


class _Stop(Exception):
    """Internal: the path cannot be continued past the current state."""

    def __init__(self, reason: FailureReason, message: str) -> None:
        super().__init__(message)
        self.reason = reason
        self.message = message


@dataclass(frozen=True)
class _Segment:
    T_a: pin.SE3
    T_b: pin.SE3
    steps: int
    progress_before: float
    """Steps completed before this segment."""


class _Planner:
    """One Cartesian path computation (holds the options; no state between calls)."""

    def __init__(self, robot: RobotModel, group: Group, ik: LocalIk, is_valid: StateValidity | None,
                 ik_options: CartesianIkOptions, precision: CartesianPrecision, collision_step: float) -> None:
        self.robot = robot
        self.group = group
        self.ik = ik
        self.is_valid = is_valid
        self.options = ik_options
        self.precision = precision
        self.collision_step = collision_step
        self.data = robot.model.createData()
        self.max_trans = 0.0
        self.max_rot = 0.0

    def tcp(self, q_full: np.ndarray) -> pin.SE3:
        return self.robot.fk(q_full, self.robot.tcp_frame_id, self.data)

    def check_state(self, q_full: np.ndarray) -> None:
        if self.is_valid is not None and not self.is_valid(q_full):
            p = np.round(self.tcp(q_full).translation, 4).tolist()
            raise _Stop(FailureReason.COLLISION, f"the state with the TCP at {p} m is in collision")

    def solve(self, T_target: pin.SE3, q_seed: np.ndarray) -> np.ndarray:
        result = self.ik(T_target, q_seed)
        if not result.converged:
            p = np.round(T_target.translation, 4).tolist()
            if result.at_limit:
                raise _Stop(FailureReason.JOINT_LIMITS, f"IK reaches a joint limit before the pose at {p} m")
            raise _Stop(FailureReason.OUT_OF_REACH, f"IK finds no configuration for the pose at {p} m")
        q = np.asarray(result.q_full, dtype=float)
        t_err, r_err = pose_error(self.tcp(q), T_target, self.options)
        self.max_trans = max(self.max_trans, t_err)
        self.max_rot = max(self.max_rot, r_err)
        return q

    def straight_enough(self, q_a: np.ndarray, q_b: np.ndarray, seg: _Segment, u_a: float, u_b: float) -> bool:
        """The TCP along the joint-space segment q_a -> q_b stays within precision of the Cartesian line."""
        worst_t = worst_r = 0.0
        for f in (0.25, 0.5, 0.75):
            q = q_a + f * (q_b - q_a)
            line = interpolate_pose(seg.T_a, seg.T_b, u_a + f * (u_b - u_a))
            t_err, r_err = pose_error(self.tcp(q), line, self.options)
            worst_t, worst_r = max(worst_t, t_err), max(worst_r, r_err)
        ok = worst_t <= self.precision.translational and worst_r <= self.precision.rotational
        if ok:
            self.max_trans = max(self.max_trans, worst_t)
            self.max_rot = max(self.max_rot, worst_r)
        return ok

    def check_motion(self, q_a: np.ndarray, q_b: np.ndarray) -> None:
        """Validity of the joint-space segment q_a -> q_b (q_a already checked) at `collision_step`."""
        qi = self.group.q_indices
        n = max(1, math.ceil(float(np.linalg.norm(q_b[qi] - q_a[qi])) / self.collision_step))
        for k in range(1, n + 1):
            self.check_state(q_a + (k / n) * (q_b - q_a))

    def cartesian_distance(self, seg: _Segment, u_a: float, u_b: float) -> float:
        T_a = interpolate_pose(seg.T_a, seg.T_b, u_a)
        T_b = interpolate_pose(seg.T_a, seg.T_b, u_b)
        t, r = pose_error(T_a, T_b, CartesianIkOptions())
        return max(t, r)

    def connect(self, q_a: np.ndarray, u_a: float, q_b: np.ndarray, u_b: float, seg: _Segment,
                out: list[tuple[np.ndarray, float]]) -> None:
        """Append the states from q_a (excluded) to q_b (included), subdividing until straight enough.

        Each appended state has been checked (validity of it and of the motion from its predecessor), so on a
        _Stop the states already in `out` form a valid partial path.
        """
        if self.straight_enough(q_a, q_b, seg, u_a, u_b):
            self.check_motion(q_a, q_b)
            out.append((q_b, u_b))
            return
        if self.cartesian_distance(seg, u_a, u_b) < self.precision.max_resolution:
            raise _Stop(FailureReason.INVALID_PATH,
                        "the joint motion cannot follow the line here (an IK branch change or a singularity)")
        u_m = 0.5 * (u_a + u_b)
        q_m = self.solve(interpolate_pose(seg.T_a, seg.T_b, u_m), q_a)
        self.check_state(q_m)
        self.connect(q_a, u_a, q_m, u_m, seg, out)
        self.connect(q_m, u_m, q_b, u_b, seg, out)


MAX_CARTESIAN_STEPS = 100_000
"""Most IK steps of one Cartesian path (MoveIt bounds the resolution the same way): beyond it a run would spin
for minutes on a tiny eef_step."""


def _segments(T_start: pin.SE3, waypoints: Sequence[pin.SE3], eef_step: float, rotation_step: float,
              options: CartesianIkOptions) -> list[_Segment]:
    segments: list[_Segment] = []
    progress = 0.0
    T_prev = T_start
    for T in waypoints:
        trans = float(np.linalg.norm(T.translation - T_prev.translation))
        rot = 0.0 if options.orientation == "none" else float(np.linalg.norm(pin.log3(T_prev.rotation.T @ T.rotation)))
        steps = math.ceil(trans / eef_step - 1e-9)
        if rotation_step > 0.0:
            steps = max(steps, math.ceil(rot / rotation_step - 1e-9))
        if trans < 1e-9 and rot < 1e-9:
            continue  # a repeated waypoint
        steps = max(steps, 1)
        segments.append(_Segment(T_prev, T, steps, progress))
        progress += steps
        T_prev = T
    return segments


def _truncate_at_jump(states: np.ndarray, jump_threshold: float, absolute_jump_threshold: float) -> int:
    """Number of states to keep: all, or up to (excluding) the first state reached by a joint-space jump.

    Relative (MoveIt's `jump_threshold`): a step longer than jump_threshold * the mean step. Absolute: a
    joint moving more than `absolute_jump_threshold` [rad] in one step. 0 disables either test.
    """
    if len(states) < 2:
        return len(states)
    steps = np.diff(states, axis=0)
    keep = len(states)
    if jump_threshold > 0.0:
        dist = np.linalg.norm(steps, axis=1)
        over = np.flatnonzero(dist > jump_threshold * float(np.mean(dist)))
        if len(over):
            keep = min(keep, int(over[0]) + 1)
    if absolute_jump_threshold > 0.0:
        over = np.flatnonzero(np.max(np.abs(steps), axis=1) > absolute_jump_threshold)
        if len(over):
            keep = min(keep, int(over[0]) + 1)
    return keep


def cartesian_path(
    robot: RobotModel,
    group: Group,
    q_start_full: np.ndarray,
    waypoints: Sequence[pin.SE3],
    *,
    eef_step: float = 0.005,
    rotation_step: float = 0.05,
    jump_threshold: float = 0.0,
    absolute_jump_threshold: float = 0.0,
    min_fraction: float = 0.95,
    is_valid: StateValidity | None = None,
    ik: LocalIk | None = None,
    ik_options: CartesianIkOptions | IkOptionsLike | None = None,
    precision: CartesianPrecision | None = None,
    collision_step: float = 0.01,
    start_state_max_bounds_error: float = DEFAULT_START_STATE_MAX_BOUNDS_ERROR,
) -> CartesianResult:
    """Joint path moving the TCP along straight lines through `waypoints` (T_base_tcp poses).

    eef_step: largest TCP translation per IK step [m]; rotation_step: largest rotation per step [rad]
    (0: translation only, as MoveIt's eef_step). jump_threshold: MoveIt's relative jump factor (0 disables);
    absolute_jump_threshold [rad] (0 disables). min_fraction: the smallest achieved fraction returned as a
    success (the seed's rule: 0.95; use 1.0 to demand the whole path). is_valid: full configuration ->
    collision free (see `collision_free(world)`); None checks joint limits only. ik: a local IK (default:
    `default_local_ik`); ik_options: the IK mode and tolerance (CartesianIkOptions or the project's IkOptions,
    of which position_only / free_axis / tolerance count). collision_step: joint-space step of the checks
    between states [rad]. A start at most `start_state_max_bounds_error` [rad] outside the joint limits is
    clamped onto them first (MoveIt's CheckStartStateBounds; the path starts at the clamped state and
    `start_clamp` says which joints moved); farther out the path fails.
    """
    if eef_step <= 0.0:
        raise ValueError(f"eef_step must be > 0 [m], got {eef_step}")
    if not 0.0 <= min_fraction <= 1.0:
        raise ValueError(f"min_fraction must be in [0, 1], got {min_fraction}")
    if collision_step <= 0.0:
        raise ValueError(f"collision_step must be > 0 [rad], got {collision_step}")
    options = as_cartesian_options(ik_options)
    solver: LocalIk = ik if ik is not None else default_local_ik(robot, group, options)
    planner = _Planner(robot, group, solver, is_valid, options, precision or CartesianPrecision(), collision_step)
    q0 = np.array(q_start_full, dtype=float)
    qi = group.q_indices
    names = tuple(group.joint_names)

    def joint_path(states: list[np.ndarray]) -> JointPath:
        return JointPath(names, np.array([s[qi] for s in states]))

    bounds = check_start_bounds(q0[qi], names, group.lower, group.upper, start_state_max_bounds_error)
    if isinstance(bounds, StartOutOfBounds):
        return CartesianFailure(FailureReason.START_OUT_OF_BOUNDS, 0.0, bounds.describe(), joint_path([q0]))
    q0[qi] = bounds.q
    if is_valid is not None and not is_valid(q0):
        return CartesianFailure(FailureReason.START_IN_COLLISION, 0.0, "the start state is in collision",
                                joint_path([q0]))
    segments = _segments(planner.tcp(q0), waypoints, eef_step, rotation_step, options)
    total = segments[-1].progress_before + segments[-1].steps if segments else 0
    if total > MAX_CARTESIAN_STEPS:
        length = sum(float(np.linalg.norm(s.T_b.translation - s.T_a.translation)) for s in segments)
        return CartesianFailure(
            FailureReason.NO_SOLUTION, 0.0,
            f"the line needs {total} IK steps ({length:.3f} m at eef_step {eef_step:g} m), more than "
            f"{MAX_CARTESIAN_STEPS}: raise eef_step", joint_path([q0]))
    states: list[np.ndarray] = [q0]
    progress: list[float] = [0.0]
    stop: _Stop | None = None
    try:
        for seg in segments:
            q_prev, u_prev = states[-1], 0.0
            for k in range(1, seg.steps + 1):
                u = k / seg.steps
                q = planner.solve(interpolate_pose(seg.T_a, seg.T_b, u), q_prev)
                planner.check_state(q)
                added: list[tuple[np.ndarray, float]] = []
                try:
                    planner.connect(q_prev, u_prev, q, u, seg, added)
                finally:
                    for q_s, u_s in added:
                        states.append(q_s)
                        progress.append(seg.progress_before + u_s * seg.steps)
                q_prev, u_prev = q, u
    except _Stop as exc:
        stop = exc

    keep = _truncate_at_jump(np.array([s[qi] for s in states]), jump_threshold, absolute_jump_threshold)
    if keep < len(states):
        states, progress = states[:keep], progress[:keep]
        stop = _Stop(FailureReason.INVALID_PATH, "a joint-space jump exceeds the jump threshold")
    fraction = 1.0 if total == 0 else min(1.0, progress[-1] / total)
    if stop is None:
        fraction = 1.0
    path = joint_path(states)
    percent = f"{100.0 * fraction:.1f} %"
    if stop is not None and fraction < min_fraction:
        return CartesianFailure(
            stop.reason, fraction,
            f"Cartesian path feasible for {percent} only (min_fraction {100.0 * min_fraction:.1f} %): {stop.message}",
            path,
        )
    message = "complete" if stop is None else f"stopped at {percent}: {stop.message}"
    return CartesianSuccess(path, fraction, None if stop is None else stop.reason, message,
                            planner.max_trans, planner.max_rot, bounds.clamps)


@dataclass(frozen=True)
class LinSuccess:
    """A Pilz-style LIN motion: the Cartesian straight line and its time parameterization."""

    cartesian: CartesianSuccess
    trajectory: Trajectory
    max_line_deviation: float
    """Largest distance of the TCP at any trajectory sample from the straight line [m]."""
    timing: TimingReport


def _line_distance(points: np.ndarray, p_a: np.ndarray, p_b: np.ndarray) -> np.ndarray:
    d = p_b - p_a
    length2 = float(d @ d)
    if length2 == 0.0:
        return np.asarray(np.linalg.norm(points - p_a, axis=1))
    t = np.clip((points - p_a) @ d / length2, 0.0, 1.0)
    return np.asarray(np.linalg.norm(points - (p_a + t[:, None] * d), axis=1))


def plan_lin(
    robot: RobotModel,
    group: Group,
    q_start_full: np.ndarray,
    T_base_goal: pin.SE3,
    *,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
    eef_step: float = 0.005,
    is_valid: StateValidity | None = None,
    ik: LocalIk | None = None,
    ik_options: CartesianIkOptions | IkOptionsLike | None = None,
    precision: CartesianPrecision | None = None,
    sample_dt: float = DEFAULT_SAMPLE_DT,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
    start_state_max_bounds_error: float = DEFAULT_START_STATE_MAX_BOUNDS_ERROR,
) -> LinSuccess | CartesianFailure | TimingFailure:
    """Pilz LIN: the TCP on a straight line from its current pose to `T_base_goal`, then timed with toppra.

    The whole line must be feasible (min_fraction 1.0). Velocity / acceleration scaling are fractions of the
    group's joint limits (Pilz's own Cartesian limits are not modelled).
    """
    result = cartesian_path(robot, group, q_start_full, [T_base_goal], eef_step=eef_step, min_fraction=1.0,
                            is_valid=is_valid, ik=ik, ik_options=ik_options, precision=precision,
                            start_state_max_bounds_error=start_state_max_bounds_error)
    if isinstance(result, CartesianFailure):
        return result
    timing = time_parameterize_report(result.path, group, velocity_scaling, acceleration_scaling,
                                      sample_dt=sample_dt, path_tolerance=path_tolerance)
    if isinstance(timing, TimingFailure):
        return timing
    q_full = np.array(q_start_full, dtype=float)
    data = robot.model.createData()
    tcp = np.empty((len(timing.trajectory.q), 3))
    for i, qg in enumerate(timing.trajectory.q):
        q_full[group.q_indices] = qg
        tcp[i] = robot.fk(q_full, robot.tcp_frame_id, data).translation
    p_a = robot.fk(np.asarray(q_start_full, dtype=float), robot.tcp_frame_id, data).translation
    deviation = float(np.max(_line_distance(tcp, p_a, T_base_goal.translation)))
    return LinSuccess(result, timing.trajectory, deviation, timing)


__all__ = [
    "CartesianFailure",
    "CartesianIkOptions",
    "CartesianPrecision",
    "CartesianResult",
    "CartesianSuccess",
    "DlsLocalIk",
    "IkOptionsLike",
    "KinematicsLocalIk",
    "LinSuccess",
    "LocalIk",
    "LocalIkResult",
    "OrientationMode",
    "StateValidity",
    "SupportsInCollision",
    "as_cartesian_options",
    "cartesian_path",
    "collision_free",
    "default_local_ik",
    "interpolate_pose",
    "plan_lin",
    "pose_error",
]
