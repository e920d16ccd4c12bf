"""Time-optimal parameterization of joint paths with toppra (TOPP-RA), verified on the sampled output.

How a waypoint path becomes a trajectory:

1. Consecutive duplicate waypoints are dropped; a single remaining point gives a trivial trajectory (one
   sample at rest).
2. The polyline is turned into a C1 geometric path: straight segments joined by a quadratic blend at each
   interior corner (as MoveIt's TOTG does with circular blends). The blend length at a corner with unit
   directions d0 -> d1 is `l = min(4 path_tolerance / |d1 - d0|, half of each adjacent segment)`, so the
   path never leaves the polyline by more than `path_tolerance` [rad] while straight parts stay exactly
   straight. (A cubic spline through the raw waypoints would overshoot between sparse waypoints and leave
   the collision-checked polyline; through densified waypoints it rings near corners and needs a much finer
   grid.) The path parameter s is the cumulative joint-space distance of the polyline [rad].
3. toppra computes the time-optimal velocity profile on a grid of s. Its limits hold only at grid points,
   so the grid is refined adaptively: every interval is checked at interior points under toppra's
   constant-path-acceleration profile and the intervals whose velocity or acceleration exceeds a limit by
   more than half the tolerance are halved, until none do (or a grid size cap is reached).
4. The profile is sampled at a fixed `sample_dt` (plus a last sample at the exact end time) and VERIFIED:
   if any sampled joint velocity or acceleration still exceeds its limit by more than `limit_tolerance`,
   time is stretched uniformly by `k = max(velocity_ratio, sqrt(acceleration_ratio))` (velocities scale
   by 1/k, accelerations by 1/k^2) and the result sampled and verified again (the new samples fall on other
   path points), at most a few rounds. The factor is reported as `time_scale`.
"""

from __future__ import annotations

import importlib.util
import math
import sys
import types
from dataclasses import dataclass

import numpy as np

from manipctl.failures import FailureReason
from manipctl.robot.model import Group
from manipctl.trajectory import JointPath, Trajectory

DEFAULT_SAMPLE_DT = 0.002
"""Sample interval of the output trajectory [s] (the simulation time step)."""
DEFAULT_PATH_TOLERANCE = 1e-3
"""Largest distance the timed path may keep from the waypoint polyline at a corner [rad]."""
DEFAULT_LIMIT_TOLERANCE = 0.01
"""Largest relative overshoot of a velocity or acceleration limit accepted at a sample (0.01 = 1 %)."""

_DUPLICATE_DISTANCE = 1e-9
"""Waypoints closer than this [rad] to their predecessor are dropped (toppra needs strictly increasing s)."""
_MAX_REFINEMENTS = 12
_MAX_GRID_POINTS = 20000
_MAX_TIME_SCALINGS = 5
_CHECK_FRACTIONS = np.array([0.0, 0.25, 0.5, 0.75, 1.0])


@dataclass(frozen=True)
class TimingFailure:
    """Time parameterization failed (toppra found no feasible profile, or the input cannot be timed)."""

    reason: FailureReason
    message: str


@dataclass(frozen=True)
class TimingReport:
    """A timed trajectory and what the verification of its samples measured."""

    trajectory: Trajectory
    max_velocity_ratio: float
    """max over samples and joints of |qd| / (velocity_scaling * max_velocity); 1.0 = at the limit."""
    max_acceleration_ratio: float
    """max over samples and joints of |qdd| / (acceleration_scaling * max_acceleration)."""
    max_path_deviation: float
    """Largest joint-space distance of a sample from the input polyline [rad]."""
    grid_points: int
    """Size of toppra's final grid."""
    refinements: int
    """Grid refinement rounds that were needed."""
    time_scale: float
    """Uniform time stretch applied after verification (1.0 = none)."""


TimingResult = TimingReport | TimingFailure


