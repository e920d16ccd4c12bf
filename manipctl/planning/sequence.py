"""Kinematic planning of a manipulation sequence on a given state, before anything moves.

One question, asked by a run before it executes a grasp sequence (on the simulated state) and by
`validate --deep` (on the initial state): can these stages be planned from here? The stages are goal states
reached by IK (a pre-grasp, the pose above a place) and straight lines (descend, lift, retreat, the place
descent), with the held object attached to the TCP link in between. A joint-space transit to an IK goal counts
as plannable when the goal is collision-free (the planner itself runs later).

Every free choice (grasp yaw, grasp candidate, IK solution) is made so that the whole sequence is feasible:
the alternatives of each stage are tried depth-first in a fixed order, and a choice whose later stages fail
is given up for the next one. The answer names the chosen alternative of every stage and why each rejected
one failed. IK restarts draw from the generator the caller passes, so the same state and seed give the same
choices.

This module knows robots, collision worlds and planners only (plain parameters, no step models, no
simulation); `manipctl.lookahead` turns steps into stages.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import pinocchio as pin

from manipctl.failures import FailureReason
from manipctl.planning.bounds import DEFAULT_START_STATE_MAX_BOUNDS_ERROR
from manipctl.planning.cartesian import (
    CartesianFailure,
    CartesianIkOptions,
    CartesianResult,
    KinematicsLocalIk,
    cartesian_path,
)
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.placement import PlaceSetup, touch_zone, yaw_key
from manipctl.planning.targets import (
    GraspParams,
    GraspShape,
    offset_pose,
    top_down_grasps,
    top_down_rotation,
    yaw_of,
)
from manipctl.robot.kinematics import IkFailure, IkOptions, IkSolver, IkSuccess, solver_kind
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.planning import KinematicsConfig
from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import SceneObject

FloatArray = np.ndarray

IK_SECONDS_PER_ITERATION = 3e-5
"""Wall-clock IK timeouts would make answers depend on the machine's load: a timeout becomes an iteration
budget instead (about 30 us per iteration here), so the same state and seed give the same solutions."""
_MORE_SOLUTIONS = "IK solution "
"""The key prefix of an alternative's second and later IK solutions."""
MORE_IK_SEEDS = 16
"""Seeds for other arm postures of a pre-grasp, tried only when the first solutions leave no feasible sequence."""
SAME_SOLUTION = 1e-3
"""Two IK solutions closer than this in every joint [rad] are one alternative, not two."""


@dataclass(frozen=True)
class LineSettings:
    """A straight-line motion's settings (the steps' `eef_step`, `jump_threshold`, `min_fraction`)."""

    eef_step: float = 0.005
    jump_threshold: float = 0.0
    min_fraction: float = 1.0
    start_state_max_bounds_error: float = DEFAULT_START_STATE_MAX_BOUNDS_ERROR
    """A start this far [rad] outside the joint limits is clamped onto them (MoveIt's CheckStartStateBounds)."""


