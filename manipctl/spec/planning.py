"""Planning configuration with the keys of MoveIt's config files.

A user can paste from `moveit_config.yaml`, `moveit_cpp.yaml`, `ompl_planning.yaml` (under `ompl:`, where
MoveIt 2 loads it, or at the top level), `pilz_industrial_motion_planner_planning.yaml` (under `pilz:`),
`chomp_planning.yaml` / `stomp_planning.yaml` (under `chomp:` / `stomp:`), `kinematics.yaml` and
`trac_ik_kinematics.yaml` (under `kinematics:`): `planning_pipelines` (either MoveItCpp's nested
`pipeline_names` or move_group's map of pipelines), `planner_configs`, per-group settings as keys named after
the group, `kinematics` per group and `plan_request_params`.

What MoveIt can load but this build cannot run (OMPL planner types the OMPL Python bindings lack, planner
parameters they cannot set, the CHOMP and STOMP pipelines) is accepted as long as nothing selects it:
`unavailable_planner_configs` and `unavailable_pipelines` name it, for a warning, and selecting it is an error.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from manipctl.spec.base import Bool, Float, Int, Model, Name, NonNegFloat, PosFloat, PosInt, Str
from manipctl.spec.planner_params import GROWTH_PARAMETERS

# Every OMPL geometric planner we drive, by its MoveIt type name, with the parameters MoveIt's
# ompl_planning.yaml documents for it, limited to what the OMPL 2.0 Python bindings expose (a setter per
# parameter; KPIECE/BKPIECE/LBKPIECE are the bindings' KPIECE1/BKPIECE1/LBKPIECE1). A test checks this
# table against the bindings.
_RRTSTAR_PARAMETERS = (
    "range", "goal_bias", "delay_collision_checking", "rewire_factor", "use_k_nearest", "tree_pruning",
    "prune_threshold", "pruned_measure", "focus_search", "number_sampling_attempts", "new_state_rejection",
    "use_admissible_heuristic", "sample_rejection", "informed_sampling", "ordered_sampling", "ordering_batch_size",
)
"""RRTstar's parameters, shared by its informed variants (InformedRRTstar, SORRTstar)."""

COMPILED_RRTCONNECT = "manipctl::CompiledRRTConnect"
"""The compiled RRTConnect (`manipctl.planning.rrtc`) on the sphere checker (exact verdicts); OMPL's
RRTConnect where the spheres cannot model the robot or world."""

PLANNER_PARAMETERS: dict[str, tuple[str, ...]] = {
    "geometric::RRTConnect": ("range", "intermediate_states"),
    "geometric::RRT": ("range", "goal_bias", "intermediate_states"),
    "geometric::RRTstar": _RRTSTAR_PARAMETERS,
    "geometric::KPIECE": ("range", "goal_bias", "border_fraction", "failed_expansion_score_factor",
                          "min_valid_path_fraction"),
    "geometric::BKPIECE": ("range", "border_fraction", "failed_expansion_score_factor", "min_valid_path_fraction"),
    "geometric::LBKPIECE": ("range", "border_fraction", "min_valid_path_fraction"),
    "geometric::PRM": ("max_nearest_neighbors",),
    "geometric::PRMstar": (),
    "geometric::FMT": ("num_samples", "radius_multiplier", "nearest_k", "cache_cc", "heuristics", "extended_fmt"),
    "geometric::BFMT": ("num_samples", "radius_multiplier", "nearest_k", "heuristics", "cache_cc", "extended_fmt"),
    "geometric::BITstar": (
        "rewire_factor", "samples_per_batch", "use_k_nearest", "use_graph_pruning",
        "prune_threshold_as_fractional_cost_change", "delay_rewiring_to_first_solution",
        "use_just_in_time_sampling", "drop_unconnected_samples_on_prune", "stop_on_each_solution_improvement",
        "use_strict_queue_ordering", "find_approximate_solutions",
    ),
    "geometric::InformedRRTstar": _RRTSTAR_PARAMETERS,
    "geometric::SORRTstar": _RRTSTAR_PARAMETERS,
    "geometric::AORRTC": ("range",),
    COMPILED_RRTCONNECT: ("range", *GROWTH_PARAMETERS),
}
"""Planner types and their parameters: OMPL's geometric planners by their MoveIt names, and manipctl's
compiled RRTConnect (`manipctl.planning.rrtc`: the whole search in compiled code on the sphere checker,
OMPL's RRTConnect where the spheres cannot model the robot or world; its tree balancing and dynamic domains
are `rrtc.Growth`)."""


