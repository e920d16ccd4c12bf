"""`manipctl validate --deep`: a kinematic dry run of a task file, before anything moves.

The robot model and the collision world of the run are built (the simulation is not), then the steps are
walked in order and every motion that can be judged without simulating is checked:

- `move` to a named state or a joint goal: within the joint limits and collision-free;
- `move` to a pose in a fixed frame (world, robot base, a task frame, an object at its initial pose): a
  collision-free IK solution with the step's solver settings (the group's kinematics config, `position_only`,
  `ik_seed`);
- `approach` from a known configuration: the sequence it starts (descend, grasp, retreat, place, release...)
  planned ahead with the run's own look-ahead (`manipctl.lookahead`, `manipctl.planning.sequence`), on the
  dry run's state and with the run's generator seed, so that it makes the run's choices; the steps it
  planned take its end states. Without a feasible plan the stepwise checks below say where it fails, else
  the approach reports the look-ahead's reasons;
- `approach` to an object at its initial pose otherwise: a collision-free IK solution of one of the pre-grasp
  poses (the fingers may touch the object, as in a run);
- straight lines (`cartesian`, `descend`, `retreat`, `move_relative`, the Pilz `LIN` planner) that start from a
  known configuration: reach their `min_fraction`; a `descend` to an object from an unknown configuration
  still needs a collision-free IK solution of the grasp pose, and absolute `cartesian` waypoints one each.

The known configuration: the run starts at the robot's home state with the gripper open. After a move to a
named state, a joint goal or a solved pose target the group's joints are known; after a motion whose end
depends on the simulation (placing a held object, `pick`) or on an earlier unchecked step they are not, and
checks relative to the current state are skipped, not guessed. The gripper joints keep a best guess when a
grasp closes them on an object.

Objects stay at their initial poses until the robot takes them (`grasp` of the object, `attach`, `pick`); from
then on their pose comes from the simulation, so they leave the dry run's collision world. That can only make
later checks more lenient, never report a collision the run will not meet. `allow_collision`, `add_object`
and `remove_object` edit the world as in a run.

Targets, IK and straight lines are `manipctl.planning.sequence.Kinematics`, the code `RunContext` uses (named
orientations, grasp yaws, grasp offsets, the same iteration budget instead of a wall-clock IK timeout), and
IK draws its seeds from a Generator seeded with the task's seed in the order of a run: the same file gives
the same answers on any machine. This module imports pinocchio and coal, so it sits above the planners and is
imported only for `--deep`: `validate_deep` runs `manipctl.spec.validate`'s checks of every file, then the dry
run of each task that passed them.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal

import numpy as np
import pinocchio as pin

from manipctl.lookahead import lookahead_seed, plan_steps, sequence_stages
from manipctl.planning.cartesian import CartesianFailure, CartesianResult
from manipctl.planning.collision import OVERLAP_DEPTH, CollisionWorld, overlap_message
from manipctl.planning.placement import PlaceRequest, above, place_setup, touch_zone, vec3, world_box
from manipctl.planning.sequence import (
    Kinematics,
    KinState,
    LineSettings,
    PlaceFunction,
    PlaceOption,
    PlaceQuery,
    PlaceUnknown,
    SequencePlan,
    StageChoice,
    place_options,
)
from manipctl.planning.targets import (
    base_pose,
    frame_world,
    in_world_frame,
    object_world_pose,
    offset_pose,
    pose_target,
    start_poses,
)
from manipctl.resolve import ResolvedTask, resolve_task
from manipctl.robot.kinematics import IkFailure, IkSolver, IkSuccess
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.description import RobotDescription
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath, format_path
from manipctl.spec.frames import AnchorKind
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.poses import Pose
from manipctl.spec.scene import SceneObject
from manipctl.spec.steps.add_object import AddObject
from manipctl.spec.steps.allow_collision import AllowCollision
from manipctl.spec.steps.approach import Approach
from manipctl.spec.steps.attach import Attach
from manipctl.spec.steps.base import CartesianOptions, GraspGeometry, MotionOptions
from manipctl.spec.steps.cartesian import Cartesian
from manipctl.spec.steps.descend import Descend
from manipctl.spec.steps.grasp import Grasp
from manipctl.spec.steps.gripper import Gripper
from manipctl.spec.steps.move import Move
from manipctl.spec.steps.move_relative import MoveRelative
from manipctl.spec.steps.pick import Pick
from manipctl.spec.steps.place import Place
from manipctl.spec.steps.release import Release
from manipctl.spec.steps.remove_object import RemoveObject
from manipctl.spec.steps.retreat import Retreat
from manipctl.spec.validate import Report, inspect_file, validate_paths

FloatArray = np.ndarray

ROTATION_STEP = 0.05
"""`cartesian_path`'s default rotation step [rad] (the run leaves it at the default): used only to tell which
waypoint a Cartesian path stopped before."""


CheckStatus = Literal["passed", "failed", "skipped"]


@dataclass(frozen=True)
class Finding:
    """One problem the dry run found: where in the task file, and what."""

    path: FieldPath
    message: str


@dataclass(frozen=True)
class Check:
    """One check the dry run made (or skipped), for reports and tests: `steps[3].move`, `ik`, `passed`."""

    at: str
    check: str
    """`start`, `joint_goal`, `ik` (a collision-free IK solution), `line` (a Cartesian path), or why it was skipped."""
    status: CheckStatus


@dataclass(frozen=True)
class DryRunReport:
    """What a dry run found, and every check it made or skipped, in step order."""

    findings: tuple[Finding, ...]
    checks: tuple[Check, ...]
    choices: tuple[tuple[str, str], ...] = ()
    """(step, alternative) for every choice a look-ahead made, e.g. (`steps[2].approach`, `yaw 1.571`)."""


class DeepSession:
    """What the deep checks of several files share in one `validate` call: robot models and IK solvers.

    Building a robot model costs ~10 ms for the Panda and ~1.4 s for the SO-101 (its 16 MB of meshes), a
    "trac" seed database ~60 ms; neither depends on the task, and IK answers do not depend on call order.
    """

    def __init__(self) -> None:
        self._models: dict[tuple[Path, Path], tuple[RobotDescription, RobotModel]] = {}
        self._solvers: dict[tuple[int, str], IkSolver] = {}

    def model(self, description: RobotDescription) -> RobotModel:
        key = (description.directory, description.urdf_path)
        cached = self._models.get(key)
        if cached is None or cached[0] is not description:
            cached = (description, RobotModel(description))
            self._models[key] = cached
        return cached[1]

    def solver(self, model: RobotModel, group: Group) -> IkSolver:
        key = (id(model), group.name)
        solver = self._solvers.get(key)
        if solver is None:
            solver = IkSolver(model, group)
            self._solvers[key] = solver
        return solver

    def check(self, path: Path, loaded: LoadedYaml | None = None) -> list[Diagnostic]:
        """The deep diagnostics of a task file that passed the schema and semantic checks."""
        loaded = loaded if loaded is not None else load_file(path)
        report = dry_run(resolve_task(path), self)
        return [loaded.diagnostic(f.path, f.message) for f in report.findings]


def check_file_deep(path: Path, session: DeepSession, warnings: list[Diagnostic] | None = None) -> list[Diagnostic]:
    """`validate --deep` of one file: the checks of `manipctl.spec.validate`, then the dry run of a task that
    passed them. `warnings`, when given, receives the file's warnings."""
    checked = inspect_file(path, warnings=warnings)
    if checked.valid_task is None:
        return checked.diagnostics
    try:
        return session.check(path, checked.valid_task)
    except DiagnosticError as exc:
        return list(exc.diagnostics)


