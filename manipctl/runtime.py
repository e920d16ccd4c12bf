"""The run context: robot model, collision world, planners and simulator of one run, and the motions built on them.

Step handlers receive a `RunContext` and call its methods; this is the only module of the interpreter that
imports the heavy libraries (through the modules that wrap them). The planning start state of every motion is
the simulated state at that moment, and the collision world follows the simulation before every step.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import pinocchio as pin

from manipctl.detection import Detection
from manipctl.failures import FailureReason
from manipctl.geometry import RigidPose
from manipctl.grasps import GraspCandidate, PickCandidates
from manipctl.planning.bounds import DEFAULT_START_STATE_MAX_BOUNDS_ERROR, JointClamp
from manipctl.planning.cartesian import CartesianFailure, CartesianIkOptions
from manipctl.planning.collision import OVERLAP_DEPTH, CollisionWorld, Support, overlap_message
from manipctl.planning.joint import JointPlanRequest, plan_joint
from manipctl.planning.placement import (
    PlaceRequest,
    PlaceSetup,
    PlaceTarget,
    above,
    place_setup,
    same_place,
    touch_zone,
    vec3,
    world_box,
    yaw_key,
)
from manipctl.planning.repair import TIMED_PLAN_ATTEMPTS, RepairedTrajectory, sample_checker, time_collision_free
from manipctl.planning.sequence import (
    Candidates,
    Kinematics,
    KinState,
    LineSettings,
    PlaceFunction,
    PlaceOption,
    PlaceQuery,
    PlaceUnknown,
    SequenceFailure,
    SequencePlan,
    StageChoice,
    ik_failure,
    place_options,
)
from manipctl.planning.targets import (
    base_pose,
    frame_world,
    in_box,
    in_world_frame,
    object_world_pose,
    offset_pose,
    pose_target,
    start_poses,
)
from manipctl.planning.timing import TimingFailure, time_parameterize
from manipctl.planning.types import PlanFailure
from manipctl.resolve import MotionSettings, ResolvedTask
from manipctl.robot.kinematics import IkFailure, IkOptions, IkSolver, IkSuccess
from manipctl.robot.model import Group, RobotModel
from manipctl.robot.se3 import rigid, se3
from manipctl.sim.hold import HoldState, measure_hold, slip
from manipctl.sim.scene import build_scene
from manipctl.sim.session import ExecutionFailure, ExecutionResult, Session
from manipctl.spec.conditions import Condition
from manipctl.spec.diagnostics import DiagnosticError, FieldPath
from manipctl.spec.frames import AnchorKind, FrameError
from manipctl.spec.poses import Pose
from manipctl.spec.scene import SceneObject
from manipctl.spec.steps.approach import Approach
from manipctl.spec.steps.base import CartesianOptions, GraspGeometry, MotionOptions
from manipctl.spec.steps.place import Place
from manipctl.trajectory import JointPath, Trajectory

DIVERGED = 0.005
"""An object farther than this [m] from where the look-ahead assumed it makes the run plan again."""

LONG_TRAJECTORY = 60.0
"""A planned motion longer than this [s] gets a warning in its step message (a scaling factor set far too low)."""
HELD_SLIP_TOLERANCE = 0.01
"""The `held` check: an object that moved more than this in the hand since the grasp [m] is not held firmly."""


class StepError(Exception):
    """A step cannot be carried out; the run stops there with this message (exit code 1)."""


@dataclass(frozen=True)
class StepOutcome:
    """What a step handler returns when the step succeeded."""

    message: str
    planning_s: float = 0.0
    """Wall time spent planning [s]."""
    exec_s: float = 0.0
    """Simulated execution time [s]."""


@dataclass(frozen=True)
class MotionResult:
    """A planned and executed motion."""

    trajectory: Trajectory
    execution: ExecutionResult
    planning_s: float
    planner: str
    fraction: float = 1.0
    notes: tuple[str, ...] = ()
    """What the planner adjusted on the way (a start state clamped onto the joint limits)."""

    def outcome(self, what: str) -> StepOutcome:
        e = self.execution
        frac = f", {self.fraction:.0%} of the line" if self.fraction < 1.0 else ""
        error = f"TCP error {e.max_tcp_error * 1e3:.2f} mm"
        notes = "".join(f"; {n}" for n in self.notes)
        return StepOutcome(
            f"{what} ({self.planner}{frac}, {self.trajectory.duration:.2f} s, {error}){notes}",
            self.planning_s,
            e.duration,
        )


@dataclass(frozen=True)
class PlacePlan:
    """How `place` sets an object down: the chosen target, the support and the configuration above it."""

    held: str
    target: PlaceTarget
    support: Support | None
    """None for a TCP position given directly (no surface looked for)."""
    q_above: np.ndarray
    """Full configuration at the pose above the release pose."""
    T_touch: pin.SE3 | None
    """`T_world_tcp` where the touch zone begins (None: the whole descent is in it)."""
    tried: int
    rejected: tuple[str, ...]
    """Why the yaws before the chosen one were rejected."""
    planning_s: float


@dataclass
class RunEvents:
    """Hooks a recorder can set (all optional)."""

    on_trajectory: Callable[[str, Trajectory, str, float, float], None] | None = None
    """(step label, trajectory, planner, planning time [s], Cartesian fraction)."""
    on_start: Callable[[RunContext], None] | None = None
    """The run context is built and the robot is at its start state; no step has run yet."""
    on_detection: Callable[[str, Detection], None] | None = None
    """(step label, detection): a `detect_grasps` rendered its camera and ranked grasps (also when none is kept)."""
    on_grasp_candidates: Callable[[str, PickCandidates], None] | None = None
    """(step label, candidates): a `pick` ranked its candidates, and again when it finished."""
    color_images: bool = False
    """Detections also render the camera's color image (for `on_detection`; the detector does not use it)."""


