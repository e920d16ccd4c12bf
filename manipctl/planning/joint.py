"""Joint-space motion planning with OMPL (nanobind bindings of OMPL 2.0), MoveIt-style.

A query runs MoveIt's request adapters (start state within bounds, clamped when it is no more than
`start_state_max_bounds_error` outside; start and goal collision-free and within bounds), an OMPL
planner chosen by its MoveIt type name with its parameters, a budgeted shortcutting simplifier and a
response check that re-validates the final path at `max_step` (0.01 rad) per joint. Pilz's `PTP` (a
synchronized straight joint-space move) is available as a planner too.

Collision checking goes through an edge checker (exact verdicts: `TieredChecker`, which starts with
batched coal checks and moves to `manipctl.planning.spheres.SphereChecker`, many states per compiled
call, once a world has seen enough checks) behind an OMPL MotionValidator: each edge is cut so that consecutive
states are at most `max_step` apart per joint (and no farther than MoveIt's
`longest_valid_segment_fraction` of the space extent), the same cut the response check makes.

Determinism: OMPL draws every random number from RNG objects seeded from one process-wide generator.
`ou.RNG.setSeed` re-seeds that generator (the bindings print an error on the second call but do
re-seed; the message is silenced here), so each query seeds it from the caller's seed right before it
creates its OMPL objects, and the planner stops at its first exact solution. Same seed, same world, same
request -> the same path, in the same process or another. A query that runs into its time limit is not
reproducible (it fails either way). All OMPL objects live inside functions (no nanobind leaks at exit).
"""

from __future__ import annotations

import math
import operator
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np

from manipctl.failures import FailureReason
from manipctl.planning.bounds import JointClamp, StartOutOfBounds, check_start_bounds
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.edges import edge_count, edge_states
from manipctl.planning.types import PlanFailure, PlanResult, PlanSuccess
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.planning import COMPILED_RRTCONNECT, PLANNER_PARAMETERS, planner_type
from manipctl.trajectory import JointPath

if TYPE_CHECKING:
    from manipctl.planning import rrtc
    from manipctl.planning.spheres import SphereChecker

Array = np.ndarray
ParamValue = float | int | bool | str

DEFAULT_MAX_STEP = 0.01
"""Collision-check resolution along a motion: the largest step of any joint between checked states [rad]."""

OMPL_CLASSES: dict[str, str] = {
    "geometric::RRTConnect": "RRTConnect",
    "geometric::RRT": "RRT",
    "geometric::RRTstar": "RRTstar",
    "geometric::KPIECE": "KPIECE1",
    "geometric::BKPIECE": "BKPIECE1",
    "geometric::LBKPIECE": "LBKPIECE1",
    "geometric::PRM": "PRM",
    "geometric::PRMstar": "PRMstar",
    "geometric::FMT": "FMT",
    "geometric::BFMT": "BFMT",
    "geometric::BITstar": "BITstar",
    "geometric::InformedRRTstar": "InformedRRTstar",
    "geometric::SORRTstar": "SORRTstar",
    "geometric::AORRTC": "AORRTC",
}
"""MoveIt planner type -> class name in `ompl.geometric`: every geometric planner the OMPL 2.0 bindings
expose (they have no LazyPRM, EST, BiTRRT or SBL). The bindings expose no ParamSet either, so parameters
are set through each class's setters, see PARAMETER_SETTERS."""

PARAMETER_SETTERS: dict[str, str] = {
    "range": "setRange",
    "goal_bias": "setGoalBias",
    "intermediate_states": "setIntermediateStates",
    "delay_collision_checking": "setDelayCC",
    "rewire_factor": "setRewireFactor",
    "use_k_nearest": "setKNearest",
    "tree_pruning": "setTreePruning",
    "prune_threshold": "setPruneThreshold",
    "pruned_measure": "setPrunedMeasure",
    "focus_search": "setFocusSearch",
    "number_sampling_attempts": "setNumSamplingAttempts",
    "new_state_rejection": "setNewStateRejection",
    "use_admissible_heuristic": "setAdmissibleCostToCome",
    "sample_rejection": "setSampleRejection",
    "informed_sampling": "setInformedSampling",
    "ordered_sampling": "setOrderedSampling",
    "ordering_batch_size": "setBatchSize",
    "border_fraction": "setBorderFraction",
    "failed_expansion_score_factor": "setFailedExpansionCellScoreFactor",
    "min_valid_path_fraction": "setMinValidPathFraction",
    "max_nearest_neighbors": "setMaxNearestNeighbors",
    "num_samples": "setNumSamples",
    "radius_multiplier": "setRadiusMultiplier",
    "nearest_k": "setNearestK",
    "cache_cc": "setCacheCC",
    "heuristics": "setHeuristics",
    "extended_fmt": "setExtendedFMT",
    "samples_per_batch": "setSamplesPerBatch",
    "use_graph_pruning": "setPruning",
    "prune_threshold_as_fractional_cost_change": "setPruneThresholdFraction",
    "delay_rewiring_to_first_solution": "setDelayRewiringUntilInitialSolution",
    "use_just_in_time_sampling": "setJustInTimeSampling",
    "drop_unconnected_samples_on_prune": "setDropSamplesOnPrune",
    "stop_on_each_solution_improvement": "setStopOnSolnImprovement",
    "use_strict_queue_ordering": "setStrictQueueOrdering",
    "find_approximate_solutions": "setConsiderApproximateSolutions",
}
"""MoveIt's ompl_planning.yaml parameter name -> setter of the OMPL planner class (see SETTER_OVERRIDES)."""