UNAVAILABLE_PLANNERS: tuple[str, ...] = (
    "geometric::AnytimePathShortening", "geometric::SBL", "geometric::pSBL", "geometric::EST", "geometric::BiEST",
    "geometric::ProjEST", "geometric::TRRT", "geometric::BiTRRT", "geometric::LBTRRT", "geometric::LazyLBTRRT",
    "geometric::PDST", "geometric::STRIDE", "geometric::LazyPRM", "geometric::LazyPRMstar", "geometric::LazyRRT",
    "geometric::pRRT", "geometric::SPARS", "geometric::SPARStwo", "geometric::TrajOpt", "geometric::ABITstar",
    "geometric::AITstar", "geometric::EITstar", "geometric::RRTsharp", "geometric::RRTXstatic",
    "geometric::CForest", "geometric::SST",
)
"""Planner types MoveIt's OMPL interface knows (and its example configs list) that the OMPL 2.0 Python
bindings do not expose: accepted in `planner_configs`, an error when selected."""

UNSETTABLE_PARAMETERS: dict[str, dict[str, float | int | bool | str]] = {
    "geometric::BFMT": {"balanced": 1, "optimality": 1},
}
"""Parameters MoveIt documents for a planner that the bindings have no setter for, with OMPL's default.
A config that gives the default runs (the value is what OMPL uses anyway); any other value cannot be
honoured, so the config is unavailable."""
# BFMT's constructor expands the two trees in turn (SWAP_EVERY_TIME: balanced) and stops at the best path
# (OPTIMALITY), as MoveIt's ompl_planning.yaml comments say ("default: 1" for both).


def planner_type(name: str) -> str | None:
    """The planner type that `name` means: a type (`geometric::RRTConnect`) or its short name
    (`RRTConnect`); None when it is neither."""
    if name in PLANNER_PARAMETERS:
        return name
    for full in PLANNER_PARAMETERS:
        if full.split("::", 1)[1] == name:
            return full
    return None


def unavailable_type(name: str) -> str | None:
    """The planner type a name means when this build lacks it (`SBL`, `geometric::SBL`); None otherwise."""
    full = name if "::" in name else f"geometric::{name}"
    return full if full in UNAVAILABLE_PLANNERS else None


PILZ_PLANNERS: tuple[str, ...] = ("PTP", "LIN")
"""Pilz industrial motion planner ids: synchronized joint-space move and Cartesian straight line."""

KINEMATICS_SOLVERS: dict[str, str] = {
    "kdl_kinematics_plugin/KDLKinematicsPlugin": "dls",
    "trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin": "trac",
    "manipctl/DLS": "dls",
    "manipctl/TracIK": "trac",
    "manipctl/CompiledTracIK": "compiled",
}
"""Accepted `kinematics_solver` names and the manipctl solver each selects."""

PLANNING_PLUGINS: tuple[str, ...] = ("ompl_interface/OMPLPlanner", "pilz_industrial_motion_planner/CommandPlanner")

UNAVAILABLE_PLUGINS: dict[str, str] = {
    "chomp_interface/CHOMPPlanner": "chomp",
    "stomp_moveit/StompPlanner": "stomp",
}
"""MoveIt planning plugins this build lacks, with the pipeline name MoveIt's configs give them."""

PIPELINES: tuple[str, ...] = ("ompl", "pilz")
"""Pipelines this build runs (`planning_pipeline` / `pipeline_names` values)."""
UNAVAILABLE_PIPELINES: tuple[str, ...] = ("chomp", "stomp")

