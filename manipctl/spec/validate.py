"""`manipctl validate`: schema and semantic checks of task, robot and world files, all errors reported."""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

from pydantic import ValidationError

from manipctl.robot.description import RobotDescription, RobotNotFound, load_description
from manipctl.robot.resources import available_worlds, project_root, worlds_dir
from manipctl.spec.diagnostics import Diagnostic, DiagnosticError, FieldPath
from manipctl.spec.loader import LoadedYaml, load_file
from manipctl.spec.planning import PILZ_PLANNERS, PLANNER_PARAMETERS, PlanningConfig, merge_planning, planner_type
from manipctl.spec.poses import Pose
from manipctl.spec.robot import RobotConfig
from manipctl.spec.scene import MeshObject, MoveItScene, World
from manipctl.spec.suggest import closest
from manipctl.spec.sweep import Sweep
from manipctl.spec.task import Task
from manipctl.spec.validation import validate_model
from manipctl.steps.add_object import AddObject
from manipctl.steps.allow_collision import AllowCollision
from manipctl.steps.approach import Approach
from manipctl.steps.attach import Attach
from manipctl.steps.base import MotionOptions
from manipctl.steps.cartesian import Cartesian
from manipctl.steps.check import Check
from manipctl.steps.detect_grasps import DetectGrasps
from manipctl.steps.grasp import Grasp
from manipctl.steps.gripper import Gripper as GripperStep
from manipctl.steps.move import Move
from manipctl.steps.release import Release
from manipctl.steps.remove_object import RemoveObject

if TYPE_CHECKING:
    from manipctl.spec.deep import DeepSession

FileKind = Literal["task", "robot", "world", "sweep"]


@dataclass
class Report:
    """What `validate` found."""

    files: list[Path] = field(default_factory=list)
    diagnostics: list[Diagnostic] = field(default_factory=list)
    failed_files: int = 0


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
        if p.is_dir():
            out += sorted(q for q in p.rglob("*.yaml") if q.is_file())
            out += sorted(q for q in p.rglob("*.yml") if q.is_file())
        else:
            out.append(p)
    return out


def _unknown(kind: str, name: str, options: Iterable[str], plural: str | None = None) -> str:
    opts = sorted(set(options))
    hint = closest(name, opts)
    did = f" (did you mean '{hint}'?)" if hint else ""
    return f"unknown {kind} '{name}'{did}; {plural or kind + 's'}: {', '.join(opts) or '(none)'}"