SETTER_OVERRIDES: dict[tuple[str, str], str] = {
    ("geometric::BITstar", "use_k_nearest"): "setUseKNearest",
}
"""Planner classes whose setter for a parameter has another name."""


def setter_name(planner_type: str, param: str) -> str:
    """The method of the OMPL planner class that sets MoveIt parameter `param`."""
    return SETTER_OVERRIDES.get((planner_type, param), PARAMETER_SETTERS[param])

PTP = "PTP"
_LAZY_STATE_PLANNERS = frozenset({"geometric::RRTConnect"})
_MAX_RESTARTS = 1000


class StateChecker(Protocol):
    """Collision checks of group configurations (rows of Qg) with exact verdicts."""

    def valid(self, Qg: Array) -> bool: ...

    def valid_edge(self, ab: Array, n: int, first: int) -> bool:
        """Whether the states ab[0] + (ab[1] - ab[0]) * j / n, j = first..n, are all collision-free
        (ab: (2, dof) float64, C-contiguous)."""
        ...

    def valid_states(self, Qg: Array) -> Array: ...

    def full(self, Qg: Array) -> Array: ...


class ExactChecker:
    """The StateChecker that asks the CollisionWorld for every state (batched coal)."""

    def __init__(self, world: CollisionWorld, group: Group, q_base: Array) -> None:
        self.world = world
        self.group = group
        self.q_base = np.asarray(q_base, dtype=float).copy()

    def full(self, Qg: Array) -> Array:
        Q = np.repeat(self.q_base[None, :], len(Qg), axis=0)
        Q[:, self.group.q_indices] = Qg
        return Q

    def valid(self, Qg: Array) -> bool:
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        return not bool(self.world.in_collision_batch(self.full(Qg), stop_at_first=True).any())

    def valid_edge(self, ab: Array, n: int, first: int) -> bool:
        return self.valid(edge_states(ab, n, first))

    def valid_states(self, Qg: Array) -> Array:
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        return np.asarray(~self.world.in_collision_batch(self.full(Qg)))


TIER_UP_STATES = 20_000
"""Exact state checks in one world after which the tiered checker builds the sphere checker: about what
its construction costs (distance grid, spheres and, first in a process, loading the compiled kernels:
0.1-0.3 s) at ~12 us per exact state."""


def _sphere_checker(world: CollisionWorld, group: Group, q_base: Array) -> StateChecker | None:
    """The sphere checker, or None when the robot or world has something it cannot model."""
    from manipctl.planning.spheres import SphereChecker
    from manipctl.robot.chain import UnsupportedModel

    try:
        return SphereChecker(world, group, q_base)
    except UnsupportedModel:
        return None


class TieredChecker:
    """Exact checks first, the sphere checker once this world has needed `tier_up` exact state checks.

    A world that sees few queries (a pick-and-place step between two scene changes) never pays for the
    sphere checker's construction; one that sees many (a hard planning problem, a benchmark) gets it
    early. Both give exactly the same verdicts, so which one answers never changes a result.
    """

    def __init__(self, world: CollisionWorld, group: Group, q_base: Array, tier_up: int = TIER_UP_STATES) -> None:
        self.world = world
        self.group = group
        self.q_base = np.asarray(q_base, dtype=float).copy()
        self._exact = ExactChecker(world, group, self.q_base)
        self._fast: StateChecker | None = None
        self._tier_up: float = tier_up
        self._states = 0

    @property
    def tiered_up(self) -> bool:
        """Whether the sphere checker answers now."""
        return self._fast is not None

    def _checker(self, states: int) -> StateChecker:
        if self._fast is not None:
            return self._fast
        self._states += states
        if self._states > self._tier_up:
            fast = _sphere_checker(self.world, self.group, self.q_base)
            if fast is None:
                self._tier_up = math.inf  # never again
                return self._exact
            self._fast = fast
        return self._exact

    def full(self, Qg: Array) -> Array:
        return self._exact.full(Qg)

    def valid(self, Qg: Array) -> bool:
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        return self._checker(len(Qg)).valid(Qg)

    def valid_edge(self, ab: Array, n: int, first: int) -> bool:
        return self._checker(n - first + 1).valid_edge(ab, n, first)

    def valid_states(self, Qg: Array) -> Array:
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        return self._checker(len(Qg)).valid_states(Qg)


def make_checker(world: CollisionWorld, group: Group, q_base: Array, *, eager: bool = False) -> StateChecker:
    """The checker of planning queries in this world: tiered (exact, then the sphere checker once the
    world has seen enough checks), or with `eager` the sphere checker right away (falling back to the
    exact one where it cannot model the robot). Kept by the world until it changes, so queries in an
    unchanged world share it."""
    base = np.asarray(q_base, dtype=float)

    def build() -> StateChecker:
        if eager:
            return _sphere_checker(world, group, base) or ExactChecker(world, group, base)
        return TieredChecker(world, group, base)

    return world.derived(("checker", eager, group.name, base.tobytes()), build)


