"""From a task file to a ResolvedTask: robot + world + task merged, defaults applied (what a run logs)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manipctl.spec.description import RobotDescription, load_description
from manipctl.spec.diagnostics import DiagnosticError
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.planning import (
    PILZ_PLANNERS,
    KinematicsConfig,
    PlannerConfig,
    PlanningConfig,
    PlanRequestParams,
    planner_type,
)
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject, Camera, FrameSpec, MoveItScene, Region, SceneObject, World
from manipctl.spec.steps.base import MotionOptions
from manipctl.spec.task import Task
from manipctl.spec.validate import check_file, world_path
from manipctl.spec.validation import validate_model


@dataclass(frozen=True)
class PlannerChoice:
    """Which planner a motion uses: an OMPL type with parameters, or a Pilz planner id."""

    name: str
    """The config name (or type) the user gave."""
    type: str
    """`geometric::X`, or `PTP` / `LIN`."""
    params: dict[str, float | int | bool | str]

    @property
    def is_pilz(self) -> bool:
        return self.type in PILZ_PLANNERS


@dataclass(frozen=True)
class MotionSettings:
    """Planning settings of one motion: request params with the step's overrides applied."""

    planner: PlannerChoice
    planning_time: float
    planning_attempts: int
    velocity_scaling: float
    acceleration_scaling: float
    longest_valid_segment_fraction: float
    start_state_max_bounds_error: float = 0.05
    """How far outside its limits the start state may be and still be clamped onto them [rad]."""


@dataclass(frozen=True)
class ResolvedTask:
    """A validated task with its robot, world and planning configuration resolved."""

    path: Path
    task: Task
    robot: RobotDescription
    world: World
    planning: PlanningConfig
    objects: dict[str, SceneObject]
    regions: dict[str, Region]
    frames: dict[str, FrameSpec]
    cameras: dict[str, Camera]

    @property
    def request_params(self) -> PlanRequestParams:
        return self.planning.plan_request_params or PlanRequestParams()

    def kinematics(self, group: str) -> KinematicsConfig:
        return self.planning.kinematics.get(group, KinematicsConfig())

    def planner(self, name: str | None, group: str) -> PlannerChoice:
        """Resolve a planner name: a planner config, a Pilz id, an OMPL type or its short name.

        No name: `planner_id`, else the group's `default_planner_config`, else the planning-wide one, else
        RRTConnect (MoveIt's OMPL interface does the same; it never takes the first of a group's list).
        """
        if name is None:
            settings = self.planning.groups.get(group)
            name = self.request_params.planner_id
            if name is None and settings is not None:
                name = settings.default_planner_config
            if name is None:
                name = self.planning.default_planner_config
            if name is None:
                name = "geometric::RRTConnect"
        configs = self.planning.all_planner_configs
        if name in configs:
            cfg: PlannerConfig = configs[name]
            if cfg.unavailable is not None:
                raise ValueError(f"planner config '{name}' cannot run here (validation should have caught this)")
            return PlannerChoice(name, cfg.type, cfg.settable_params())
        if name in PILZ_PLANNERS:
            return PlannerChoice(name, name, {})
        full = planner_type(name)
        if full is None:
            raise ValueError(f"unknown planner '{name}' (validation should have caught this)")
        return PlannerChoice(name, full, {})

    def start_state_max_bounds_error(self, pilz: bool) -> float:
        """The pipeline's `start_state_max_bounds_error` [rad] (MoveIt's CheckStartStateBounds), from the `ompl:` /
        `pilz:` block or `planning_pipelines`; the other pipeline's value when only that one is given; 0.05."""
        names = ("pilz", "ompl") if pilz else ("ompl", "pilz")
        pipelines = self.planning.planning_pipelines
        for name in names:
            block = getattr(self.planning, name)
            if block is None and isinstance(pipelines, dict):
                block = pipelines.get(name)
            if block is not None:
                return float(block.start_state_max_bounds_error)
        return 0.05

    def motion(self, step: MotionOptions | None, group: str) -> MotionSettings:
        params = self.request_params
        settings = self.planning.groups.get(group)
        lvsf = (settings.longest_valid_segment_fraction if settings is not None else None) or (
            self.planning.longest_valid_segment_fraction or 0.005
        )
        planner = self.planner(step.planner if step is not None else None, group)
        return MotionSettings(
            planner=planner,
            planning_time=(step.planning_time if step is not None and step.planning_time else None)
            or params.planning_time,
            planning_attempts=params.planning_attempts,
            velocity_scaling=(step.max_velocity_scaling_factor if step is not None else None)
            or params.max_velocity_scaling_factor,
            acceleration_scaling=(step.max_acceleration_scaling_factor if step is not None else None)
            or params.max_acceleration_scaling_factor,
            longest_valid_segment_fraction=lvsf,
            start_state_max_bounds_error=self.start_state_max_bounds_error(planner.is_pilz),
        )

    def collision_objects(self) -> dict[str, SceneObject]:
        """The objects of the collision world: the scene's, plus the floor as a thin slab below z = 0."""
        objects = dict(self.objects)
        if self.world.floor and "floor" not in objects:
            objects["floor"] = BoxObject(
                shape="box", size=(20.0, 20.0, 0.02), pose=Pose(xyz=(0.0, 0.0, -0.01)), static=True
            )
        return objects

    def to_json(self) -> dict[str, Any]:
        """The resolved task as logged: task, world and planning after defaults and overrides."""
        return {
            "task": self.task.model_dump(mode="json", by_alias=True, exclude_none=True),
            "robot": self.robot.name,
            "world": self.world.model_dump(mode="json", exclude_none=True),
            "planning": self.planning.model_dump(mode="json", exclude_none=True),
        }


def _load_world(task: Task, loaded: LoadedYaml, base_dir: Path) -> World:
    ref = task.world
    if isinstance(ref, World):
        world = ref
        scene_dir = base_dir
    elif isinstance(ref, MoveItScene):
        world = World(name=Path(ref.moveit_scene).stem, floor=False, moveit_scene=ref.moveit_scene)
        scene_dir = base_dir
    else:
        path = world_path(ref, base_dir)
        if path is None:
            raise DiagnosticError([loaded.diagnostic(("world",), f"world '{ref}' not found")])
        world = validate_model(World, load_file(path))
        scene_dir = path.parent
    if world.moveit_scene is not None:
        from manipctl.spec.moveit_scene import load_planning_scene

        imported = load_planning_scene(scene_dir / world.moveit_scene)
        world = world.model_copy(update={"objects": {**imported, **world.objects}, "moveit_scene": None})
    return world


def resolve_task(path: Path) -> ResolvedTask:
    """Validate a task file (schema and semantics) and resolve it. Raises DiagnosticError when invalid."""
    diagnostics = check_file(path)
    if diagnostics:
        raise DiagnosticError(diagnostics)
    loaded = load_file(path)
    task = validate_model(Task, loaded)
    base_dir = path.resolve().parent
    robot = load_description(task.robot, relative_to=base_dir)
    world = _load_world(task, loaded, base_dir)
    planning = PlanningConfig.model_validate(robot.task_planning(loaded.data.get("planning")))
    return ResolvedTask(
        path=path,
        task=task,
        robot=robot,
        world=world,
        planning=planning,
        objects={**world.objects, **task.objects},
        regions={**world.regions, **task.regions},
        frames={**world.frames, **task.frames},
        cameras={**world.cameras, **task.cameras},
    )
