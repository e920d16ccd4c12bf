"""Inverse kinematics on a planning group: damped least squares ("dls") and a TRAC-IK-like solver ("trac").

Both solvers move only the joints of a `Group`; every other joint keeps the value of the full configuration
passed in. Targets are poses of a frame (the robot's TCP by default) in the robot base frame, `T_base_target`.

The local method is a Levenberg-Marquardt / damped least squares iteration on the world-aligned pose error
`e = [p_target - p, log3(R_target R^T)]` with the world-aligned frame Jacobian. Joint limits are handled by an
active set: joints that a step would push past a limit are clamped and the step is re-solved with the remaining
joints, so the others compensate instead of losing the clamped motion (plain clipping stalls far more often).

- "dls" (selected by `kdl_kinematics_plugin/KDLKinematicsPlugin`): KDL's Newton-Raphson with joint limits, i.e.
  a fixed small damping, plain clipping at the limits, and a uniform random restart after
  `DLS_RESTART_ITERATIONS` iterations or when the error stops halving.
- "trac" (selected by `trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin`): TRAC-IK's idea of not trusting one
  local solver: error-adaptive damping (Sugihara's LM, `lambda = c |e|^2 + b`), the active-set limits, early stall
  detection, and restarts from a seed database (the stored configurations whose frame poses are nearest the
  target, like MoveIt's cached IK plugin) before uniform random restarts. The two damping schedules alternate
  between restarts, which is the single-process version of TRAC-IK's racing solvers.
- "compiled" (selected by `manipctl/CompiledTracIK`): the "trac" solver with its local search compiled
  (`manipctl.robot.ik_kernels`, numba): the same iteration, schedules, limits and restarts at well under a
  microsecond an iteration instead of ~11 us. It loads numba (~0.25 s once a process, and a one-off compile
  per install), so it pays where many queries are solved: `manipctl ik`, benchmarks, a task with many IK
  steps. Its answers can differ from "trac"'s in the last digits, and then in which restart converges.

Budget: a solve stops at `timeout * attempts` [s] of wall time or after `max_iterations` iterations in total
(one iteration = one forward kinematics + Jacobian), whichever comes first. With `timeout=None` only the
iteration budget governs, and the result is a pure function of (target, configuration, seed, Generator state),
independent of CPU speed. With a timeout, a slow (or loaded) machine may stop earlier, after fewer restarts.
A failed search then spends at most `_PROBE_ITERATIONS` more iterations (and a quarter of the budget) finding
out whether the joint limits are to blame. A target farther from the shoulder than the arm reaches fails at
once, without a search.

Cost on this 2-core machine (pinocchio 4.1, numpy 2.4): ~11 us per iteration, ~20 us per query on top;
`manipctl bench ik` measures the whole.
"""

from __future__ import annotations

import itertools
import json
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

import numpy as np
import numpy.typing as npt
import pinocchio as pin
from scipy.linalg import lapack  # type: ignore[import-untyped]
from scipy.spatial import cKDTree  # type: ignore[import-untyped]

from manipctl.errors import UserError
from manipctl.failures import FailureReason
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.diagnostics import printable
from manipctl.spec.files import UnreadableFile, read_regular
from manipctl.spec.planning import KINEMATICS_SOLVERS, KinematicsConfig

FloatArray = npt.NDArray[np.float64]
SolverKind = Literal["dls", "trac", "compiled"]
SolveType = Literal["Speed", "Distance", "Manip1", "Manip2"]
"""TRAC-IK's solve types: Speed returns the first solution; the others search the whole budget and return the
solution closest to the seed (Distance), of largest manipulability sqrt(det(J J^T)) (Manip1), or of largest
ratio of the Jacobian's smallest to largest singular value (Manip2)."""
ValidityFn = Callable[[FloatArray], bool]

DLS_DAMPING = 1e-4
"""Fixed damping of the "dls" solver [m^2] (KDL-like)."""
DLS_RESTART_ITERATIONS = 100
"""The "dls" solver restarts from a random configuration after this many iterations without converging..."""
DLS_CHECK_EVERY = 10
"""... or when the squared error has not halved over this many iterations."""
TRAC_SCHEDULES: tuple[tuple[float, float, int, int], ...] = ((0.05, 1e-9, 4, 60), (0.2, 1e-9, 4, 60))
"""The "trac" damping schedules, alternating between restarts: (c, b, check_every, max_iterations) with the
damping `lambda = c |e|^2 + b` [m^2], a stall check every `check_every` iterations, and a restart after
`max_iterations` iterations."""
STALL_RATIO = 0.5
"""An attempt is restarted when its squared error has not fallen below this fraction of its value
`check_every` iterations earlier..."""
PATIENT_BELOW = 1e-6
"""... unless it is below this squared error [m^2]: near-singular targets crawl the last millimetre, and a
restart there throws the nearly finished work away."""
SEED_DATABASE_SIZE_PER_DOF = 1500
"""Configurations in the "trac" seed database per group joint (10,500 for the Panda arm, built in ~50 ms)."""
SEED_DATABASE_ORIENTATION_WEIGHT = 0.15
"""How many metres one unit of rotation-matrix difference counts for in the seed database's pose metric [m]."""
SEED_DATABASE_NEIGHBOURS = 16
"""Restarts from the seed database before the solver falls back to uniform random restarts."""
_SEED_DATABASE_RNG_SEED = 20240611
"""The seed database is a fixed sample (its own local Generator), so results do not depend on call order."""

_DLS_SCHEDULES = ((0.0, DLS_DAMPING, DLS_CHECK_EVERY, DLS_RESTART_ITERATIONS),)
_dposv = lapack.dposv
_COMPILED_CHUNK = 128
"""Iterations per call of the compiled search between wall-clock checks (~0.1 ms)."""
_PROBE_ITERATIONS = 60
"""After a failed search, a search without limits of at most this many iterations (and a quarter of the time
budget) tells a joint-limit failure from a plain timeout."""
_ZERO3 = np.zeros(3)
_ZERO3.flags.writeable = False


def _clock(kind: str) -> Callable[[], float]:
    """The clock of `IkOptions.clock` [s]."""
    return time.thread_time if kind == "cpu" else time.perf_counter


_KINDS: dict[str, SolverKind] = {"dls": "dls", "trac": "trac", "compiled": "compiled"}


def solver_kind(name: str) -> SolverKind:
    """The solver a MoveIt plugin name (or "dls" / "trac" / "compiled") selects; ValueError for unknown names."""
    kind = _KINDS.get(name) or _KINDS.get(KINEMATICS_SOLVERS.get(name, ""))
    if kind is None:
        raise ValueError(f"unknown kinematics solver '{name}'; supported: {', '.join(_KINDS)}, "
                         f"{', '.join(KINEMATICS_SOLVERS)}")
    return kind