@dataclass(frozen=True)
class JointPlanRequest:
    """A joint-space planning query for one group. Start and goal hold the group's joints in its order."""

    start: Array
    goal: Array
    planner: str = "geometric::RRTConnect"
    """A MoveIt planner type (`geometric::RRTConnect`), its short name (`RRTConnect`) or `PTP`."""
    params: Mapping[str, ParamValue] = field(default_factory=dict)
    """Planner parameters by their MoveIt names (`range` [rad], `goal_bias`, ...)."""
    planning_time: float = 5.0
    """Time budget per attempt [s]."""
    planning_attempts: int = 1
    """Attempts (each with its own seed); the shortest valid path is kept."""
    longest_valid_segment_fraction: float = 0.005
    """MoveIt's check resolution as a fraction of the space extent (the finer of it and max_step wins)."""
    max_step: float = DEFAULT_MAX_STEP
    """Largest joint step between checked states, planning and response check [rad]."""
    simplify: bool = True
    simplify_checks: int = 8
    """Budget of edge checks for shortcutting (a count, not a time, so results are reproducible)."""
    start_state_max_bounds_error: float = 0.05
    """A start state at most this far outside its bounds is clamped onto them [rad]."""
    restart_checks: int | None = None
    """Restart the planner from a new seed after this many edge checks without a solution (None: never);
    the time budget still covers all restarts. A count keeps results reproducible."""
    goal_tolerance: float = 1e-9
    """How far outside its bounds a goal may be and still be clamped [rad] (MoveIt: none)."""
    seed: int = 0


def resolve_planner_type(name: str) -> str:
    """`RRTConnect` or `geometric::RRTConnect` -> `geometric::RRTConnect`; `PTP` stays. ValueError if unknown."""
    if name == PTP:
        return PTP
    full = planner_type(name)
    if full is None:
        from manipctl.spec.suggest import closest

        known = [*(t.split("::", 1)[1] for t in PLANNER_PARAMETERS), PTP]
        hint = closest(name.split("::")[-1], known)
        did = f" (did you mean '{hint}'?)" if hint else ""
        raise ValueError(f"unknown planner '{name}'{did}; planners: {', '.join(known)}")
    return full


def _attempt_rng(seed: int, attempt: int) -> np.random.Generator:
    """The generator of one planning attempt: `np.random.default_rng([seed mod 2**32, attempt, 1])`, built
    from the entropy as uint32 words, which is the same seed sequence (the same stream) in 6 us instead of 12
    (numpy converts a list of Python ints word by word)."""
    entropy = np.array((int(seed) & 0xFFFFFFFF, attempt, 1), dtype=np.uint32)
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence(entropy)))


def _seed_ompl(seed: int) -> None:
    """Re-seed OMPL's process-wide seed generator (see the module docstring)."""
    from ompl import util as ou

    level = ou.getLogLevel()
    ou.setLogLevel(ou.LogLevel.LOG_NONE)
    try:
        ou.RNG.setSeed(int(seed))
    finally:
        ou.setLogLevel(level)


def _ompl_seed(seed: int, attempt: int) -> int:
    # OMPL takes a positive 32-bit seed; mix the attempt in so attempts differ
    return 1 + (int(np.random.default_rng([int(seed) & 0xFFFFFFFF, attempt]).integers(0, 2**31 - 2)))


def _set_params(planner: object, planner_type: str, params: Mapping[str, ParamValue]) -> None:
    allowed = PLANNER_PARAMETERS.get(planner_type, ())
    for key, value in params.items():
        if key not in allowed or key not in PARAMETER_SETTERS:
            listing = ", ".join(allowed) or "(none)"
            raise ValueError(f"unknown parameter '{key}' of {planner_type}; parameters: {listing}")
        setter = getattr(planner, setter_name(planner_type, key))
        if isinstance(value, str):
            value = {"true": True, "false": False}.get(value.lower(), value)
            if isinstance(value, str):
                value = float(value)
        if key == "range" and float(value) <= 0:
            continue  # MoveIt's 0: let OMPL choose (0.2 x the space extent)
        setter(value)


class _Edges:
    """Edge checks at the request's resolution, counted. An edge is `ab`, shape (2, dof): its start and end
    as one C-contiguous float64 array (what the kernels take, made from OMPL's states in one call)."""

    def __init__(self, checker: StateChecker, max_step: float, segment_length: float) -> None:
        self.checker = checker
        self.max_step = max_step
        self.segment_length = segment_length
        self.calls = 0
        self._valid: set[bytes] = set()
        """Edges found valid (the bytes of ab), cut at max_step (the response check's cut) or finer."""

    def cut(self, ab: Array, *, segment: bool = True) -> int:
        """The number of steps of edge ab: at most max_step per joint, and at most segment_length long
        unless `segment` is False (the response check's cut)."""
        return edge_count(ab, self.max_step, self.segment_length if segment else math.inf)

    def states(self, a: Array, b: Array, *, include_start: bool = False) -> Array:
        ab = np.array((a, b), dtype=np.float64)
        return edge_states(ab, self.cut(ab), 0 if include_start else 1)

    def valid_ab(self, ab: Array, *, include_start: bool = False) -> bool:
        """Whether the motion ab[0] -> ab[1] is collision-free (ab[1] included; ab[0] too with include_start)."""
        self.calls += 1
        ok = self.checker.valid_edge(ab, self.cut(ab), 0 if include_start else 1)
        if ok:
            self._valid.add(ab.tobytes())
        return ok

    def valid(self, a: Array, b: Array, *, include_start: bool = False) -> bool:
        """Whether the motion a -> b is collision-free (b included; a too with include_start)."""
        return self.valid_ab(np.array((a, b), dtype=np.float64), include_start=include_start)

    def checked(self, ab: Array) -> bool:
        """Whether the motion ab[0] -> ab[1] ((2, dof) float64, either direction) was checked valid, at
        least as finely as the response check cuts it (every edge is cut at max_step per joint or finer)."""
        return ab.tobytes() in self._valid or ab[::-1].tobytes() in self._valid