@dataclass
class RunState:
    """What the run remembers between steps."""

    held: str | None = None
    released: str | None = None
    """The object just released: it may still touch the fingers until the gripper moves away."""
    supports: list[tuple[str, str]] = field(default_factory=list)
    """(held object, what it rested on): allowed to touch during the motion right after the grasp."""
    initial_poses: dict[str, RigidPose] = field(default_factory=dict)
    robot_world_contacts: list[tuple[str, str, str, float]] = field(default_factory=list)
    """(step, robot body, other body, max force [N]) for every robot-world contact that was not planned."""
    planning_s: float = 0.0
    exec_s: float = 0.0
    detections: dict[str, list[GraspCandidate]] = field(default_factory=dict)
    """Grasp candidates stored by `detect_grasps` under their `store` name, best first; `pick` reads them."""
    grasped_at: dict[str, np.ndarray] = field(default_factory=dict)
    """4x4 `T_tcp_object` of each object when it was attached: the `held` check measures slip against it."""
    step_index: int = -1
    """The index of the step being run (set by the interpreter)."""
    plan: dict[int, StageChoice] = field(default_factory=dict)
    """The look-ahead's choice for each step of the planned sequence (by step index)."""
    plan_poses: dict[str, np.ndarray] = field(default_factory=dict)
    """Where the look-ahead assumed each free object [m]."""
    lookaheads: dict[int, int] = field(default_factory=dict)
    """How many look-aheads started at each step (the seed of the next one)."""
    pending_planning_s: float = 0.0
    """Planning time [s] spent outside the motions of the current step (its look-ahead, candidate evaluation):
    the interpreter adds it to the step's reported planning time."""
    picked_at: dict[str, np.ndarray] = field(default_factory=dict)
    """4x4 `T_world_object` of each object when it was attached: `place` sets it down in this orientation."""



def refuse_overlaps(resolved: ResolvedTask, world: CollisionWorld) -> None:
    """A free object that starts inside another (a cube inside the table) is invalid input: the simulation would
    eject it. DiagnosticError at the object's line (in the task file, or the world file that defines it)."""
    overlaps = world.object_overlaps(OVERLAP_DEPTH)
    if not overlaps:
        return
    from manipctl.spec.loader import load_file
    from manipctl.spec.validate import world_path

    base_dir = resolved.path.resolve().parent
    world_file = world_path(resolved.task.world, base_dir) if isinstance(resolved.task.world, str) else None
    diagnostics = []
    for a, b, depth in overlaps:
        message = overlap_message(a, b, depth)
        prefix: FieldPath
        if a in resolved.task.objects or world_file is None:
            loaded, prefix = load_file(resolved.path), ("objects", a, "pose")
            if a not in resolved.task.objects:
                prefix = ("world", "objects", a, "pose")
        else:
            loaded, prefix = load_file(world_file), ("objects", a, "pose")
        diagnostics.append(loaded.diagnostic(prefix, message))
    raise DiagnosticError(diagnostics)

DEFAULT_MAX_SIM_TIME = 3600.0
"""Default limit of a run's simulated time [s] (`run --max-sim-time`): an hour, far beyond any shipped task."""