@dataclass(frozen=True)
class IkOptions:
    """How to solve: solver, budget, tolerance and which parts of the pose count."""

    solver: SolverKind = "trac"
    timeout: float | None = 0.005
    """Wall-time budget per attempt [s]; None: no time limit (then `max_iterations` is required)."""
    attempts: int = 1
    """MoveIt's `kinematics_solver_attempts`: the time budget is `timeout * attempts` (restarts happen inside)."""
    max_iterations: int | None = None
    """Iteration budget over all restarts; None: only the timeout governs."""
    tolerance: float = 1e-5
    """Convergence tolerance: position error [m] and rotation error [rad], each as a norm."""
    position_only: bool = False
    """Solve for the frame's position only (MoveIt's `position_only_ik`)."""
    diagnose: bool = True
    """After a failed search, spend up to `_PROBE_ITERATIONS` iterations (and a quarter of the time budget) on a
    search without limits, to report JOINT_LIMITS instead of TIMEOUT when the limits are to blame. False: report
    at once (for callers that retry in short rounds)."""
    clock: Literal["wall", "cpu"] = "wall"
    """What the timeout and the reported times measure: wall time, or the calling thread's CPU time (which other
    processes on a shared machine do not eat into; for benchmarks)."""
    free_axis: tuple[float, float, float] | None = None
    """5-DoF mode: an axis of the frame (e.g. (0, 0, 1), the approach axis) that must point along the same axis
    of the target; the rotation about it is free (the orientation error about it is ignored)."""
    solve_type: SolveType = "Speed"
    """TRAC-IK's solve type (see `SolveType`): anything but Speed spends the whole time / iteration budget."""

    def __post_init__(self) -> None:
        if self.timeout is None and self.max_iterations is None:
            raise ValueError("give a timeout or max_iterations (or both)")
        if self.timeout is not None and not self.timeout > 0:
            raise ValueError(f"timeout must be > 0 s, got {self.timeout}")
        if self.max_iterations is not None and self.max_iterations < 1:
            raise ValueError(f"max_iterations must be >= 1, got {self.max_iterations}")
        if self.attempts < 1:
            raise ValueError(f"attempts must be >= 1, got {self.attempts}")
        if not self.tolerance > 0:
            raise ValueError(f"tolerance must be > 0, got {self.tolerance}")
        if self.free_axis is not None:
            if len(self.free_axis) != 3 or not np.linalg.norm(self.free_axis) > 1e-9:
                raise ValueError(f"free_axis must be a non-zero 3-vector, got {self.free_axis}")
            if self.position_only:
                raise ValueError("give position_only or free_axis, not both")

    @classmethod
    def from_config(cls, config: KinematicsConfig, **overrides: object) -> IkOptions:
        """Options from a kinematics.yaml group entry (`overrides` replace single fields)."""
        axis = config.free_axis
        values: dict[str, object] = {
            "solver": solver_kind(config.kinematics_solver),
            "timeout": config.kinematics_solver_timeout,
            "attempts": config.kinematics_solver_attempts,
            "tolerance": config.tolerance,
            "position_only": config.position_only_ik,
            "free_axis": (float(axis[0]), float(axis[1]), float(axis[2])) if axis is not None else None,
            "solve_type": config.solve_type,
        }
        values.update(overrides)
        return cls(**values)  # type: ignore[arg-type]

    @property
    def mode(self) -> Literal["pose", "axis", "position"]:
        if self.position_only:
            return "position"
        return "axis" if self.free_axis is not None else "pose"


@dataclass(frozen=True, eq=False)
class IkSuccess:
    """A configuration that puts the frame on the target within the tolerance (and passed `is_valid`)."""

    q: FloatArray
    """The full configuration (non-group joints as given)."""
    q_group: FloatArray
    """The group's joint values, in `Group.joint_names` order."""
    iterations: int
    restarts: int
    time_s: float
    """Time spent [s] (wall or CPU time, as `IkOptions.clock` says)."""
    position_error: float
    """[m]"""
    rotation_error: float
    """[rad] (about the constrained axes only in 5-DoF mode; 0 in position-only mode)."""

    success: Literal[True] = field(default=True, init=False)

    @property
    def error(self) -> float:
        """The larger of the position [m] and rotation [rad] errors."""
        return max(self.position_error, self.rotation_error)


@dataclass(frozen=True, eq=False)
class IkFailure:
    """No solution: why, in words a user can act on, and the best configuration found."""

    reason: FailureReason
    message: str
    time_s: float
    """Time spent [s] (wall or CPU time, as `IkOptions.clock` says)."""
    iterations: int
    best_position_error: float
    """Position error of the best iterate [m] (inf if the search did not run)."""
    best_rotation_error: float
    """Rotation error of the best iterate [rad]."""
    best_q: FloatArray | None = None
    """The full configuration of the best iterate (None if the search did not run)."""
    restarts: int = 0

    success: Literal[False] = field(default=False, init=False)

    @property
    def best_error(self) -> float:
        return max(self.best_position_error, self.best_rotation_error)


IkResult = IkSuccess | IkFailure


def _unit(v: Sequence[float]) -> FloatArray:
    a = np.asarray(v, dtype=float)
    return np.asarray(a / float(np.linalg.norm(a)), dtype=float)


def _any_perpendicular(u: FloatArray) -> FloatArray:
    w = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    p = np.cross(u, w)
    return p / float(np.linalg.norm(p))


def _axis_error(u: FloatArray, v: tuple[float, float, float], out: FloatArray) -> None:
    """Write into `out` the rotation vector [rad] (world) of the shortest rotation taking unit vector u onto v.

    Plain float arithmetic: for 3-vectors it is several times cheaper than np.cross + np.linalg.norm.
    """
    ux, uy, uz = u.tolist()
    vx, vy, vz = v
    cx, cy, cz = uy * vz - uz * vy, uz * vx - ux * vz, ux * vy - uy * vx
    s = math.sqrt(cx * cx + cy * cy + cz * cz)
    d = ux * vx + uy * vy + uz * vz
    if s > 1e-12:
        k = math.atan2(s, d) / s
        out[0], out[1], out[2] = k * cx, k * cy, k * cz
    elif d > 0:
        out[:] = 0.0  # aligned
    else:
        out[:] = math.pi * _any_perpendicular(u)  # opposite: any perpendicular axis, by pi


def _outside(values: list[float], lower: list[float], upper: list[float]) -> bool:
    """Whether any value is outside its bounds (plain floats: cheaper than numpy for a handful of joints)."""
    for v, lo, hi in zip(values, lower, upper, strict=True):  # noqa: SIM110 (any() with a generator is slower)
        if v < lo or v > hi:
            return True
    return False