def _shortcut(path: Array, edges: _Edges, budget: int, rng: np.random.Generator) -> Array:
    """Shorten a valid path with at most `budget` edge checks: the direct connection, greedy vertex
    reduction, then random shortcuts between points on the path. New edges are checked; the pieces of
    old edges that a shortcut leaves (from a vertex to the cut point) are left to the response check."""
    P = np.asarray(path, dtype=float)
    used = 0
    # greedy: from each kept vertex jump to the farthest vertex it connects to (the first check from the
    # start is the direct start-goal edge); out of budget, the original edges are kept
    out = [P[0]]
    i = 0
    while i < len(P) - 1:
        j = len(P) - 1
        while j > i + 1:
            if used >= budget:
                j = i + 1
                break
            used += 1
            if edges.valid(P[i], P[j]):
                break
            j -= 1
        out.append(P[j])
        i = j
    P = np.asarray(out)
    # random shortcuts between two points on different segments
    while used < budget and len(P) > 2:
        seg = np.linalg.norm(np.diff(P, axis=0), axis=1)
        s = np.concatenate([[0.0], np.cumsum(seg)])
        total = float(s[-1])
        if total <= 0:
            break
        u, v = np.sort(rng.uniform(0.0, total, size=2))
        ia, ib = int(np.searchsorted(s, u, side="right") - 1), int(np.searchsorted(s, v, side="right") - 1)
        ia, ib = min(ia, len(P) - 2), min(ib, len(P) - 2)
        if ib <= ia:
            used += 1
            continue
        a = P[ia] + (P[ia + 1] - P[ia]) * ((u - s[ia]) / max(seg[ia], 1e-12))
        b = P[ib] + (P[ib + 1] - P[ib]) * ((v - s[ib]) / max(seg[ib], 1e-12))
        used += 1
        if edges.valid(a, b):
            P = np.vstack([P[: ia + 1], a[None], b[None], P[ib + 1:]])
    return _drop_duplicates(P)


def _drop_duplicates(P: Array, eps: float = 1e-9) -> Array:
    keep = [0]
    for k in range(1, len(P)):
        if np.max(np.abs(P[k] - P[keep[-1]])) > eps:
            keep.append(k)
    if keep[-1] != len(P) - 1:
        keep[-1] = len(P) - 1
    return P[keep] if len(keep) > 1 else P[[0, -1]]


@dataclass(frozen=True)
class _Prepared:
    start: Array
    goal: Array
    q_base: Array
    start_clamp: tuple[JointClamp, ...] = ()

    def full(self, group: Group) -> Array:
        """The start and the goal as full configurations (2, nq)."""
        Q = np.repeat(self.q_base[None, :], 2, axis=0)
        Q[:, group.q_indices] = np.array((self.start, self.goal))
        return Q


def _check_bounds(q: Array, values: list[float], lower: list[float], upper: list[float], group: Group,
                  tolerance: float, what: str) -> tuple[Array, str | None]:
    """Clamp q (its values, and the group's bounds, as Python floats) onto the group's bounds when within
    `tolerance` outside; else an error message."""
    # on Python floats: a query's fixed cost, where numpy's scalar indexing took 5 us for seven joints
    if _inside(values, lower, upper):
        return q.copy(), None  # what np.clip gives, without its ~3 us
    bad = [k for k, (x, lo, hi) in enumerate(zip(values, lower, upper, strict=True))
           if (x < lo and lo - x > tolerance) or (x > hi and x - hi > tolerance)]
    if bad:
        parts = [f"{group.joint_names[k]} = {q[k]:.4f} outside [{group.lower[k]:.4f}, {group.upper[k]:.4f}]"
                 for k in bad]
        return q, f"{what} is out of bounds: " + "; ".join(parts)
    return np.clip(q, group.lower, group.upper), None


def _inside(values: list[float], lower: list[float], upper: list[float]) -> bool:
    """Whether every value is within its bounds (bounds included)."""
    return all(map(operator.le, lower, values)) and all(map(operator.le, values, upper))


def prepare(world: CollisionWorld, group: Group, request: JointPlanRequest,
            q_base: Array | None, checker: StateChecker | None = None, *,
            collisions: bool = True) -> _Prepared | PlanFailure:
    """MoveIt's request adapters: bounds (clamp within tolerance) and, with `collisions`, collision of start
    and goal (by `checker` when given: a checker of this world, group and base)."""
    robot = world.robot
    base = robot.neutral() if q_base is None else np.asarray(q_base, dtype=float)
    start = np.asarray(request.start, dtype=float).reshape(-1)
    goal = np.asarray(request.goal, dtype=float).reshape(-1)
    dof = group.dof
    values: list[list[float]] = []
    for name, q in (("start", start), ("goal", goal)):
        if q.shape != (dof,):
            raise ValueError(f"{name} must have {dof} values ({', '.join(group.joint_names)}), got {q.size}")
        listed = q.tolist()
        if not all(map(math.isfinite, listed)):  # Python floats: 0.5 us, numpy's isfinite and all 3.5 us
            raise ValueError(f"{name} has non-finite values")
        values.append(listed)
    lower, upper = group.lower.tolist(), group.upper.tolist()
    clamps: tuple[JointClamp, ...] = ()
    if _inside(values[0], lower, upper):
        start = start.copy()  # what check_start_bounds gives a start within its bounds (np.clip: ~3 us)
    else:
        bounds = check_start_bounds(start, group.joint_names, group.lower, group.upper,
                                    request.start_state_max_bounds_error)
        if isinstance(bounds, StartOutOfBounds):
            return PlanFailure(FailureReason.START_OUT_OF_BOUNDS, bounds.describe())
        start, clamps = bounds.q, bounds.clamps
    goal, message = _check_bounds(goal, values[1], lower, upper, group, request.goal_tolerance, "goal state")
    if message is not None:
        return PlanFailure(FailureReason.GOAL_OUT_OF_BOUNDS, message)
    prepared = _Prepared(start, goal, base, clamps)
    if not collisions:
        return prepared
    # both in one call: the start, then the goal (full configurations only when the checker needs them)
    free = (~world.in_collision_batch(prepared.full(group)) if checker is None else
            checker.valid_states(np.array((start, goal)))).tolist()
    if not (free[0] and free[1]):
        return _end_collides(world, group, prepared, 0 if not free[0] else 1)
    return prepared