class Kinematics:
    """Targets, IK and straight lines of one robot in one collision world (the world's current state)."""

    def __init__(
        self,
        robot: RobotModel,
        world: CollisionWorld,
        config: RobotConfig,
        T_world_base: pin.SE3,
        kinematics: Callable[[str], KinematicsConfig],
        solver: Callable[[Group], IkSolver],
    ) -> None:
        self.robot = robot
        self.world = world
        self.config = config
        self.T_world_base = T_world_base
        self.kinematics = kinematics
        self.solver = solver
        self.last_invalid: FloatArray | None = None
        self.ik_queries = 0
        """IK solver calls made so far (a benchmark's count)."""
        """The configuration that stopped the last `line` (in collision), if one did."""

    # --- targets --------------------------------------------------------------------------------------
    @property
    def finger_links(self) -> tuple[str, ...]:
        g = self.config.gripper
        return tuple(g.finger_links) if g is not None else ()

    def tcp_world(self, q: FloatArray) -> pin.SE3:
        """`T_world_tcp` at q."""
        return self.T_world_base * self.robot.fk(q)

    def top_down(self, yaw: float = 0.0) -> FloatArray:
        """The TCP orientation of `orientation: top_down` in the world, rotated by `yaw` [rad] about world z."""
        return top_down_rotation(self.config, self.T_world_base.rotation, yaw)

    def tcp_yaw(self, R_world_tcp: FloatArray) -> float:
        """The yaw [rad] of a TCP orientation relative to `top_down`."""
        return yaw_of(R_world_tcp @ np.linalg.inv(self.top_down()))

    def along_approach(self, T_world_tcp: pin.SE3, distance: float) -> pin.SE3:
        """The TCP pose moved `distance` [m] along its approach axis (negative: back, away from the object)."""
        axis = T_world_tcp.rotation @ np.asarray(self.config.tcp.approach_axis, dtype=float)
        return pin.SE3(T_world_tcp.rotation, T_world_tcp.translation + distance * axis)

    @staticmethod
    def offset_tcp(
        T_now: pin.SE3, translation: Sequence[float], rotation_rpy: Sequence[float], frame: Literal["tcp", "world"]
    ) -> pin.SE3:
        """The TCP pose moved by a translation [m] and rotation [rad], in world or TCP axes (`offset_pose`; the
        run's other frames pass their axes to it themselves)."""
        return offset_pose(T_now, translation, rotation_rpy, None if frame == "tcp" else np.eye(3))

    def grasp_candidates(
        self, obj: SceneObject, T_world_object: pin.SE3, geometry: GraspShape, R_world_tcp_now: FloatArray
    ) -> list[pin.SE3]:
        """Top-down grasps of an object at `T_world_object`, the yaw closest to the current TCP first."""
        return top_down_grasps(
            self.config, self.T_world_base.rotation, obj, T_world_object, geometry, R_world_tcp_now
        )

    # --- IK and lines ---------------------------------------------------------------------------------
    def ik_options(self, group: str, *, position_only: bool | None = None) -> IkOptions:
        """The group's kinematics config as IK options, with an iteration budget instead of a timeout."""
        k = self.kinematics(group)
        budget = k.kinematics_solver_timeout * k.kinematics_solver_attempts
        pos_only = k.position_only_ik if position_only is None else position_only
        axis = k.free_axis
        return IkOptions(
            solver=solver_kind(k.kinematics_solver),
            timeout=None,
            attempts=k.kinematics_solver_attempts,
            max_iterations=max(50, int(budget / IK_SECONDS_PER_ITERATION)),
            tolerance=k.tolerance,
            position_only=pos_only,
            free_axis=None if pos_only or axis is None else (float(axis[0]), float(axis[1]), float(axis[2])),
        )

    def cartesian_ik_options(self, group: str) -> CartesianIkOptions:
        k = self.kinematics(group)
        return CartesianIkOptions.from_kinematics(k.position_only_ik, k.free_axis, min(k.tolerance, 1e-5))

    def valid(self, q: FloatArray) -> bool:
        return not self.world.in_collision(q)

    def solve_ik(
        self,
        T_world_target: pin.SE3,
        group: Group,
        q_now: FloatArray,
        draw: Callable[[], int],
        *,
        seed: str | FloatArray | None = None,
        position_only: bool | None = None,
        collision_free: bool = True,
    ) -> IkSuccess | IkFailure:
        """IK seeded from `seed`, else from `q_now` and then the home state; `draw()` seeds each query's restarts."""
        try:
            solver = self.solver(group)
        except ValueError as exc:  # a group that does not move the TCP
            return IkFailure(FailureReason.NO_SOLUTION, str(exc), 0.0, 0, math.inf, math.inf)
        options = self.ik_options(group.name, position_only=position_only)
        T_base = self.T_world_base.actInv(T_world_target)
        seeds: list[str | FloatArray] = [seed] if seed is not None else [q_now, self.config.home]
        result: IkSuccess | IkFailure | None = None
        for s in seeds:
            self.ik_queries += 1
            result = solver.solve(
                T_base,
                q_now,
                np.random.default_rng(draw()),
                seed=s,
                is_valid=self.valid if collision_free else None,
                options=options,
            )
            if isinstance(result, IkSuccess):
                return result
        assert result is not None
        return result

    def ik_message(self, result: IkFailure) -> str:
        """Why IK failed; for a collision, the pairs in contact at the best rejected solution."""
        if result.reason == FailureReason.COLLISION:
            detail = ""
            if result.best_q is not None:
                report = self.world.check(result.best_q)
                if report.in_collision:
                    detail = "; e.g. " + ", ".join(p.describe() for p in report.pairs[:3])
            return f"no collision-free IK solution: {result.message}{detail}"
        return ik_failure("no IK solution", result.message)

    def line(
        self,
        q_start: FloatArray,
        targets: Sequence[pin.SE3],
        group: Group,
        settings: LineSettings,
        *,
        avoid_collisions: bool = True,
    ) -> CartesianResult:
        """A straight-line path from `q_start` through `targets` (T_world_tcp)."""
        ik_options = self.cartesian_ik_options(group.name)
        self.last_invalid = None
        return cartesian_path(
            self.robot,
            group,
            q_start,
            [self.T_world_base.actInv(T) for T in targets],
            eef_step=settings.eef_step,
            jump_threshold=settings.jump_threshold,
            min_fraction=settings.min_fraction,
            is_valid=self._valid_noting if avoid_collisions else None,
            ik=KinematicsLocalIk(self.robot, group, ik_options, solver=self.solver(group)),
            ik_options=ik_options,
            start_state_max_bounds_error=settings.start_state_max_bounds_error,
        )

    def _valid_noting(self, q: FloatArray) -> bool:
        if self.world.in_collision(q):
            self.last_invalid = np.array(q, dtype=float)
            return False
        return True

    def line_message(self, result: CartesianFailure) -> str:
        """Why the last `line` failed: for a collision, the pairs in contact and how far the line got."""
        if result.reason != FailureReason.COLLISION or self.last_invalid is None:
            return result.message
        pairs = self.world.check(self.last_invalid).pairs
        if not pairs:
            return result.message
        listed = ", ".join(p.describe() for p in pairs[:3])
        return f"in collision ({listed}) at {100.0 * result.fraction:.0f} % of the line"