class RunContext:
    """Everything a step handler needs: one per run, built from the resolved task."""

    def __init__(
        self,
        resolved: ResolvedTask,
        rng: np.random.Generator,
        events: RunEvents | None = None,
        *,
        seed: int | None = None,
        max_sim_time: float = DEFAULT_MAX_SIM_TIME,
    ) -> None:
        self.resolved = resolved
        self.rng = rng
        self.seed = resolved.task.seed if seed is None else seed
        """The run's seed: look-aheads draw from generators derived from it, not from `rng`."""
        self.events = events or RunEvents()
        self.max_sim_time = max_sim_time
        """Simulated time a run may take [s]; a motion or a wait that would go past it fails its step."""
        self.robot = RobotModel(resolved.robot)
        cfg = resolved.robot.config
        self.T_world_base = base_pose(resolved.world.robot_base, resolved.frames)
        self.world = CollisionWorld(self.robot, padding=cfg.collision_padding, T_world_base=self.T_world_base)
        base_dir = resolved.path.resolve().parent
        self._links = frozenset({*resolved.robot.links, "tcp"})
        self._extra_objects: dict[str, SceneObject] = {}
        self._removed_objects: set[str] = set()
        q0 = self.robot.neutral()
        if cfg.gripper is not None and cfg.gripper.open_state in resolved.robot.named_states:
            q0 = self.robot.named_configuration(cfg.gripper.open_state, q0)
        # object poses in frames are resolved once, where everything stands at the start (as the scene is built)
        collision_objects = resolved.collision_objects()
        self._start_poses = start_poses(
            collision_objects,
            resolved.frames,
            self._links,
            lambda link: self.T_world_base * self.robot.fk(q0, None if link == "tcp" else link),
            self.top_down,
        )
        self.world.add_objects(
            {name: in_world_frame(obj, self._start_poses[name]) for name, obj in collision_objects.items()},
            base_dir=base_dir,
        )
        refuse_overlaps(resolved, self.world)
        self.scene = build_scene(
            resolved.robot,
            resolved.world,
            dict(resolved.task.objects),
            dict(resolved.cameras),
            frames=dict(resolved.frames),
            joint_names=self.robot.joint_names,
            task_dir=base_dir,
        )
        self.sim = Session(self.scene)
        self.sim.reset(q0)
        self.state = RunState(initial_poses=self.sim.object_poses())
        self._ik: dict[str, IkSolver] = {}
        self.kin = Kinematics(
            self.robot, self.world, cfg, self.T_world_base, resolved.kinematics, self.ik_solver
        )
        self._attempt = 0

    # --- state ----------------------------------------------------------------------------------------
    @property
    def gripper_links(self) -> tuple[str, ...]:
        g = self.resolved.robot.config.gripper
        return tuple(g.finger_links) if g is not None else ()

    def q(self) -> np.ndarray:
        """The current simulated configuration (pinocchio order)."""
        return np.array(self.sim.q, dtype=float)

    def sync_world(self) -> None:
        """Move the collision world's free objects to where the simulation has them."""
        attached = self.world.attached_objects()
        for name, pose in self.sim.object_poses().items():
            if name not in attached and name in self.world.object_names:
                self.world.set_object_pose(name, se3(pose))

    def tcp_world(self, q: np.ndarray | None = None) -> pin.SE3:
        """`T_world_tcp` at q (default: now)."""
        return self.T_world_base * self.robot.fk(self.q() if q is None else q)

    def next_seed(self) -> int:
        """A fresh seed for one planning query, drawn from the run's generator."""
        self._attempt += 1
        return int(self.rng.integers(0, 2**31 - 1))

    # --- targets --------------------------------------------------------------------------------------
    def top_down(self, yaw: float = 0.0) -> np.ndarray:
        """The TCP orientation of `orientation: top_down` in the world, rotated by `yaw` about world z."""
        return self.kin.top_down(yaw)

    def objects(self) -> dict[str, SceneObject]:
        """The objects of the world now: the task's and the world's, plus those added, minus those removed."""
        objects = {**self.resolved.objects, **self._extra_objects}
        return {n: o for n, o in objects.items() if n not in self._removed_objects}

    def frame_pose(self, frame: str) -> pin.SE3:
        """`T_world_frame` now, for `world`, a robot link, a task/world frame or an object.

        Frames on robot links and on objects follow them: they are evaluated here, at the time of use.
        """
        objects = self.objects()
        try:
            T = frame_world(frame, self.resolved.frames, objects, self._links, self._anchor_now, self.top_down,
                            anchors=objects)
        except FrameError as exc:
            # validate resolves every frame of the file; an object removed by a step can still leave one dangling
            raise StepError(f"frame '{frame}': {exc}") from None
        assert T is not None
        return T

    def _anchor_now(self, name: str, kind: AnchorKind) -> pin.SE3:
        if kind == "world":
            return pin.SE3.Identity()
        if kind == "object":
            return se3(self.object_pose(name))
        if name == "tcp":
            return self.tcp_world()
        return self.T_world_base * self.robot.fk(self.q(), name)

    def point_world(self, xyz: Sequence[float], frame: str) -> np.ndarray:
        """A point [m] given in `frame`, in the world now."""
        return np.asarray(self.frame_pose(frame).act(np.asarray(xyz, dtype=float)), dtype=float)

    def region_pose(self, name: str) -> pin.SE3:
        """`T_world_region` now: the region's center, with the axes of its frame (the box's axes)."""
        region = self.resolved.regions[name]
        T_frame = self.frame_pose(region.frame)
        return pin.SE3(T_frame.rotation, T_frame.act(np.asarray(region.center, dtype=float)))

    def pose_target(self, pose: Pose, default: np.ndarray | None = None) -> pin.SE3:
        """`T_world_tcp` for a pose of the file format (orientation: the given one, else `default`, else top-down)."""
        return pose_target(pose, self.frame_pose(pose.frame), self.top_down, default)

    def offset_tcp(
        self,
        translation: Sequence[float],
        rotation_rpy: Sequence[float],
        frame: str,
        T_world_tcp: pin.SE3 | None = None,
    ) -> pin.SE3:
        """The TCP pose moved by a translation [m] and rotation [rad], in the axes of `frame` (`tcp`, `world`,
        or any other frame, evaluated now)."""
        T_now = self.tcp_world() if T_world_tcp is None else T_world_tcp
        if frame in ("tcp", "world"):
            return self.kin.offset_tcp(T_now, translation, rotation_rpy, "tcp" if frame == "tcp" else "world")
        return offset_pose(T_now, translation, rotation_rpy, self.frame_pose(frame).rotation)

    def grasp_target(self, name: str, geometry: GraspGeometry) -> pin.SE3:
        """`T_world_tcp` that grasps object `name` from above (candidate yaws tried by the caller)."""
        return self.grasp_candidates(name, geometry)[0]

    def grasp_candidates(self, name: str, geometry: GraspGeometry) -> list[pin.SE3]:
        """Top-down grasps of object `name` where it is now, the yaw closest to the current TCP first."""
        if name not in self.resolved.objects:
            raise StepError(f"unknown object '{name}'")
        return self.kin.grasp_candidates(
            self.resolved.objects[name], se3(self.sim.object_pose(name)), geometry, self.tcp_world().rotation
        )

    def approach_axis_world(self, R_world_tcp: np.ndarray) -> np.ndarray:
        return np.asarray(R_world_tcp @ np.asarray(self.resolved.robot.config.tcp.approach_axis, dtype=float))

    def along_approach(self, T_world_tcp: pin.SE3, distance: float) -> pin.SE3:
        """The TCP pose moved `distance` [m] along its approach axis (negative: back, away from the object)."""
        return self.kin.along_approach(T_world_tcp, distance)

    def with_position(self, T_world_tcp: pin.SE3, xyz: Sequence[float] | np.ndarray) -> pin.SE3:
        return pin.SE3(T_world_tcp.rotation, np.asarray(xyz, dtype=float))

    # --- place ----------------------------------------------------------------------------------------
    def held_grasp(self, name: str) -> tuple[pin.SE3, pin.SE3]:
        """(`T_tcp_object` measured when the grasp closed, the object's world pose then) of a held object."""
        T_now = se3(self.sim.object_pose(name))
        grasped = self.state.grasped_at.get(name)
        picked = self.state.picked_at.get(name)
        T_tcp_obj = pin.SE3(grasped) if grasped is not None else self.tcp_world().actInv(T_now)
        T_picked = pin.SE3(np.asarray(picked, dtype=float)) if picked is not None else T_now
        return T_tcp_obj, T_picked

    def place_request(self, step: Place) -> PlaceRequest:
        """A `place` step's target as plain parameters in the world (`planning.placement`), as its frames stand
        now: `at` / `tcp` through the step's `frame`, a region's box through its own (`region_pose`)."""
        center = size = None
        if step.region is not None:
            center, size = world_box(self.region_pose(step.region), self.resolved.regions[step.region].size)
        return PlaceRequest(
            at=vec3(None if step.at is None else self.point_world(step.at, step.frame)),
            region=step.region,
            region_center=center,
            region_size=size,
            tcp=vec3(None if step.tcp is None else self.point_world(step.tcp, step.frame)),
            yaw=step.yaw,
            clearance=step.clearance,
        )

    def place_setup(self, step: Place, held: str, T_tcp_obj: pin.SE3, T_picked: pin.SE3,
                    world: CollisionWorld | None = None, request: PlaceRequest | None = None) -> PlaceSetup:
        """The place targets of `step` for object `held` held by `T_tcp_obj` and picked at `T_picked`, the
        support looked up in `world` (default: the run's, as it is now); `request`: the step's target in the
        world (default: `place_request`, now)."""
        objects = {**self.resolved.objects, **self._extra_objects}
        return place_setup(world or self.world, held, objects[held], T_tcp_obj, T_picked,
                           request or self.place_request(step), self.T_world_base.translation, self.top_down())

    def place_held(self, step: Place) -> str:
        """The object a `place` step sets down: named, held, or what is between the fingers (a StepError if
        nothing or something else is held)."""
        held = step.object or self.state.held
        between = sorted(self.sim.held_objects())
        if held is None and len(between) == 1:
            held = between[0]  # closed without naming it: what is between the fingers
        if held is None:
            raise StepError("nothing is held: grasp an object first (`grasp: {object: ...}`) or name it in `object`")
        objects = {**self.resolved.objects, **self._extra_objects}
        if held not in objects or held in self._removed_objects:
            raise StepError(f"unknown object '{held}'")
        if held != self.state.held and held not in self.world.attached_objects() and held not in between:
            what = f"'{self.state.held}' is" if self.state.held is not None else "nothing is"
            raise StepError(f"'{held}' is not held ({what} held): grasp it first")
        return held

    def place_function(self, step: Place) -> PlaceFunction:
        """The place alternatives of `step` (its yaws, preferred first) as a function of a look-ahead's state:
        the same targets as `place_plan`, the support looked up in the look-ahead's world; its frames are
        evaluated now (a StepError if one no longer resolves)."""
        objects = {**self.resolved.objects, **self._extra_objects}
        request = self.place_request(step)

        def options(query: PlaceQuery) -> tuple[PlaceOption, ...] | PlaceUnknown:
            held = step.object or query.held
            if held is None or held != query.held or held not in objects or query.T_tcp_object is None:
                # what is held is known only when the gripper closes: the run plans this place then
                return PlaceUnknown("the held object is not known ahead")
            T_picked = query.T_world_object_picked
            if T_picked is None:  # the sequence starts with the object held: as the run measured the grasp
                picked = self.state.picked_at.get(held)
                if picked is None:
                    return PlaceUnknown(f"where '{held}' was picked is not known")
                T_picked = pin.SE3(np.asarray(picked, dtype=float))
            setup = self.place_setup(step, held, query.T_tcp_object, T_picked, query.world, request)
            return place_options(setup, step.approach, query.world.padding)

        return options

    def planned_place(self, step: Place, group: Group) -> tuple[PlacePlan, str] | None:
        """The look-ahead's place (its IK goal above, its yaw) and its explanation, if it still holds: no object
        moved since it planned and its place pose is one of the targets of the grasp the run measured."""
        choice = self.planned()
        if choice is None or choice.q_goal is None or choice.target is None:
            return None
        t0 = time.perf_counter()
        self.sync_world()
        held = self.place_held(step)
        T_tcp_obj, T_picked = self.held_grasp(held)
        setup = self.place_setup(step, held, T_tcp_obj, T_picked)
        for target in setup.targets:
            if same_place(target.T_world_tcp, choice.target):
                touch = touch_zone(self.world.padding, step.approach)
                T_touch = above(target.T_world_tcp, touch) if step.approach - touch > 1e-6 else None
                plan = PlacePlan(held, target, setup.support, np.array(choice.q_goal, dtype=float), T_touch, 1, (),
                                 time.perf_counter() - t0)
                return plan, choice.describe()
        return None

    def place_plan(self, step: Place, group: Group) -> PlacePlan:
        """Where the held object is set down (the support under the target, `planning.placement`) and the first
        of its yaws whose pose above (collision-free IK), descent and release are all feasible."""
        t0 = time.perf_counter()
        self.sync_world()
        held = self.place_held(step)
        T_tcp_obj, T_picked = self.held_grasp(held)
        setup = self.place_setup(step, held, T_tcp_obj, T_picked)
        support = setup.support
        touch = touch_zone(self.world.padding, step.approach)
        tolerance = self.settings(step, group).start_state_max_bounds_error
        rejected: list[str] = []
        for target in setup.targets:
            T_release = target.T_world_tcp
            T_above = above(T_release, step.approach)
            T_touch = above(T_release, touch) if step.approach - touch > 1e-6 else None
            ik = self.solve_ik(T_above, group)
            why = yaw_key(target.yaw)
            if isinstance(ik, IkFailure):
                rejected.append(f"{why}: no IK above the place pose ({ik.message})")
                continue
            try:
                q = ik.q
                if T_touch is not None:
                    path = self.cartesian_to([T_touch], group, step, q_start=q,
                                             start_state_max_bounds_error=tolerance)[0]
                    q = self._full(path.goal, group, q)
                with self.allow_support(held, support):
                    self.cartesian_to([T_release], group, step, q_start=q, start_state_max_bounds_error=tolerance)
            except StepError as exc:
                rejected.append(f"{why}: descent: {exc}")
                continue
            return PlacePlan(held, target, support, ik.q, T_touch, len(rejected) + 1, tuple(rejected),
                             time.perf_counter() - t0)
        where = f"on '{support.name}' (top z {support.z:.3f})" if support is not None else "at the TCP position"
        raise StepError(f"cannot set '{held}' down {where}{setup.hint}: " + "; ".join(rejected))

    def place_descent(self, label: str, plan: PlacePlan, group: Group, step: Place) -> list[MotionResult]:
        """The straight descent of `place`: down to the touch zone, then (the object may touch its support) to the
        release pose."""
        out = []
        if plan.T_touch is not None:
            out.append(self.move_line(label, [plan.T_touch], group, step, step))
        with self.allow_support(plan.held, plan.support):
            out.append(self.move_line(label, [plan.target.T_world_tcp], group, step, step))
        return out

    @contextmanager
    def allow_support(self, held: str, support: Support | None) -> Iterator[None]:
        """The held object may touch the support it is set down on, for the last line of the descent only."""
        name = support.name if support is not None and support.name in self.world.object_names else None
        if name is None or held not in self.world.object_names or self.world.allowed(held, name):
            yield
            return
        self.world.allow(held, name, True)
        try:
            yield
        finally:
            self.world.allow(held, name, False)

    def _full(self, q_group: np.ndarray, group: Group, base: np.ndarray) -> np.ndarray:
        q = np.array(base, dtype=float)
        q[group.q_indices] = q_group
        return q

    # --- look-ahead -----------------------------------------------------------------------------------
    def look_ahead(self, *, pick: Candidates | None = None, lift: float = 0.0) -> SequencePlan | SequenceFailure:
        """Plan the manipulation sequence that starts at the current step, on the simulated state.

        The choices are kept in `state.plan` (by step index) for the steps to execute; with `pick`, the
        current step is a pick and these are its ranked candidates.
        """
        from manipctl.lookahead import lookahead_seed, plan_steps, sequence_stages

        i = self.state.step_index
        # a handler called outside the step loop (no position in the task): only the given pick is planned
        steps = self.resolved.task.steps if i >= 0 else []
        i = max(i, 0)

        # a frame that does not resolve now (an object removed since) ends the sequence: its step fails by name
        def approach_pose(step: Approach) -> pin.SE3 | None:
            try:
                return self.pose_target(step.pose) if step.pose is not None else None
            except StepError:
                return None

        def point(xyz: Sequence[float], frame: str) -> np.ndarray | None:
            try:
                return self.point_world(xyz, frame)
            except StepError:
                return None

        def place(step: Place) -> PlaceFunction | None:
            try:
                return self.place_function(step)
            except StepError:
                return None

        stages = sequence_stages(self.resolved, steps, i, place, approach_pose, point, pick=pick, lift=lift)
        self.sync_world()
        n = self.state.lookaheads.get(i, 0)
        self.state.lookaheads[i] = n + 1
        held = self.state.held
        start = KinState(q=self.q(), held=held)
        t0 = time.perf_counter()
        result = plan_steps(self.kin, stages, start, lookahead_seed(self.seed, i, n))
        self.state.pending_planning_s += time.perf_counter() - t0
        self.state.plan = {}
        self.state.plan_poses = {name: np.asarray(p.xyz, dtype=float) for name, p in self.sim.object_poses().items()}
        if isinstance(result, SequencePlan):
            for choice in result.choices:
                self.state.plan.setdefault(stages.steps[choice.index], choice)
        return result

    @property
    def planned_step(self) -> int:
        """The key of the current step in `state.plan` (0 outside the step loop, as `look_ahead` plans it)."""
        return max(self.state.step_index, 0)

    def planned(self) -> StageChoice | None:
        """The look-ahead's choice for the current step, unless an object moved since it planned."""
        choice = self.state.plan.get(self.planned_step)
        if choice is None:
            return None
        for name, p in self.sim.object_poses().items():
            assumed = self.state.plan_poses.get(name)
            if name == self.state.held or assumed is None:
                continue  # the held object moves with the hand, as planned
            if float(np.linalg.norm(np.asarray(p.xyz) - assumed)) > DIVERGED:
                return None
        return choice

    def plan_here(self) -> StageChoice:
        """The current step's choice: the planned one, else a new look-ahead from here (a StepError if none)."""
        choice = self.planned()
        if choice is not None:
            return choice
        result = self.look_ahead()
        if isinstance(result, SequenceFailure):
            raise StepError(f"no feasible plan from here: {result.message}")
        choice = self.state.plan.get(self.planned_step)
        if choice is None:
            raise StepError("the look-ahead planned nothing for this step")
        return choice

    # --- kinematics -------------------------------------------------------------------------------------
    def ik_options(self, group: str, *, position_only: bool | None = None) -> IkOptions:
        return self.kin.ik_options(group, position_only=position_only)

    def cartesian_ik_options(self, group: str) -> CartesianIkOptions:
        return self.kin.cartesian_ik_options(group)

    def solve_ik(
        self,
        T_world_target: pin.SE3,
        group: Group,
        *,
        seed: str | np.ndarray | None = None,
        position_only: bool | None = None,
        collision_free: bool = True,
    ) -> IkSuccess | IkFailure:
        """IK from the current state (seeded from `seed`, else the current state then home), restarts drawn
        from the run's generator."""
        return self.kin.solve_ik(
            T_world_target, group, self.q(), self.next_seed, seed=seed, position_only=position_only,
            collision_free=collision_free,
        )

    # --- planning and execution -----------------------------------------------------------------------
    def group(self, name: str | None) -> Group:
        return self.robot.group(name or self.resolved.robot.config.arm_group)

    def settings(self, step: MotionOptions | None, group: Group) -> MotionSettings:
        return self.resolved.motion(step, group.name)

    def plan_to(self, q_goal: np.ndarray, group: Group, settings: MotionSettings
                ) -> tuple[JointPath, float, str, tuple[str, ...]]:
        """A collision-free joint path from the current state to `q_goal` (full configuration), and notes (a
        start state clamped onto the joint limits)."""
        q_now = self.q()
        planner = settings.planner
        request = JointPlanRequest(
            start=q_now[group.q_indices],
            goal=np.asarray(q_goal, dtype=float)[group.q_indices],
            planner=planner.type,
            params=planner.params,
            planning_time=settings.planning_time,
            planning_attempts=settings.planning_attempts,
            longest_valid_segment_fraction=settings.longest_valid_segment_fraction,
            start_state_max_bounds_error=settings.start_state_max_bounds_error,
            seed=self.next_seed(),
        )
        start = time.perf_counter()
        result = plan_joint(self.world, group, request, q_base=q_now)
        elapsed = time.perf_counter() - start
        if isinstance(result, PlanFailure):
            raise StepError(f"planning failed: {result.message}")
        return result.path, elapsed, planner.name, _clamp_notes(result.start_clamp)

    def ik_solver(self, group: Group) -> IkSolver:
        """The run's IK solver of a group (kept: it caches its reach and seed table between queries)."""
        solver = self._ik.get(group.name)
        if solver is None:
            solver = IkSolver(self.robot, group)
            self._ik[group.name] = solver
        return solver

    def cartesian_to(
        self,
        waypoints: Sequence[pin.SE3],
        group: Group,
        options: CartesianOptions,
        *,
        avoid_collisions: bool = True,
        q_start: np.ndarray | None = None,
        start_state_max_bounds_error: float = DEFAULT_START_STATE_MAX_BOUNDS_ERROR,
    ) -> tuple[JointPath, float, float, tuple[str, ...]]:
        """A straight-line path through `waypoints` (T_world_tcp) from `q_start` (default: now); returns (path,
        fraction, planning time, notes: a start state clamped onto the joint limits)."""
        start = time.perf_counter()
        settings = LineSettings(options.eef_step, options.jump_threshold, options.min_fraction,
                                start_state_max_bounds_error)
        q0 = self.q() if q_start is None else np.asarray(q_start, dtype=float)
        result = self.kin.line(q0, waypoints, group, settings, avoid_collisions=avoid_collisions)
        elapsed = time.perf_counter() - start
        if isinstance(result, CartesianFailure):
            # the planner's message says how much of the line was feasible; a start-state failure names no line
            at_start = result.reason in (FailureReason.START_OUT_OF_BOUNDS, FailureReason.START_IN_COLLISION)
            raise StepError(f"no Cartesian path: {result.message}" if at_start else result.message)
        return result.path, result.fraction, elapsed, _clamp_notes(result.start_clamp)

    def plan_timed(
        self, q_goal: np.ndarray, group: Group, settings: MotionSettings
    ) -> tuple[JointPath, Trajectory, float, str, tuple[str, ...]]:
        """`plan_to`, then the timed trajectory checked collision-free where its corner blends leave the path
        (the planner checked the rest) and repaired there (`manipctl.planning.repair`); a path that still
        collides is planned again, a few times.

        Returns (path, trajectory, planning time [s], planner, notes: a start state clamped onto the limits)."""
        total = 0.0
        failures: list[str] = []
        for _ in range(TIMED_PLAN_ATTEMPTS):
            path, planning_s, planner, notes = self.plan_to(q_goal, group, settings)
            t0 = time.perf_counter()
            timed = time_collision_free(path, group, settings.velocity_scaling, settings.acceleration_scaling,
                                        sample_checker(self.world, group, self.q(), checked=path.waypoints))
            total += planning_s + time.perf_counter() - t0
            if isinstance(timed, RepairedTrajectory):
                return path, timed.trajectory, total, planner, notes
            if timed.reason != FailureReason.INVALID_PATH:
                raise StepError(f"time parameterization failed: {timed.message}")
            failures.append(timed.message)
        raise StepError(f"planning failed: {len(failures)} plans, each {failures[-1]}")

    def execute(
        self,
        label: str,
        path: JointPath,
        group: Group,
        settings: MotionSettings,
        planning_s: float,
        planner: str,
        fraction: float = 1.0,
        *,
        trajectory: Trajectory | None = None,
        notes: tuple[str, ...] = (),
    ) -> MotionResult:
        """Time-parameterize `path` (unless `trajectory` is its timing already), log it, run it in the
        simulation and record unplanned contacts."""
        traj: Trajectory | TimingFailure
        if trajectory is None:
            t0 = time.perf_counter()
            traj = time_parameterize(path, group, settings.velocity_scaling, settings.acceleration_scaling)
            planning_s += time.perf_counter() - t0
        else:
            traj = trajectory
        if not isinstance(traj, Trajectory):
            raise StepError(f"time parameterization failed: {traj.message}")
        self.check_sim_time(traj.duration, "the trajectory", "raise max_velocity_scaling_factor or --max-sim-time")
        if traj.duration > LONG_TRAJECTORY:
            notes = (*notes, f"warning: this motion lasts {traj.duration:.0f} s of simulated time (velocity scaling "
                             f"{settings.velocity_scaling:g}, acceleration scaling {settings.acceleration_scaling:g}); "
                             "raise max_velocity_scaling_factor for a motion of a few seconds")
        if self.events.on_trajectory is not None:
            self.events.on_trajectory(label, traj, planner, planning_s, fraction)
        outcome = self.sim.execute(traj)
        if isinstance(outcome, ExecutionFailure):
            raise StepError(f"execution failed ({outcome.reason.value}): {outcome.message}")
        self.note_contacts(label, outcome)
        self.state.planning_s += planning_s
        self.state.exec_s += outcome.duration
        return MotionResult(traj, outcome, planning_s, planner, fraction, notes)

    def check_sim_time(self, duration: float, what: str, hint: str) -> None:
        """Refuse to simulate `duration` [s] more when it would take the run past `max_sim_time`."""
        if self.sim.time + duration > self.max_sim_time:
            raise StepError(
                f"{what} lasts {duration:.1f} s and would take the run to {self.sim.time + duration:.1f} s of "
                f"simulated time, past the limit of {self.max_sim_time:g} s: {hint}"
            )

    def note_contacts(self, label: str, outcome: ExecutionResult) -> None:
        """Keep robot-world contacts that no step allowed (the fingers may touch the held / released object)."""
        allowed_objects = {n for n in (self.state.held, self.state.released) if n is not None}
        links = set(self.scene.links)
        fingers = set(self.gripper_links)
        if self.scene.gripper is not None:
            fingers |= {self.scene.body_name(b) for b in self.scene.gripper.jaw_body_ids}
        for event in outcome.contacts:
            pair = (event.body1, event.body2)
            robot_side = [b for b in pair if b in links]
            if len(robot_side) != 1:
                continue
            robot_body = robot_side[0]
            other = pair[1] if pair[0] == robot_body else pair[0]
            if other in allowed_objects and robot_body in fingers:
                continue
            self.state.robot_world_contacts.append((label, robot_body, other, event.max_force))

    def move_joints(self, label: str, q_goal: np.ndarray, group: Group, step: MotionOptions | None) -> MotionResult:
        settings = self.settings(step, group)
        self.sync_world()
        if settings.planner.type == "LIN":
            T_goal = self.tcp_world(q_goal)
            path, fraction, planning_s, notes = self.cartesian_to(
                [T_goal], group, CartesianOptions(min_fraction=1.0),
                start_state_max_bounds_error=settings.start_state_max_bounds_error)
            return self.execute(label, path, group, settings, planning_s, "LIN", fraction, notes=notes)
        path, traj, planning_s, planner, notes = self.plan_timed(q_goal, group, settings)
        return self.execute(label, path, group, settings, planning_s, planner, trajectory=traj, notes=notes)

    def move_pose(
        self,
        label: str,
        T_world_target: pin.SE3,
        group: Group,
        step: MotionOptions | None,
        *,
        seed: str | None = None,
        position_only: bool | None = None,
    ) -> MotionResult:
        """IK to a joint goal (seeded from `seed` / the current state / home), then plan there."""
        settings = self.settings(step, group)
        self.sync_world()
        if settings.planner.type == "LIN":
            path, fraction, planning_s, notes = self.cartesian_to(
                [T_world_target], group, CartesianOptions(min_fraction=1.0),
                start_state_max_bounds_error=settings.start_state_max_bounds_error)
            return self.execute(label, path, group, settings, planning_s, "LIN", fraction, notes=notes)
        t0 = time.perf_counter()
        ik = self.solve_ik(T_world_target, group, seed=seed, position_only=position_only)
        ik_s = time.perf_counter() - t0
        if isinstance(ik, IkFailure):
            raise StepError(ik_failure("IK has no solution", ik.message))
        path, traj, planning_s, planner, notes = self.plan_timed(ik.q, group, settings)
        return self.execute(label, path, group, settings, planning_s + ik_s, planner, trajectory=traj, notes=notes)

    def move_line(
        self,
        label: str,
        waypoints: Sequence[pin.SE3],
        group: Group,
        step: MotionOptions,
        options: CartesianOptions,
        *,
        avoid_collisions: bool = True,
    ) -> MotionResult:
        settings = self.settings(step, group)
        self.sync_world()
        path, fraction, planning_s, notes = self.cartesian_to(
            waypoints, group, options, avoid_collisions=avoid_collisions,
            start_state_max_bounds_error=settings.start_state_max_bounds_error)
        return self.execute(label, path, group, settings, planning_s, "cartesian", fraction, notes=notes)

    # --- gripper and attachments --------------------------------------------------------------------------
    def allow_fingers(self, name: str, allowed: bool = True) -> None:
        for link in self.gripper_links:
            self.world.allow(name, link, allowed)

    def attach(self, name: str) -> None:
        """Attach a grasped object; whatever it rests on may touch it until the next motion is done."""
        cfg = self.resolved.robot.config
        q = self.q()
        self.sync_world()
        self.world.attach(name, cfg.tcp.link, q, touch_links=self.gripper_links)
        self.state.held = name
        T_world_obj = se3(self.sim.object_pose(name))
        self.state.grasped_at[name] = np.asarray(self.tcp_world().actInv(T_world_obj).homogeneous)
        self.state.picked_at[name] = np.asarray(T_world_obj.homogeneous)
        for pair in self.world.check(q).pairs:
            if name in (pair.a, pair.b):
                other = pair.b if pair.a == name else pair.a
                self.world.allow(name, other, True)
                self.state.supports.append((name, other))

    def forbid_supports(self) -> None:
        """End the allowance of `attach`: the held object must not touch its former support any more."""
        for a, b in self.state.supports:
            self.world.allow(a, b, False)
        self.state.supports.clear()

    def detach(self, name: str) -> None:
        if name in self.world.attached_objects():
            self.world.detach(name, self.q())
        if self.state.held == name:
            self.state.held = None

    def add_object(self, name: str, obj: SceneObject) -> None:
        """Add an object to the collision world and rebuild the simulation around the current state.

        Its pose frame is evaluated now (a frame on a link or a free object where that is at this step).
        """
        obj = in_world_frame(obj, object_world_pose(obj, self.frame_pose(obj.pose.frame), self.top_down))
        self.world.add_object(name, obj, base_dir=self.resolved.path.resolve().parent)
        self._removed_objects.discard(name)
        self._extra_objects[name] = obj
        self._rebuild_sim()

    def remove_object(self, name: str) -> None:
        if name in self.world.attached_objects():
            self.detach(name)
        self.world.remove_object(name)
        self._removed_objects.add(name)
        self._extra_objects.pop(name, None)
        self._rebuild_sim()

    def _sim_objects(self) -> dict[str, SceneObject]:
        objects = {**self.resolved.task.objects, **self._extra_objects}
        return {n: o for n, o in objects.items() if n not in self._removed_objects}

    def _rebuild_sim(self) -> None:
        """A new simulation with the current object set; robot and objects keep their simulated poses."""
        q = self.q()
        poses = self.sim.object_poses()
        time_now = self.sim.time
        width = self.sim.gripper_width()
        world = self.resolved.world.model_copy(
            update={"objects": {n: o for n, o in self.resolved.world.objects.items() if n not in self._removed_objects}}
        )
        self.scene = build_scene(
            self.resolved.robot,
            world,
            self._sim_objects(),
            dict(self.resolved.cameras),
            frames=dict(self.resolved.frames),
            joint_names=self.robot.joint_names,
            task_dir=self.resolved.path.resolve().parent,
        )
        self.sim = Session(self.scene)
        self.sim.reset(q)
        self.sim.data.time = time_now
        for name, pose in poses.items():
            if name in self.scene.objects:
                self.sim.set_object_pose(name, pose)
        if width is not None:
            self.sim.move_gripper(width)

    def object_pose(self, name: str) -> RigidPose:
        """The simulated pose of a free object, or the fixed pose of a static one."""
        poses = self.sim.object_poses()
        if name in poses:
            return poses[name]
        if name in self._extra_objects:
            return rigid(object_world_pose(self._extra_objects[name], pin.SE3.Identity(), self.top_down))
        return rigid(self._start_poses[name])

    # --- conditions ------------------------------------------------------------------------------------
    def held_check(self, obj: str) -> tuple[bool, str]:
        """The `held` condition: both jaws touch `obj` and it has not slipped in the hand since it was attached.

        The detail reports the grip force, the slip since the grasp and the weight the fingers carry (as a mass).
        """
        if self.sim.scene.gripper is None or obj not in self.sim.scene.objects:
            return False, "not held"
        state = measure_hold(self.sim, obj, self.tcp_world())
        if not state.held:
            return False, "not held"
        detail = f"held: grip force {state.grip_force:.1f} N, estimated mass {state.mass_estimate * 1e3:.0f} g"
        reference = self.state.grasped_at.get(obj)
        if reference is None:
            return True, detail
        T_ref = HoldState(True, reference, 0.0, 0.0)
        moved, _ = slip(T_ref, state)
        if moved > HELD_SLIP_TOLERANCE:
            return False, (
                f"slipped {moved * 1e3:.1f} mm in the hand since the grasp (grip force {state.grip_force:.1f} N)"
            )
        return True, f"{detail}, slip {moved * 1e3:.1f} mm since the grasp"

    def evaluate(self, cond: Condition) -> tuple[bool, str]:
        """Whether `cond` holds on the simulated world now, and what was measured."""
        p = cond.predicate
        if p == "robot_at":
            assert cond.robot_at is not None
            target = self.robot.named_configuration(cond.robot_at, self.q())
            state = self.resolved.robot.named_states[cond.robot_at]
            idx = [self.robot.joint_index(j) for j in state.joints]
            err = float(np.max(np.abs(self.q()[idx] - target[idx])))
            return err <= cond.angle_tolerance, f"max joint error {err:.4f} rad"
        assert cond.object is not None
        pose = self.object_pose(cond.object)
        xyz = np.asarray(pose.xyz, dtype=float)
        start = self.state.initial_poses.get(cond.object, pose)
        if p == "in_region":
            assert cond.in_region is not None
            region = self.resolved.regions[cond.in_region]
            inside = in_box(xyz, self.region_pose(cond.in_region), region.size)
            return inside, f"{cond.object} at {_fmt(xyz)}"
        if p == "lifted":
            assert cond.lifted is not None and start is not None
            dz = float(xyz[2] - start.xyz[2])
            return dz >= cond.lifted, f"lifted {dz:.3f} m"
        if p == "held":
            held, detail = self.held_check(cond.object)
            return held == cond.held, detail
        if p == "near":
            assert cond.near is not None
            d = float(np.linalg.norm(xyz - self.point_world(cond.near, cond.frame)))
            return d <= cond.tolerance, f"{d:.4f} m away"
        if p == "unmoved":
            assert start is not None
            d = float(np.linalg.norm(xyz - np.asarray(start.xyz)))
            return (d <= cond.tolerance) == bool(cond.unmoved), f"moved {d:.4f} m"
        R = se3(pose).rotation
        angle = math.acos(max(-1.0, min(1.0, float(R[2, 2]))))
        return (angle <= cond.angle_tolerance) == bool(cond.upright), f"tilted {angle:.3f} rad"


def _clamp_notes(clamps: Sequence[JointClamp]) -> tuple[str, ...]:
    """The step-message note of a start state clamped onto the joint limits (none when nothing moved)."""
    if not clamps:
        return ()
    return ("start state clamped onto the joint limits: " + ", ".join(c.describe() for c in clamps),)


def _fmt(v: np.ndarray) -> str:
    return "(" + ", ".join(f"{x:.3f}" for x in v) + ")"


Direction = Literal["up", "back"]