def _end_collides(world: CollisionWorld, group: Group, prepared: _Prepared, end: int,
                  elapsed: float = 0.0) -> PlanFailure:
    """The failure of a query whose start (`end` 0) or goal (1) is in collision, with what collides."""
    name, reason = (("start", FailureReason.START_IN_COLLISION), ("goal", FailureReason.GOAL_IN_COLLISION))[end]
    return PlanFailure(reason, f"{name} state is in collision: {world.check(prepared.full(group)[end]).describe()}",
                       elapsed)


def _space_extent(group: Group) -> float:
    """The diagonal of the joint box [rad]: what np.linalg.norm gives (the square root of the dot product, the
    same double), without its ~1 us of argument handling."""
    d = group.upper - group.lower
    return math.sqrt(float(d.dot(d)))


def _solve_ompl(planner_type: str, params: Mapping[str, ParamValue], group: Group, start: Array, goal: Array,
                edges: _Edges, planning_time: float, seed: int, max_checks: int | None = None) -> Array | None:
    """One OMPL solve; the raw path (n, dof) or None. Stops at the first exact solution, after
    `planning_time` [s], or after `max_checks` edge checks. All OMPL objects stay local."""
    from ompl import base as ob
    from ompl import geometric as og
    from ompl import util as ou

    ou.setLogLevel(ou.LogLevel.LOG_ERROR)
    _seed_ompl(seed)
    dof = group.dof
    space = ob.RealVectorStateSpace(dof)
    bounds = ob.RealVectorBounds(dof)
    for k in range(dof):
        bounds.setLow(k, float(group.lower[k]))
        bounds.setHigh(k, float(group.upper[k]))
    space.setBounds(bounds)
    setup = og.SimpleSetup(space)
    checker = edges.checker

    # RRTConnect checks a new goal-tree state with isValid and then the motion from it; checking that
    # state inside the motion's batch instead saves a call per extension (every tree state still gets
    # checked: it enters the tree only through a valid motion, start and goal were checked before)
    lazy = planner_type in _LAZY_STATE_PLANNERS

    def state_valid(state: object) -> bool:
        return lazy or checker.valid(np.array(state[0:dof])[None, :])  # type: ignore[index]

    class EdgeValidator(ob.MotionValidator):  # type: ignore[misc]
        def checkMotion(self, s1: object, s2: object, *_: object) -> bool:
            # one array from both states' value lists: the cheapest conversion the bindings allow
            return edges.valid_ab(np.array((s1[0:dof], s2[0:dof])), include_start=lazy)  # type: ignore[index]

    setup.setStateValidityChecker(state_valid)
    si = setup.getSpaceInformation()
    validator = EdgeValidator(si)
    si.setMotionValidator(validator)
    s0 = space.allocState()
    s1 = space.allocState()
    for k in range(dof):
        s0[k] = float(start[k])
        s1[k] = float(goal[k])
    setup.setStartAndGoalStates(s0, s1)
    planner = getattr(og, OMPL_CLASSES[planner_type])(si)
    try:
        _set_params(planner, planner_type, params)
    except (ValueError, TypeError):
        # AORRTC crashes when destroyed before its setup: set it up before the error unwinds
        planner.setProblemDefinition(setup.getProblemDefinition())
        planner.setup()
        raise
    setup.setPlanner(planner)
    # optimizing planners (RRTstar, BITstar, ...) stop at their first solution too: any cost satisfies
    objective = ob.PathLengthOptimizationObjective(si)
    objective.setCostThreshold(ob.Cost(math.inf))
    setup.setOptimizationObjective(objective)
    setup.setup()
    ptc = ob.plannerOrTerminationCondition(
        ob.timedPlannerTerminationCondition(float(planning_time)),
        ob.exactSolnPlannerTerminationCondition(setup.getProblemDefinition()),
    )
    if max_checks is not None:
        first = edges.calls
        # a count, not a clock: where the planner gives up does not depend on the machine's load
        ptc = ob.plannerOrTerminationCondition(
            ptc, ob.PlannerTerminationCondition(lambda: edges.calls - first >= max_checks)
        )
    setup.solve(ptc)
    if not setup.haveExactSolutionPath():
        setup.clear()
        return None
    path = setup.getSolutionPath()
    out = np.array([path.getState(i)[0:dof] for i in range(path.getStateCount())], dtype=float)
    setup.clear()
    del validator
    return out


def _validate(edges: _Edges, path: Array) -> tuple[bool, int]:
    """The response check: every state at most max_step apart per joint along the path. Edges that
    the planner or the shortcutter already found valid at this resolution are not checked again.
    Returns the verdict and the number of edges checked."""
    checker = edges.checker
    P = np.ascontiguousarray(path, dtype=np.float64)
    parts = [P[:1]]
    fresh = 0
    for k in range(len(P) - 1):
        ab = P[k:k + 2]
        if edges.checked(ab):
            continue
        fresh += 1
        parts.append(edge_states(ab, edges.cut(ab, segment=False), 1))
    if fresh == 0:
        return True, 0
    return bool(np.all(checker.valid_states(np.vstack(parts)))), fresh