# --- stages ---------------------------------------------------------------------------------------------------
@dataclass(frozen=True)
class PreGrasp:
    """Reach a pre-grasp: `distance` back along the approach axis from a grasp of `object` (or from `pose`).

    The alternatives are the object's grasp yaws (closest to the current TCP first), each with the IK solutions
    seeded from the current state and from home; with `lin`, a straight line from the current state instead.
    """

    label: str
    group: str
    distance: float
    object: str | None = None
    shape: SceneObject | None = None
    geometry: GraspShape = field(default_factory=GraspParams)
    pose: pin.SE3 | None = None
    lin: bool = False


@dataclass(frozen=True)
class GraspChoice:
    """One precomputed grasp (a `pick` candidate): its pre-grasp and grasp configurations."""

    label: str
    q_pre: FloatArray
    q_grasp: FloatArray
    T_grasp: pin.SE3


@dataclass(frozen=True)
class Candidates:
    """Reach the pre-grasp of one of several precomputed grasps, then descend to it in a straight line."""

    label: str
    group: str
    object: str
    choices: tuple[GraspChoice, ...]
    settings: LineSettings = LineSettings()


@dataclass(frozen=True)
class Line:
    """A straight line of the TCP: to the chosen grasp (`grasp`), `up` (world +z), `back` along the approach
    axis, `down` along it (`distance`), or `to` a position keeping the orientation."""

    label: str
    group: str
    kind: Literal["grasp", "up", "back", "down", "to"]
    settings: LineSettings = LineSettings()
    distance: float = 0.0
    to: tuple[float, float, float] | None = None
    object: str | None = None
    shape: SceneObject | None = None
    geometry: GraspShape = field(default_factory=GraspParams)


@dataclass(frozen=True)
class Hold:
    """Close on `object`: it rides on the TCP link from here on (touching the fingers); what it rests on may
    touch it during the next motion."""

    label: str
    object: str


@dataclass(frozen=True)
class PlaceQuery:
    """What a look-ahead knows at a place: the TCP, the held object, how it sits in the hand and how it stood
    when it was picked (None where the state does not know: a sequence that starts with the object held), and
    the collision world in the state's configuration (the support under the target is looked up in it)."""

    T_world_tcp: pin.SE3
    held: str | None
    T_tcp_object: pin.SE3 | None
    T_world_object_picked: pin.SE3 | None
    world: CollisionWorld


@dataclass(frozen=True)
class PlaceOption:
    """One way to set the held object down: the TCP pose at release, and the support that may touch the
    object in the last `touch` [m] of the descent (None: nothing may)."""

    key: str
    """Which alternative (`yaw +90 deg`), empty when it is the only one."""
    T_place: pin.SE3
    support: str | None = None
    touch: float = 0.0
    hint: str = ""
    """Added to why this place failed (a higher surface where the object was meant to go, say)."""


