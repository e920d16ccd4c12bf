"""What each planner parameter (OMPL's, and the compiled RRTConnect's) accepts, so that a bad value is a
validation error and not a crash of the planner's setter (or a silent misconfiguration) when a step plans.

Ranges are OMPL's: probabilities and fractions in [0, 1], distances and factors positive, counts positive
integers. OMPL's boolean parameters are written `true`/`false`, or `0`/`1` as MoveIt's ompl_planning.yaml files
often do; any other value (`no`, `off`, `"yes"`) is an error.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Literal

__all__ = ["DOMAIN_MIN_RADIUS_RANGES", "DOMAIN_RADIUS_RANGES", "GROWTH_PARAMETERS", "PARAMETER_KINDS",
           "domain_problem", "parameter_problem"]

Kind = Literal["fraction", "nonneg", "positive", "count", "bool"]

_FRACTIONS = ("goal_bias", "border_fraction", "min_valid_path_fraction", "failed_expansion_score_factor",
              "prune_threshold", "prune_threshold_as_fractional_cost_change", "domain_alpha")
_NONNEG = ("range",)
_POSITIVE = ("rewire_factor", "radius_multiplier", "tree_ratio", "domain_radius", "domain_min_radius")
_COUNTS = ("max_nearest_neighbors", "num_samples", "samples_per_batch", "number_sampling_attempts",
           "ordering_batch_size")
_BOOLS = (
    "intermediate_states", "delay_collision_checking", "use_k_nearest", "tree_pruning", "pruned_measure",
    "focus_search", "new_state_rejection", "use_admissible_heuristic", "sample_rejection", "informed_sampling",
    "ordered_sampling", "nearest_k", "cache_cc", "heuristics", "extended_fmt", "use_graph_pruning",
    "delay_rewiring_to_first_solution", "use_just_in_time_sampling", "drop_unconnected_samples_on_prune",
    "stop_on_each_solution_improvement", "use_strict_queue_ordering", "find_approximate_solutions", "balance",
    "dynamic_domain",
)

GROWTH_PARAMETERS: tuple[str, ...] = ("balance", "tree_ratio", "dynamic_domain", "domain_radius", "domain_alpha",
                                      "domain_min_radius")
"""The compiled RRTConnect's parameters besides `range`: its tree balancing and dynamic domains
(`manipctl.planning.rrtc.Growth`)."""
DOMAIN_RADIUS_RANGES = 3.0
DOMAIN_MIN_RADIUS_RANGES = 1.0
"""An unset `domain_radius` / `domain_min_radius` is this many times the range."""

PARAMETER_KINDS: dict[str, Kind] = {
    **dict.fromkeys(_FRACTIONS, "fraction"),
    **dict.fromkeys(_NONNEG, "nonneg"),
    **dict.fromkeys(_POSITIVE, "positive"),
    **dict.fromkeys(_COUNTS, "count"),
    **dict.fromkeys(_BOOLS, "bool"),
}

_MAX_COUNT = 10_000_000
_MAX_DISTANCE = 1e3
"""Larger than any joint space's extent [rad or m]; beyond it a value is a typo, not a setting."""


def parameter_problem(name: str, value: object) -> str | None:
    """Why `value` is not a valid value of OMPL parameter `name`, or None (also for parameters not listed)."""
    kind = PARAMETER_KINDS.get(name)
    if kind is None:
        return None
    if kind == "bool":
        if isinstance(value, bool) or (isinstance(value, int) and value in (0, 1)):
            return None
        return f"{name} is a boolean: write true or false (or 1 / 0), got {value!r}"
    if isinstance(value, bool) or not isinstance(value, int | float):
        return f"{name} must be a number, got {value!r}"
    if kind == "count":
        if not isinstance(value, int) or not 0 < value <= _MAX_COUNT:
            return f"{name} must be a whole number in [1, {_MAX_COUNT}], got {value!r}"
        return None
    v = float(value)
    if kind == "fraction" and not 0.0 <= v <= 1.0:
        return f"{name} is a fraction in [0, 1], got {value!r}"
    if kind == "nonneg" and not 0.0 <= v <= _MAX_DISTANCE:
        return f"{name} must be in [0, {_MAX_DISTANCE:g}] (0: OMPL's default), got {value!r}"
    if kind == "positive" and not 0.0 < v <= _MAX_DISTANCE:
        return f"{name} must be positive (at most {_MAX_DISTANCE:g}), got {value!r}"
    return None


def domain_problem(params: Mapping[str, object]) -> tuple[str, str] | None:
    """(parameter, why) when the compiled RRTConnect's dynamic-domain radii contradict each other: the
    radius shrinks from `domain_radius` down to `domain_min_radius`, so the minimum cannot exceed it. Unset
    radii are 3 x and 1 x `range`; with `range` unset or 0 (a default that depends on the robot) only two
    given radii are compared. None when they agree or a value is not a number (`parameter_problem` says so)."""
    def number(key: str, scale: float) -> float | None:
        value = params.get(key)
        if value is None:
            step = params.get("range")
            ok = isinstance(step, int | float) and not isinstance(step, bool) and step > 0
            return scale * float(step) if ok else None  # type: ignore[arg-type]
        return float(value) if isinstance(value, int | float) and not isinstance(value, bool) else None

    radius, low = number("domain_radius", DOMAIN_RADIUS_RANGES), number("domain_min_radius", DOMAIN_MIN_RADIUS_RANGES)
    if radius is None or low is None or low <= radius:
        return None
    key = "domain_min_radius" if "domain_min_radius" in params else "domain_radius"
    low_text = f"{low:g} rad" + ("" if "domain_min_radius" in params else f", {DOMAIN_MIN_RADIUS_RANGES:g} x range")
    radius_text = f"{radius:g} rad" + ("" if "domain_radius" in params else f", {DOMAIN_RADIUS_RANGES:g} x range")
    return key, (f"domain_min_radius ({low_text}) exceeds domain_radius ({radius_text}): a dynamic domain "
                 "shrinks from domain_radius down to domain_min_radius")