def _range(params: Mapping[str, ParamValue], extent: float) -> float:
    """RRTConnect's `range` [rad]; 0 or unset: OMPL's default, 0.2 x the space's extent (`_space_extent`)."""
    value = float(params.get("range", 0.0))
    return value if value > 0 else 0.2 * extent


def _compiled_model(world: CollisionWorld, group: Group, q_base: Array,
                    checker: StateChecker | None) -> SphereChecker | None:
    """The sphere checker that the compiled planner searches with: `checker` itself, or (another checker, or
    none given) the world's sphere checker of this group and base; None when the spheres cannot model this
    robot or world."""
    from manipctl.planning.spheres import SphereChecker

    fast = checker if isinstance(checker, SphereChecker) else make_checker(world, group, q_base, eager=True)
    return fast if isinstance(fast, SphereChecker) and fast.decides else None


def _solve_restarting(planner_type: str, request: JointPlanRequest, group: Group, start: Array, goal: Array,
                      edges: _Edges, attempt: int, time_left: float, counts: dict[str, float]) -> Array | None:
    """OMPL's planner (RRTConnect for the compiled one) within `time_left` [s], restarted from a new seed
    after `request.restart_checks` edge checks: heavy-tailed planners (RRTConnect in narrow passages) often
    finish sooner from a new seed than from a long run. The raw path, or None."""
    ompl_type = "geometric::RRTConnect" if planner_type == COMPILED_RRTCONNECT else planner_type
    # the compiled planner's own parameters (balancing, dynamic domains) are not OMPL's
    params = {k: v for k, v in request.params.items() if k in PLANNER_PARAMETERS[ompl_type]}
    t1 = time.perf_counter()
    for restart in range(_MAX_RESTARTS if request.restart_checks else 1):
        remaining = time_left - (time.perf_counter() - t1)
        if remaining <= 0:
            break
        raw = _solve_ompl(ompl_type, params, group, start, goal, edges, remaining,
                          _ompl_seed(request.seed, attempt * _MAX_RESTARTS + restart), request.restart_checks)
        if raw is not None:
            return raw
        counts["restarts"] += 1
    return None


def _solve_compiled(spheres: SphereChecker, request: JointPlanRequest, group: Group, start: Array, goal: Array,
                    segment: float, extent: float, edges: _Edges, attempt: int,
                    counts: dict[str, float]) -> rrtc.SearchResult:
    """One attempt of the compiled RRTConnect (`manipctl.planning.rrtc`), with its shortcutting when the
    request asks for it (`extent`: `_space_extent`). Undecided edges get the exact verdict through `edges`,
    undecided states through the sphere checker."""
    from manipctl.planning import rrtc

    step = _range(request.params, extent)
    try:
        growth = rrtc.Growth.of(request.params, step)
    except ValueError as exc:
        raise ValueError(f"{COMPILED_RRTCONNECT}: {exc}") from None
    found = rrtc.solve(spheres.kernel_model(), start, goal, group.lower, group.upper, step, request.max_step, segment,
                       request.planning_time, request.seed, attempt, edges.valid_ab, spheres.exact_free,
                       request.restart_checks, growth=growth,
                       shortcut_tries=request.simplify_checks if request.simplify else None,
                       check_ends=attempt == 0)  # a later attempt comes only after free ends
    spheres.count(found.edges + found.shortcut_edges, found.visited + found.shortcut_states)
    counts["compiled_edges"] += found.edges + found.shortcut_edges
    counts["restarts"] += found.restarts
    counts["exact_edges"] += found.exact_edges
    return found