class _SearchState:
    """Counters and the best iterate of one solve (mutable, local to the solve)."""

    __slots__ = ("best_position_error", "best_q", "best_rotation_error", "best_score", "collisions",
                 "iterations", "restarts")

    def __init__(self) -> None:
        self.iterations = 0
        self.restarts = 0
        self.collisions = 0
        self.best_score = math.inf
        self.best_position_error = math.inf
        self.best_rotation_error = math.inf
        self.best_q: FloatArray | None = None

    def note(self, q: FloatArray, e_position: FloatArray, err2: float) -> None:
        """Remember the last iterate of an attempt if it is the best so far (for the failure report)."""
        if err2 < self.best_score:
            self.note_errors(q, float(e_position @ e_position), err2)

    def note_errors(self, q: FloatArray, ep2: float, err2: float) -> None:
        """`note` with the squared position error given."""
        if err2 < self.best_score:
            self.best_score, self.best_q = err2, q.copy()
            self.best_position_error, self.best_rotation_error = math.sqrt(ep2), math.sqrt(max(err2 - ep2, 0.0))


@dataclass(frozen=True)
class _Run:
    """One search: the target (position, rotation, mode, the free axis in the frame), the options, the
    wall-clock deadline and iteration budget, the counters it updates, and the validity test of solutions."""

    p_target: FloatArray
    R_target: FloatArray
    mode: str
    axis: FloatArray
    opts: IkOptions
    deadline: float
    max_iterations: int
    state: _SearchState
    is_valid: ValidityFn | None


class _Ranking:
    """TRAC-IK's Distance / Manip1 / Manip2: every valid solution the search finds is scored and set aside
    (the search is told it was rejected, so it restarts elsewhere until its budget is spent); the best one
    is the answer."""

    def __init__(self, solver: IkSolver, solve_type: SolveType, q_seed: FloatArray,
                 is_valid: ValidityFn | None) -> None:
        self.solver = solver
        self.solve_type = solve_type
        self.q_seed = np.array(q_seed, dtype=float)
        self.is_valid = is_valid
        self.data = solver._model.createData()
        self.best: FloatArray | None = None
        self.best_score = -math.inf
        self.offers = 0

    def score(self, q_full: FloatArray) -> float:
        solver = self.solver
        if self.solve_type == "Distance":
            d = q_full[solver._q_sel] - self.q_seed
            return -float(d @ d)
        J = pin.computeFrameJacobian(solver._model, self.data, q_full, solver.frame_id, pin.LOCAL_WORLD_ALIGNED)
        s = np.linalg.svd(np.asarray(J)[:, solver._v_sel], compute_uv=False)
        if self.solve_type == "Manip1":
            return float(np.prod(s))
        return float(s[-1] / s[0]) if s[0] > 0 else 0.0

    def offer(self, q_full: FloatArray) -> bool:
        if self.is_valid is None or self.is_valid(q_full):
            self.offers += 1
            value = self.score(q_full)
            if value > self.best_score:
                self.best_score, self.best = value, q_full.copy()
        return False

    def errors(self, q_full: FloatArray, p_target: FloatArray, R_target: FloatArray, mode: str,
               axis: FloatArray) -> tuple[float, float]:
        """Position [m] and rotation [rad] error of a solution, as the search measures them."""
        solver = self.solver
        pin.forwardKinematics(solver._model, self.data, q_full)
        T = pin.updateFramePlacement(solver._model, self.data, solver.frame_id)
        ep = float(np.linalg.norm(np.asarray(T.translation) - p_target))
        R = np.asarray(T.rotation)
        if mode == "position":
            return ep, 0.0
        if mode == "axis":
            c = float(np.clip((R @ axis) @ (R_target @ axis), -1.0, 1.0))
            return ep, math.acos(c)
        return ep, float(np.linalg.norm(pin.log3(R.T @ R_target)))