@dataclass(frozen=True)
class PlaceUnknown:
    """The place poses cannot be known ahead in this state (which object is held is known only when the
    gripper closes, say): the sequence is planned up to this place, and the run plans the place itself."""

    reason: str


PlaceFunction = Callable[[PlaceQuery], tuple[PlaceOption, ...] | PlaceUnknown]
"""The place alternatives of a `place` step in a look-ahead's state, preferred first."""


def place_options(setup: PlaceSetup, approach: float, padding: float) -> tuple[PlaceOption, ...]:
    """The look-ahead's alternatives of a place: each of the setup's targets (named by its yaw when there are
    several), the support allowed in the last `touch_zone` of the descent, as in a run."""
    support = setup.support.name if setup.support is not None else None
    touch = touch_zone(padding, approach)
    many = len(setup.targets) > 1
    return tuple(PlaceOption(yaw_key(t.yaw) if many else "", t.T_world_tcp, support, touch, setup.hint)
                 for t in setup.targets)


@dataclass(frozen=True)
class PlaceDown:
    """Reach the pose `approach` above one of the place poses (IK, or a line with `lin`), then lower in a
    straight line, the last `touch` of it with the object allowed to touch its support."""

    label: str
    group: str
    target: PlaceFunction
    approach: float
    settings: LineSettings = LineSettings()
    lin: bool = False


@dataclass(frozen=True)
class Let:
    """Open the gripper: the held object stays where it is (and may touch the fingers until they move away)."""

    label: str
    object: str | None = None


Stage = PreGrasp | Candidates | Line | Hold | PlaceDown | Let


# --- states and answers ---------------------------------------------------------------------------------------
@dataclass(frozen=True)
class KinState:
    """A kinematic state of the sequence: the configuration, and what the world looks like around it."""

    q: FloatArray
    grasp: pin.SE3 | None = None
    """The grasp pose chosen by a pre-grasp, for the descent that follows."""
    held: str | None = None
    attached_at: FloatArray | None = None
    """The configuration at which `held` was attached (its pose in the hand follows from it)."""
    supports: tuple[str, ...] = ()
    """What the held object rested on: allowed to touch it during the next motion."""
    released: str | None = None
    moved: tuple[tuple[str, pin.SE3], ...] = ()
    """Objects set down somewhere else (name, T_world_object)."""


@dataclass(frozen=True)
class StageChoice:
    """What a stage chose: the alternative's name, its goal and the rejected alternatives with why."""

    index: int
    """Position of the stage in the sequence."""
    label: str
    chosen: str
    q: FloatArray
    """The configuration at the end of the stage."""
    q_goal: FloatArray | None = None
    """The IK goal of a transit (pre-grasp, above the place)."""
    target: pin.SE3 | None = None
    """The TCP target the stage aimed at (the grasp pose of a pre-grasp, the place pose)."""
    rejected: tuple[tuple[str, str], ...] = ()

    def describe(self) -> str:
        """`yaw 1.571 chosen; yaw 0.000: descend#3: ...` (empty when there was nothing to choose)."""
        if not self.rejected:
            return ""
        return f"{self.chosen} chosen; {summarize(dict(self.rejected))}"


def summarize(rejected: dict[str, str]) -> str:
    """Rejected alternatives by reason: `yaw 0.000, yaw 3.142: descend#3: ...` (the keys of further IK
    solutions of one alternative are left out)."""
    by_reason: dict[str, list[str]] = {}
    for key, why in rejected.items():
        by_reason.setdefault(why, []).append(key)
    # the stage and phase that every reason names (`place#2: descent to the place pose: `) are said once
    shared = _shared_context(list(by_reason)) if len(by_reason) > 1 else ""
    parts = []
    for why, keys in by_reason.items():
        named = [k for k in keys if k and not k.startswith(_MORE_SOLUTIONS)]
        rest = why[len(shared):]
        parts.append(f"{', '.join(named)}: {rest}" if named else rest)
    return shared + "; ".join(parts)


def _shared_context(reasons: Sequence[str]) -> str:
    """The longest run of leading `label: ` segments common to all `reasons` (empty when none is)."""
    common = ""
    first = reasons[0]
    end = first.find(": ")
    while end >= 0:
        head = first[: end + 2]
        if not all(r.startswith(head) and len(r) > len(head) for r in reasons):
            break
        common = head
        end = first.find(": ", end + 2)
    return common