def validate_deep(paths: Sequence[Path]) -> Report:
    """`manipctl validate --deep`: every file checked, valid tasks dry-run, robot models shared between files."""
    session = DeepSession()
    return validate_paths(paths, lambda path, warnings: check_file_deep(path, session, warnings))


def check_task(path: Path, session: DeepSession | None = None) -> list[Diagnostic]:
    """`manipctl validate --deep` of one valid task file (a fresh session unless one is given)."""
    return (session or DeepSession()).check(path)


def dry_run(resolved: ResolvedTask, session: DeepSession | None = None) -> DryRunReport:
    """Walk the steps of a resolved task without simulating: every problem found and every check made."""
    run = _DryRun(resolved, session or DeepSession())
    run.run()
    return DryRunReport(tuple(run.findings), tuple(run.checks), tuple(run.choices))


def _fmt(v: FloatArray) -> str:
    return "(" + ", ".join(f"{float(x):.3f}" for x in v) + ")"


class _DryRun:
    """One dry run: the collision world and the known configuration, advanced step by step."""

    def __init__(self, resolved: ResolvedTask, session: DeepSession) -> None:
        self.resolved = resolved
        self.session = session
        self.findings: list[Finding] = []
        self.checks: list[Check] = []
        self.at: FieldPath = ()
        """The step being checked."""
        self.robot = session.model(resolved.robot)
        cfg = resolved.robot.config
        self.cfg = cfg
        self.T_world_base = base_pose(resolved.world.robot_base, resolved.frames)
        self.world = CollisionWorld(self.robot, padding=cfg.collision_padding, T_world_base=self.T_world_base)
        self.kin = Kinematics(
            self.robot, self.world, cfg, self.T_world_base, resolved.kinematics,
            lambda group: session.solver(self.robot, group),
        )
        """Targets, IK and lines: the run's code (`RunContext.kin`), on the dry run's world and state."""
        self.planned: dict[int, StageChoice] = {}
        """The look-ahead's choices by step index (as a run keeps them in `RunState.plan`)."""
        self.choices: list[tuple[str, str]] = []
        """(step, what the look-ahead chose there) for reports and tests."""
        # as in a run: the seed of every IK query and plan is drawn from one Generator seeded by the task
        self.rng = np.random.default_rng(resolved.task.seed)
        # IK queries a run does not make (reachability of a LIN goal, say) draw from their own Generator,
        # so that they do not shift the run's sequence
        self.side_rng = np.random.default_rng(np.random.SeedSequence(resolved.task.seed).spawn(1)[0])
        q = self.robot.neutral()
        if cfg.gripper is not None and cfg.gripper.open_state in resolved.robot.named_states:
            q = self.robot.named_configuration(cfg.gripper.open_state, q)
        self.q: FloatArray = q
        self.known = np.ones(self.robot.nq, dtype=bool)
        """Which joints of `q` are statically known (the others hold a guess)."""
        self.lost: set[str] = set()
        """Objects whose pose now comes from the simulation: no longer in the dry run's world."""
        self.held: str | None = None
        self.held_grasps: dict[str, tuple[pin.SE3, pin.SE3, FloatArray | None]] = {}
        """(T_tcp_object, T_world_object, hull points) of objects grasped at a known configuration."""
        self.initial_poses: dict[str, pin.SE3] = {}
        self.added: dict[str, SceneObject] = {}
        """Objects added by `add_object` steps so far."""
        self.links = frozenset({*resolved.robot.links, "tcp"})
        self.finger_q: np.ndarray = (
            self.robot.group(cfg.gripper.group).q_indices if cfg.gripper is not None else np.zeros(0, dtype=int)
        )

    # --- bookkeeping ----------------------------------------------------------------------------------------
    def error(self, path: FieldPath, message: str) -> None:
        self.findings.append(Finding(path, message))

    def record(self, check: str, ok: bool | None) -> None:
        status: CheckStatus = "skipped" if ok is None else "passed" if ok else "failed"
        self.checks.append(Check(format_path(self.at), check, status))

    def skip(self, group: Group, why: str) -> None:
        """Nothing to check statically: the group's joints are unknown after this step."""
        self.record(why, None)
        self.forget(group)

    def draw(self) -> int:
        """A seed for one planning query, as `RunContext.next_seed` draws it."""
        return int(self.rng.integers(0, 2**31 - 1))

    def arm_known(self, group: Group) -> bool:
        return bool(np.all(self.known[group.q_indices]))

    def forget(self, group: Group) -> None:
        self.known[group.q_indices] = False

    def lose(self, name: str) -> None:
        """Object `name` now moves with the simulation: take it out of the checks."""
        if name in self.lost or name not in self.world.object_names:
            return
        self.world.remove_object(name)
        self.lost.add(name)

    # --- the world ------------------------------------------------------------------------------------------
    def build_world(self) -> bool:
        base_dir = self.resolved.path.resolve().parent
        ok = True
        objects = self.resolved.collision_objects()
        # where the objects start, their frames resolved as the run resolves them
        starts = start_poses(
            objects,
            self.resolved.frames,
            self.links,
            lambda link: self.T_world_base * self.robot.fk(self.q, None if link == "tcp" else link),
            self.top_down,
        )
        for name, obj in objects.items():
            try:
                self.world.add_object(name, in_world_frame(obj, starts[name]), base_dir=base_dir)
            except ValueError as exc:
                where: FieldPath = ("objects", name, "pose") if name in self.resolved.task.objects else ("world",)
                self.error(where, f"object '{name}' cannot be placed in the collision world: {exc}")
                ok = False
                continue
            self.initial_poses[name] = self.world.object_pose(name)
        for a, b, depth in self.world.object_overlaps(OVERLAP_DEPTH):  # as the start of a run refuses them
            self.error(("objects", a, "pose") if a in self.resolved.task.objects else ("world",),
                       overlap_message(a, b, depth))
            ok = False
        return ok

    def collision_path(self, pairs: Sequence[tuple[str, str]]) -> FieldPath:
        """Where to point for a collision of the start configuration: a task object, else the world / robot."""
        for a, b in pairs:
            for name in (a, b):
                if name in self.resolved.task.objects:
                    return ("objects", name, "pose")
        if any(a in self.world.object_names or b in self.world.object_names for a, b in pairs):
            return ("world",)
        return ("robot",)

    # --- frames and targets (as RunContext computes them) -----------------------------------------------------
    def frame_known(self, frame: str) -> bool:
        """Whether the pose of robot frame `frame` is statically known (every joint that moves it is known)."""
        model = self.robot.model
        joint = int(model.frames[self.robot.frame_id(frame)].parentJoint)
        while joint > 0:
            j = model.joints[joint]
            if j.nq > 0 and not bool(np.all(self.known[j.idx_q : j.idx_q + j.nq])):
                return False
            joint = int(model.parents[joint])
        return True

    def tcp_world(self, q: FloatArray | None = None) -> pin.SE3:
        return self.T_world_base * self.robot.fk(self.q if q is None else q)

    def top_down(self, yaw: float = 0.0) -> FloatArray:
        return self.kin.top_down(yaw)

    def frame_pose(self, frame: str) -> pin.SE3 | None:
        """`T_world_frame` (as RunContext.frame_pose), or None when it is not statically known (a moving link,
        an object taken by the simulation)."""
        objects = {**self.resolved.objects, **self.added}
        return frame_world(frame, self.resolved.frames, objects, self.links, self.anchor_pose, self.top_down,
                           anchors=objects)

    def anchor_pose(self, name: str, kind: AnchorKind) -> pin.SE3 | None:
        if kind == "world":
            return pin.SE3.Identity()
        if kind == "object":
            return None if name in self.lost or name not in self.initial_poses else self.initial_poses[name]
        if not self.frame_known(name):
            return None
        return self.T_world_base * self.robot.fk(self.q, None if name == "tcp" else name)

    def point_world(self, xyz: Sequence[float], frame: str) -> FloatArray | None:
        """A point given in `frame`, in the world (RunContext.point_world), None if the frame is not known."""
        T = self.frame_pose(frame)
        return None if T is None else np.asarray(T.act(np.asarray(xyz, dtype=float)), dtype=float)

    def pose_target(self, pose: Pose, default: FloatArray | None = None) -> pin.SE3 | None:
        """`T_world_tcp` of a file-format pose (RunContext.pose_target), None if its frame is not known."""
        T_frame = self.frame_pose(pose.frame)
        return None if T_frame is None else pose_target(pose, T_frame, self.top_down, default)

    def offset_tcp(
        self,
        translation: Sequence[float],
        rotation_rpy: Sequence[float],
        frame: Literal["tcp", "world"],
        T_now: pin.SE3,
    ) -> pin.SE3:
        """RunContext.offset_tcp in the TCP's or the world's axes."""
        return self.kin.offset_tcp(T_now, translation, rotation_rpy, frame)

    def offset_in(
        self, translation: Sequence[float], rotation_rpy: Sequence[float], frame: str, T_now: pin.SE3
    ) -> pin.SE3 | None:
        """RunContext.offset_tcp in the axes of any frame; None when the frame is not statically known."""
        if frame in ("tcp", "world"):
            return self.offset_tcp(translation, rotation_rpy, "tcp" if frame == "tcp" else "world", T_now)
        T_frame = self.frame_pose(frame)
        return None if T_frame is None else offset_pose(T_now, translation, rotation_rpy, T_frame.rotation)

    def along_approach(self, T_world_tcp: pin.SE3, distance: float) -> pin.SE3:
        return self.kin.along_approach(T_world_tcp, distance)

    def grasp_candidates(self, name: str, geometry: GraspGeometry) -> list[pin.SE3] | None:
        """Top-down grasps of an object at its initial pose, closest yaw to the current TCP first (as a run)."""
        if name in self.lost or name not in self.initial_poses:
            return None
        return self.kin.grasp_candidates(
            self.resolved.objects[name], self.initial_poses[name], geometry, self.tcp_world().rotation
        )

    # --- kinematics -----------------------------------------------------------------------------------------
    def valid(self, q: FloatArray) -> bool:
        return self.kin.valid(q)

    def side_draw(self) -> int:
        return int(self.side_rng.integers(0, 2**31 - 1))

    def solve_ik(
        self,
        T_world: pin.SE3,
        group: Group,
        *,
        seed: str | None = None,
        position_only: bool | None = None,
        side: bool = False,
    ) -> IkSuccess | IkFailure:
        """RunContext.solve_ik: seeded from `seed`, else the current state then home; collision-free."""
        draw = self.side_draw if side else self.draw
        return self.kin.solve_ik(T_world, group, self.q, draw, seed=seed, position_only=position_only)

    def ik_message(self, result: IkFailure) -> str:
        return self.kin.ik_message(result)

    def line(
        self, targets: Sequence[pin.SE3], group: Group, options: CartesianOptions, avoid_collisions: bool = True
    ) -> CartesianResult:
        """RunContext.cartesian_to from the known configuration (targets are T_world_tcp)."""
        settings = LineSettings(options.eef_step, options.jump_threshold, options.min_fraction)
        return self.kin.line(self.q, targets, group, settings, avoid_collisions=avoid_collisions)

    # --- look-ahead (RunContext.look_ahead) --------------------------------------------------------------
    def place_request(self, step: Place) -> PlaceRequest | None:
        """RunContext.place_request: the step's target as plain parameters in the world, through its frames
        (None: one of them moves before the dry run gets there)."""
        center = size = None
        if step.region is not None:
            region = self.resolved.regions[step.region]
            T_frame = self.frame_pose(region.frame)
            if T_frame is None:
                return None
            T_region = pin.SE3(T_frame.rotation, T_frame.act(np.asarray(region.center, dtype=float)))
            center, size = world_box(T_region, region.size)
        point = step.at if step.at is not None else step.tcp
        world = self.point_world(point, step.frame) if point is not None else None
        if point is not None and world is None:
            return None
        return PlaceRequest(
            at=vec3(world) if step.at is not None else None,
            region=step.region,
            region_center=center,
            region_size=size,
            tcp=vec3(world) if step.tcp is not None else None,
            yaw=step.yaw,
            clearance=step.clearance,
        )

    def place_function(self, step: Place) -> PlaceFunction | None:
        """RunContext.place_function: the place alternatives of `step` for a look-ahead's state (None: its point
        is in a frame that moves before the dry run gets there)."""
        request = self.place_request(step)
        if request is None:
            return None

        def options(query: PlaceQuery) -> tuple[PlaceOption, ...] | PlaceUnknown:
            held = step.object or query.held
            if held is None or held != query.held or held not in self.resolved.objects or query.T_tcp_object is None:
                return PlaceUnknown("the held object is not known ahead")
            T_picked = query.T_world_object_picked
            if T_picked is None:
                grasp = self.held_grasps.get(held)
                if grasp is None:
                    return PlaceUnknown(f"where '{held}' was picked is not known")
                T_picked = grasp[1]
            setup = place_setup(query.world, held, self.resolved.objects[held], query.T_tcp_object, T_picked,
                                request, self.T_world_base.translation, self.top_down())
            return place_options(setup, step.approach, query.world.padding)

        return options

    def look_ahead(self, index: int) -> SequencePlan | str:
        """The run's look-ahead of the sequence starting at step `index`, on the dry run's state."""

        def approach_pose(step: Approach) -> pin.SE3 | None:
            return self.pose_target(step.pose) if step.pose is not None else None

        stages = sequence_stages(
            self.resolved, self.resolved.task.steps, index, self.place_function, approach_pose, self.point_world
        )
        start = KinState(q=self.q.copy(), held=self.held)
        result = plan_steps(self.kin, stages, start, lookahead_seed(self.resolved.task.seed, index, 0))
        self.planned = {}
        if not isinstance(result, SequencePlan):
            return result.message
        for choice in result.choices:
            self.planned.setdefault(stages.steps[choice.index], choice)
        return result

    def adopt(self, index: int, group: Group) -> bool:
        """A step the look-ahead planned: its end state is the planned one (True), or not planned (False)."""
        choice = self.planned.get(index)
        if choice is None:
            return False
        self.record("sequence", True)
        self.q = self.q.copy()
        self.q[group.q_indices] = choice.q[group.q_indices]
        self.known[group.q_indices] = True
        return True

    def follow(
        self,
        targets: Sequence[pin.SE3],
        group: Group,
        options: CartesianOptions,
        at: FieldPath,
        avoid_collisions: bool = True,
    ) -> CartesianResult | None:
        """A straight-line motion from the known configuration: checked and followed (None: not checkable)."""
        if not self.arm_known(group):
            self.skip(group, "line from an unknown configuration")
            return None
        result = self.line(targets, group, options, avoid_collisions)
        self.record("line", not isinstance(result, CartesianFailure))
        if isinstance(result, CartesianFailure):
            self.error(at, result.message)
            self.forget(group)
            return result
        self.q = self.q.copy()
        self.q[group.q_indices] = result.path.goal
        return result

    # --- motions --------------------------------------------------------------------------------------------
    def move_pose(
        self,
        T_world: pin.SE3,
        group: Group,
        step: MotionOptions,
        *,
        seed: str | None = None,
        position_only: bool | None = None,
    ) -> str | None:
        """RunContext.move_pose without planning: the error message, or None (the configuration moves on)."""
        if self.resolved.motion(step, group.name).planner.type == "LIN":
            if self.arm_known(group):
                result = self.line([T_world], group, CartesianOptions(min_fraction=1.0))
                self.record("line", not isinstance(result, CartesianFailure))
                if isinstance(result, CartesianFailure):
                    self.forget(group)
                    return result.message
                self.q = self.q.copy()
                self.q[group.q_indices] = result.path.goal
                return None
            # from an unknown start, the goal must at least be reachable
            ik = self.solve_ik(T_world, group, seed=seed, position_only=position_only, side=True)
            self.record("ik", isinstance(ik, IkSuccess))
            self.forget(group)
            return None if isinstance(ik, IkSuccess) else self.ik_message(ik)
        ik = self.solve_ik(T_world, group, seed=seed, position_only=position_only)
        self.record("ik", isinstance(ik, IkSuccess))
        if isinstance(ik, IkFailure):
            self.forget(group)
            return self.ik_message(ik)
        self.draw()  # the joint-space plan's seed
        self.q = np.array(ik.q, dtype=float)
        self.known[group.q_indices] = True
        return None

    def move_joints(
        self, q_goal: FloatArray, joints: Sequence[int], group: Group, step: MotionOptions, what: str
    ) -> str | None:
        """A joint goal (named state or values): within limits and collision-free; then the plan's draw."""
        message: str | None = None
        if not group.within_limits(q_goal[group.q_indices]):
            message = f"{what} is outside the joint limits"
        else:
            report = self.world.check(q_goal)
            if report.in_collision:
                message = f"{what} is {report.describe()}"
        if message is None and self.resolved.motion(step, group.name).planner.type == "LIN":
            if self.arm_known(group):
                result = self.line([self.tcp_world(q_goal)], group, CartesianOptions(min_fraction=1.0))
                self.record("line", not isinstance(result, CartesianFailure))
                if isinstance(result, CartesianFailure):
                    message = result.message
        elif message is None:
            self.draw()
        self.record("joint_goal", message is None)
        self.q = np.array(q_goal, dtype=float)
        self.known[list(joints)] = message is None
        return message

    # --- steps ----------------------------------------------------------------------------------------------
    def run(self) -> list[Finding]:
        if not self.build_world():
            return self.findings
        start = self.world.check(self.q)
        self.record("start", not start.in_collision)
        if start.in_collision:
            gripper = self.cfg.gripper
            hand = f", gripper '{gripper.open_state}'" if gripper is not None else ""
            self.error(
                self.collision_path([(p.a, p.b) for p in start.pairs]),
                f"the start configuration (home '{self.cfg.home}'{hand}) is {start.describe()}",
            )
            return self.findings
        for i, entry in enumerate(self.resolved.task.steps):
            self.at = ("steps", i, entry.kind)
            self.step(self.at, entry.body)
        return self.findings

    def group_of(self, body: MotionOptions) -> Group:
        return self.robot.group(body.group or self.cfg.arm_group)

    def step(self, at: FieldPath, body: object) -> None:
        if isinstance(body, Move):
            self.move(at, body)
        elif isinstance(body, MoveRelative):
            self.move_relative(at, body)
        elif isinstance(body, Cartesian):
            self.cartesian(at, body)
        elif isinstance(body, Approach):
            self.approach(at, body)
        elif isinstance(body, Descend):
            self.descend(at, body)
        elif isinstance(body, Retreat):
            self.retreat(at, body)
        elif isinstance(body, Place):
            self.place(at, body)
        elif isinstance(body, Grasp):
            self.grasp(body)
        elif isinstance(body, Release):
            self.release(body)
        elif isinstance(body, Gripper):
            self.gripper(body)
        elif isinstance(body, Attach):
            self.lose(body.object)
        elif isinstance(body, AllowCollision):
            self.allow_collision(at, body)
        elif isinstance(body, AddObject):
            self.add_object(at, body)
        elif isinstance(body, RemoveObject):
            self.lose(body.object)
        elif isinstance(body, Pick):
            self.pick(body)
        # detach, wait, check, detect_grasps: the arm holds still and nothing statically known changes

    def move(self, at: FieldPath, body: Move) -> None:
        group = self.group_of(body)
        if body.named is not None:
            q_goal = self.robot.named_configuration(body.named, self.q)
            joints = [
                self.robot.model.joints[self.robot.model.getJointId(j)].idx_q
                for j in self.resolved.robot.named_states[body.named].joints
            ]
            message = self.move_joints(q_goal, joints, group, body, f"named state '{body.named}'")
            if message is not None:
                self.error((*at, "named"), message)
            return
        if body.joints is not None:
            values = (
                body.joints if isinstance(body.joints, dict) else dict(zip(group.joint_names, body.joints, strict=True))
            )
            q_goal = self.robot.configuration(values, self.q)
            joints = [self.robot.model.joints[self.robot.model.getJointId(j)].idx_q for j in values]
            message = self.move_joints(q_goal, joints, group, body, "the joint goal")
            if message is not None:
                self.error((*at, "joints"), message)
            return
        assert body.pose is not None
        if body.tcp is not None:
            # the run refuses it (RunContext has no IK for other frames yet)
            self.error((*at, "tcp"), "moving a frame other than the TCP to a pose is not supported yet: drop `tcp`")
            self.forget(group)
            return
        T = self.pose_target(body.pose)
        if T is None:
            self.skip(group, "pose in a moving frame")
            return
        message = self.move_pose(T, group, body, seed=body.ik_seed, position_only=body.position_only)
        if message is not None:
            self.error((*at, "pose"), message)

    def move_relative(self, at: FieldPath, body: MoveRelative) -> None:
        group = self.group_of(body)
        key = "translation" if any(body.translation) else "rotation"
        if not self.arm_known(group):
            self.skip(group, "offset from an unknown configuration")
            return
        T_goal = self.offset_tcp(body.translation, body.rotation, body.frame, self.tcp_world())
        if body.cartesian:
            self.follow([T_goal], group, body, (*at, key))
            return
        message = self.move_pose(T_goal, group, body)
        if message is not None:
            self.error((*at, key), message)

    def cartesian(self, at: FieldPath, body: Cartesian) -> None:
        group = self.group_of(body)
        if not self.arm_known(group):
            if not body.relative:
                self.reachable_waypoints(at, body, group)
            self.skip(group, "line from an unknown configuration")
            return
        T_start = self.tcp_world()
        targets: list[pin.SE3] = []
        for wp in body.waypoints:
            if body.relative:
                T = self.offset_in(wp.xyz, wp.rpy or (0.0, 0.0, 0.0), wp.frame, T_start)
            else:
                T = self.pose_target(wp, default=T_start.rotation)
            if T is None:
                self.skip(group, "waypoint in a moving frame")
                return
            targets.append(T)
        result = self.line(targets, group, body, body.avoid_collisions)
        self.record("line", not isinstance(result, CartesianFailure))
        if isinstance(result, CartesianFailure):
            j = self.stopped_before(T_start, targets, result.fraction, body.eef_step, group)
            self.error((*at, "waypoints", j), result.message)
            self.forget(group)
            return
        self.q = self.q.copy()
        self.q[group.q_indices] = result.path.goal

    def reachable_waypoints(self, at: FieldPath, body: Cartesian, group: Group) -> None:
        """From an unknown start, absolute waypoints with an orientation in known frames need an IK solution."""
        for j, wp in enumerate(body.waypoints):
            if not wp.has_orientation:
                continue  # "keep the current orientation": unknown
            T = self.pose_target(wp)
            if T is None:
                continue
            ik = self.solve_ik(T, group, side=True)
            self.record("ik", isinstance(ik, IkSuccess))
            if isinstance(ik, IkFailure):
                self.error((*at, "waypoints", j), self.ik_message(ik))

    def stopped_before(
        self, T_start: pin.SE3, targets: Sequence[pin.SE3], fraction: float, eef_step: float, group: Group
    ) -> int:
        """The waypoint whose segment the path stopped on, counting IK steps as `cartesian_path` does."""
        position_only = self.resolved.kinematics(group.name).position_only_ik
        counts: list[int] = []
        T_prev = T_start
        for T in targets:
            trans = float(np.linalg.norm(T.translation - T_prev.translation))
            rot = 0.0 if position_only else float(np.linalg.norm(pin.log3(T_prev.rotation.T @ T.rotation)))
            if trans < 1e-9 and rot < 1e-9:
                counts.append(0)
                continue
            counts.append(max(math.ceil(trans / eef_step - 1e-9), math.ceil(rot / ROTATION_STEP - 1e-9), 1))
            T_prev = T
        done = fraction * sum(counts)
        total = 0
        for j, n in enumerate(counts):
            total += n
            if n and total > done + 1e-9:
                return j
        return len(targets) - 1

    def approach(self, at: FieldPath, body: Approach) -> None:
        group = self.group_of(body)
        index = int(at[1])
        movable = body.object is None or (body.object not in self.lost and body.object in self.initial_poses)
        if not self.arm_known(group) or not movable:
            self.planned = {}
            self.stepwise_approach(at, body)
            return
        if body.object is not None:
            self.allow_fingers(body.object)
        planned = self.look_ahead(index)
        if isinstance(planned, SequencePlan):
            choice = self.planned[index]
            self.choices.append((format_path(at), choice.chosen))
            if choice.q_goal is not None:
                self.draw()  # the joint-space plan's seed, as the run's move_joints draws it
            self.adopt(index, group)
            return
        self.record("sequence", False)
        found = len(self.findings)
        self.stepwise_approach(at, body)
        if len(self.findings) == found:
            self.error((*at, "object" if body.object is not None else "pose"), f"no feasible plan: {planned}")
            self.forget(group)

    def stepwise_approach(self, at: FieldPath, body: Approach) -> None:
        """The approach alone (its first reachable pre-grasp), where no look-ahead applies or none succeeded."""
        group = self.group_of(body)
        was_known = self.arm_known(group)
        if body.object is not None:
            candidates = self.grasp_candidates(body.object, body)
            if candidates is None:
                self.skip(group, "object moved by the simulation")
                return
            self.allow_fingers(body.object)
            key = "object"
        else:
            assert body.pose is not None
            T = self.pose_target(body.pose)
            if T is None:
                self.skip(group, "pose in a moving frame")
                return
            candidates, key = [T], "pose"
        errors: list[str] = []
        known = self.known.copy()
        for T_grasp in candidates:
            self.known = known.copy()  # a failed candidate leaves the arm where it was (a run tries the next)
            T_pre = self.along_approach(T_grasp, -body.distance)
            message = self.move_pose(T_pre, group, body)
            if message is None:
                if not was_known and len(candidates) > 1:
                    self.forget(group)  # which grasp yaw a run takes first depends on the unknown TCP yaw
                return
            errors.append(message)
        self.forget(group)
        what = f" above '{body.object}'" if body.object is not None else ""
        tried = f" ({len(candidates)} grasp orientations tried)" if len(candidates) > 1 else ""
        self.error((*at, key), f"pre-grasp{what}: {errors[0]}{tried}")

    def descend(self, at: FieldPath, body: Descend) -> None:
        group = self.group_of(body)
        if self.adopt(int(at[1]), group):
            return
        if body.object is not None:
            candidates = self.grasp_candidates(body.object, body)
            if candidates is None:
                self.skip(group, "object moved by the simulation")
                return
            self.allow_fingers(body.object)
            if self.arm_known(group):
                self.follow([candidates[0]], group, body, (*at, "object"))
                return
            # from an unknown configuration: some grasp pose must at least have a collision-free IK solution
            errors = []
            for T in candidates:
                ik = self.solve_ik(T, group, side=True)
                if isinstance(ik, IkSuccess):
                    self.record("ik", True)
                    break
                errors.append(self.ik_message(ik))
            else:
                self.record("ik", False)
                tried = f" ({len(candidates)} grasp orientations tried)" if len(candidates) > 1 else ""
                self.error((*at, "object"), f"grasp of '{body.object}': {errors[0]}{tried}")
            self.forget(group)
            return
        if not self.arm_known(group):
            self.skip(group, "line from an unknown configuration")
            return
        T_now = self.tcp_world()
        if body.to is not None:
            to = self.point_world(body.to, body.frame)
            if to is None:
                self.skip(group, "point in a moving frame")
                return
            T_goal = pin.SE3(T_now.rotation, to)
            key = "to"
        else:
            assert body.distance is not None
            T_goal = self.along_approach(T_now, body.distance)
            key = "distance"
        self.follow([T_goal], group, body, (*at, key))

    def retreat(self, at: FieldPath, body: Retreat) -> None:
        group = self.group_of(body)
        if self.adopt(int(at[1]), group):
            return
        if not self.arm_known(group):
            self.skip(group, "line from an unknown configuration")
            return
        T_now = self.tcp_world()
        if body.direction == "up":
            T_goal = self.offset_tcp((0.0, 0.0, body.distance), (0.0, 0.0, 0.0), "world", T_now)
        else:
            T_goal = self.along_approach(T_now, -body.distance)
        self.follow([T_goal], group, body, (*at, "distance"))

    def place(self, at: FieldPath, body: Place) -> None:
        """RunContext.place_plan and place_descent on the known configuration: the same targets
        (`planning.placement`), the first yaw whose IK above and descent hold."""
        group = self.group_of(body)
        choice = self.planned.get(int(at[1]))
        if choice is not None:
            if choice.q_goal is not None:
                self.draw()  # the joint-space plan above the place
            self.adopt(int(at[1]), group)
            return
        name = body.object or self.held
        grasp = self.held_grasps.get(name) if name is not None else None
        if grasp is None or not self.arm_known(group):
            self.skip(group, "place pose depends on the grasp in the simulation")
            return
        if any(o != name for o in self.lost):
            self.skip(group, "the surface under the place may have been moved by the simulation")
            return
        request = self.place_request(body)
        if request is None:
            self.skip(group, "place point in a moving frame")
            return
        assert name is not None
        T_tcp_obj, T_world_picked, points = grasp
        obj = self.resolved.objects[name]
        key = "tcp" if body.tcp is not None else "at" if body.at is not None else "region"
        setup = place_setup(self.world, name, obj, T_tcp_obj, T_world_picked, request,
                            self.T_world_base.translation, self.top_down(), points)
        targets = setup.targets
        touch = touch_zone(self.world.padding, body.approach)
        q_now = self.q
        errors: list[str] = []
        for target in targets:
            T_release = target.T_world_tcp
            T_above = above(T_release, body.approach)
            ik = self.solve_ik(T_above, group)
            if isinstance(ik, IkFailure):
                errors.append(f"above the place pose {_fmt(T_above.translation)}: {self.ik_message(ik)}")
                continue
            self.q = np.array(ik.q, dtype=float)
            waypoints = [above(T_release, touch), T_release] if body.approach - touch > 1e-6 else [T_release]
            result = self.line(waypoints, group, body)
            if isinstance(result, CartesianFailure):
                errors.append(f"descent to the place pose: {result.message}")
                self.q = q_now
                continue
            self.record("ik", True)
            self.record("line", True)
            self.draw()  # the joint-space plan's seed
            self.q = self.q.copy()
            self.q[group.q_indices] = result.path.goal
            return
        self.record("ik", False)
        self.forget(group)
        tried = f" ({len(targets)} yaws tried)" if len(targets) > 1 else ""
        self.error((*at, key), f"{errors[0]}{tried}")

    # --- gripper and world edits ----------------------------------------------------------------------------
    def allow_fingers(self, name: str) -> None:
        """As RunContext.allow_fingers: the fingers may touch the object to be grasped."""
        gripper = self.cfg.gripper
        if gripper is None or name in self.lost or name not in self.world.object_names:
            return
        for link in gripper.finger_links:
            self.world.allow(name, link, True)

    def set_fingers(self, state: str | None, width: float | None, known: bool) -> None:
        gripper = self.cfg.gripper
        if gripper is None:
            return
        if state is not None:
            self.q = self.robot.named_configuration(state, self.q)
        elif width is not None:
            table = np.asarray(gripper.width.table, dtype=float)
            order = np.argsort(table[:, 1])
            value = float(np.interp(width, table[order, 1], table[order, 0]))
            self.q = self.robot.configuration({gripper.width.joint: value}, self.q)
        self.known[self.finger_q] = known

    def grasp(self, body: Grasp) -> None:
        gripper = self.cfg.gripper
        if gripper is None:
            return
        # the fingers stop on the object: their closed state (or width) is the guess that collides least
        self.set_fingers(body.state or (gripper.closed_state if body.width is None else None), body.width, False)
        if body.object is not None:
            self.held = body.object
            if self.arm_known(self.robot.group(self.cfg.arm_group)) and body.object in self.world.object_names:
                # what the run measures when the grasp closes (RunContext.held_grasp)
                T_obj = self.world.object_pose(body.object)
                self.held_grasps[body.object] = (self.tcp_world().actInv(T_obj), T_obj,
                                                 self.world.object_points(body.object))
            self.lose(body.object)

    def release(self, body: Release) -> None:
        gripper = self.cfg.gripper
        if gripper is None:
            return
        state = body.state or (gripper.open_state if body.width is None else None)
        self.set_fingers(state, body.width, True)
        if self.held is not None:
            self.held_grasps.pop(self.held, None)
        self.held = None

    def gripper(self, body: Gripper) -> None:
        # closing on a held object stops at the object: then the command is only a guess
        self.set_fingers(body.state, body.width, self.held is None)

    def allow_collision(self, at: FieldPath, body: AllowCollision) -> None:
        if body.object in self.lost:
            return
        for j, other in enumerate(body.with_):
            if other in self.lost:
                continue
            try:
                self.world.allow(body.object, other, body.allowed)
            except KeyError as exc:
                # a link without collision geometry: the run's collision world refuses it the same way
                bad = body.object if body.object not in (*self.world.object_names, *self.world.link_names) else None
                where: FieldPath = (*at, "object") if bad is not None else (*at, "with", j)
                self.error(where, str(exc).strip("'\""))

    def add_object(self, at: FieldPath, body: AddObject) -> None:
        T_frame = self.frame_pose(body.object.pose.frame)
        if T_frame is None:
            # a frame on a moving link or object: the run places it where that is; the dry run cannot follow
            self.record("add_object in a moving frame", None)
            self.lost.add(body.name)
            return
        self.added[body.name] = body.object
        obj = in_world_frame(body.object, object_world_pose(body.object, T_frame, self.top_down))
        try:
            self.world.add_object(body.name, obj, base_dir=self.resolved.path.resolve().parent)
        except ValueError as exc:
            self.error((*at, "object", "pose"), f"object '{body.name}' cannot be placed in the collision world: {exc}")
            return
        self.lost.discard(body.name)
        self.initial_poses[body.name] = self.world.object_pose(body.name)

    def pick(self, body: Pick) -> None:
        """Candidates, grasp and lift all come from the simulation: everything it touches becomes unknown."""
        self.skip(self.group_of(body), "pick runs in the simulation")
        self.known[self.finger_q] = False
        if body.object is not None:
            self.lose(body.object)
            self.held = body.object
            self.held_grasps.pop(body.object, None)
        else:
            for name, obj in self.resolved.objects.items():
                if obj.movable:
                    self.lose(name)
            self.held = None


__all__ = ["Check", "CheckStatus", "DeepSession", "DryRunReport", "Finding", "check_task", "dry_run"]
