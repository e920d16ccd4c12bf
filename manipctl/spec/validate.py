"""`manipctl validate`: schema and semantic checks of task, robot and world files, all errors reported."""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Literal

from pydantic import ValidationError

from manipctl.spec.description import RobotDescription, RobotNotFound, fold_mimic_joints, load_description
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath, format_path, printable
from manipctl.spec.files import path_problem, regular_file_problem
from manipctl.spec.frames import FrameChain, FrameError, frame_chain
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.meshes import mesh_problem
from manipctl.spec.moveit_scene import read_planning_scene
from manipctl.spec.planner_params import domain_problem, parameter_problem
from manipctl.spec.planning import (
    COMPILED_RRTCONNECT,
    PILZ_PLANNERS,
    PIPELINES,
    PLANNER_PARAMETERS,
    UNAVAILABLE_PIPELINES,
    UNAVAILABLE_PLANNERS,
    PipelineNames,
    PlanningConfig,
    pipeline_name,
    planner_type,
    unavailable_type,
)
from manipctl.spec.poses import Pose
from manipctl.spec.resources import available_worlds, project_root, worlds_dir
from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import (
    Camera,
    FrameSpec,
    MeshObject,
    MoveItScene,
    Region,
    RobotPlacement,
    SceneObject,
    World,
)
from manipctl.spec.steps.add_object import AddObject
from manipctl.spec.steps.allow_collision import AllowCollision
from manipctl.spec.steps.approach import Approach
from manipctl.spec.steps.attach import Attach
from manipctl.spec.steps.base import MotionOptions
from manipctl.spec.steps.cartesian import Cartesian
from manipctl.spec.steps.check import Check
from manipctl.spec.steps.descend import Descend
from manipctl.spec.steps.detect_grasps import DetectGrasps
from manipctl.spec.steps.grasp import Grasp
from manipctl.spec.steps.gripper import Gripper as GripperStep
from manipctl.spec.steps.move import Move
from manipctl.spec.steps.pick import Pick
from manipctl.spec.steps.place import Place
from manipctl.spec.steps.release import Release
from manipctl.spec.steps.remove_object import RemoveObject
from manipctl.spec.suggest import closest
from manipctl.spec.sweep import Sweep
from manipctl.spec.task import Task
from manipctl.spec.validation import validate_model

FileKind = Literal["task", "robot", "world", "sweep"]


@dataclass
class Report:
    """What `validate` found."""

    files: list[Path] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    failed_files: int = 0
    warnings: list[Diagnostic] = field(default_factory=list)
    """What is accepted but will not be used as MoveIt would (planners this build lacks, ignored options)."""


_TASK_ONLY_KEYS = frozenset({"robot", "steps", "world", "seed", "planning", "success"})
_WORLD_ONLY_KEYS = frozenset({"floor", "lights", "robot_base", "moveit_scene"})


def file_kind(path: Path, data: Any, lines: Sequence[str] = ()) -> FileKind:
    """What a YAML file is: by its name, its directory, its schema modeline, then its keys.

    When nothing tells, it is a task: a task file missing `robot` and `steps` must not pass as a valid world.
    """
    if path.name in ("robot.yaml", "robot.yml"):
        return "robot"
    if path.parent.name == "worlds":
        return "world"
    if path.parent.name == "tasks":
        return "task"
    if path.parent.name == "sweeps":
        return "sweep"
    for line in lines[:3]:
        if "yaml-language-server" in line and "$schema=" in line:
            if "world.schema" in line:
                return "world"
            if "task.schema" in line:
                return "task"
            if "sweep.schema" in line:
                return "sweep"
    keys = set(data) if isinstance(data, dict) else set()
    if "trials" in keys and keys & {"task", "tasks"} and "steps" not in keys:
        return "sweep"
    if keys & _WORLD_ONLY_KEYS and not keys & _TASK_ONLY_KEYS:
        return "world"
    return "task"


def collect(paths: Sequence[Path]) -> list[Path]:
    if not paths:
        root = project_root()
        paths = [p for p in (root / "tasks", root / "robots", root / "worlds") if p.exists()]
    out: list[Path] = []
    for p in paths:
        if path_problem(p) is None and _is_dir(p):
            out += sorted(q for q in p.rglob("*.yaml") if q.is_file())
            out += sorted(q for q in p.rglob("*.yml") if q.is_file())
        else:
            out.append(p)
    return out


MAX_IK_TIMEOUT = 10.0
"""Longest IK timeout per attempt [s]; a run turns it into an iteration budget."""
MAX_IK_ATTEMPTS = 1000
def _is_dir(path: Path) -> bool:
    try:
        return path.is_dir()
    except (OSError, ValueError):
        return False


def _unknown(kind: str, name: str, options: Iterable[str], plural: str | None = None) -> str:
    opts = sorted(set(options))
    hint = closest(name, opts)
    did = f" (did you mean '{hint}'?)" if hint else ""
    return f"unknown {kind} '{name}'{did}; {plural or kind + 's'}: {', '.join(opts) or '(none)'}"


@dataclass(frozen=True)
class _FrameScope:
    """What frame names can refer to in one file: frames, objects, robot links (None: no robot known)."""

    frames: Mapping[str, FrameSpec]
    objects: Mapping[str, SceneObject]
    links: frozenset[str] | None
    base_link: str

    def with_object(self, name: str, obj: SceneObject) -> _FrameScope:
        return _FrameScope(self.frames, {**self.objects, name: obj}, self.links, self.base_link)