_REQUEST_ADAPTERS = (
    "AddTimeOptimalParameterization",  # move_group's older form kept it among request adapters
    "FixWorkspaceBounds",
    "FixStartStateBounds",
    "FixStartStateCollision",
    "FixStartStatePathConstraints",
    "ResolveConstraintFrames",
    "ValidateWorkspaceBounds",
    "CheckStartStateBounds",
    "CheckStartStateCollision",
    "CheckStartStatePathConstraints",
)
_RESPONSE_ADAPTERS = (
    "AddTimeOptimalParameterization",
    "AddRuckigTrajectorySmoothing",
    "ValidateSolution",
    "DisplayMotionPath",
)
REQUEST_ADAPTERS: tuple[str, ...] = tuple(
    f"{ns}/{name}"
    for ns in ("default_planner_request_adapters", "default_planning_request_adapters")
    for name in _REQUEST_ADAPTERS
)
RESPONSE_ADAPTERS: tuple[str, ...] = tuple(
    f"{ns}/{name}"
    for ns in ("default_planner_response_adapters", "default_planning_response_adapters")
    for name in _RESPONSE_ADAPTERS
)


def _unknown(kind: str, value: str, allowed: tuple[str, ...] | list[str]) -> PydanticCustomError:
    from manipctl.spec.suggest import closest

    hint = closest(value, allowed)
    did = f" (did you mean '{hint}'?)" if hint else ""
    return PydanticCustomError(
        "unknown_name",
        "unknown {kind} '{value}'{did}; supported: {allowed}",
        {"kind": kind, "value": value, "did": did, "allowed": ", ".join(allowed)},
    )


def _string_list(value: Any) -> Any:
    """MoveIt's older configs give lists as one whitespace-separated string (`request_adapters: >- a b`)."""
    if isinstance(value, str):
        return value.split()
    return value


AdapterList = Annotated[
    list[Str], Field(description="Adapter plugin names (a list, or one whitespace-separated string).")
]


class PlannerConfig(Model):
    """One entry of `planner_configs`: an OMPL planner type and its parameters."""

    type: Str = Field(description="Planner type, e.g. `geometric::RRTConnect`.")
    params: dict[Str, Float | Int | Bool | Str] = Field(
        default_factory=dict, description="Planner parameters (`range` [rad], `goal_bias`, ...)."
    )

    @model_validator(mode="before")
    @classmethod
    def _collect_params(cls, data: Any) -> Any:
        # MoveIt writes parameters beside `type`; keep them apart so unknown ones can be named.
        if isinstance(data, dict) and "params" not in data:
            return {"type": data.get("type"), "params": {k: v for k, v in data.items() if k != "type"}} | (
                {} if "type" in data else {"type": None}
            )
        return data

    @classmethod
    def __get_pydantic_json_schema__(cls, core_schema: Any, handler: Any) -> dict[str, Any]:
        return {
            "type": "object",
            "description": cls.__doc__,
            "required": ["type"],
            "properties": {"type": {"enum": [*PLANNER_PARAMETERS, *UNAVAILABLE_PLANNERS]}},
            "additionalProperties": {"type": ["number", "boolean", "string"]},
        }

    @field_validator("type")
    @classmethod
    def _known_type(cls, value: str) -> str:
        if value not in PLANNER_PARAMETERS and value not in UNAVAILABLE_PLANNERS:
            raise _unknown("planner type", value, (*PLANNER_PARAMETERS, *UNAVAILABLE_PLANNERS))
        return value

    @model_validator(mode="after")
    def _known_params(self) -> PlannerConfig:
        if self.type in UNAVAILABLE_PLANNERS:
            return self  # never run, so its parameters are MoveIt's business
        allowed = (*PLANNER_PARAMETERS[self.type], *UNSETTABLE_PARAMETERS.get(self.type, {}))
        for key in self.params:
            if key not in allowed:
                raise _unknown(f"parameter of {self.type}", key, list(allowed) or ["(none)"])
        return self

    @property
    def unavailable(self) -> str | None:
        """Why this build cannot run the config (its type, or a parameter it cannot set); None: it can."""
        if self.type in UNAVAILABLE_PLANNERS:
            return f"type {self.type} is not in this build's OMPL"
        defaults = UNSETTABLE_PARAMETERS.get(self.type, {})
        off = [f"{k}: {self.params[k]}" for k in defaults if k in self.params and self.params[k] != defaults[k]]
        if off:
            shown = ", ".join(f"{k}: {v}" for k, v in defaults.items())
            return f"{', '.join(off)} cannot be set in this build's OMPL (only its default, {shown})"
        return None

    def settable_params(self) -> dict[str, float | int | bool | str]:
        """The parameters handed to the planner: those without a setter are at OMPL's default already."""
        skip = UNSETTABLE_PARAMETERS.get(self.type, {})
        return {k: v for k, v in self.params.items() if k not in skip}