def plan_joint(world: CollisionWorld, group: Group, request: JointPlanRequest, *, q_base: Array | None = None,
               checker: StateChecker | None = None) -> PlanResult:
    """Plan a collision-free joint path for `group` from request.start to request.goal.

    `q_base` holds the joints outside the group (default: the robot's neutral state); `checker` may be
    passed to reuse one across queries in an unchanged world. Returns PlanSuccess (path waypoints, not
    timed; `details`: attempts, edge checks, raw waypoint count, solve/simplify/validate time [s]; the
    compiled planner reports one solve time, its shortcutting included) or PlanFailure with a reason.
    """
    t0 = time.perf_counter()
    planner_type = resolve_planner_type(request.planner)
    if planner_type != PTP:
        allowed = PLANNER_PARAMETERS.get(planner_type, ())
        for key in request.params:
            if key not in allowed:
                raise ValueError(f"unknown parameter '{key}' of {planner_type}; parameters: "
                                 f"{', '.join(allowed) or '(none)'}")
    base = world.robot.neutral() if q_base is None else np.asarray(q_base, dtype=float)
    spheres = _compiled_model(world, group, base, checker) if planner_type == COMPILED_RRTCONNECT else None
    # the compiled planner checks the start and the goal in its search's first kernel call (`rrtc.search`)
    prepared = prepare(world, group, request, base, checker, collisions=spheres is None)
    if isinstance(prepared, PlanFailure):
        return PlanFailure(prepared.reason, prepared.message, time.perf_counter() - t0)
    if checker is None:
        checker = make_checker(world, group, prepared.q_base)
    extent = _space_extent(group)
    segment = max(request.longest_valid_segment_fraction * extent, 1e-6)
    edges = _Edges(checker, request.max_step, segment)
    start, goal = prepared.start, prepared.goal
    name = request.planner
    if planner_type == PTP:
        if not edges.valid(start, goal):
            return PlanFailure(FailureReason.COLLISION, _blocked_message(world, group, prepared, edges),
                               time.perf_counter() - t0)
        path = np.vstack([start, goal])
        return PlanSuccess(JointPath(group.joint_names, path), name, time.perf_counter() - t0,
                           {"edge_checks": float(edges.calls), "attempts": 1.0}, prepared.start_clamp)
    best: Array | None = None
    best_length: float | None = None
    raw_count = 0
    invalid = 0
    attempts = max(1, int(request.planning_attempts))
    counts = {"restarts": 0.0, "compiled_edges": 0.0, "exact_edges": 0.0}
    # the compiled planner shortens in the search's kernel call and has nothing to validate: one time
    spent = ({"solve_time": 0.0} if spheres is not None else
             {"solve_time": 0.0, "simplify_time": 0.0, "validate_time": 0.0})
    if planner_type == COMPILED_RRTCONNECT and spheres is None:
        counts["ompl_fallback"] = 1.0  # the spheres cannot model this robot or world
    for attempt in range(attempts):
        t1 = time.perf_counter()
        if spheres is not None:
            # the search and its shortcutting in the same kernel call: solve_time holds both. Every edge of the
            # path was found free at the planner's cut, which is at least as fine as the response check's:
            # nothing is left to check
            found = _solve_compiled(spheres, request, group, start, goal, segment, extent, edges, attempt, counts)
            spent["solve_time"] += time.perf_counter() - t1
            if found.blocked_end >= 0:
                return _end_collides(world, group, prepared, found.blocked_end, time.perf_counter() - t0)
            if not found.solved:
                continue
            path, raw_count = found.path, found.raw_waypoints
        else:
            rng = _attempt_rng(request.seed, attempt)
            raw = _solve_restarting(planner_type, request, group, start, goal, edges, attempt,
                                    request.planning_time, counts)
            t2 = time.perf_counter()
            spent["solve_time"] += t2 - t1
            if raw is None:
                continue
            raw_count = len(raw)
            path = _shortcut(raw, edges, request.simplify_checks, rng) if request.simplify else raw
            t3 = time.perf_counter()
            spent["simplify_time"] += t3 - t2
            ok, _ = _validate(edges, path)
            if not ok and path is not raw:
                # a shortcut splice cuts a checked edge at new points, so its states differ from the ones that
                # were checked: a grazing contact can show up there. The planner's own path is all checked
                # edges.
                path = raw
                ok, _ = _validate(edges, path)
            spent["validate_time"] += time.perf_counter() - t3
            if not ok:
                invalid += 1
                continue
        if best is None:
            best = path  # its length only when another attempt's path is to be compared with it
        else:
            if best_length is None:
                best_length = JointPath(group.joint_names, best).length()
            length = JointPath(group.joint_names, path).length()
            if length < best_length:
                best, best_length = path, length
    elapsed = time.perf_counter() - t0
    if best is None:
        if invalid:
            return PlanFailure(FailureReason.INVALID_PATH,
                               f"{invalid} path(s) failed the response check at {request.max_step} rad", elapsed)
        return PlanFailure(FailureReason.NO_SOLUTION,
                           f"{planner_type} found no path in {attempts} attempt(s) of {request.planning_time} s",
                           elapsed)
    details = {"edge_checks": float(edges.calls) + counts["compiled_edges"], "attempts": float(attempts),
               "raw_waypoints": float(raw_count), **counts, **spent}
    return PlanSuccess(JointPath(group.joint_names, best), name, elapsed, details, prepared.start_clamp)


def _blocked_message(world: CollisionWorld, group: Group, prepared: _Prepared, edges: _Edges) -> str:
    states = edges.states(prepared.start, prepared.goal)
    ok = edges.checker.valid_states(states)
    k = int(np.argmin(ok))
    full = prepared.q_base.copy()
    full[group.q_indices] = states[k]
    return (f"straight joint-space move is blocked at {100.0 * (k + 1) / len(states):.0f}% of the way: "
            f"{world.check(full).describe()}")


def path_is_valid(world: CollisionWorld, group: Group, path: JointPath, q_base: Array,
                  max_step: float = DEFAULT_MAX_STEP) -> bool:
    """Exact re-check of a path (coal, every state at most `max_step` apart per joint)."""
    full = np.repeat(np.asarray(q_base, dtype=float)[None, :], len(path.waypoints), axis=0)
    full[:, group.q_indices] = path.waypoints
    return world.check_path(full, max_step).valid


def parse_joint_state(text: str, robot: RobotModel, group: Group, base: Array) -> Array:
    """A full configuration from a named state or JSON `{"joint_names": [...], "positions": [...]}`:
    `base` with the given joints set. The group's joints must all be given. Raises UserError."""
    import json

    from manipctl.errors import UserError

    stripped = text.strip()
    if stripped.startswith("{"):
        try:
            data = json.loads(stripped)
        except json.JSONDecodeError as exc:
            raise UserError(f"bad joint state JSON ({exc.msg} at column {exc.colno}): {stripped[:60]}") from None
        names, positions = data.get("joint_names"), data.get("positions")
        if not isinstance(data, dict) or not isinstance(names, list) or not isinstance(positions, list):
            raise UserError('a joint state JSON needs "joint_names" and "positions" lists')
        if len(names) != len(positions):
            raise UserError(f"{len(names)} joint names but {len(positions)} positions")
        values: dict[str, float] = {}
        for n, v in zip(names, positions, strict=True):
            if not isinstance(n, str) or isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
                raise UserError(f"bad joint state entry {n!r}: {v!r}")
            values[n] = float(v)
        from manipctl.spec.description import fold_mimic_joints

        try:  # a ROS / MoveIt joint state lists mimic joints too (the Panda's panda_finger_joint2)
            values, _ = fold_mimic_joints(robot.description.joints, values)
        except ValueError as exc:
            raise UserError(f"joint state: {exc}") from None
        missing = [j for j in group.joint_names if j not in values]
        if missing:
            raise UserError(f"joint state lacks {', '.join(missing)} (group {group.name})")
        try:
            return robot.configuration(values, base)
        except KeyError as exc:
            raise UserError(str(exc.args[0])) from None
    states = robot.description.named_states
    if stripped in states and states[stripped].group != group.name:
        raise UserError(f"named state '{stripped}' is for group '{states[stripped].group}', not '{group.name}'")
    try:
        return robot.named_configuration(stripped, base)
    except KeyError as exc:
        raise UserError(str(exc.args[0])) from None