def ik_failure(lead: str, message: str) -> str:
    """`lead` (`no IK solution`) and the solver's message, the solver's `no solution within ...` said once."""
    if message.startswith("no solution "):
        return lead + message[len("no solution") :]
    return f"{lead}: {message}"


@dataclass(frozen=True)
class SequencePlan:
    """Every stage feasible: the choices, in stage order."""

    choices: tuple[StageChoice, ...]


@dataclass(frozen=True)
class SequenceFailure:
    """No combination of choices makes every stage feasible: why, per alternative of the first choice."""

    message: str
    stage: int
    """The stage whose alternatives were all rejected."""


@dataclass(frozen=True)
class _Alt:
    key: str
    """Which alternative of the stage (several share a key: IK solutions of one yaw)."""
    state: KinState
    q_goal: FloatArray | None = None
    target: pin.SE3 | None = None


@dataclass(frozen=True)
class _Reject:
    key: str
    reason: str


@dataclass(frozen=True)
class _Stop:
    """The sequence cannot be planned further ahead than this stage: what came before is the plan."""

    reason: str


@dataclass(frozen=True)
class _Dead:
    reason: str
    stage: int


def _end(q_start: FloatArray, group: Group, goal: FloatArray) -> FloatArray:
    """The full configuration at the end of a line of the group's joints from `q_start`."""
    q = np.array(q_start, dtype=float)
    q[group.q_indices] = np.asarray(goal, dtype=float)
    return q


def _fmt(v: FloatArray) -> str:
    return "(" + ", ".join(f"{float(x):.3f}" for x in v) + ")"