class _Checker:
    """Semantic checks that need more than one model: references between task, robot and world."""

    def __init__(self, loaded: LoadedYaml) -> None:
        self.loaded = loaded
        self.errors: list[Diagnostic] = []
        self.redirect: tuple[FieldPath, str] | None = None
        """While checking another file's content (a world file a task names): where to report, and a prefix."""
        self.warnings: list[Diagnostic] = []

    def error(self, path: FieldPath, message: str, *, key: bool = False) -> None:
        if self.redirect is not None:
            path, message = self.redirect[0], f"{self.redirect[1]}{format_path(path)}: {message}"
        self.errors.append(self.loaded.diagnostic(path, message, prefer_key=key))

    def warning(self, path: FieldPath, message: str, *, key: bool = False) -> None:
        d = self.loaded.diagnostic(path, message, prefer_key=key)
        self.warnings.append(replace(d, severity="warning"))

    # --- robots ---------------------------------------------------------------------------------------
    def robot_file(self, desc: RobotDescription) -> None:
        cfg = desc.config
        self.robot_refs(desc, cfg)
        if "planning" in self.loaded.data:  # without it there is nothing to check (and no sub-tree to validate)
            self.planning(desc, cfg.planning, ("planning",), raw=self.loaded.data["planning"])

    def robot_refs(self, desc: RobotDescription, cfg: RobotConfig) -> None:
        links, joints, groups = set(desc.links), desc.joints, desc.groups
        children = {j.child for j in joints.values()}
        roots = [link for link in desc.links if link not in children]
        if cfg.base_link not in links:
            self.error(("base_link",), _unknown("link", cfg.base_link, links))
        elif roots and cfg.base_link not in roots:
            # the planning model is the whole URDF tree: poses are given in its root's frame
            self.error(
                ("base_link",),
                f"base_link '{cfg.base_link}' is not the URDF's root link: only the root ('{roots[0]}') is "
                "supported as the base; place the robot with the world's robot_base",
            )
        if cfg.arm_group not in groups:
            self.error(("arm_group",), _unknown("group", cfg.arm_group, groups))
        if cfg.tcp.link not in links:
            self.error(("tcp", "link"), _unknown("link", cfg.tcp.link, links))
        if cfg.home not in desc.named_states:
            self.error(("home",), _unknown("named state", cfg.home, desc.named_states))
        if cfg.gripper is not None:
            g = cfg.gripper
            if g.group not in groups:
                self.error(("gripper", "group"), _unknown("group", g.group, groups))
            own = groups.get(g.group, ())
            for i, j in enumerate(g.joints):
                if j not in joints:
                    self.error(("gripper", "joints", i), _unknown("joint", j, joints))
                elif g.group in groups and j not in own:
                    self.error(
                        ("gripper", "joints", i),
                        f"joint '{j}' is not in the gripper group '{g.group}'; its joints: "
                        f"{', '.join(own) or '(none)'}",
                    )
            if g.width.joint not in joints:
                self.error(("gripper", "width", "joint"), _unknown("joint", g.width.joint, joints))
            else:
                wj = joints[g.width.joint]
                for i, row in enumerate(g.width.table):
                    if wj.type != "continuous" and not (wj.lower - 1e-9 <= row[0] <= wj.upper + 1e-9):
                        self.error(
                            ("gripper", "width", "table", i, 0),
                            f"{row[0]} is outside the limits of {wj.name} [{wj.lower}, {wj.upper}]",
                        )
            for key, state_name in (("open_state", g.open_state), ("closed_state", g.closed_state)):
                if state_name not in desc.named_states:
                    self.error(("gripper", key), _unknown("named state", state_name, desc.named_states))
            for i, link in enumerate(g.finger_links):
                if link not in links:
                    self.error(("gripper", "finger_links", i), _unknown("link", link, links))
        for name, state in cfg.named_states.items():
            try:
                fold_mimic_joints(joints, state.joints)
            except ValueError as exc:
                self.error(("named_states", name, "joints"), str(exc))
            if desc.group_name(state.group) not in groups:
                self.error(("named_states", name, "group"), _unknown("group", state.group, groups))
            for jn, value in state.joints.items():
                self.joint_value(desc, ("named_states", name, "joints", jn), jn, value)
        for alias, target in cfg.group_aliases.items():
            if target not in groups:
                self.error(("group_aliases", alias), _unknown("group", target, groups))
            elif alias in groups and alias != target:
                self.error(("group_aliases", alias), f"'{alias}' is a group of its own; it cannot name '{target}'",
                           key=True)
        for jn, value in cfg.initial_positions.items():
            info = joints.get(jn)
            if info is not None and info.mimic is not None:
                continue  # MoveIt's initial_positions list mimic joints too; their value is implied
            self.joint_value(desc, ("initial_positions", jn), jn, value)
        for jn in cfg.joint_limits:
            if jn not in joints:
                self.error(("joint_limits", jn), _unknown("joint", jn, desc.movable_joints()), key=True)
            elif not joints[jn].movable:
                self.error(("joint_limits", jn), f"joint '{jn}' is {joints[jn].type}: it has no limits to set",
                           key=True)
        for jn in cfg.simulation.actuators:
            if jn not in joints:
                self.error(("simulation", "actuators", jn), _unknown("joint", jn, desc.movable_joints()), key=True)
        for link, override in cfg.collision_overrides.items():
            if link not in links:
                self.error(("collision_overrides", link), _unknown("link", link, links), key=True)
                continue
            meshes = desc.collision_meshes.get(link, ())
            named = [("drop", override.drop)] if isinstance(override.drop, list) else []
            for key, names in [*named, ("no_object_contact", override.no_object_contact)]:
                for i, mesh in enumerate(names):
                    if mesh not in meshes:
                        self.error(
                            ("collision_overrides", link, key, i),
                            _unknown(f"collision mesh of {link}", mesh, meshes, f"meshes of {link}"),
                        )

    def joint_value(self, desc: RobotDescription, path: FieldPath, name: str, value: float) -> None:
        joint = desc.joints.get(name)
        if joint is None or not joint.movable:
            self.error(path, _unknown("joint", name, desc.movable_joints()), key=True)
            return
        if joint.type != "continuous" and not (joint.lower - 1e-9 <= value <= joint.upper + 1e-9):
            self.error(path, f"{value} is outside the limits of {name} [{joint.lower}, {joint.upper}]")

    def planning(
        self, desc: RobotDescription, raw_cfg: dict[str, Any] | PlanningConfig | None, path: FieldPath, raw: Any
    ) -> PlanningConfig | None:
        if raw_cfg is None:
            return None
        if isinstance(raw_cfg, PlanningConfig):
            cfg = raw_cfg
        else:
            try:
                cfg = validate_model(PlanningConfig, self.loaded, path)
            except DiagnosticError as exc:
                self.errors += exc.diagnostics
                return None
        own = self.own_planning(path)
        if own is not None:
            self.planning_warnings(own, path)
        groups = desc.group_names()
        blocks: list[tuple[FieldPath, dict[str, Any]]] = [(path, dict(cfg.__pydantic_extra__ or {}))]
        if cfg.ompl is not None:
            blocks.append(((*path, "ompl"), dict(cfg.ompl.__pydantic_extra__ or {})))
        for at, block in blocks:
            for g in block:
                if g not in groups:
                    hint = closest(g, [*PlanningConfig.model_fields, *groups])
                    did = f" (did you mean '{hint}'?)" if hint else ""
                    self.error(
                        (*at, g),
                        f"'{g}' is neither a planning key nor a group{did}; groups: {', '.join(groups)}",
                        key=True,
                    )
        for g in cfg.kinematics:
            if g not in groups:
                self.error((*path, "kinematics", g), _unknown("group", g, groups), key=True)
        configs = cfg.all_planner_configs
        for at, block in blocks:
            for g, settings in block.items():
                key = self.file_key(at, g, desc.group_aliases)
                for i, name in enumerate(settings.planner_configs):
                    if name not in configs:
                        self.error((*at, key, "planner_configs", i), _unknown("planner config", name, configs))
                if settings.default_planner_config is not None:
                    self.planner_name(cfg, (*at, key, "default_planner_config"), settings.default_planner_config)
        if cfg.default_planner_config is not None:
            self.planner_name(cfg, (*path, "default_planner_config"), cfg.default_planner_config)
        for name, pc in configs.items():
            where = (*path, "planner_configs", name) if name in cfg.planner_configs else (
                *path, "ompl", "planner_configs", name)
            for key, value in pc.params.items():
                problem = parameter_problem(key, value)
                if problem is not None:
                    self.error((*where, key), problem)
            if pc.type == COMPILED_RRTCONNECT:
                contradiction = domain_problem(pc.params)
                if contradiction is not None:
                    self.error((*where, contradiction[0]), contradiction[1])
        for g, kin in cfg.kinematics.items():
            at = (*path, "kinematics", g)
            if kin.free_axis is not None and sum(c * c for c in kin.free_axis) < 1e-12:
                self.error(
                    (*at, "free_axis"), "free_axis is the zero vector: give the free rotation axis, e.g. [0, 0, 1]"
                )
            if kin.kinematics_solver_timeout > MAX_IK_TIMEOUT:
                self.error(
                    (*at, "kinematics_solver_timeout"),
                    f"timeout per IK attempt is at most {MAX_IK_TIMEOUT:g} s, got {kin.kinematics_solver_timeout:g}"
                    " (MoveIt's default is 0.005 s)",
                )
            if kin.kinematics_solver_attempts > MAX_IK_ATTEMPTS:
                self.error(
                    (*at, "kinematics_solver_attempts"),
                    f"at most {MAX_IK_ATTEMPTS} IK attempts, got {kin.kinematics_solver_attempts}",
                )
        params = cfg.plan_request_params
        if params is not None and params.planner_id is not None:
            self.planner_name(cfg, (*path, "plan_request_params", "planner_id"), params.planner_id)
        if params is not None:
            chosen = pipeline_name(params.planning_pipeline)
            if chosen not in PIPELINES:
                why = "this build lacks it" if chosen in UNAVAILABLE_PIPELINES else "unknown pipeline"
                self.error(
                    (*path, "plan_request_params", "planning_pipeline"),
                    f"pipeline '{params.planning_pipeline}' cannot be used ({why}); pipelines: {', '.join(PIPELINES)}",
                )
        pipes = cfg.planning_pipelines
        if isinstance(pipes, PipelineNames):
            loaded = [pipeline_name(n) for n in pipes.pipeline_names]
            chosen = pipeline_name(params.planning_pipeline) if params is not None else "ompl"
            if chosen in PIPELINES and chosen not in loaded:
                # requests would go to a pipeline that is not loaded: MoveIt refuses them, so must we
                own = self.own_planning(path)
                named = own is not None and own.plan_request_params is not None and (
                    "planning_pipeline" in own.plan_request_params.model_fields_set)
                at = (*path, "plan_request_params", "planning_pipeline") if named else (
                    *path, "planning_pipelines", "pipeline_names")
                self.error(at, f"requests plan with pipeline '{chosen}', which pipeline_names does not load "
                               f"({', '.join(pipes.pipeline_names)}): add {chosen} to pipeline_names")
        return cfg

    def file_key(self, at: FieldPath, group: str, aliases: dict[str, str]) -> str:
        """The key this file gives `group` by under `at`: its own name or a MoveIt alias of it (a task's
        planning is checked merged over the robot's, with the aliases resolved)."""
        data: Any = self.loaded.data
        for part in at:
            data = data.get(part) if isinstance(data, dict) else None
        if isinstance(data, dict) and group not in data:
            return next((a for a, g in aliases.items() if g == group and a in data), group)
        return group

    def own_planning(self, path: FieldPath) -> PlanningConfig | None:
        """This file's own planning block (not merged with a robot's), when it is valid."""
        data: Any = self.loaded.data
        for part in path:
            data = data.get(part) if isinstance(data, dict) else None
        if not isinstance(data, dict):
            return None
        try:
            return PlanningConfig.model_validate(data)
        except ValidationError:
            return None

    def planning_warnings(self, cfg: PlanningConfig, path: FieldPath) -> None:
        """One warning for the planner configs this build cannot run, one per pipeline it lacks."""
        unavailable = cfg.unavailable_planner_configs()
        if unavailable:
            top = [n for n in unavailable if n in cfg.planner_configs]
            first = top[0] if top else next(iter(unavailable))
            at = (*path, "planner_configs", first) if top else (*path, "ompl", "planner_configs", first)
            types = sorted({cfg.all_planner_configs[n].type for n in unavailable
                            if cfg.all_planner_configs[n].type in UNAVAILABLE_PLANNERS})
            params = [f"{n} ({why})" for n, why in unavailable.items()
                      if cfg.all_planner_configs[n].type not in UNAVAILABLE_PLANNERS]
            parts = [f"types {', '.join(t.split('::', 1)[1] for t in types)}"] if types else []
            parts += [f"parameters of {', '.join(params)}"] if params else []
            self.warning(
                at,
                f"{len(unavailable)} planner config(s) cannot run in this build ({'; '.join(parts)}): accepted, "
                "an error only where a step, a group default or planner_id selects one",
                key=True,
            )
        for name, pipeline in cfg.pipelines().items():
            if pipeline.unavailable is not None or name in UNAVAILABLE_PIPELINES:
                self.warning(
                    (*path, *(("planning_pipelines",) if isinstance(cfg.planning_pipelines, dict)
                              and name in cfg.planning_pipelines else ()), name),
                    f"pipeline '{name}' ({pipeline.unavailable or name}) is not in this build: accepted, an error "
                    "only where planning_pipeline selects it",
                    key=True,
                )
        if not isinstance(cfg.planning_pipelines, dict) and cfg.planning_pipelines is not None:
            for i, name in enumerate(cfg.planning_pipelines.pipeline_names):
                if name in UNAVAILABLE_PIPELINES and name not in cfg.pipelines():
                    self.warning((*path, "planning_pipelines", "pipeline_names", i),
                                 f"pipeline '{name}' is not in this build: it is not loaded")

    def planner_name(self, cfg: PlanningConfig | None, path: FieldPath, name: str) -> None:
        configs = cfg.all_planner_configs if cfg is not None else {}
        available = cfg.available_planners() if cfg is not None else [
            *PILZ_PLANNERS, *(t.split("::", 1)[1] for t in PLANNER_PARAMETERS)]
        if name in configs and configs[name].unavailable is not None:
            self.error(path, f"planner config '{name}' cannot run in this build ({configs[name].unavailable}); "
                             f"planners: {', '.join(available)}")
            return
        if name in configs or name in PILZ_PLANNERS or planner_type(name) is not None:
            return
        if unavailable_type(name) is not None:
            self.error(path, f"planner type '{name}' is not in this build's OMPL; planners: {', '.join(available)}")
            return
        short = {t.split("::")[-1] for t in PLANNER_PARAMETERS}
        hint = closest(name, [*configs, *PILZ_PLANNERS, *PLANNER_PARAMETERS, *short])
        did = f" (did you mean '{hint}'?)" if hint else ""
        self.error(
            path,
            f"unknown planner '{name}'{did}; use a planner config ({', '.join(sorted(configs)) or 'none'})"
            f", Pilz {' or '.join(PILZ_PLANNERS)}, or an OMPL type such as geometric::RRTConnect "
            "(listed by an unknown planner_configs type)",
        )

    # --- worlds ---------------------------------------------------------------------------------------
    def world_objects(
        self, world: World, prefix: FieldPath, base_dir: Path, scope: _FrameScope | None = None
    ) -> None:
        """Meshes and MoveIt scenes found, frames resolved (without a robot, unknown names may be its links)."""
        scope = scope or _FrameScope(world.frames, world.objects, None, "")
        self.frames(scope, prefix, world.frames, world.objects, world.regions, world.cameras, world.robot_base)
        self.mesh_files(world.objects, (*prefix, "objects"), base_dir)
        if world.moveit_scene is not None:
            self.moveit_scene((*prefix, "moveit_scene"), world.moveit_scene, base_dir)

    def mesh_files(self, objects: Mapping[str, SceneObject], prefix: FieldPath, base_dir: Path) -> None:
        for name, obj in objects.items():
            if not isinstance(obj, MeshObject):
                continue
            path = base_dir / obj.file
            problem = path_problem(obj.file) or mesh_problem(path)
            if problem == "file not found":
                self.error((*prefix, name, "file"), f"mesh file not found: {printable(str(path))}")
            elif problem is not None:
                self.error((*prefix, name, "file"), f"{printable(str(path))}: {problem}")

    def moveit_scene(self, path: FieldPath, ref: str, base_dir: Path) -> None:
        """The scene file is read and checked now: run reads it the same way."""
        scene = base_dir / ref
        problem = path_problem(ref) or regular_file_problem(scene)
        if problem == "file not found":
            self.error(path, f"file not found: {printable(str(scene))}")
            return
        if problem is not None:
            self.error(path, f"{printable(str(scene))}: {problem}: name a MoveIt PlanningScene YAML file")
            return
        try:
            read_planning_scene(scene)
        except DiagnosticError as exc:
            first = exc.diagnostics[0]
            self.error(path, f"the MoveIt scene is invalid: {first.file}:{first.line}:{first.column}: {first.message}")
            self.errors += exc.diagnostics

    # --- frames ---------------------------------------------------------------------------------------
    def frame_ref(
        self, scope: _FrameScope, name: str, path: FieldPath, inside: Sequence[str] = ()
    ) -> FrameChain | None:
        """The chain of frame `name`, or None when it does not resolve.

        The reason is reported once, where it is written: an unknown name where it is named, a cycle at the
        definitions (`inside[0]`) on it; a use of a frame whose definition is broken says nothing more.
        """
        try:
            return frame_chain(name, scope.frames, scope.objects, scope.links or (), inside=inside)
        except FrameError as exc:
            if exc.kind == "cycle":
                here = bool(inside) and inside[0] in exc.names
            else:
                here = scope.links is not None and exc.names[0] == name
            if here:
                self.error(path, str(exc))
            return None

    def frames(
        self,
        scope: _FrameScope,
        prefix: FieldPath,
        frames: Mapping[str, FrameSpec],
        objects: Mapping[str, SceneObject],
        regions: Mapping[str, Region],
        cameras: Mapping[str, Camera],
        base: RobotPlacement | None = None,
    ) -> None:
        """Every frame of a task or world resolves: parents known, no cycles; objects start in fixed frames; the
        robot base stands in a chain of frames on the world."""
        if base is not None and base.frame != "world":
            try:
                frame_chain(base.frame, scope.frames, {}, ())
            except FrameError as exc:
                if exc.kind == "unknown":
                    self.error(
                        (*prefix, "robot_base", "frame"),
                        f"the robot base is given in frames on the world only (robot links and objects depend on "
                        f"where the base is): '{exc.names[0]}' is not a frame; frames: "
                        f"{', '.join(sorted({'world', *scope.frames}))}",
                    )
        for name, spec in frames.items():
            self.frame_ref(scope, spec.parent, (*prefix, "frames", name, "parent"), inside=(name,))
        for name, obj in objects.items():
            self.object_frame(scope, name, obj, (*prefix, "objects", name, "pose", "frame"))
        for name, region in regions.items():
            self.frame_ref(scope, region.frame, (*prefix, "regions", name, "frame"))
        for name, cam in cameras.items():
            self.frame_ref(scope, cam.frame, (*prefix, "cameras", name, "frame"))

    def object_frame(self, scope: _FrameScope, name: str, obj: SceneObject, path: FieldPath) -> None:
        chain = self.frame_ref(scope, obj.pose.frame, path, inside=(name,))
        if chain is not None and not chain.fixed(scope.base_link) and chain.kind == "link":
            self.error(
                path,
                f"object '{name}' starts in frame '{obj.pose.frame}', which moves with robot link "
                f"'{chain.anchor}': give its pose in a frame that stands still (world, the base link "
                f"'{scope.base_link}', a frame on them, or an object)",
            )

    # --- sweeps ---------------------------------------------------------------------------------------
    def sweep(self, sweep: Sweep, base_dir: Path) -> None:
        """A sweep's task files are valid tasks that have the objects it randomizes and know its planners."""
        key = "task" if sweep.task is not None else "tasks"
        for i, ref in enumerate(sweep.task_files):
            at: FieldPath = (key,) if key == "task" else (key, i)
            task_path = base_dir / ref
            if not task_path.is_file():
                self.error(at, f"task file not found: {task_path}")
                continue
            diagnostics = check_file(task_path)
            if diagnostics:
                self.error(at, f"task file {ref} is invalid ({len(diagnostics)} error(s), below)")
                self.errors += diagnostics
                continue
            loaded = load_file(task_path)
            task = validate_model(Task, loaded)
            for name in sweep.randomize.objects:
                if name not in task.objects:
                    self.error(("randomize", "objects", name), _unknown(f"object of {ref}", name, task.objects,
                                                                        f"objects of {ref}"), key=True)
                elif sweep.randomize.objects[name].mass is not None and not task.objects[name].movable:
                    self.error(("randomize", "objects", name, "mass"),
                               f"'{name}' is a static object in {ref}: only free objects (with a mass) have one")
            desc = load_description(task.robot, relative_to=task_path.parent)
            merged = desc.task_planning(loaded.data.get("planning") or {})
            cfg = PlanningConfig.model_validate(merged)
            for block in ("randomize", "matrix"):
                node = sweep.randomize.task if block == "randomize" else sweep.matrix
                where: FieldPath = ("randomize", "task", "planner") if block == "randomize" else ("matrix", "planner")
                for j, planner in enumerate(node.planner or ()):
                    self.planner_name(cfg, (*where, j), planner)

    # --- tasks ----------------------------------------------------------------------------------------
    def task(self, task: Task, base_dir: Path) -> None:
        data = self.loaded.data
        try:
            desc = load_description(task.robot, relative_to=base_dir)
        except RobotNotFound as exc:
            self.error(("robot",), str(exc))
            return
        except DiagnosticError as exc:
            self.error(
                ("robot",), f"robot '{task.robot}' is invalid: {exc.diagnostics[0].format_text().splitlines()[0]}"
            )
            return
        world = self.resolve_world(task, base_dir)
        world_objects = dict(world.objects) if world is not None else {}
        scope = _FrameScope(
            {**(world.frames if world is not None else {}), **task.frames},
            {**world_objects, **task.objects},
            frozenset({*desc.links, "tcp"}),
            desc.config.base_link,
        )
        if world is not None and not isinstance(task.world, str | MoveItScene):
            self.world_objects(world, ("world",), base_dir, scope)
        elif world is not None and isinstance(task.world, str):
            # the world file's frames with this task's robot: reported at `world:`
            self.redirect = (("world",), f"world '{task.world}': ")
            self.frames(scope, (), world.frames, world.objects, world.regions, world.cameras, world.robot_base)
            self.redirect = None
        self.frames(scope, (), task.frames, task.objects, task.regions, task.cameras)
        planning: PlanningConfig | None = None
        merged = desc.task_planning(data.get("planning"))
        try:
            planning = PlanningConfig.model_validate(merged)
        except ValidationError:
            self.error(
                ("planning",),
                f"the task's planning settings merged over robot '{desc.name}''s "
                "defaults are invalid: run manipctl validate on the robot file",
            )
        if planning is not None:
            self.planning(desc, planning, ("planning",), data.get("planning"))
        self.mesh_files(task.objects, ("objects",), base_dir)
        objects = set(world_objects) | set(task.objects)
        regions = set(task.regions) | (set(world.regions) if world is not None else set())
        frames = (
            set(task.frames) | (set(world.frames) if world is not None else set()) | set(desc.links) | {"world", "tcp"}
        )
        cameras = set(task.cameras) | (set(world.cameras) if world is not None else set())
        seen_names: dict[str, int] = {}
        stores: set[str] = set()
        gripper = desc.config.gripper
        for i, entry in enumerate(task.steps):
            if entry.name is not None:
                if entry.name in seen_names:
                    self.error(
                        ("steps", i, "name"),
                        f"duplicate step name '{entry.name}' (also step "
                        f"{seen_names[entry.name]}); step names must be unique",
                    )
                seen_names.setdefault(entry.name, i)
            kind = entry.kind
            body = entry.body
            at: FieldPath = ("steps", i, kind)
            group_name = desc.config.arm_group
            if isinstance(body, MotionOptions):
                if body.group is not None:
                    if desc.group_name(body.group) not in desc.groups:
                        self.error((*at, "group"), _unknown("group", body.group, desc.group_names()))
                        continue
                    group_name = desc.group_name(body.group)
                if body.planner is not None:
                    self.planner_name(planning, (*at, "planner"), body.planner)
            if isinstance(body, AddObject):
                if body.name in objects:
                    self.error(
                        (*at, "name"),
                        f"object '{body.name}' already exists: choose another name (or remove_object it first)",
                    )
                # its pose is resolved when the step runs, in the world of that moment
                self.frame_ref(scope, body.object.pose.frame, (*at, "object", "pose", "frame"), inside=(body.name,))
                objects.add(body.name)
                scope = scope.with_object(body.name, body.object)
                continue
            if isinstance(body, DetectGrasps):
                stores.add(body.store)
            if isinstance(body, Pick) and body.candidates == "detected" and body.detections not in stores:
                self.error(
                    (*at, "detections"),
                    f"no detect_grasps step before this one stores grasps as '{body.detections}'; stored: "
                    f"{', '.join(sorted(stores)) or '(none)'}",
                )
            if isinstance(body, AllowCollision):
                names = objects | set(desc.links)
                if body.object not in names:
                    self.error((*at, "object"), _unknown("object or link", body.object, names))
                for j, other in enumerate(body.with_):
                    if other not in names:
                        self.error((*at, "with", j), _unknown("object or link", other, names))
                continue
            ref = getattr(body, "object", None)
            if isinstance(ref, str) and ref not in objects:
                self.error((*at, "object"), _unknown("object", ref, objects))
            if isinstance(body, RemoveObject):
                objects.discard(body.object)
            region = getattr(body, "region", None)
            if isinstance(region, str) and region not in regions:
                self.error((*at, "region"), _unknown("region", region, regions))
            if isinstance(body, Check):
                if body.in_region is not None and body.in_region not in regions:
                    self.error((*at, "in_region"), _unknown("region", body.in_region, regions))
                if body.robot_at is not None and body.robot_at not in desc.named_states:
                    self.error((*at, "robot_at"), _unknown("named state", body.robot_at, desc.named_states))
            elif isinstance(body, DetectGrasps) and body.camera not in cameras:
                self.error((*at, "camera"), _unknown("camera", body.camera, cameras))
            point_frame = getattr(body, "frame", None)
            if isinstance(body, Place | Descend | Check) and isinstance(point_frame, str):
                self.frame_ref(scope, point_frame, (*at, "frame"))
            elif isinstance(body, Move):
                self.move_goal(desc, body, at, group_name, frames, scope)
            elif isinstance(body, Cartesian):
                for j, wp in enumerate(body.waypoints):
                    self.pose_frame(wp, (*at, "waypoints", j), scope)
            elif isinstance(body, Approach) and body.pose is not None:
                self.pose_frame(body.pose, (*at, "pose"), scope)
            elif isinstance(body, GripperStep | Grasp | Release):
                if gripper is None:
                    self.error(at, f"robot '{desc.name}' has no gripper")
                elif body.state is not None:
                    self.gripper_state(desc, (*at, "state"), body.state)
            elif isinstance(body, Attach):
                if body.link is not None and body.link not in desc.links:
                    self.error((*at, "link"), _unknown("link", body.link, desc.links))
                for j, tl in enumerate(body.touch_links or ()):
                    if tl not in desc.links:
                        self.error((*at, "touch_links", j), _unknown("link", tl, desc.links))
        for i, cond in enumerate(task.success):
            self.frame_ref(scope, cond.frame, ("success", i, "frame"))
            if cond.object is not None and cond.object not in objects:
                self.error(("success", i, "object"), _unknown("object", cond.object, objects))
            if cond.in_region is not None and cond.in_region not in regions:
                self.error(("success", i, "in_region"), _unknown("region", cond.in_region, regions))
            if cond.robot_at is not None and cond.robot_at not in desc.named_states:
                self.error(("success", i, "robot_at"), _unknown("named state", cond.robot_at, desc.named_states))

    def frame_cycles(self, task: Task, world: World | None) -> None:
        """A frame that is its own ancestor has no pose: report each cycle once, at its first frame's parent."""
        parents = {n: f.parent for n, f in (world.frames.items() if world is not None else ())}
        parents.update({n: f.parent for n, f in task.frames.items()})
        reported: set[str] = set()
        for start in task.frames:
            chain = [start]
            while chain[-1] in parents and len(chain) <= len(parents):
                nxt = parents[chain[-1]]
                if nxt in chain:
                    cycle = chain[chain.index(nxt) :]
                    if not reported & set(cycle):
                        reported |= set(cycle)
                        shown = " -> ".join([*cycle, nxt])
                        at = next((c for c in cycle if c in task.frames), start)
                        self.error(("frames", at, "parent"), f"frames form a cycle ({shown}): parent one of them "
                                   "to world or a robot link")
                    break
                chain.append(nxt)

    def gripper_state(self, desc: RobotDescription, path: FieldPath, state: str) -> None:
        gripper = desc.config.gripper
        options = [n for n, s in desc.named_states.items() if gripper is not None and s.group == gripper.group]
        if state not in options:
            self.error(path, _unknown("gripper state", state, options))

    def pose_frame(self, pose: Pose, path: FieldPath, scope: _FrameScope) -> None:
        self.frame_ref(scope, pose.frame, (*path, "frame"))

    def move_goal(
        self, desc: RobotDescription, body: Move, at: FieldPath, group: str, frames: set[str], scope: _FrameScope
    ) -> None:
        if body.named is not None:
            states = [
                n
                for n, s in desc.named_states.items()
                if s.group in (group, "arm_and_hand") or set(s.joints) <= set(desc.groups.get(group, ()))
            ]
            if body.named not in desc.named_states:
                self.error((*at, "named"), _unknown("named state", body.named, desc.named_states))
            elif body.named not in states:
                self.error(
                    (*at, "named"),
                    f"named state '{body.named}' belongs to group "
                    f"'{desc.named_states[body.named].group}', not '{group}'",
                )
        if body.ik_seed is not None and body.ik_seed not in desc.named_states:
            self.error((*at, "ik_seed"), _unknown("named state", body.ik_seed, desc.named_states))
        if body.tcp is not None and body.tcp not in frames:
            self.error((*at, "tcp"), _unknown("frame", body.tcp, frames))
        if body.pose is not None:
            self.pose_frame(body.pose, (*at, "pose"), scope)
        if isinstance(body.joints, dict):
            for jn, value in body.joints.items():
                if jn not in desc.groups[group]:
                    self.error(
                        (*at, "joints", jn),
                        _unknown(f"joint of group {group}", jn, desc.groups[group], f"joints of {group}"),
                        key=True,
                    )
                else:
                    self.joint_value(desc, (*at, "joints", jn), jn, value)
        elif isinstance(body.joints, list):
            names = desc.groups[group]
            if len(body.joints) != len(names):
                self.error(
                    (*at, "joints"),
                    f"group '{group}' has {len(names)} joints ({', '.join(names)}), got {len(body.joints)} values",
                )
            else:
                for j, (jn, value) in enumerate(zip(names, body.joints, strict=True)):
                    self.joint_value(desc, (*at, "joints", j), jn, value)

    def resolve_world(self, task: Task, base_dir: Path) -> World | None:
        ref = task.world
        if isinstance(ref, World):
            return ref
        if isinstance(ref, MoveItScene):
            self.moveit_scene(("world", "moveit_scene"), ref.moveit_scene, base_dir)
            return None
        problem = path_problem(ref)
        if problem is not None:
            self.error(("world",), f"world '{printable(ref)}': {problem}: name a world or a world file")
            return None
        path = world_path(ref, base_dir)
        if path is None:
            self.error(("world",), _unknown("world", printable(ref), available_worlds()))
            return None
        try:
            loaded = load_file(path)
            return validate_model(World, loaded)
        except DiagnosticError as exc:
            first = exc.diagnostics[0]
            self.error(
                ("world",),
                f"world '{printable(ref)}' is invalid: {first.file}:{first.line}:{first.column}: {first.message}"
                f" (run manipctl validate {printable(str(path))})",
            )
            return None