class GroupPlanning(Model):
    """Per-group settings of ompl_planning.yaml (written under the group's name)."""

    planner_configs: list[Str] = Field(default_factory=list, description="Planner config names for this group.")
    default_planner_config: Str | None = Field(default=None, description="The planner config used by default.")
    projection_evaluator: Str | None = Field(
        default=None, description="KPIECE-family projection, e.g. `joints(panda_joint1,panda_joint2)`."
    )
    longest_valid_segment_fraction: Annotated[Float, Field(gt=0, le=1)] | None = Field(
        default=None, description="Collision-check resolution as a fraction of the state space extent."
    )
    enforce_joint_model_state_space: Bool | None = Field(default=None, description="Accepted, no effect.")


class PipelineConfig(Model):
    """One planning pipeline: the `ompl:` / `pilz:` block of moveit_cpp.yaml (a pasted ompl_planning.yaml, with
    its `planner_configs` and per-group blocks, or pilz_industrial_motion_planner_planning.yaml), or an entry
    of move_group's pipelines. A CHOMP or STOMP pipeline's own parameters are kept, unchecked, in `parameters`
    (this build cannot run those pipelines). Other keys are per-group settings."""

    model_config = Model.model_config | {"extra": "allow"}

    planning_plugin: Str | None = Field(default=None, description="Plugin name (MoveIt up to Iron).")
    planning_plugins: list[Str] | None = Field(default=None, description="Plugin names (MoveIt Jazzy and later).")
    request_adapters: AdapterList = Field(default_factory=list)
    response_adapters: AdapterList = Field(default_factory=list)
    start_state_max_bounds_error: NonNegFloat = Field(
        default=0.05, description="How far outside its bounds the start state may be and still be fixed [rad]."
    )
    planner_configs: dict[Name, PlannerConfig] = Field(
        default_factory=dict, description="Named planner configurations (ompl_planning.yaml)."
    )
    default_planner_config: Str | None = Field(
        default=None, description="The pipeline's default planner (Pilz: `PTP`, `LIN`)."
    )
    capabilities: Str | None = Field(default=None, description="move_group capabilities; accepted, no effect.")
    parameters: dict[Str, Any] = Field(
        default_factory=dict, description="A CHOMP / STOMP pipeline's parameters (accepted, never run)."
    )

    __pydantic_extra__: dict[str, GroupPlanning] = Field(init=False)

    @model_validator(mode="before")
    @classmethod
    def _foreign_parameters(cls, data: Any) -> Any:
        # a pipeline this build cannot run: its own keys are not ours to check
        if isinstance(data, dict) and "parameters" not in data and _foreign(data):
            own = {"planning_plugin", "planning_plugins", "request_adapters", "response_adapters"}
            return {k: v for k, v in data.items() if k in own} | {
                "parameters": {k: v for k, v in data.items() if k not in own}
            }
        return data

    @field_validator("request_adapters", "response_adapters", mode="before")
    @classmethod
    def _split(cls, value: Any) -> Any:
        return _string_list(value)

    @field_validator("planning_plugin")
    @classmethod
    def _known_plugin(cls, value: str | None) -> str | None:
        if value is not None and value not in PLANNING_PLUGINS and value not in UNAVAILABLE_PLUGINS:
            raise _unknown("planning plugin", value, (*PLANNING_PLUGINS, *UNAVAILABLE_PLUGINS))
        return value

    @field_validator("planning_plugins")
    @classmethod
    def _known_plugins(cls, value: list[str] | None) -> list[str] | None:
        for v in value or ():
            if v not in PLANNING_PLUGINS and v not in UNAVAILABLE_PLUGINS:
                raise _unknown("planning plugin", v, (*PLANNING_PLUGINS, *UNAVAILABLE_PLUGINS))
        return value

    @field_validator("request_adapters")
    @classmethod
    def _known_request(cls, value: list[str]) -> list[str]:
        for v in value:
            if v not in REQUEST_ADAPTERS:
                raise _unknown("request adapter", v, REQUEST_ADAPTERS[len(_REQUEST_ADAPTERS) :])
        return value

    @field_validator("response_adapters")
    @classmethod
    def _known_response(cls, value: list[str]) -> list[str]:
        for v in value:
            if v not in RESPONSE_ADAPTERS:
                raise _unknown("response adapter", v, RESPONSE_ADAPTERS[len(_RESPONSE_ADAPTERS) :])
        return value

    @property
    def plugins(self) -> tuple[str, ...]:
        return (*([self.planning_plugin] if self.planning_plugin else []), *(self.planning_plugins or []))

    @property
    def unavailable(self) -> str | None:
        """The plugin this build lacks (CHOMP, STOMP), if the pipeline names one."""
        return next((p for p in self.plugins if p in UNAVAILABLE_PLUGINS), None)

    @property
    def groups(self) -> dict[str, GroupPlanning]:
        return dict(self.__pydantic_extra__ or {})