class SequencePlanner:
    """Depth-first search over the stages' alternatives on a `Kinematics` (its world is restored afterwards)."""

    def __init__(self, kin: Kinematics, draw: Callable[[], int]) -> None:
        self.kin = kin
        self.draw = draw
        self._applied: tuple[object, ...] | None = None

    def plan(self, stages: Sequence[Stage], start: KinState) -> SequencePlan | SequenceFailure:
        world = self.kin.world
        saved = world.save()
        self._base = saved
        self._applied = None
        try:
            found = self._search(stages, 0, start)
        finally:
            world.restore(saved)
        if isinstance(found, _Dead):
            return SequenceFailure(found.reason, found.stage)
        return SequencePlan(found)

    # --- search ---------------------------------------------------------------------------------------
    def _search(self, stages: Sequence[Stage], k: int, state: KinState) -> tuple[StageChoice, ...] | _Dead:
        if k == len(stages):
            return ()
        stage = stages[k]
        rejected: dict[str, str] = {}
        deepest: _Dead | None = None
        for item in self._alternatives(stage, state):
            if isinstance(item, _Stop):
                return ()
            if isinstance(item, _Reject):
                rejected.setdefault(item.key, item.reason)
                continue
            rest = self._search(stages, k + 1, item.state)
            if isinstance(rest, _Dead):
                rejected.setdefault(item.key, rest.reason)
                if deepest is None or rest.stage > deepest.stage:
                    deepest = rest
                continue
            others = tuple((key, why) for key, why in rejected.items() if key != item.key)
            choice = StageChoice(k, stage.label, item.key, item.state.q, item.q_goal, item.target, others)
            return (choice, *rest)
        if not rejected:
            return _Dead(f"{stage.label}: nothing to try", k)
        if len(set(rejected.values())) == 1 and deepest is not None:
            return _Dead(summarize(rejected), deepest.stage)
        return _Dead(summarize(rejected), k)

    def _alternatives(self, stage: Stage, state: KinState) -> Iterator[_Alt | _Reject | _Stop]:
        self._apply(state)
        if isinstance(stage, PreGrasp):
            yield from self._pre_grasp(stage, state)
        elif isinstance(stage, Candidates):
            yield from self._candidates(stage, state)
        elif isinstance(stage, Line):
            yield from self._line(stage, state)
        elif isinstance(stage, Hold):
            yield self._hold(stage, state)
        elif isinstance(stage, PlaceDown):
            yield from self._place(stage, state)
        else:
            yield self._let(stage, state)

    # --- the world of a state ---------------------------------------------------------------------------
    def _apply(self, state: KinState) -> None:
        """The world as `state` has it: the held object attached, its supports and a released object allowed."""
        key = (
            state.held,
            None if state.attached_at is None else state.attached_at.tobytes(),
            state.supports,
            state.released,
            tuple((name, T.homogeneous.tobytes()) for name, T in state.moved),
        )
        if key == self._applied:
            return
        world = self.kin.world
        world.restore(self._base)
        for name, T in state.moved:
            if name in world.attached_objects():
                world.detach(name, state.q)
            if name in world.object_names:
                world.set_object_pose(name, T)
        fingers = self.kin.finger_links
        if state.held is not None and state.attached_at is not None and state.held in world.object_names:
            world.attach(state.held, self.kin.config.tcp.link, state.attached_at, touch_links=fingers)
            for other in state.supports:
                world.allow(state.held, other, True)
        if state.released is not None and state.released in world.object_names:
            for link in fingers:
                world.allow(state.released, link, True)
        self._applied = key

    def _allow_fingers(self, name: str | None) -> None:
        """The fingers may touch the object to be grasped (kept in the base state, as a run does)."""
        world = self.kin.world
        if name is None or name not in world.object_names:
            return
        changed = False
        for link in self.kin.finger_links:
            if not world.allowed(name, link):
                world.allow(name, link, True)
                changed = True
        if changed:
            self._base = world.save()
            self._applied = None

    # --- stages ---------------------------------------------------------------------------------------
    def _ik_goals(
        self, T: pin.SE3, group: Group, state: KinState
    ) -> Iterator[IkSuccess | IkFailure]:
        """IK solutions of T seeded from the current state, then from home (distinct ones only)."""
        found: list[FloatArray] = []
        first_failure: IkFailure | None = None
        for seed in (state.q, self.kin.config.home):
            ik = self.kin.solve_ik(T, group, state.q, self.draw, seed=seed)
            if isinstance(ik, IkFailure):
                first_failure = first_failure or ik
                continue
            if any(np.all(np.abs(ik.q - f) < SAME_SOLUTION) for f in found):
                continue
            found.append(ik.q)
            yield ik
        if not found and first_failure is not None:
            yield first_failure

    def _reach(self, T: pin.SE3, group: Group, state: KinState, lin: bool) -> Iterator[tuple[FloatArray, str | None]]:
        """Configurations reaching T (goal q, or None and the reason)."""
        if lin:
            result = self.kin.line(state.q, [T], group, LineSettings())
            if isinstance(result, CartesianFailure):
                yield state.q, self.kin.line_message(result)
            else:
                yield _end(state.q, group, result.path.goal), None
            return
        for ik in self._ik_goals(T, group, state):
            if isinstance(ik, IkFailure):
                yield state.q, self.kin.ik_message(ik)
            else:
                yield ik.q, None

    def _pre_grasp(self, stage: PreGrasp, state: KinState) -> Iterator[_Alt | _Reject]:
        group = self.kin.robot.group(stage.group)
        if stage.pose is not None:
            grasps = [("", stage.pose)]
        else:
            assert stage.object is not None and stage.shape is not None
            self._allow_fingers(stage.object)
            self._apply(state)
            T_obj = self.kin.world.object_pose(stage.object)
            R_now = self.kin.tcp_world(state.q).rotation
            poses = self.kin.grasp_candidates(stage.shape, T_obj, stage.geometry, R_now)
            grasps = [(f"yaw {self.kin.tcp_yaw(T.rotation):.3f}" if len(poses) > 1 else "", T) for T in poses]
        for key, T_grasp in grasps:
            T_pre = self.kin.along_approach(T_grasp, -stage.distance)
            for q, why in self._reach(T_pre, group, state, stage.lin):
                if why is not None:
                    yield _Reject(key, f"{stage.label}: pre-grasp at {_fmt(T_pre.translation)}: {why}")
                    continue
                goal = q.copy()
                yield _Alt(key, replace(state, q=goal, grasp=T_grasp, released=None), None if stage.lin else goal,
                           T_grasp)
                self._apply(state)
        if stage.lin:
            return
        # only when every grasp failed with the IK solutions seeded from here and from home (the generator is
        # lazy): other arm postures of the same grasps, from seeds spread over the joint ranges. A redundant arm
        # reaches a side grasp in postures whose joints sit at different limits, and the lines after it (the
        # descent, the retreat) may be feasible from one and not from another.
        for key, T_grasp in grasps:
            T_pre = self.kin.along_approach(T_grasp, -stage.distance)
            for ik in self._more_ik_goals(T_pre, group, state):
                yield _Alt(key, replace(state, q=ik.q.copy(), grasp=T_grasp, released=None), ik.q.copy(), T_grasp)
                self._apply(state)

    def _more_ik_goals(self, T: pin.SE3, group: Group, state: KinState) -> Iterator[IkSuccess]:
        """Other IK solutions of T than those seeded from the current state and home: from MORE_IK_SEEDS seeds (the
        middle of the joint ranges, then uniform draws), the ones farthest from their joint limits first."""
        found: list[FloatArray] = []
        for seed in (state.q, self.kin.config.home):
            ik = self.kin.solve_ik(T, group, state.q, self.draw, seed=seed)
            if isinstance(ik, IkSuccess):
                found.append(ik.q)
        more: list[IkSuccess] = []
        rng = np.random.default_rng(self.draw())
        for i in range(MORE_IK_SEEDS):
            seed_q = np.array(state.q, dtype=float)
            seed_q[group.q_indices] = group.mid if i == 0 else rng.uniform(group.lower, group.upper)
            ik = self.kin.solve_ik(T, group, state.q, self.draw, seed=seed_q)
            if isinstance(ik, IkFailure) or any(np.all(np.abs(ik.q - f) < SAME_SOLUTION) for f in found):
                continue
            found.append(ik.q)
            more.append(ik)
        span = np.maximum(group.upper - group.lower, 1e-9)

        def margin(ik: IkSuccess) -> float:
            qg = ik.q[group.q_indices]
            return float(np.min(np.minimum(qg - group.lower, group.upper - qg) / span))

        yield from sorted(more, key=margin, reverse=True)

    def _candidates(self, stage: Candidates, state: KinState) -> Iterator[_Alt | _Reject]:
        group = self.kin.robot.group(stage.group)
        self._allow_fingers(stage.object)
        self._apply(state)
        for c in stage.choices:
            down = self.kin.line(c.q_pre, [c.T_grasp], group, stage.settings)
            if isinstance(down, CartesianFailure):
                yield _Reject(c.label, f"{stage.label}: descent: {self.kin.line_message(down)}")
                continue
            q = _end(c.q_pre, group, down.path.goal)
            yield _Alt(c.label, replace(state, q=q, grasp=c.T_grasp, released=None), c.q_pre, c.T_grasp)
            self._apply(state)

    def _line(self, stage: Line, state: KinState) -> Iterator[_Alt | _Reject]:
        group = self.kin.robot.group(stage.group)
        T_now = self.kin.tcp_world(state.q)
        if stage.kind == "grasp":
            self._allow_fingers(stage.object)
            self._apply(state)
            if state.grasp is not None:
                T_goal = state.grasp
            else:
                assert stage.object is not None and stage.shape is not None
                T_obj = self.kin.world.object_pose(stage.object)
                T_goal = self.kin.grasp_candidates(stage.shape, T_obj, stage.geometry, T_now.rotation)[0]
        elif stage.kind == "up":
            T_goal = self.kin.offset_tcp(T_now, (0.0, 0.0, stage.distance), (0.0, 0.0, 0.0), "world")
        elif stage.kind == "back":
            T_goal = self.kin.along_approach(T_now, -stage.distance)
        elif stage.kind == "down":
            T_goal = self.kin.along_approach(T_now, stage.distance)
        else:
            assert stage.to is not None
            T_goal = pin.SE3(T_now.rotation, np.asarray(stage.to, dtype=float))
        result = self.kin.line(state.q, [T_goal], group, stage.settings)
        if isinstance(result, CartesianFailure):
            yield _Reject("", f"{stage.label}: {self.kin.line_message(result)}")
            return
        q = _end(state.q, group, result.path.goal)
        # the supports' allowance ends with the first motion after the grasp
        yield _Alt("", replace(state, q=q, grasp=None, supports=(), released=None), None, T_goal)

    def _hold(self, stage: Hold, state: KinState) -> _Alt:
        world = self.kin.world
        if stage.object not in world.object_names:
            return _Alt("", replace(state, grasp=None))
        attached = replace(state, grasp=None, held=stage.object, attached_at=state.q.copy(), supports=(),
                           released=None)
        self._apply(attached)
        supports = tuple(
            pair.b if pair.a == stage.object else pair.a
            for pair in world.check(state.q).pairs
            if stage.object in (pair.a, pair.b)
        )
        return _Alt("", replace(attached, supports=supports))

    def _place(self, stage: PlaceDown, state: KinState) -> Iterator[_Alt | _Reject | _Stop]:
        group = self.kin.robot.group(stage.group)
        world = self.kin.world
        T_now = self.kin.tcp_world(state.q)
        T_tcp_obj = self._held_in_tcp(state)
        T_picked = None
        if T_tcp_obj is not None and state.held is not None and state.attached_at is not None:
            T_picked = world.object_pose(state.held, state.attached_at)
        options = stage.target(PlaceQuery(T_now, state.held, T_tcp_obj, T_picked, world))
        if isinstance(options, PlaceUnknown):
            yield _Stop(options.reason)
            return
        for option in options:
            T_place = option.T_place
            T_above = self.kin.offset_tcp(T_place, (0.0, 0.0, stage.approach), (0.0, 0.0, 0.0), "world")
            n = 0
            # what the held object rested on may still touch it if this is the first motion after the grasp
            for q, why in self._reach(T_above, group, state, stage.lin):
                n += 1
                key = option.key if n == 1 else f"{_MORE_SOLUTIONS}{n} of {option.key or 'the place pose'}"
                if why is not None:
                    yield _Reject(key, f"{stage.label}{option.hint}: above the place pose {_fmt(T_above.translation)}: "
                                       f"{why}")
                    continue
                end = self._descent(q, option, stage, state, group)
                if isinstance(end, str):
                    yield _Reject(key, f"{stage.label}{option.hint}: descent to the place pose: {end}")
                    continue
                yield _Alt(key, replace(state, q=end, grasp=None, supports=(), released=None),
                           None if stage.lin else q.copy(), T_place)
                self._apply(state)  # the next IK solution is tried in this stage's world

    def _descent(self, q: FloatArray, option: PlaceOption, stage: PlaceDown, state: KinState, group: Group
                 ) -> FloatArray | str:
        """The place descent from `q` (the configuration above): down to the touch zone, then (the support
        allowed to touch the held object) to the release pose. The end configuration, or why it failed."""
        world = self.kin.world
        T_place = option.T_place
        if stage.approach - option.touch > 1e-6:
            T_touch = self.kin.offset_tcp(T_place, (0.0, 0.0, option.touch), (0.0, 0.0, 0.0), "world")
            first = self.kin.line(q, [T_touch], group, stage.settings)
            if isinstance(first, CartesianFailure):
                return self.kin.line_message(first)
            q = _end(q, group, first.path.goal)
        support, held = option.support, state.held
        allow = (
            support is not None and held is not None and support in world.object_names
            and held in world.object_names and not world.allowed(held, support)
        )
        if allow:
            assert support is not None and held is not None
            world.allow(held, support, True)
        try:
            last = self.kin.line(q, [T_place], group, stage.settings)
            message = self.kin.line_message(last) if isinstance(last, CartesianFailure) else None
        finally:
            if allow:
                assert support is not None and held is not None
                world.allow(held, support, False)
        if isinstance(last, CartesianFailure):
            assert message is not None
            return message
        return _end(q, group, last.path.goal)

    def _held_in_tcp(self, state: KinState) -> pin.SE3 | None:
        """`T_tcp_object` of the held object in the state's world (None when nothing is held)."""
        world = self.kin.world
        if state.held is None or state.held not in world.attached_objects():
            return None
        return self.kin.tcp_world(state.q).actInv(world.object_pose(state.held, state.q))

    def _let(self, stage: Let, state: KinState) -> _Alt:
        world = self.kin.world
        moved = state.moved
        name = state.held if state.held is not None else stage.object
        if name is not None and name in world.attached_objects():
            T = world.object_pose(name, state.q)
            moved = (*tuple(m for m in moved if m[0] != name), (name, T))
        return _Alt("", replace(state, held=None, attached_at=None, supports=(), released=name, moved=moved))


__all__ = [
    "IK_SECONDS_PER_ITERATION",
    "Candidates",
    "GraspChoice",
    "Hold",
    "KinState",
    "Kinematics",
    "Let",
    "Line",
    "LineSettings",
    "PlaceDown",
    "PlaceFunction",
    "PlaceOption",
    "PlaceQuery",
    "PlaceUnknown",
    "PreGrasp",
    "SequenceFailure",
    "SequencePlan",
    "SequencePlanner",
    "Stage",
    "StageChoice",
    "place_options",
]