def world_path(ref: str, base_dir: Path) -> Path | None:
    """`tabletop` -> worlds/tabletop.yaml; a path stays a path (relative to the task file)."""
    if ref == "empty" and not (worlds_dir() / "empty.yaml").exists():
        return None
    if path_problem(ref) is not None:
        return None
    if ref.endswith((".yaml", ".yml")) or "/" in ref:
        p = Path(ref)
        p = p if p.is_absolute() else (base_dir / p)
    else:
        p = worlds_dir() / f"{ref}.yaml"
    # a symlink loop, a FIFO or a device is a path that exists: load_file says what is wrong with it
    return p if regular_file_problem(p) != "file not found" else None


@dataclass(frozen=True)
class CheckedFile:
    """What the checks of one file found, and the loaded file when it is a task that passed them (what the
    kinematic dry run of `validate --deep`, `manipctl.deep`, goes on with)."""

    diagnostics: list[Diagnostic]
    valid_task: LoadedYaml | None = None


FileCheck = Callable[[Path, list[Diagnostic]], list[Diagnostic]]
"""All diagnostics for one file (empty when it is valid); its warnings are appended to the list given."""


def check_file(path: Path, *, warnings: list[Diagnostic] | None = None) -> list[Diagnostic]:
    """All diagnostics for one file (empty when it is valid).

    `warnings`, when given, receives the file's warnings (they do not make it invalid).
    """
    return inspect_file(path, warnings=warnings).diagnostics