class _Checker:
    """Semantic checks that need more than one model: references between task, robot and world."""

    def __init__(self, loaded: LoadedYaml) -> None:
        self.loaded = loaded
        self.errors: list[Diagnostic] = []

    def error(self, path: FieldPath, message: str, *, key: bool = False) -> None:
        self.errors.append(self.loaded.diagnostic(path, message, prefer_key=key))

    # --- robots ---------------------------------------------------------------------------------------
    def robot_file(self, desc: RobotDescription) -> None:
        cfg = desc.config
        self.robot_refs(desc, cfg)
        if "planning" in self.loaded.data:  # without it there is nothing to check (and no sub-tree to validate)
            self.planning(desc, cfg.planning, ("planning",), raw=self.loaded.data["planning"])

    def robot_refs(self, desc: RobotDescription, cfg: RobotConfig) -> None:
        links, joints, groups = set(desc.links), desc.joints, desc.groups
        if cfg.base_link not in links:
            self.error(("base_link",), _unknown("link", cfg.base_link, links))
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
            for i, j in enumerate(g.joints):
                if j not in joints:
                    self.error(("gripper", "joints", i), _unknown("joint", j, joints))
            if g.width.joint not in joints:
                self.error(("gripper", "width", "joint"), _unknown("joint", g.width.joint, joints))
            for key, state_name in (("open_state", g.open_state), ("closed_state", g.closed_state)):
                if state_name not in desc.named_states:
                    self.error(("gripper", key), _unknown("named state", state_name, desc.named_states))
            for i, link in enumerate(g.finger_links):
                if link not in links:
                    self.error(("gripper", "finger_links", i), _unknown("link", link, links))
        for name, state in cfg.named_states.items():
            if state.group not in groups:
                self.error(("named_states", name, "group"), _unknown("group", state.group, groups))
            for jn, value in state.joints.items():
                self.joint_value(desc, ("named_states", name, "joints", jn), jn, value)
        for jn in cfg.joint_limits:
            if jn not in joints:
                self.error(("joint_limits", jn), _unknown("joint", jn, desc.movable_joints()), key=True)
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
        groups = desc.groups
        for g in cfg.groups:
            if g not in groups:
                hint = closest(g, [*PlanningConfig.model_fields, *groups])
                did = f" (did you mean '{hint}'?)" if hint else ""
                self.error(
                    (*path, g),
                    f"'{g}' is neither a planning key nor a group{did}; groups: {', '.join(groups)}",
                    key=True,
                )
        for g in cfg.kinematics:
            if g not in groups:
                self.error((*path, "kinematics", g), _unknown("group", g, groups), key=True)
        for g, settings in cfg.groups.items():
            for i, name in enumerate(settings.planner_configs):
                if name not in cfg.planner_configs:
                    self.error((*path, g, "planner_configs", i), _unknown("planner config", name, cfg.planner_configs))
        params = cfg.plan_request_params
        if params is not None and params.planner_id is not None:
            self.planner_name(cfg, (*path, "plan_request_params", "planner_id"), params.planner_id)
        return cfg

    def planner_name(self, cfg: PlanningConfig | None, path: FieldPath, name: str) -> None:
        short = {t.split("::")[-1] for t in PLANNER_PARAMETERS}
        configs = set(cfg.planner_configs) if cfg is not None else set()
        if name in configs or name in PILZ_PLANNERS or planner_type(name) is not None:
            return
        hint = closest(name, [*configs, *PILZ_PLANNERS, *PLANNER_PARAMETERS, *short])
        did = f" (did you mean '{hint}'?)" if hint else ""
        self.error(
            path,
            f"unknown planner '{name}'{did}; use a planner config ({', '.join(sorted(configs)) or 'none'})"
            f", Pilz {' or '.join(PILZ_PLANNERS)}, or an OMPL type such as geometric::RRTConnect "
            "(listed by an unknown planner_configs type)",
        )

    # --- worlds ---------------------------------------------------------------------------------------
    def world_objects(self, world: World, prefix: FieldPath, base_dir: Path) -> None:
        for name, obj in world.objects.items():
            if isinstance(obj, MeshObject) and not (base_dir / obj.file).exists():
                self.error((*prefix, "objects", name, "file"), f"mesh file not found: {base_dir / obj.file}")
        if world.moveit_scene is not None and not (base_dir / world.moveit_scene).exists():
            self.error((*prefix, "moveit_scene"), f"file not found: {base_dir / world.moveit_scene}")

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
            merged = merge_planning(desc.config.planning, loaded.data.get("planning") or {})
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
        if world is not None and not isinstance(task.world, str | MoveItScene):
            self.world_objects(world, ("world",), base_dir)
        planning: PlanningConfig | None = None
        merged = merge_planning(desc.config.planning, data.get("planning") or {})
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
        for name, obj in task.objects.items():
            if isinstance(obj, MeshObject) and not (base_dir / obj.file).exists():
                self.error(("objects", name, "file"), f"mesh file not found: {base_dir / obj.file}")
        world_objects = dict(world.objects) if world is not None else {}
        objects = set(world_objects) | set(task.objects)
        regions = set(task.regions) | (set(world.regions) if world is not None else set())
        frames = (
            set(task.frames) | (set(world.frames) if world is not None else set()) | set(desc.links) | {"world", "tcp"}
        )
        cameras = set(task.cameras) | (set(world.cameras) if world is not None else set())
        for name, f in task.frames.items():
            if f.parent not in frames:
                self.error(("frames", name, "parent"), _unknown("frame", f.parent, frames))
        for name, cam in task.cameras.items():
            if cam.frame not in frames:
                self.error(("cameras", name, "frame"), _unknown("frame", cam.frame, frames))
        seen_names: dict[str, int] = {}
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
                    if body.group not in desc.groups:
                        self.error((*at, "group"), _unknown("group", body.group, desc.groups))
                        continue
                    group_name = body.group
                if body.planner is not None:
                    self.planner_name(planning, (*at, "planner"), body.planner)
            if isinstance(body, AddObject):
                objects.add(body.name)
                continue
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
            elif isinstance(body, Move):
                self.move_goal(desc, body, at, group_name, frames, objects)
            elif isinstance(body, Cartesian):
                for j, wp in enumerate(body.waypoints):
                    self.pose_frame(wp, (*at, "waypoints", j), frames, objects)
            elif isinstance(body, Approach) and body.pose is not None:
                self.pose_frame(body.pose, (*at, "pose"), frames, objects)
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
            if cond.object is not None and cond.object not in objects:
                self.error(("success", i, "object"), _unknown("object", cond.object, objects))
            if cond.in_region is not None and cond.in_region not in regions:
                self.error(("success", i, "in_region"), _unknown("region", cond.in_region, regions))
            if cond.robot_at is not None and cond.robot_at not in desc.named_states:
                self.error(("success", i, "robot_at"), _unknown("named state", cond.robot_at, desc.named_states))

    def gripper_state(self, desc: RobotDescription, path: FieldPath, state: str) -> None:
        gripper = desc.config.gripper
        options = [n for n, s in desc.named_states.items() if gripper is not None and s.group == gripper.group]
        if state not in options:
            self.error(path, _unknown("gripper state", state, options))

    def pose_frame(self, pose: Pose, path: FieldPath, frames: set[str], objects: set[str]) -> None:
        if pose.frame not in frames | objects:
            self.error((*path, "frame"), _unknown("frame", pose.frame, frames | objects))

    def move_goal(
        self, desc: RobotDescription, body: Move, at: FieldPath, group: str, frames: set[str], objects: set[str]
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
            self.pose_frame(body.pose, (*at, "pose"), frames, objects)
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
            if not (base_dir / ref.moveit_scene).exists():
                self.error(("world", "moveit_scene"), f"file not found: {base_dir / ref.moveit_scene}")
            return None
        path = world_path(ref, base_dir)
        if path is None:
            self.error(("world",), _unknown("world", ref, available_worlds()))
            return None
        try:
            loaded = load_file(path)
            return validate_model(World, loaded)
        except DiagnosticError:
            self.error(("world",), f"world '{ref}' is invalid: run manipctl validate {path}")
            return None


def world_path(ref: str, base_dir: Path) -> Path | None:
    """`tabletop` -> worlds/tabletop.yaml; a path stays a path (relative to the task file)."""
    if ref == "empty" and not (worlds_dir() / "empty.yaml").exists():
        return None
    if ref.endswith((".yaml", ".yml")) or "/" in ref:
        p = Path(ref)
        p = p if p.is_absolute() else (base_dir / p)
        return p if p.exists() else None
    p = worlds_dir() / f"{ref}.yaml"
    return p if p.exists() else None


def check_file(path: Path, deep: bool = False, *, session: DeepSession | None = None) -> list[Diagnostic]:
    """All diagnostics for one file (empty when it is valid).

    `deep`: a task file without schema or semantic errors then also gets the kinematic dry run of
    `manipctl.spec.deep` (robot model and collision world, no simulation); `session` shares its robot models
    between files.
    """
    try:
        loaded = load_file(path)
    except DiagnosticError as exc:
        return list(exc.diagnostics)
    kind = file_kind(path, loaded.data, loaded.source.lines)
    checker = _Checker(loaded)
    try:
        if kind == "robot":
            validate_model(RobotConfig, loaded)
            try:
                desc = load_description(str(path.resolve()))
            except DiagnosticError as exc:
                return list(exc.diagnostics)
            checker.robot_file(desc)
        elif kind == "world":
            world = validate_model(World, loaded)
            checker.world_objects(world, (), path.parent)
        elif kind == "sweep":
            checker.sweep(validate_model(Sweep, loaded), path.parent)
        else:
            task = validate_model(Task, loaded)
            checker.task(task, path.parent)
            if deep and not checker.errors:
                from manipctl.spec.deep import DeepSession  # pinocchio and coal: only for --deep

                return (session or DeepSession()).check(path, loaded)
    except DiagnosticError as exc:
        return list(exc.diagnostics)
    return checker.errors


def validate_paths(paths: Sequence[Path], deep: bool = False) -> Report:
    report = Report()
    session: DeepSession | None = None
    if deep:
        from manipctl.spec.deep import DeepSession

        session = DeepSession()
    for path in collect(paths):
        report.files.append(path)
        diags = check_file(path, deep, session=session)
        if diags:
            report.failed_files += 1
            report.diagnostics += diags
    if not report.files:
        report.diagnostics.append(Diagnostic(str(paths[0]) if paths else ".", 1, 1, "", "no YAML files found"))
    return report