def _foreign(data: dict[str, Any]) -> bool:
    plugins = data.get("planning_plugins")
    names = [data.get("planning_plugin"), *(plugins if isinstance(plugins, list) else [])]
    return any(isinstance(n, str) and n in UNAVAILABLE_PLUGINS for n in names)


class PipelineNames(Model):
    """MoveItCpp's nested form: `planning_pipelines: {pipeline_names: [ompl]}`."""

    pipeline_names: list[Str] = Field(min_length=1, description="Pipelines to load, e.g. [ompl, pilz].")


class KinematicsConfig(Model):
    """One group of kinematics.yaml."""

    kinematics_solver: Str = Field(
        default="trac_ik_kinematics_plugin/TRAC_IKKinematicsPlugin",
        description="IK solver plugin name (KDL -> damped least squares; TRAC-IK -> Newton + LM with restarts).",
    )
    kinematics_solver_search_resolution: PosFloat = Field(default=0.005, description="Search resolution [rad].")
    kinematics_solver_timeout: PosFloat = Field(default=0.05, description="Timeout per attempt [s].")
    kinematics_solver_attempts: PosInt = Field(default=3, description="Attempts (random restarts).")
    position_only_ik: Bool = Field(default=False, description="Solve for position only, ignore orientation.")
    free_axis: Annotated[list[Float], Field(min_length=3, max_length=3)] | None = Field(
        default=None,
        description="5-DoF mode: the tool-frame axis whose rotation is left free (e.g. [0, 0, 1] for the "
        "approach axis of a 5-DoF arm).",
    )
    tolerance: PosFloat = Field(default=1e-5, description="Convergence tolerance on the pose error [m, rad].")
    epsilon: PosFloat | None = Field(
        default=None, description="TRAC-IK's name for the tolerance (trac_ik_kinematics.yaml) [m, rad]."
    )
    solve_type: Literal["Speed", "Distance", "Manip1", "Manip2"] = Field(
        default="Speed",
        description="TRAC-IK's solve type: Speed returns the first solution; Distance (closest to the seed), "
        "Manip1 (largest sqrt(det(J J^T))) and Manip2 (largest smallest/largest singular value ratio) search the "
        "whole timeout (in a run: its iteration budget) and return the best solution found.",
    )

    @model_validator(mode="before")
    @classmethod
    def _epsilon(cls, data: Any) -> Any:
        # trac_ik_kinematics.yaml calls the tolerance `epsilon`
        if isinstance(data, dict) and "epsilon" in data and "tolerance" not in data:
            return {**data, "tolerance": data["epsilon"]}
        return data

    @model_validator(mode="after")
    def _one_tolerance(self) -> KinematicsConfig:
        if self.epsilon is not None and self.epsilon != self.tolerance:
            raise ValueError(f"epsilon {self.epsilon} and tolerance {self.tolerance} disagree: give one of them")
        return self

    @field_validator("kinematics_solver")
    @classmethod
    def _known_solver(cls, value: str) -> str:
        if value not in KINEMATICS_SOLVERS:
            raise _unknown("kinematics solver", value, tuple(KINEMATICS_SOLVERS))
        return value


class PlanRequestParams(Model):
    """`plan_request_params` of moveit_cpp.yaml: defaults of every plan request."""

    planning_attempts: PosInt = Field(default=1, description="Attempts; the shortest solution is kept.")
    planning_pipeline: Str = Field(default="ompl", description="Pipeline name: `ompl` or `pilz`.")
    planner_id: Str | None = Field(default=None, description="Planner config name or type (e.g. RRTConnect, PTP).")
    planning_time: PosFloat = Field(default=5.0, description="Time budget per attempt [s].")
    max_velocity_scaling_factor: Annotated[Float, Field(gt=0, le=1)] = Field(
        default=1.0, description="Fraction of the velocity limits."
    )
    max_acceleration_scaling_factor: Annotated[Float, Field(gt=0, le=1)] = Field(
        default=1.0, description="Fraction of the acceleration limits."
    )