class BlendedPolyline:
    """A waypoint polyline with a quadratic blend at each interior corner, usable as a toppra path.

    Piecewise quadratic in the path parameter s [rad]: on piece k, `q(s) = A_k + B_k t + C_k t^2` with
    `t = s - breaks[k]`. Lines have C = 0 and |B| = 1; a blend at corner c with half-length l starts at
    `c - l d0` with B = d0 and has the constant second derivative `(d1 - d0) / (2 l)`, so it ends at
    `c + l d1` with first derivative d1 (C1 joints). s equals the polyline's arc length outside blends.
    """

    def __init__(self, waypoints: np.ndarray, tolerance: float) -> None:
        """`waypoints` (n >= 2, dof) without consecutive duplicates; `tolerance`: blend deviation bound [rad]."""
        w = np.asarray(waypoints, dtype=float)
        if w.ndim != 2 or len(w) < 2:
            raise ValueError("BlendedPolyline needs at least two waypoints")
        seg = np.diff(w, axis=0)
        seg_len = np.linalg.norm(seg, axis=1)
        if np.any(seg_len <= 0.0):
            raise ValueError("consecutive waypoints must differ")
        unit = seg / seg_len[:, None]
        s_way = np.concatenate([[0.0], np.cumsum(seg_len)])
        n_seg = len(seg)
        # blend half-length at each waypoint: 0 at the ends and where the direction does not change
        half = np.zeros(len(w))
        for c in range(1, len(w) - 1):
            turn = float(np.linalg.norm(unit[c] - unit[c - 1]))
            if turn > 1e-12:
                half[c] = min(4.0 * tolerance / turn, 0.5 * seg_len[c - 1], 0.5 * seg_len[c])
        starts: list[float] = []
        coef_a: list[np.ndarray] = []
        coef_b: list[np.ndarray] = []
        coef_c: list[np.ndarray] = []
        segment_of: list[tuple[int, int]] = []
        zero = np.zeros(w.shape[1])
        for i in range(n_seg):
            if i > 0 and half[i] > 0.0:
                starts.append(s_way[i] - half[i])
                coef_a.append(w[i] - half[i] * unit[i - 1])
                coef_b.append(unit[i - 1])
                coef_c.append((unit[i] - unit[i - 1]) / (4.0 * half[i]))
                segment_of.append((i - 1, i))
            line_start = s_way[i] + half[i]
            line_end = s_way[i + 1] - half[i + 1]
            if line_end - line_start > 1e-12 * max(1.0, s_way[-1]):
                starts.append(line_start)
                coef_a.append(w[i] + half[i] * unit[i])
                coef_b.append(unit[i])
                coef_c.append(zero)
                segment_of.append((i, i))
        self.waypoints = w
        self.breaks = np.array([*starts, s_way[-1]])
        """Piece boundaries in s [rad], shape (pieces + 1,)."""
        self._a = np.array(coef_a)
        self._b = np.array(coef_b)
        self._c = np.array(coef_c)
        self.segments = np.array(segment_of, dtype=int)
        """For each piece, the indices of the polyline segments it runs along (two for a blend)."""
        self.blend_half_lengths = half

    @property
    def dof(self) -> int:
        return int(self.waypoints.shape[1])

    @property
    def length(self) -> float:
        """Path length [rad]."""
        return float(self.breaks[-1])

    @property
    def path_interval(self) -> np.ndarray:
        return np.array([0.0, self.length])

    def piece_index(self, s: np.ndarray) -> np.ndarray:
        """The piece each path position belongs to (a boundary belongs to the piece it starts)."""
        idx = np.searchsorted(self.breaks, s, side="right") - 1
        return np.clip(idx, 0, len(self._a) - 1)

    def evaluate(self, s: np.ndarray, order: int = 0, pieces: np.ndarray | None = None) -> np.ndarray:
        """q (order 0), dq/ds (1) or d2q/ds2 (2) at path positions `s`, on `pieces` if given."""
        s_arr = np.atleast_1d(np.asarray(s, dtype=float))
        k = self.piece_index(s_arr) if pieces is None else pieces
        t = (s_arr - self.breaks[k])[:, None]
        if order == 0:
            out = self._a[k] + self._b[k] * t + self._c[k] * t * t
        elif order == 1:
            out = self._b[k] + 2.0 * self._c[k] * t
        elif order == 2:
            out = 2.0 * self._c[k]
        else:
            raise ValueError(f"derivative order {order} not supported (0, 1 or 2)")
        return np.asarray(out)

    def __call__(self, s: float | np.ndarray, order: int = 0) -> np.ndarray:
        """toppra's path interface: a scalar s gives shape (dof,), an array gives (len(s), dof)."""
        out = self.evaluate(np.asarray(s, dtype=float), order)
        return out[0] if np.ndim(s) == 0 else out

    # toppra's older accessors
    def eval(self, s: float | np.ndarray) -> np.ndarray:
        return self(s, 0)

    def evald(self, s: float | np.ndarray) -> np.ndarray:
        return self(s, 1)

    def evaldd(self, s: float | np.ndarray) -> np.ndarray:
        return self(s, 2)