class IkSolver:
    """IK for one group and frame of a robot; keeps its own pinocchio Data and (lazily) a seed database.

    Reuse one solver for many queries: construction is cheap; the reach estimate (~15 ms) and the "trac" seed
    database (~50 ms for 7 DoF) are built on first use (or by `prepare`), again only if locked joints that move
    the frame change. Not thread-safe: one solver per thread.
    """

    def __init__(
        self,
        robot: RobotModel,
        group: str | Group | None = None,
        frame: str | int | None = None,
        options: IkOptions | None = None,
    ) -> None:
        self.robot = robot
        self.group: Group = group if isinstance(group, Group) else robot.group(group)
        self.frame_id: int = (
            robot.tcp_frame_id if frame is None else (frame if isinstance(frame, int) else robot.frame_id(frame))
        )
        self.frame_name: str = str(robot.model.frames[self.frame_id].name)
        self.options = options if options is not None else IkOptions()
        model = robot.model
        self._model = model
        self._data = model.createData()
        if self.group.dof == 0:
            raise ValueError(f"group '{self.group.name}' has no movable joints")
        for name in self.group.joint_names:
            joint = model.joints[model.getJointId(name)]
            if joint.nq != 1 or joint.nv != 1:
                raise ValueError(f"joint '{name}' has {joint.nq} configuration values: only 1-DoF joints are supported")
        qi = np.asarray(self.group.q_indices, dtype=int)
        vi = np.asarray(self.group.v_indices, dtype=int)
        # A contiguous group is addressed by a slice: Jacobian columns become a view, not a copy.
        contiguous = bool(np.all(np.diff(qi) == 1)) and bool(np.all(np.diff(vi) == 1))
        self._q_sel: slice | npt.NDArray[np.intp] = slice(int(qi[0]), int(qi[-1]) + 1) if contiguous else qi
        self._v_sel: slice | npt.NDArray[np.intp] = slice(int(vi[0]), int(vi[-1]) + 1) if contiguous else vi
        self._lower = np.asarray(self.group.lower, dtype=float).copy()
        self._upper = np.asarray(self.group.upper, dtype=float).copy()
        self._lower_list: list[float] = self._lower.tolist()
        self._upper_list: list[float] = self._upper.tolist()
        # Sampling needs finite bounds; an unbounded joint is sampled over one turn.
        self._sample_lower = np.where(np.isfinite(self._lower), self._lower, -math.pi)
        self._sample_upper = np.where(np.isfinite(self._upper), self._upper, math.pi)
        ancestors = self._ancestor_joints()
        group_joint_ids = {model.getJointId(n) for n in self.group.joint_names}
        if not group_joint_ids & set(ancestors):
            raise ValueError(f"no joint of group '{self.group.name}' moves frame '{self.frame_name}'")
        chain = [j for j in ancestors if j in group_joint_ids]
        self._first_joint: int = chain[0]
        self._second_joint: int | None = chain[1] if len(chain) > 1 else None
        # Locked joints that move the frame: the seed database and the reach depend on their values.
        self._locked_q: npt.NDArray[np.intp] = np.array(
            [model.joints[j].idx_q for j in ancestors if j not in group_joint_ids and model.joints[j].nq > 0],
            dtype=np.intp,
        )
        self._database: dict[tuple[str, bytes], tuple[FloatArray, cKDTree]] = {}
        # Work arrays of the hot loop by number of task rows (3: position only, 6: pose or 5-DoF): the pose
        # error (and its position and rotation views), J J^T (and a view of its diagonal), the clipped step.
        self._buffers: dict[int, tuple[FloatArray, ...]] = {}
        for rows in (3, 6):
            e = np.zeros(rows)
            A = np.zeros((rows, rows))
            self._buffers[rows] = (e, e[:3], e[3:], A, np.einsum("ii->i", A), np.zeros(self.group.dof))
        self._reach: dict[bytes, tuple[FloatArray, float]] = {}
        self._chains: dict[bytes, tuple[npt.NDArray[np.generic], ...]] = {}

    # --- geometry -----------------------------------------------------------------------------------------
    def _ancestor_joints(self) -> list[int]:
        """Joint ids from the root to the frame's parent joint (root first), movable or not."""
        model = self._model
        joint = int(model.frames[self.frame_id].parentJoint)
        out: list[int] = []
        while joint > 0:
            out.append(joint)
            joint = int(model.parents[joint])
        return out[::-1]

    def shoulder(self, q: FloatArray) -> FloatArray:
        """The arm's shoulder in the base frame [m]: the point of the first group joint's axis nearest the
        second group joint's origin (the first joint's origin for a one-joint chain)."""
        model, data = self._model, self._data
        pin.forwardKinematics(model, data, q)
        j1 = data.oMi[self._first_joint]
        origin = np.array(j1.translation)
        axis = self._joint_axis_world(self._first_joint, q)
        if self._second_joint is None or axis is None:
            return origin
        p2 = np.array(data.oMi[self._second_joint].translation)
        return np.asarray(origin + float((p2 - origin) @ axis) * axis, dtype=float)

    def _joint_axis_world(self, joint_id: int, q: FloatArray) -> FloatArray | None:
        """The world direction of a revolute joint's axis at q (None for a prismatic joint)."""
        model, data = self._model, self._data
        pin.computeJointJacobians(model, data, q)
        column = pin.getJointJacobian(model, data, joint_id, pin.WORLD)[:, model.joints[joint_id].idx_v]
        angular = np.array(column[3:], dtype=float)
        norm = float(np.linalg.norm(angular))
        return angular / norm if norm > 1e-12 else None

    def reach(self, q: FloatArray | None = None) -> float:
        """How far the frame gets from the shoulder [m]: the largest distance over sampled configurations,
        refined by gradient ascent. Infinite when the first group joint is prismatic (no fixed shoulder).
        `q` (default: neutral) gives the locked joints' values."""
        return self._geometry(self.robot.neutral() if q is None else np.asarray(q, dtype=float))[1]

    def _geometry(self, q_full: FloatArray) -> tuple[FloatArray, float]:
        """(shoulder [m], reach [m]) for the locked joints' values in q_full, cached."""
        key = q_full[self._locked_q].tobytes()
        cached = self._reach.get(key)
        if cached is None:
            if len(self._reach) > 8:
                self._reach.clear()
            cached = (self.shoulder(q_full), self._compute_reach(q_full))
            self._reach[key] = cached
        return cached

    def _compute_reach(self, q_full: FloatArray) -> float:
        model, data, fid = self._model, self._data, self.frame_id
        if self._joint_axis_world(self._first_joint, q_full) is None:
            return math.inf
        center = self.shoulder(q_full)
        rng = np.random.default_rng(_SEED_DATABASE_RNG_SEED + 1)
        n = 500 * self.group.dof
        samples = rng.uniform(self._sample_lower, self._sample_upper, size=(n, self.group.dof))
        q = q_full.copy()
        dist = np.empty(n)
        for i in range(n):
            q[self._q_sel] = samples[i]
            pin.forwardKinematics(model, data, q)
            dist[i] = float(np.linalg.norm(pin.updateFramePlacement(model, data, fid).translation - center))
        best = float(dist.max())
        # Projected gradient ascent of the distance from the best samples: sampling alone underestimates.
        for i in np.argsort(dist)[-8:]:
            q[self._q_sel] = samples[i]
            for _ in range(60):
                J = pin.computeFrameJacobian(model, data, q, fid, pin.LOCAL_WORLD_ALIGNED)[:3, self._v_sel]
                r = np.array(data.oMf[fid].translation) - center
                best = max(best, float(np.linalg.norm(r)))
                step = J.T @ (r / max(float(np.linalg.norm(r)), 1e-9))
                norm = float(np.linalg.norm(step))
                if norm < 1e-9:
                    break
                q[self._q_sel] = np.clip(q[self._q_sel] + 0.05 * step / max(norm, 1.0), self._lower, self._upper)
        return best

    # --- seed database --------------------------------------------------------------------------------
    def _features(self, rotation: FloatArray, translation: FloatArray, mode: str, axis: FloatArray) -> FloatArray:
        w = SEED_DATABASE_ORIENTATION_WEIGHT
        if mode == "position":
            return np.array(translation, dtype=float)
        if mode == "axis":
            return np.concatenate((translation, w * (rotation @ axis)))
        return np.concatenate((translation, w * np.asarray(rotation).reshape(-1)))

    def _seed_database(self, q_full: FloatArray, mode: str, axis: FloatArray) -> tuple[FloatArray, cKDTree]:
        key = (mode + axis.tobytes().hex() if mode == "axis" else mode, q_full[self._locked_q].tobytes())
        found = self._database.get(key)
        if found is not None:
            return found
        if len(self._database) > 8:  # locked joints keep changing: keep memory bounded
            self._database.clear()
        model, data, fid = self._model, self._data, self.frame_id
        rng = np.random.default_rng(_SEED_DATABASE_RNG_SEED)
        n = SEED_DATABASE_SIZE_PER_DOF * self.group.dof
        samples = rng.uniform(self._sample_lower, self._sample_upper, size=(n, self.group.dof))
        q = q_full.copy()
        feats = []
        for i in range(n):
            q[self._q_sel] = samples[i]
            pin.forwardKinematics(model, data, q)
            M = pin.updateFramePlacement(model, data, fid)
            feats.append(self._features(M.rotation, M.translation, mode, axis))
        entry = (samples, cKDTree(np.array(feats)))
        self._database[key] = entry
        return entry

    # --- solving --------------------------------------------------------------------------------------
    def prepare(self, q: FloatArray | None = None, options: IkOptions | None = None) -> None:
        """Do the one-off work now (reach estimate, "trac" seed database) instead of in the first query."""
        opts = options if options is not None else self.options
        q_full = self.robot.neutral() if q is None else np.asarray(q, dtype=float)
        self._geometry(q_full)
        if opts.solver != "dls":
            axis = _unit(opts.free_axis) if opts.free_axis is not None else np.zeros(3)
            self._seed_database(q_full, opts.mode, axis)
        if opts.solver == "compiled":
            # the chain, and the kernels loaded (compiled on the first use after an install) by one query
            T = self.robot.fk(q_full, self.frame_id)
            self.solve(T, q_full, np.random.default_rng(0), options=IkOptions(
                solver="compiled", timeout=None, max_iterations=1, tolerance=opts.tolerance,
                position_only=opts.position_only, free_axis=opts.free_axis, diagnose=False))

    def solve(
        self,
        T_base_target: pin.SE3,
        q: FloatArray,
        rng: np.random.Generator,
        *,
        seed: str | FloatArray | None = None,
        is_valid: ValidityFn | None = None,
        options: IkOptions | None = None,
    ) -> IkResult:
        """Joint values of the group that put the frame at `T_base_target` (a pose in the base frame).

        `q` is the full configuration: non-group joints keep its values, and the group's values in it are the
        seed unless `seed` gives one (a named state, or the group's or the full joint values). `rng` draws the
        restarts. `is_valid(q_full) -> bool` (e.g. collision-free) rejects solutions; the search then goes on.
        """
        opts = options if options is not None else self.options
        clock = _clock(opts.clock)
        t0 = clock()
        q_full = np.array(q, dtype=float)
        if q_full.shape != (self._model.nq,):
            raise ValueError(f"q must have {self._model.nq} values (the full configuration), got {q_full.shape}")
        q_start = q_full.copy()
        if seed is not None:
            if isinstance(seed, str):  # only the group's joints of the named state: the others stay as given
                q_start[self._q_sel] = self.robot.named_configuration(seed, q_full)[self._q_sel]
            else:
                s = np.asarray(seed, dtype=float)
                if s.shape == (self.group.dof,):
                    q_start[self._q_sel] = s
                elif s.shape == (self._model.nq,):
                    q_start[self._q_sel] = s[self._q_sel]
                else:
                    raise ValueError(f"seed must have {self.group.dof} or {self._model.nq} values, got {s.shape}")
        q_seed = q_start[self._q_sel]
        if _outside(q_seed.tolist(), self._lower_list, self._upper_list):
            q_start[self._q_sel] = np.minimum(np.maximum(q_seed, self._lower), self._upper)

        mode = opts.mode
        axis = _unit(opts.free_axis) if opts.free_axis is not None else _ZERO3
        p_target = np.array(T_base_target.translation, dtype=float)
        R_target = np.array(T_base_target.rotation, dtype=float)

        center, reach = self._geometry(q_full)
        offset = p_target - center
        distance = math.sqrt(float(offset @ offset))
        if distance > reach * 1.002 + 1e-4:
            where = "the shoulder" if self._second_joint is not None else "the first joint"
            return IkFailure(
                FailureReason.OUT_OF_REACH,
                f"target {distance:.3f} m from {where} of group '{self.group.name}', reach {reach:.3f} m",
                clock() - t0, 0, math.inf, math.inf,
            )

        budget_s = opts.timeout * opts.attempts if opts.timeout is not None else math.inf
        deadline = t0 + budget_s
        max_iterations = opts.max_iterations if opts.max_iterations is not None else 1 << 62
        state = _SearchState()

        seeds = self._seeds(q_start, p_target, R_target, mode, axis, rng, opts.solver)
        ranked = opts.solve_type != "Speed"
        ranking = _Ranking(self, opts.solve_type, q_start[self._q_sel], is_valid) if ranked else None
        run = _Run(p_target, R_target, mode, axis, opts, deadline, max_iterations, state,
                   ranking.offer if ranking is not None else is_valid)
        if opts.solver == "compiled":
            # the seed and the database's neighbours (the kernel draws the uniform restarts itself)
            given = np.array(list(itertools.islice(seeds, 1 + SEED_DATABASE_NEIGHBOURS)))
            found = self._search_compiled(given, rng, run, q_base=q_start)
        else:
            found = self._search(seeds, run, q_base=q_start)
        if ranking is not None and ranking.best is not None:
            qf = ranking.best
            ep, er = ranking.errors(qf, p_target, R_target, mode, axis)
            return IkSuccess(
                q=qf, q_group=qf[self._q_sel].copy(), iterations=state.iterations, restarts=state.restarts,
                time_s=clock() - t0, position_error=ep, rotation_error=er,
            )
        if found is not None:
            qf, ep, er = found
            return IkSuccess(
                q=qf, q_group=qf[self._q_sel].copy(), iterations=state.iterations, restarts=state.restarts,
                time_s=clock() - t0, position_error=ep, rotation_error=er,
            )
        return self._failure(t0, state, p_target, R_target, mode, axis, opts, q_start, deadline)

    def _seeds(
        self, q_start: FloatArray, p_target: FloatArray, R_target: FloatArray, mode: str, axis: FloatArray,
        rng: np.random.Generator, solver: SolverKind,
    ) -> Iterator[FloatArray]:
        """Start configurations of the group: the seed, then (trac) database neighbours, then uniform random."""
        yield q_start[self._q_sel].copy()
        if solver != "dls":
            samples, tree = self._seed_database(q_start, mode, axis)
            feature = self._features(R_target, p_target, mode, axis)
            _, idx = tree.query(feature, k=SEED_DATABASE_NEIGHBOURS)
            for i in np.atleast_1d(idx).tolist():
                yield samples[int(i)].copy()
        while True:
            yield rng.uniform(self._sample_lower, self._sample_upper)

    def _search(
        self,
        seeds: Iterator[FloatArray],
        run: _Run,
        *,
        q_base: FloatArray,
        limits: bool = True,
    ) -> tuple[FloatArray, float, float] | None:
        """Run the local method from successive seeds until a (valid) solution, the deadline or the budget.

        The hot loop: each query runs it ~10 times, so it allocates little and calls pinocchio once per
        iteration (`computeFrameJacobian` also updates `oMf[frame]`).
        """
        p_target, R_target, mode, axis = run.p_target, run.R_target, run.mode, run.axis
        opts, deadline, max_iterations = run.opts, run.deadline, run.max_iterations
        state, is_valid = run.state, run.is_valid
        model, data, fid = self._model, self._data, self.frame_id
        oMf = data.oMf
        cfj, lwa, log3, dposv = pin.computeFrameJacobian, pin.LOCAL_WORLD_ALIGNED, pin.log3, _dposv
        subtract, negative, matmul, add, dot = np.subtract, np.negative, np.matmul, np.add, np.dot
        minimum, maximum = np.minimum, np.maximum  # ufuncs: np.clip's Python wrapper costs ~1 us
        perf = _clock(opts.clock)
        qsel, vsel = self._q_sel, self._v_sel
        lower, upper = self._lower, self._upper
        lower_list, upper_list = self._lower_list, self._upper_list
        tol2 = opts.tolerance * opts.tolerance
        tol2x2 = 2.0 * tol2
        trac = opts.solver != "dls"
        schedules = TRAC_SCHEDULES if trac else _DLS_SCHEDULES
        pose, position = mode == "pose", mode == "position"
        n_rows = 3 if position else 6
        R_target_T = np.ascontiguousarray(R_target.T)
        ax, ay, az = (R_target @ axis).tolist()
        axis_target = (float(ax), float(ay), float(az))
        e, e_p, e_r, A, A_diag, qc = self._buffers[n_rows]
        q = q_base.copy()
        it = state.iterations  # a local counter: attribute updates cost in the hot loop
        for attempt, q_seed in enumerate(seeds):
            if attempt:
                state.restarts += 1
            c_e, bias, check_every, max_local = schedules[attempt % len(schedules)]
            qg = q_seed
            q[qsel] = qg
            e_check = math.inf
            local = 0
            while True:
                it += 1
                local += 1
                J = cfj(model, data, q, fid, lwa)
                M = oMf[fid]
                subtract(p_target, M.translation, out=e_p)
                if pose:
                    negative(log3(M.rotation @ R_target_T), out=e_r)  # = log3(R_target R^T)
                    Jg = J[:, vsel]
                elif position:
                    Jg = J[:3, vsel]
                else:
                    u = M.rotation @ axis
                    _axis_error(u, axis_target, e_r)
                    Jg = J[:, vsel]  # J is a fresh array from pinocchio: editing it in place is safe
                    # Rotating about u leaves u alone: project it out of the angular rows.
                    J_w = Jg[3:]
                    J_w -= u[:, None] * (u @ J_w)
                err2 = dot(e, e)
                if err2 <= tol2x2:
                    ep2 = dot(e_p, e_p)
                    er2 = err2 - ep2
                    if ep2 <= tol2 and er2 <= tol2:
                        if is_valid is None or is_valid(q.copy()):
                            state.iterations = it
                            return q.copy(), math.sqrt(ep2), math.sqrt(max(er2, 0.0))
                        state.collisions += 1
                        state.note(q, e_p, err2)
                        break  # a solution in collision: look elsewhere
                if it >= max_iterations or ((it & 3) == 0 and perf() > deadline):
                    state.iterations = it
                    state.note(q, e_p, err2)
                    return None
                if local % check_every == 0 or local >= max_local:
                    # Too little progress: a local minimum (often at a limit) or a slow crawl; restart.
                    if (err2 > STALL_RATIO * e_check and err2 > PATIENT_BELOW) or local >= max_local:
                        state.note(q, e_p, err2)
                        break
                    e_check = err2
                damping = c_e * err2 + bias
                matmul(Jg, Jg.T, out=A)
                add(A_diag, damping, out=A_diag)
                qn = qg + Jg.T @ dposv(A, e)[1]
                if limits and _outside(qn.tolist(), lower_list, upper_list):
                    minimum(maximum(qn, lower, out=qc), upper, out=qc)
                    qn = self._limit_step(qg, qn, qc, Jg, e, damping) if trac else qc.copy()
                q[qsel] = qn
                qg = qn
        state.iterations = it
        return None

    def _chain(self, q_full: FloatArray) -> tuple[npt.NDArray[np.generic], ...]:
        """The compiled search's model of the group and frame, for the locked joints' values in q_full
        (cached): joint_terms, joint_links, the frame's kernel frame (as a 1-array), its pose there (12,),
        the joint axes and which joints move the frame."""
        from manipctl.robot.chain import group_chain

        key = q_full[self._locked_q].tobytes()
        cached = self._chains.get(key)
        if cached is not None:
            return cached
        if len(self._chains) > 8:
            self._chains.clear()
        model, data = self._model, self._model.createData()
        pin.forwardKinematics(model, data, q_full)
        chain = group_chain(model, data, self.group)
        frame = model.frames[self.frame_id]
        f = chain.frame_of(int(frame.parentJoint))
        T_base_frame = data.oMi[frame.parentJoint] * frame.placement
        T_kernel = data.oMi[chain.joint_ids[f - 1]].actInv(T_base_frame) if f > 0 else T_base_frame
        tcp = np.ascontiguousarray(T_kernel.homogeneous[:3, :].reshape(-1), dtype=np.float64)
        ancestors = set(self._ancestor_joints())
        moves = np.array([j in ancestors for j in chain.joint_ids], dtype=np.bool_)
        entry: tuple[npt.NDArray[np.generic], ...] = (chain.joint_terms, chain.joint_links,
                                                       np.array([f], dtype=np.int64), tcp, chain.axes, moves)
        self._chains[key] = entry
        return entry

    def _search_compiled(
        self,
        given: FloatArray,
        rng: np.random.Generator,
        run: _Run,
        *,
        q_base: FloatArray,
    ) -> tuple[FloatArray, float, float] | None:
        """`_search` with the local method compiled (`manipctl.robot.ik_kernels`): from the seeds `given`
        (rows), then uniform restarts drawn inside the kernel from a random stream seeded from `rng`. The
        wall clock and validity are checked here, between calls of at most `_COMPILED_CHUNK` iterations."""
        from manipctl.compiled import random_state
        from manipctl.robot import ik_kernels as kernels

        p_target, R_target, mode, axis = run.p_target, run.R_target, run.mode, run.axis
        opts, deadline, max_iterations = run.opts, run.deadline, run.max_iterations
        state, is_valid = run.state, run.is_valid
        joint_terms, joint_links, frame, tcp, axes, moves = self._chain(q_base)
        ks = np.zeros(kernels.STATE_SIZE, dtype=np.int64)
        ks[0] = state.iterations
        ks[5] = len(given)
        best = np.array([math.inf, math.inf, math.inf, math.inf, 0.0, 0.0])
        best_q = np.zeros(self.group.dof)
        q = np.zeros(self.group.dof)
        q_full = q_base.copy()
        schedules = np.asarray(TRAC_SCHEDULES, dtype=np.float64)
        kernel_mode = {"pose": kernels.POSE, "axis": kernels.AXIS, "position": kernels.POSITION}[mode]
        args = (np.ascontiguousarray(p_target, dtype=np.float64), np.ascontiguousarray(R_target, dtype=np.float64),
                np.ascontiguousarray(axis, dtype=np.float64), np.ascontiguousarray(R_target @ axis, dtype=np.float64),
                kernel_mode, np.ascontiguousarray(given, dtype=np.float64), random_state(rng), self._lower,
                self._upper,
                self._sample_lower, self._sample_upper, schedules, True, True, opts.tolerance * opts.tolerance,
                STALL_RATIO, PATIENT_BELOW)
        model = (joint_terms, joint_links, int(frame[0]), tcp, axes, moves)
        perf = _clock(opts.clock)

        def note(err2: float, ep2: float, at: FloatArray) -> None:
            q_full[self._q_sel] = at
            state.note_errors(q_full, ep2, err2)

        def settle() -> None:
            state.iterations, state.restarts = int(ks[0]), int(ks[3])
            if math.isfinite(best[0]):  # the best end of an attempt, as _search notes them
                note(float(best[0]), float(best[1]) ** 2, best_q)

        while True:
            budget = max(1, min(_COMPILED_CHUNK, max_iterations - int(ks[0])))
            status = kernels.search(*args, budget, q, ks, best, best_q, *model)
            err2, ep2 = float(best[4]), float(best[5])
            if status == kernels.FOUND:
                q_full[self._q_sel] = q
                if is_valid is None or is_valid(q_full.copy()):
                    settle()
                    q_full[self._q_sel] = q
                    return q_full.copy(), math.sqrt(ep2), math.sqrt(max(err2 - ep2, 0.0))
                state.collisions += 1
                note(err2, ep2, q)
                ks[1] += 1  # a solution in collision: look elsewhere
                ks[4] = 0
                continue
            if ks[0] >= max_iterations or perf() > deadline:
                settle()
                note(err2, ep2, q)
                return None

    def _limit_step(
        self, qg: FloatArray, qn: FloatArray, qc: FloatArray, Jg: FloatArray, e: FloatArray, damping: float
    ) -> FloatArray:
        """The step re-solved with the joints it pushed past a limit held at that limit (an active set).

        `qn` is the unconstrained step's result and `qc` the same clipped to the limits. The clamped joints'
        remaining motion is subtracted from the error and the free joints solve for the rest.
        """
        clamped = qc != qn
        d_clamped = (qc - qg) * clamped
        Jf = Jg * ~clamped  # zero columns: the clamped joints take no part in the re-solve
        A = Jf @ Jf.T
        A.flat[:: A.shape[0] + 1] += damping
        out: FloatArray = qg + d_clamped + Jf.T @ _dposv(A, e - Jg @ d_clamped)[1]
        np.minimum(np.maximum(out, self._lower, out=out), self._upper, out=out)
        return out

    def _failure(
        self,
        t0: float,
        state: _SearchState,
        p_target: FloatArray,
        R_target: FloatArray,
        mode: str,
        axis: FloatArray,
        opts: IkOptions,
        q_start: FloatArray,
        deadline: float,
    ) -> IkFailure:
        clock = _clock(opts.clock)
        ep, er, q_best = state.best_position_error, state.best_rotation_error, state.best_q
        err = f"best error {ep * 1000:.2f} mm" + ("" if mode == "position" else f", {er:.4f} rad")
        iterations = state.iterations
        if state.collisions:
            return IkFailure(
                FailureReason.COLLISION,
                f"{state.collisions} solution(s) found, all rejected as invalid (in collision)",
                clock() - t0, iterations, ep, er, q_best, state.restarts,
            )
        if iterations >= (opts.max_iterations or 1 << 62):
            spent = f"{iterations} iterations ({state.restarts} restarts)"
        else:
            spent = f"{(deadline - t0) * 1000:.1f} ms ({iterations} iterations, {state.restarts} restarts)"
        message = f"no solution within {spent}; {err}"
        if not opts.diagnose:
            return IkFailure(FailureReason.TIMEOUT, message, clock() - t0, iterations, ep, er, q_best, state.restarts)
        # Diagnosis: a short search that ignores the limits. If it converges outside them, blame the limits.
        probe_deadline = clock() + 0.25 * (deadline - t0) if math.isfinite(deadline) else math.inf
        probe_opts = IkOptions(solver="trac", timeout=None, max_iterations=_PROBE_ITERATIONS,
                               tolerance=opts.tolerance, position_only=opts.position_only, free_axis=opts.free_axis)
        seeds = iter([q_start[self._q_sel].copy()] + ([q_best[self._q_sel].copy()] if q_best is not None else []))
        probe = _Run(p_target, R_target, mode, axis, probe_opts, probe_deadline, _PROBE_ITERATIONS, _SearchState(),
                     None)
        unlimited = self._search(seeds, probe, q_base=q_start, limits=False)
        if unlimited is not None:
            qg = unlimited[0][self._q_sel]
            outside = [
                f"{name} {value:.3f} not in [{lo:.3f}, {hi:.3f}]"
                for name, value, lo, hi in zip(self.group.joint_names, qg, self._lower, self._upper, strict=True)
                if value < lo or value > hi
            ]
            if outside:
                return IkFailure(
                    FailureReason.JOINT_LIMITS,
                    f"no solution within the joint limits in {spent}; ignoring the limits there is one with "
                    f"{'; '.join(outside)}; {err}",
                    clock() - t0, iterations, ep, er, q_best, state.restarts,
                )
        return IkFailure(FailureReason.TIMEOUT, message, clock() - t0, iterations, ep, er, q_best,
                         state.restarts)