def plan_command(robot_ref: str, world_ref: str, start: str, goal: str, planner: str | None = None,
                 seed: int = 0) -> dict[str, object]:
    """`manipctl plan`: a timed, collision-free trajectory of the robot's arm group as a JSON-able dict.

    Raises UserError / DiagnosticError for bad input and PlanningFailed when no trajectory is found.
    """
    from manipctl.errors import UserError
    from manipctl.planning.collision import world_from_reference
    from manipctl.planning.repair import TIMED_PLAN_ATTEMPTS, RepairedTrajectory, sample_checker, time_collision_free
    from manipctl.robot.model import RobotModel
    from manipctl.spec.description import RobotNotFound, load_description
    from manipctl.spec.planning import PlanningConfig, PlanRequestParams

    try:
        description = load_description(robot_ref)
    except RobotNotFound as exc:
        raise UserError(str(exc)) from None
    robot = RobotModel(description)
    group = robot.group()
    world = world_from_reference(robot, world_ref)
    base = robot.neutral()
    q_start = parse_joint_state(start, robot, group, base)
    q_goal = parse_joint_state(goal, robot, group, q_start)
    config = PlanningConfig.model_validate(description.planning)
    params = config.plan_request_params or PlanRequestParams()
    settings = config.groups.get(group.name)
    name = (planner or params.planner_id or (settings.default_planner_config if settings else None)
            or config.default_planner_config or "RRTConnect")
    configs = config.all_planner_configs
    if name in configs and configs[name].unavailable is not None:
        raise UserError(f"planner config '{name}' cannot run in this build: {configs[name].unavailable}; "
                        f"planners: {', '.join(config.available_planners())}")
    if name in configs:
        planner_type, planner_params = configs[name].type, configs[name].settable_params()
    else:
        try:
            planner_type, planner_params = resolve_planner_type(name), {}
        except ValueError as exc:
            from manipctl.spec.planning import unavailable_type

            known = ", ".join(config.available_planners())
            if unavailable_type(name) is not None:
                raise UserError(f"planner type '{name}' is not in this build's OMPL; planners: {known}") from None
            raise UserError(f"{exc.args[0].split(';')[0]}; planners: {known}") from None
    lvsf = (settings.longest_valid_segment_fraction if settings else None) or config.longest_valid_segment_fraction
    pipeline = config.ompl
    request = JointPlanRequest(
        start=q_start[group.q_indices], goal=q_goal[group.q_indices], planner=planner_type, params=planner_params,
        planning_time=params.planning_time, planning_attempts=params.planning_attempts,
        longest_valid_segment_fraction=lvsf or 0.005, seed=seed,
        start_state_max_bounds_error=pipeline.start_state_max_bounds_error if pipeline else 0.05,
    )
    bounds = check_start_bounds(request.start, group.joint_names, group.lower, group.upper,
                                request.start_state_max_bounds_error)
    if isinstance(bounds, StartOutOfBounds):
        # the start state is the user's input: exit 2, as for any other bad argument
        raise UserError(f"--start: {bounds.describe()}; give a state within the limits "
                        "(or raise the pipeline's start_state_max_bounds_error)")
    # the timed path blends corners (within 1e-3 rad): what will actually be executed is checked, repaired where
    # a blend leaves the checked path into an obstacle, and planned again (another seed) if it still collides
    check = sample_checker(world, group, q_start)
    attempt = 0
    while True:
        result = plan_joint(world, group, replace(request, seed=seed + attempt), q_base=q_start)
        if isinstance(result, PlanFailure):
            raise PlanningFailed(result)
        repaired = time_collision_free(result.path, group, params.max_velocity_scaling_factor,
                                       params.max_acceleration_scaling_factor, check)
        if isinstance(repaired, RepairedTrajectory):
            break
        if repaired.reason != FailureReason.INVALID_PATH or attempt + 1 == TIMED_PLAN_ATTEMPTS:
            raise PlanningFailed(PlanFailure(repaired.reason, repaired.message, result.planning_time))
        attempt += 1
    timed = repaired.trajectory
    out = timed.to_json()
    out["planner"] = planner_type
    out["planning_time"] = result.planning_time
    out["seed"] = seed + attempt
    out["start_clamped"] = [{"joint": c.joint, "position": c.value, "limit": c.limit} for c in result.start_clamp]
    return out


class PlanningFailed(Exception):
    """A planning query that found no valid trajectory (exit code 1 at the CLI)."""

    def __init__(self, failure: PlanFailure) -> None:
        self.failure = failure
        super().__init__(f"planning failed ({failure.reason.value}): {failure.message}")


__all__ = [
    "DEFAULT_MAX_STEP",
    "OMPL_CLASSES",
    "PARAMETER_SETTERS",
    "PTP",
    "SETTER_OVERRIDES",
    "TIER_UP_STATES",
    "ExactChecker",
    "JointPlanRequest",
    "PlanningFailed",
    "StateChecker",
    "TieredChecker",
    "make_checker",
    "parse_joint_state",
    "path_is_valid",
    "plan_command",
    "plan_joint",
    "prepare",
    "resolve_planner_type",
    "setter_name",
]