class PlanningConfig(Model):
    """Planning settings, with MoveIt's keys. Unknown top-level keys are per-group settings."""

    model_config = Model.model_config | {"extra": "allow"}

    planning_plugin: Str | None = Field(default=None, description="Default planning plugin (move_group form).")
    planning_plugins: list[Str] | None = Field(
        default=None, description="ompl_planning.yaml pasted at the top level: the OMPL pipeline's plugins."
    )
    request_adapters: AdapterList = Field(default_factory=list, description="Top-level form of the OMPL pipeline's.")
    response_adapters: AdapterList = Field(
        default_factory=list, description="Top-level form of the OMPL pipeline's."
    )
    default_planner_config: Str | None = Field(default=None, description="Default planner of every group.")
    capabilities: Str | None = Field(default=None, description="move_group capabilities; accepted, no effect.")
    planning_pipelines: PipelineNames | dict[Name, PipelineConfig] | None = Field(
        default=None, description="Pipelines: MoveItCpp's `{pipeline_names: [...]}` or a map name -> pipeline."
    )
    ompl: PipelineConfig | None = Field(default=None, description="The OMPL pipeline (moveit_cpp.yaml form).")
    pilz: PipelineConfig | None = Field(default=None, description="The Pilz pipeline (moveit_cpp.yaml form).")
    pilz_industrial_motion_planner: PipelineConfig | None = Field(
        default=None, description="The Pilz pipeline under the name MoveIt 2's tutorials give it."
    )
    chomp: PipelineConfig | None = Field(default=None, description="chomp_planning.yaml; accepted, never run.")
    stomp: PipelineConfig | None = Field(default=None, description="stomp_planning.yaml; accepted, never run.")
    planning_scene_monitor_options: dict[Str, Any] | None = Field(
        default=None, description="moveit_cpp.yaml's scene monitor (ROS topics); accepted, no effect."
    )
    planner_configs: dict[Name, PlannerConfig] = Field(
        default_factory=dict, description="Named planner configurations."
    )
    longest_valid_segment_fraction: Annotated[Float, Field(gt=0, le=1)] | None = Field(
        default=None, description="Default collision-check resolution (fraction of the space extent)."
    )
    simplify_solutions: Bool | None = Field(default=None, description="Simplify paths after planning.")
    kinematics: dict[Name, KinematicsConfig] = Field(default_factory=dict, description="kinematics.yaml by group.")
    plan_request_params: PlanRequestParams | None = Field(default=None)

    __pydantic_extra__: dict[str, GroupPlanning] = Field(init=False)

    @field_validator("request_adapters", "response_adapters", mode="before")
    @classmethod
    def _split(cls, value: Any) -> Any:
        return _string_list(value)

    @field_validator("request_adapters")
    @classmethod
    def _known_request(cls, value: list[str]) -> list[str]:
        return PipelineConfig._known_request(value)

    @field_validator("response_adapters")
    @classmethod
    def _known_response(cls, value: list[str]) -> list[str]:
        return PipelineConfig._known_response(value)

    @field_validator("planning_plugins")
    @classmethod
    def _known_plugins(cls, value: list[str] | None) -> list[str] | None:
        return PipelineConfig._known_plugins(value)

    @property
    def groups(self) -> dict[str, GroupPlanning]:
        """Per-group settings: the keys that are not planning keys, and the OMPL block's per-group blocks
        (where both give a group, the top-level keys win key by key)."""
        out = dict(self.ompl.groups) if self.ompl is not None else {}
        for name, settings in (self.__pydantic_extra__ or {}).items():
            below = out.get(name)
            out[name] = settings if below is None else below.model_copy(
                update={k: getattr(settings, k) for k in settings.model_fields_set}
            )
        return out

    @property
    def all_planner_configs(self) -> dict[str, PlannerConfig]:
        """Every planner config: the OMPL block's and the top-level ones (these win on a shared name)."""
        return {**(self.ompl.planner_configs if self.ompl is not None else {}), **self.planner_configs}

    def pipelines(self) -> dict[str, PipelineConfig]:
        """The pipeline blocks given, by name (move_group's map and the moveit_cpp.yaml blocks)."""
        out = dict(self.planning_pipelines) if isinstance(self.planning_pipelines, dict) else {}
        for name in ("ompl", "pilz", "pilz_industrial_motion_planner", "chomp", "stomp"):
            block = getattr(self, name)
            if block is not None:
                out[name] = block
        return out

    def unavailable_pipelines(self) -> list[str]:
        """Pipelines that are configured or loaded but that this build cannot run (CHOMP, STOMP)."""
        names = [n for n, p in self.pipelines().items() if p.unavailable is not None or n in UNAVAILABLE_PIPELINES]
        if isinstance(self.planning_pipelines, PipelineNames):
            names += [n for n in self.planning_pipelines.pipeline_names if n in UNAVAILABLE_PIPELINES]
        return sorted(set(names))

    def unavailable_planner_configs(self) -> dict[str, str]:
        """Planner configs this build cannot run, with the reason."""
        out: dict[str, str] = {}
        for name, cfg in self.all_planner_configs.items():
            why = cfg.unavailable
            if why is not None:
                out[name] = why
        return out

    def available_planners(self) -> list[str]:
        """What a step's `planner` or a `planner_id` may name: the runnable configs, Pilz ids, OMPL types."""
        configs = [n for n, c in self.all_planner_configs.items() if c.unavailable is None]
        names = [*configs, *PILZ_PLANNERS, *(t.split("::", 1)[1] for t in PLANNER_PARAMETERS)]
        return list(dict.fromkeys(names))