def solve_ik(
    robot: RobotModel,
    T_base_target: pin.SE3,
    q: FloatArray,
    rng: np.random.Generator,
    *,
    group: str | Group | None = None,
    frame: str | int | None = None,
    options: IkOptions | None = None,
    seed: str | FloatArray | None = None,
    is_valid: ValidityFn | None = None,
) -> IkResult:
    """One IK query (builds an `IkSolver`; reuse a solver for many queries)."""
    return IkSolver(robot, group, frame, options).solve(T_base_target, q, rng, seed=seed, is_valid=is_valid)


# --- the `manipctl ik` command -----------------------------------------------------------------------------
def _numbers(value: object, n: int, where: str) -> list[float]:
    if (not isinstance(value, list) or len(value) != n
            or not all(isinstance(v, int | float) and not isinstance(v, bool) for v in value)):
        raise UserError(f"{where}: expected a list of {n} numbers, got {json.dumps(value)}")
    out = [float(v) for v in value]
    if not all(math.isfinite(v) for v in out):
        raise UserError(f"{where}: numbers must be finite, got {json.dumps(value)}")
    return out


def load_pose_targets(path: Path) -> list[pin.SE3]:
    """Poses from a JSON file `{"poses": [{"xyz": [x, y, z], "quat_xyzw": [x, y, z, w]}, ...]}` [m].

    `quat_xyzw` may be left out (identity orientation, for position-only IK) and is normalized.
    Raises UserError with the file name and the offending entry.
    """
    name = printable(str(path))
    try:
        text = read_regular(path, 1 << 24).decode("utf-8")
    except UnreadableFile as exc:
        raise UserError(f"{name}: {'no such file' if exc.reason == 'file not found' else exc.reason}") from None
    except UnicodeDecodeError as exc:
        raise UserError(f"{name}: cannot read: {exc}") from None
    try:
        doc = json.loads(text)
    except json.JSONDecodeError as exc:
        raise UserError(f"{name}:{exc.lineno}:{exc.colno}: invalid JSON: {exc.msg}") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("poses"), list):
        raise UserError(f'{name}: expected an object with a list "poses", e.g. {{"poses": [{{"xyz": [0.4, 0, 0.3], '
                        f'"quat_xyzw": [1, 0, 0, 0]}}]}}')
    targets = []
    for i, pose in enumerate(doc["poses"]):
        where = f"{name}: poses[{i}]"
        if not isinstance(pose, dict):
            raise UserError(f"{where}: expected an object with xyz and quat_xyzw")
        unknown = sorted(set(pose) - {"xyz", "quat_xyzw"})
        if unknown:
            raise UserError(f"{where}: unknown key(s) {', '.join(unknown)}; allowed: xyz, quat_xyzw")
        if "xyz" not in pose:
            raise UserError(f"{where}: missing xyz")
        xyz = _numbers(pose["xyz"], 3, f"{where}.xyz")
        quat = _numbers(pose["quat_xyzw"], 4, f"{where}.quat_xyzw") if "quat_xyzw" in pose else [0.0, 0.0, 0.0, 1.0]
        norm = math.sqrt(sum(v * v for v in quat))
        if norm < 1e-6:
            raise UserError(f"{where}.quat_xyzw: a zero quaternion is not a rotation")
        x, y, z, w = (v / norm for v in quat)
        rotation = pin.Quaternion(w, x, y, z).toRotationMatrix()
        targets.append(pin.SE3(np.asarray(rotation, dtype=float), np.asarray(xyz, dtype=float)))
    return targets


