"""Planning configuration with the keys of MoveIt's config files.

A user can paste from `moveit_config.yaml`, `moveit_cpp.yaml`, `ompl_planning.yaml` and `kinematics.yaml`:
`planning_pipelines` (either MoveItCpp's nested `pipeline_names` or move_group's map of pipelines),
`planner_configs`, per-group settings as top-level keys named after the group, `kinematics` per group and
`plan_request_params`.
"""

from __future__ import annotations

from typing import Annotated, Any

from pydantic import Field, field_validator, model_validator
from pydantic_core import PydanticCustomError

from manipctl.spec.base import Bool, Float, Int, Model, Name, NonNegFloat, PosFloat, PosInt, Str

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
    "manipctl::CompiledRRTConnect": ("range",),
}
"""Planner types and their parameters: OMPL's geometric planners by their MoveIt names, and manipctl's
compiled RRTConnect (`manipctl.planning.rrtc`: the whole search in compiled code on the sphere checker,
OMPL's RRTConnect where the spheres cannot model the robot or world)."""


def planner_type(name: str) -> str | None:
    """The planner type that `name` means: a type (`geometric::RRTConnect`) or its short name
    (`RRTConnect`); None when it is neither."""
    if name in PLANNER_PARAMETERS:
        return name
    for full in PLANNER_PARAMETERS:
        if full.split("::", 1)[1] == name:
            return full
    return None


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
            "properties": {"type": {"enum": list(PLANNER_PARAMETERS)}},
            "additionalProperties": {"type": ["number", "boolean", "string"]},
        }

    @field_validator("type")
    @classmethod
    def _known_type(cls, value: str) -> str:
        if value not in PLANNER_PARAMETERS:
            raise _unknown("planner type", value, tuple(PLANNER_PARAMETERS))
        return value

    @model_validator(mode="after")
    def _known_params(self) -> PlannerConfig:
        allowed = PLANNER_PARAMETERS[self.type]
        for key in self.params:
            if key not in allowed:
                raise _unknown(f"parameter of {self.type}", key, list(allowed) or ["(none)"])
        return self


class PipelineConfig(Model):
    """One planning pipeline (the `ompl:` block of moveit_cpp.yaml or an entry of move_group's pipelines)."""

    planning_plugin: Str | None = Field(default=None, description="Plugin name (MoveIt up to Iron).")
    planning_plugins: list[Str] | None = Field(default=None, description="Plugin names (MoveIt Jazzy and later).")
    request_adapters: AdapterList = Field(default_factory=list)
    response_adapters: AdapterList = Field(default_factory=list)
    start_state_max_bounds_error: NonNegFloat = Field(
        default=0.05, description="How far outside its bounds the start state may be and still be fixed [rad]."
    )

    @field_validator("request_adapters", "response_adapters", mode="before")
    @classmethod
    def _split(cls, value: Any) -> Any:
        return _string_list(value)

    @field_validator("planning_plugin")
    @classmethod
    def _known_plugin(cls, value: str | None) -> str | None:
        if value is not None and value not in PLANNING_PLUGINS:
            raise _unknown("planning plugin", value, PLANNING_PLUGINS)
        return value

    @field_validator("planning_plugins")
    @classmethod
    def _known_plugins(cls, value: list[str] | None) -> list[str] | None:
        for v in value or ():
            if v not in PLANNING_PLUGINS:
                raise _unknown("planning plugin", v, PLANNING_PLUGINS)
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


class PipelineNames(Model):
    """MoveItCpp's nested form: `planning_pipelines: {pipeline_names: [ompl]}`."""

    pipeline_names: list[Str] = Field(min_length=1, description="Pipelines to load, e.g. [ompl, pilz].")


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
    planning_pipelines: PipelineNames | dict[Name, PipelineConfig] | None = Field(
        default=None, description="Pipelines: MoveItCpp's `{pipeline_names: [...]}` or a map name -> pipeline."
    )
    ompl: PipelineConfig | None = Field(default=None, description="The OMPL pipeline (moveit_cpp.yaml form).")
    pilz: PipelineConfig | None = Field(default=None, description="The Pilz pipeline (moveit_cpp.yaml form).")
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

    @property
    def groups(self) -> dict[str, GroupPlanning]:
        """Per-group settings (the keys that are not planning keys)."""
        return dict(self.__pydantic_extra__ or {})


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
    "KINEMATICS_SOLVERS",
    "PILZ_PLANNERS",
    "PLANNER_PARAMETERS",
    "GroupPlanning",
    "KinematicsConfig",
    "PipelineConfig",
    "PlanRequestParams",
    "PlannerConfig",
    "PlanningConfig",
    "merge_planning",
    "planner_type",
]