def pipeline_name(name: str) -> str:
    """A pipeline name as this build knows it: MoveIt 2's `pilz_industrial_motion_planner` is `pilz`."""
    return "pilz" if name == "pilz_industrial_motion_planner" else name


def rename_groups(raw: dict[str, Any], aliases: dict[str, str]) -> dict[str, Any]:
    """A raw planning mapping with every per-group key given by a MoveIt group name (`aliases`: MoveIt name
    -> the robot's group) renamed to the robot's group; a group given under both names is merged (the robot's
    name wins key by key)."""
    if not aliases:
        return raw

    def renamed(block: dict[str, Any], skip: frozenset[str]) -> dict[str, Any]:
        out: dict[str, Any] = {}
        moved: dict[str, Any] = {}
        for key, value in block.items():
            target = aliases.get(key) if key not in skip else None
            if target is not None and isinstance(value, dict):
                moved[target] = merge_planning(moved.get(target, {}), value)
            else:
                out[key] = value
        for target, value in moved.items():
            existing = out.get(target)
            out[target] = merge_planning(value, existing) if isinstance(existing, dict) else value
        return out

    planning_keys = frozenset(PlanningConfig.model_fields)
    pipeline_keys = frozenset(PipelineConfig.model_fields)
    out = renamed(raw, planning_keys)
    for block in ("ompl",):
        if isinstance(out.get(block), dict):
            out[block] = renamed(out[block], pipeline_keys)
    if isinstance(out.get("kinematics"), dict):
        out["kinematics"] = renamed(out["kinematics"], frozenset())
    return out


def merge_planning(base: dict[str, Any], override: dict[str, Any]) -> dict[str, Any]:
    """Deep-merge two raw planning mappings; the override wins key by key, lists are replaced."""
    out = dict(base)
    for key, value in override.items():
        if isinstance(value, dict) and isinstance(out.get(key), dict):
            out[key] = merge_planning(out[key], value)
        else:
            out[key] = value
    return out


__all__ = [
    "COMPILED_RRTCONNECT",
    "KINEMATICS_SOLVERS",
    "PILZ_PLANNERS",
    "PLANNER_PARAMETERS",
    "UNAVAILABLE_PIPELINES",
    "UNAVAILABLE_PLANNERS",
    "UNAVAILABLE_PLUGINS",
    "UNSETTABLE_PARAMETERS",
    "GroupPlanning",
    "KinematicsConfig",
    "PipelineConfig",
    "PlanRequestParams",
    "PlannerConfig",
    "PlanningConfig",
    "merge_planning",
    "pipeline_name",
    "planner_type",
    "rename_groups",
    "unavailable_type",
]