def drop_duplicates(waypoints: np.ndarray, distance: float = _DUPLICATE_DISTANCE) -> np.ndarray:
    """The waypoints without those closer than `distance` [rad] to the previous kept one."""
    w = np.asarray(waypoints, dtype=float)
    if len(w) == 0:
        return w
    keep = [0]
    for i in range(1, len(w)):
        if np.linalg.norm(w[i] - w[keep[-1]]) > distance:
            keep.append(i)
    if keep[-1] != len(w) - 1 and len(keep) > 1:
        keep[-1] = len(w) - 1  # keep the exact goal rather than a near-duplicate predecessor
    return w[keep]


def straight_segment_time(q_start: np.ndarray, q_goal: np.ndarray, max_velocity: np.ndarray,
                          max_acceleration: np.ndarray) -> float:
    """The minimum rest-to-rest time along the straight joint-space segment [s].

    Along q(s) = q_start + s (q_goal - q_start), s in [0, 1], the path velocity is bounded by
    min_i v_i / |dq_i| and the path acceleration by min_i a_i / |dq_i| (the most constraining joint); the
    optimum is the bang-bang (triangular) or trapezoidal profile of s under those bounds.
    """
    dq = np.abs(np.asarray(q_goal, dtype=float) - np.asarray(q_start, dtype=float))
    moving = dq > 0.0
    if not np.any(moving):
        return 0.0
    v = float(np.min(max_velocity[moving] / dq[moving]))
    a = float(np.min(max_acceleration[moving] / dq[moving]))
    if v * v / a >= 1.0:
        return 2.0 * math.sqrt(1.0 / a)
    return 1.0 / v + v / a


def polyline_distance(points: np.ndarray, waypoints: np.ndarray, segments: np.ndarray) -> np.ndarray:
    """Distance of each point to the nearest of its candidate polyline segments (shape (n, 2) indices)."""
    best = np.full(len(points), np.inf)
    for col in range(segments.shape[1]):
        i = segments[:, col]
        p0 = waypoints[i]
        d = waypoints[i + 1] - p0
        t = np.clip(np.einsum("ij,ij->i", points - p0, d) / np.einsum("ij,ij->i", d, d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (p0 + t[:, None] * d), axis=1))
    return best