def inspect_file(path: Path, *, warnings: list[Diagnostic] | None = None) -> CheckedFile:
    """`check_file`, keeping the loaded file of a valid task for further checks."""
    checker_warnings: list[Diagnostic] = []
    try:
        return _check_file(path, checker_warnings)
    finally:
        if warnings is not None:
            warnings += checker_warnings


def _check_file(path: Path, warnings: list[Diagnostic]) -> CheckedFile:
    try:
        loaded = load_file(path)
    except DiagnosticError as exc:
        return CheckedFile(list(exc.diagnostics))
    kind = file_kind(path, loaded.data, loaded.source.lines)
    checker = _Checker(loaded)
    checker.warnings = warnings
    try:
        if kind == "robot":
            validate_model(RobotConfig, loaded)
            try:
                desc = load_description(str(path.resolve()))
            except DiagnosticError as exc:
                return CheckedFile(list(exc.diagnostics))
            checker.robot_file(desc)
        elif kind == "world":
            world = validate_model(World, loaded)
            checker.world_objects(world, (), path.parent)
        elif kind == "sweep":
            checker.sweep(validate_model(Sweep, loaded), path.parent)
        else:
            task = validate_model(Task, loaded)
            checker.task(task, path.parent)
            if not checker.errors:
                return CheckedFile([], loaded)
    except DiagnosticError as exc:
        return CheckedFile(list(exc.diagnostics))
    return CheckedFile(checker.errors)


def validate_paths(paths: Sequence[Path], check: FileCheck | None = None) -> Report:
    """Check every file under `paths` (default: tasks/, robots/ and worlds/) with `check` (default:
    `check_file`; `manipctl.deep` adds the dry run of valid tasks)."""
    report = Report()
    for path in collect(paths):
        report.files.append(path)
        diags = check(path, report.warnings) if check is not None else check_file(path, warnings=report.warnings)
        if diags:
            report.failed_files += 1
            report.diagnostics += diags
    if not report.files:
        report.diagnostics.append(Diagnostic(str(paths[0]) if paths else ".", 1, 1, "", "no YAML files found"))
    return report