def kinematics_config(robot: RobotModel, group: str) -> KinematicsConfig:
    """The robot's kinematics.yaml entry for `group` (robot.yaml `planning.kinematics`), or the defaults."""
    raw = robot.description.planning.get("kinematics", {})
    entry = raw.get(group) if isinstance(raw, dict) else None
    return KinematicsConfig.model_validate(entry) if isinstance(entry, dict) else KinematicsConfig()


def solve_pose_file(
    robot_name: str,
    poses: Path,
    *,
    group: str | None = None,
    tcp: str | None = None,
    solver: str | None = None,
    timeout_ms: float | None = None,
    seed: int = 0,
    start: str | None = None,
    position_only: bool | None = None,
    free_axis: tuple[float, float, float] | None = None,
) -> dict[str, object]:
    """`manipctl ik`: solve every pose of a JSON file; a JSON-able dict (see `load_pose_targets`).

    Options not given come from the robot's kinematics config for the group. Every pose starts from `start`
    (a named state; default the robot's home), so the answers do not depend on the order of the poses.
    """
    from manipctl.spec.description import load_description

    targets = load_pose_targets(poses)
    if timeout_ms is not None and not timeout_ms > 0:
        raise UserError(f"--timeout-ms must be > 0, got {timeout_ms}")
    try:
        robot = RobotModel(load_description(robot_name))
    except (KeyError, ValueError, FileNotFoundError) as exc:
        raise UserError(str(exc).strip("'\"")) from None
    try:
        g = robot.group(group)
        frame = robot.frame_id(tcp) if tcp is not None else None
        config = kinematics_config(robot, g.name)
        overrides: dict[str, object] = {}
        if solver is not None:
            overrides["solver"] = solver_kind(solver)
        if timeout_ms is not None:
            overrides["timeout"] = timeout_ms / 1000.0
            overrides["attempts"] = 1
        if position_only is not None:
            overrides["position_only"] = position_only
            if position_only:
                overrides["free_axis"] = None
        if free_axis is not None:
            overrides["free_axis"] = free_axis
            overrides["position_only"] = False
        options = IkOptions.from_config(config, **overrides)
        q_start = robot.named_configuration(start) if start is not None else robot.neutral()
    except (KeyError, ValueError) as exc:
        raise UserError(str(exc).strip("'\"")) from None
    ik = IkSolver(robot, g, frame, options)
    ik.prepare(q_start)  # one-off work, so that the first pose's time is comparable with the others
    rng = np.random.default_rng(seed)
    solutions: list[dict[str, object]] = []
    for target in targets:
        result = ik.solve(target, q_start, rng)
        if result.success:
            solutions.append({"success": True, "joints": [float(v) for v in result.q_group], "reason": None,
                              "message": None, "time_ms": result.time_s * 1000.0})
        else:
            solutions.append({"success": False, "joints": None, "reason": result.reason.value,
                              "message": result.message, "time_ms": result.time_s * 1000.0})
    return {
        "robot": robot_name,
        "group": g.name,
        "frame": ik.frame_name,
        "solver": options.solver,
        "joint_names": list(g.joint_names),
        "solutions": solutions,
    }


def format_pose_report(report: dict[str, object]) -> str:
    """The text form of `solve_pose_file`'s result: one line per pose."""
    names = report["joint_names"]
    solutions = report["solutions"]
    assert isinstance(names, list) and isinstance(solutions, list)
    lines = [f"{report['robot']} group {report['group']} frame {report['frame']} solver {report['solver']}",
             f"joints: {', '.join(str(n) for n in names)}"]
    for i, sol in enumerate(solutions):
        if sol["success"]:
            values = ", ".join(f"{v:.4f}" for v in sol["joints"])
            lines.append(f"pose {i}: ok in {sol['time_ms']:.2f} ms: [{values}]")
        else:
            lines.append(f"pose {i}: {sol['reason']} after {sol['time_ms']:.2f} ms: {sol['message']}")
    solved = sum(1 for sol in solutions if sol["success"])
    lines.append(f"{solved} of {len(solutions)} pose(s) solved")
    return "\n".join(lines)


__all__ = [
    "IkFailure",
    "IkOptions",
    "IkResult",
    "IkSolver",
    "IkSuccess",
    "SolverKind",
    "format_pose_report",
    "kinematics_config",
    "load_pose_targets",
    "solve_ik",
    "solve_pose_file",
    "solver_kind",
]