@dataclass(frozen=True)
class _Profile:
    """toppra's output: path velocity sd at grid points, constant path acceleration on each interval."""

    grid: np.ndarray
    sd: np.ndarray
    sdd: np.ndarray
    t_grid: np.ndarray

    @staticmethod
    def from_velocities(grid: np.ndarray, sd: np.ndarray) -> _Profile:
        ds = np.diff(grid)
        x = sd * sd
        sdd = 0.5 * (x[1:] - x[:-1]) / ds
        dt = 2.0 * ds / (sd[:-1] + sd[1:])
        return _Profile(grid, sd, sdd, np.concatenate([[0.0], np.cumsum(dt)]))

    @property
    def duration(self) -> float:
        return float(self.t_grid[-1])

    def at_times(self, t: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """(s, sd, sdd, interval index) at times t [s]."""
        k = np.clip(np.searchsorted(self.t_grid, t, side="right") - 1, 0, len(self.sdd) - 1)
        tau = t - self.t_grid[k]
        sd = np.maximum(self.sd[k] + self.sdd[k] * tau, 0.0)
        s = np.minimum(self.grid[k] + self.sd[k] * tau + 0.5 * self.sdd[k] * tau * tau, self.grid[k + 1])
        return s, sd, self.sdd[k], k


def _interval_ratios(path: BlendedPolyline, profile: _Profile, vmax: np.ndarray,
                     amax: np.ndarray) -> np.ndarray:
    """Worst limit ratio inside each grid interval, under the constant-path-acceleration profile."""
    grid = profile.grid
    lo = grid[:-1]
    ds = np.diff(grid)
    # every interval lies inside one piece because all piece boundaries are grid points
    pieces = path.piece_index(lo + 0.5 * ds)
    worst = np.zeros(len(ds))
    x0 = profile.sd[:-1] ** 2
    for f in _CHECK_FRACTIONS:
        s = lo + f * ds
        x = np.maximum(x0 + 2.0 * profile.sdd * f * ds, 0.0)
        dq = path.evaluate(s, 1, pieces)
        ddq = path.evaluate(s, 2, pieces)
        qd = dq * np.sqrt(x)[:, None]
        qdd = dq * profile.sdd[:, None] + ddq * x[:, None]
        ratio = np.maximum(np.max(np.abs(qd) / vmax, axis=1), np.max(np.abs(qdd) / amax, axis=1))
        worst = np.maximum(worst, ratio)
    return worst


def _initial_grid(path: BlendedPolyline) -> np.ndarray:
    """Piece boundaries, every piece cut into pieces of at most 1 % of the path, blends into >= 4 intervals."""
    length = path.length
    h_max = length / 100.0
    points = [path.breaks[:1]]
    for k in range(len(path.breaks) - 1):
        a, b = path.breaks[k], path.breaks[k + 1]
        is_blend = path.segments[k, 0] != path.segments[k, 1]
        n = max(4 if is_blend else 1, math.ceil((b - a) / h_max))
        points.append(np.linspace(a, b, n + 1)[1:])
    return np.concatenate(points)


class _DeferredModule(types.ModuleType):
    """Stands in for a module until an attribute it does not have is read; then imports the real module
    (in its place in sys.modules) and forwards."""

    def __getattr__(self, name: str) -> object:  # called only for names the stand-in does not have
        real_name = self.__name__
        if sys.modules.get(real_name) is self:
            del sys.modules[real_name]
        real = importlib.import_module(real_name)
        parent, _, child = real_name.rpartition(".")
        if parent and not isinstance(sys.modules.get(parent), _DeferredModule):
            # `import a.b` then `a.b.x` must find b on the real package
            setattr(sys.modules[parent], child, real)
        return getattr(real, name)


def _defer_pyplot() -> None:
    """Let `import matplotlib.pyplot` bind stand-ins that import matplotlib and pyplot when first used.

    toppra imports pyplot at import time only to offer plotting helpers (never called here), and
    matplotlib plus pyplot cost ~0.2 s of every run's start-up. Code that does plot (`replay --plot`)
    gets the real modules: reading any attribute of a stand-in imports the real module in its place.
    """
    if "matplotlib.pyplot" in sys.modules or importlib.util.find_spec("matplotlib") is None:
        return
    pyplot = _DeferredModule("matplotlib.pyplot")
    if "matplotlib" in sys.modules:
        sys.modules["matplotlib.pyplot"] = pyplot
        return
    package = _DeferredModule("matplotlib")
    # `import matplotlib.pyplot as plt` reads this attribute: nothing is imported
    setattr(package, "pyplot", pyplot)  # noqa: B010
    sys.modules["matplotlib"] = package
    sys.modules["matplotlib.pyplot"] = pyplot


def _run_toppra(path: BlendedPolyline, grid: np.ndarray, vmax: np.ndarray, amax: np.ndarray) -> np.ndarray | None:
    """Path velocities at the grid points, or None when toppra reports a failure."""
    _defer_pyplot()
    import toppra.algorithm as ta_algo
    import toppra.constraint as ta_constraint

    constraints = [
        ta_constraint.JointVelocityConstraint(np.column_stack([-vmax, vmax])),
        ta_constraint.JointAccelerationConstraint(np.column_stack([-amax, amax])),
    ]
    instance = ta_algo.TOPPRA(constraints, path, gridpoints=grid, solver_wrapper="seidel",
                              parametrizer="ParametrizeConstAccel")
    instance.compute_parameterization(0.0, 0.0)
    data = instance.problem_data
    if str(data.return_code.name) != "Ok" or data.sd_vec is None:
        return None
    sd = np.asarray(data.sd_vec, dtype=float)
    if not np.all(np.isfinite(sd)):
        return None
    sd[0] = sd[-1] = 0.0  # rest to rest
    return sd


def _sample(path: BlendedPolyline, profile: _Profile, times: np.ndarray,
            time_scale: float) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """s, q, qd, qdd at output times (the profile's time stretched by `time_scale`)."""
    s, sd, sdd, _ = profile.at_times(times / time_scale)
    # a sample exactly at a grid point belongs to the interval after it; the path piece follows s
    pieces = path.piece_index(s)
    dq = path.evaluate(s, 1, pieces)
    q = path.evaluate(s, 0, pieces)
    qd = dq * (sd / time_scale)[:, None]
    qdd = (dq * sdd[:, None] + path.evaluate(s, 2, pieces) * (sd * sd)[:, None]) / time_scale**2
    return s, q, qd, qdd


def _sample_times(duration: float, dt: float) -> np.ndarray:
    n = math.floor(duration / dt + 1e-9)
    times = np.arange(n + 1) * dt
    if duration - times[-1] > 1e-9:
        times = np.append(times, duration)
    else:
        times[-1] = duration
    return times


def _check_inputs(path: JointPath, group: Group, velocity_scaling: float, acceleration_scaling: float,
                  sample_dt: float, path_tolerance: float) -> None:
    if tuple(path.joint_names) != tuple(group.joint_names):
        raise ValueError(
            f"path joints {list(path.joint_names)} do not match group '{group.name}' joints {list(group.joint_names)}"
        )
    for name, value in (("velocity_scaling", velocity_scaling), ("acceleration_scaling", acceleration_scaling)):
        if not (0.0 < value <= 1.0):
            raise ValueError(f"{name} must be in (0, 1], got {value}")
    if not sample_dt > 0.0:
        raise ValueError(f"sample_dt must be > 0 [s], got {sample_dt}")
    if not path_tolerance > 0.0:
        raise ValueError(f"path_tolerance must be > 0 [rad], got {path_tolerance}")


def time_parameterize_report(
    path: JointPath,
    group: Group,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
    *,
    sample_dt: float = DEFAULT_SAMPLE_DT,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
    limit_tolerance: float = DEFAULT_LIMIT_TOLERANCE,
) -> TimingResult:
    """Time-optimal rest-to-rest trajectory along `path` under the group's scaled limits, with measurements.

    velocity_scaling / acceleration_scaling: fractions (0, 1] of `group.max_velocity` [rad/s] and
    `group.max_acceleration` [rad/s^2]. sample_dt: output sample interval [s]. path_tolerance: largest
    distance from the waypoint polyline at a corner blend [rad]. limit_tolerance: accepted relative overshoot
    of a limit at a sample. See the module docstring for the method.
    """
    _check_inputs(path, group, velocity_scaling, acceleration_scaling, sample_dt, path_tolerance)
    if not np.all(np.isfinite(path.waypoints)):
        return TimingFailure(FailureReason.INVALID_PATH, "path has non-finite waypoints")
    names = tuple(path.joint_names)
    waypoints = drop_duplicates(path.waypoints)
    if len(waypoints) == 0:
        return TimingFailure(FailureReason.INVALID_PATH, "path has no waypoints")
    if len(waypoints) == 1:
        zeros = np.zeros((1, len(names)))
        traj = Trajectory(names, np.zeros(1), waypoints.copy(), zeros, zeros.copy())
        return TimingReport(traj, 0.0, 0.0, 0.0, 0, 0, 1.0)

    vmax = velocity_scaling * np.asarray(group.max_velocity, dtype=float)
    amax = acceleration_scaling * np.asarray(group.max_acceleration, dtype=float)
    if np.any(vmax <= 0.0) or np.any(amax <= 0.0):
        return TimingFailure(FailureReason.INVALID_PATH, "every joint needs positive velocity and acceleration limits")
    geometric = BlendedPolyline(waypoints, path_tolerance)
    grid = _initial_grid(geometric)
    refinements = 0
    while True:
        sd = _run_toppra(geometric, grid, vmax, amax)
        if sd is None:
            return TimingFailure(
                FailureReason.NO_SOLUTION,
                f"toppra found no feasible profile ({len(waypoints)} waypoints, "
                f"{len(grid)} grid points)",
            )
        profile = _Profile.from_velocities(grid, sd)
        over = _interval_ratios(geometric, profile, vmax, amax) > 1.0 + 0.5 * limit_tolerance
        if not np.any(over) or refinements >= _MAX_REFINEMENTS or len(grid) + int(over.sum()) > _MAX_GRID_POINTS:
            break
        midpoints = 0.5 * (grid[:-1][over] + grid[1:][over])
        grid = np.sort(np.concatenate([grid, midpoints]))
        refinements += 1

    times = _sample_times(profile.duration, sample_dt)
    s, q, qd, qdd = _sample(geometric, profile, times, 1.0)
    v_ratio = float(np.max(np.abs(qd) / vmax))
    a_ratio = float(np.max(np.abs(qdd) / amax))
    time_scale = 1.0
    for _ in range(_MAX_TIME_SCALINGS):
        if v_ratio <= 1.0 + limit_tolerance and a_ratio <= 1.0 + limit_tolerance:
            break
        # the stretched samples fall on other path points, hence the loop (one round is the rule)
        time_scale *= max(1.0, v_ratio, math.sqrt(a_ratio)) * (1.0 + 1e-9)
        times = _sample_times(profile.duration * time_scale, sample_dt)
        s, q, qd, qdd = _sample(geometric, profile, times, time_scale)
        v_ratio = float(np.max(np.abs(qd) / vmax))
        a_ratio = float(np.max(np.abs(qdd) / amax))
    # exact end points: toppra's s(T) equals the path length up to rounding
    q[0], q[-1] = waypoints[0], waypoints[-1]
    qd[0] = qd[-1] = 0.0
    deviation = float(np.max(polyline_distance(q, waypoints, geometric.segments[geometric.piece_index(s)])))
    traj = Trajectory(names, times, q, qd, qdd)
    return TimingReport(traj, v_ratio, a_ratio, deviation, len(grid), refinements, time_scale)


def time_parameterize(
    path: JointPath,
    group: Group,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
    *,
    sample_dt: float = DEFAULT_SAMPLE_DT,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
    limit_tolerance: float = DEFAULT_LIMIT_TOLERANCE,
) -> Trajectory | TimingFailure:
    """Time-optimal rest-to-rest trajectory along `path`, sampled every `sample_dt` [s].

    Limits: `velocity_scaling * group.max_velocity` [rad/s] and `acceleration_scaling *
    group.max_acceleration` [rad/s^2], respected at every sample within `limit_tolerance` (relative).
    The trajectory starts at `path.start` and ends at `path.goal` at rest and stays within `path_tolerance`
    [rad] of the waypoint polyline. Raises ValueError for inputs that are a caller's bug (joint names that
    are not the group's, scaling outside (0, 1]); returns TimingFailure when toppra fails.
    """
    result = time_parameterize_report(
        path, group, velocity_scaling, acceleration_scaling, sample_dt=sample_dt,
        path_tolerance=path_tolerance, limit_tolerance=limit_tolerance,
    )
    return result.trajectory if isinstance(result, TimingReport) else result


__all__ = [
    "DEFAULT_LIMIT_TOLERANCE",
    "DEFAULT_PATH_TOLERANCE",
    "DEFAULT_SAMPLE_DT",
    "BlendedPolyline",
    "TimingFailure",
    "TimingReport",
    "TimingResult",
    "drop_duplicates",
    "polyline_distance",
    "straight_segment_time",
    "time_parameterize",
    "time_parameterize_report",
]
