"""`manipctl bench timing`: toppra durations against the closed-form optimum, limit overshoot, path deviation.

Straight joint-space segments between uniform random configurations are timed and compared with
`straight_segment_time` (the trapezoidal / bang-bang profile of the most constraining joint): the ratio
should stay <= 1.01. Overshoots are measured independently of the parameterizer's own verification, on the
returned samples: `max(0, max |qd| / v_max - 1)` and the same for accelerations. Random polylines
(`polyline_waypoints` waypoints) add the deviation from the polyline and the cost of corners.
"""

from __future__ import annotations

import itertools
import time

import numpy as np

from manipctl.planning.timing import (
    DEFAULT_PATH_TOLERANCE,
    DEFAULT_SAMPLE_DT,
    TimingReport,
    straight_segment_time,
    time_parameterize_report,
)
from manipctl.robot.model import Group
from manipctl.trajectory import JointPath


def _overshoot(values: np.ndarray, limit: np.ndarray) -> float:
    return max(0.0, float(np.max(np.abs(values) / limit)) - 1.0)


def _polyline_distance(points: np.ndarray, waypoints: np.ndarray) -> float:
    best = np.full(len(points), np.inf)
    for p0, p1 in itertools.pairwise(waypoints):
        d = p1 - p0
        t = np.clip((points - p0) @ d / (d @ d), 0.0, 1.0)
        best = np.minimum(best, np.linalg.norm(points - (p0 + t[:, None] * d), axis=1))
    return float(np.max(best))


def run_timing_bench(
    robot: str = "panda",
    samples: int = 100,
    seed: int = 0,
    *,
    group_name: str | None = None,
    velocity_scaling: float = 1.0,
    acceleration_scaling: float = 1.0,
    polyline_waypoints: int = 5,
    sample_dt: float = DEFAULT_SAMPLE_DT,
    path_tolerance: float = DEFAULT_PATH_TOLERANCE,
) -> dict[str, object]:
    """Time `samples` random straight segments and `samples` random polylines; JSON-able statistics.

    Keys: robot, samples, mean_ratio, max_ratio (duration / closed-form optimum of the straight segments),
    max_velocity_overshoot, max_acceleration_overshoot (relative, over every sample of every trajectory,
    straight and polyline), plus `straight` / `polyline` details and wall times [ms].
    """
    import toppra.algorithm  # noqa: F401  (imported before the clock starts: the first import takes ~1 s)

    from manipctl.errors import UserError
    from manipctl.robot.model import RobotModel
    from manipctl.spec.description import RobotNotFound, load_description

    if samples < 1:
        raise UserError("samples must be >= 1")
    try:
        model = RobotModel(load_description(robot))
    except RobotNotFound as exc:
        raise UserError(str(exc)) from None
    group: Group = model.group(group_name)
    vmax = velocity_scaling * group.max_velocity
    amax = acceleration_scaling * group.max_acceleration
    rng = np.random.default_rng(seed)

    def timed(waypoints: np.ndarray) -> tuple[TimingReport, float]:
        start = time.perf_counter()
        result = time_parameterize_report(
            JointPath(group.joint_names, waypoints), group, velocity_scaling, acceleration_scaling,
            sample_dt=sample_dt, path_tolerance=path_tolerance,
        )
        elapsed = 1e3 * (time.perf_counter() - start)
        if not isinstance(result, TimingReport):
            raise RuntimeError(f"time parameterization failed: {result.message}")
        return result, elapsed

    ratios: list[float] = []
    straight_ms: list[float] = []
    v_over = a_over = 0.0
    for _ in range(samples):
        w = rng.uniform(group.lower, group.upper, size=(2, group.dof))
        report, ms = timed(w)
        optimum = straight_segment_time(w[0], w[1], vmax, amax)
        ratios.append(report.trajectory.duration / optimum)
        straight_ms.append(ms)
        v_over = max(v_over, _overshoot(report.trajectory.qd, vmax))
        a_over = max(a_over, _overshoot(report.trajectory.qdd, amax))

    deviations: list[float] = []
    poly_ms: list[float] = []
    time_scales: list[float] = []
    grid_sizes: list[int] = []
    poly_v_over = poly_a_over = 0.0
    for _ in range(samples):
        w = rng.uniform(group.lower, group.upper, size=(polyline_waypoints, group.dof))
        report, ms = timed(w)
        poly_ms.append(ms)
        deviations.append(_polyline_distance(report.trajectory.q, w))
        time_scales.append(report.time_scale)
        grid_sizes.append(report.grid_points)
        poly_v_over = max(poly_v_over, _overshoot(report.trajectory.qd, vmax))
        poly_a_over = max(poly_a_over, _overshoot(report.trajectory.qdd, amax))

    r = np.array(ratios)
    return {
        "robot": robot,
        "samples": samples,
        "mean_ratio": float(np.mean(r)),
        "max_ratio": float(np.max(r)),
        "max_velocity_overshoot": max(v_over, poly_v_over),
        "max_acceleration_overshoot": max(a_over, poly_a_over),
        "seed": seed,
        "group": group.name,
        "velocity_scaling": velocity_scaling,
        "acceleration_scaling": acceleration_scaling,
        "sample_dt": sample_dt,
        "straight": {
            "min_ratio": float(np.min(r)),
            "max_velocity_overshoot": v_over,
            "max_acceleration_overshoot": a_over,
            "median_ms": float(np.median(straight_ms)),
            "max_ms": float(np.max(straight_ms)),
        },
        "polyline": {
            "waypoints": polyline_waypoints,
            "path_tolerance": path_tolerance,
            "max_deviation": float(np.max(deviations)),
            "max_velocity_overshoot": poly_v_over,
            "max_acceleration_overshoot": poly_a_over,
            "time_scaled": int(np.sum(np.array(time_scales) > 1.0)),
            "max_time_scale": float(np.max(time_scales)),
            "median_grid_points": float(np.median(grid_sizes)),
            "median_ms": float(np.median(poly_ms)),
            "max_ms": float(np.max(poly_ms)),
        },
    }



def _num(value: object) -> float:
    if not isinstance(value, int | float):
        raise TypeError(f"expected a number, got {value!r}")
    return float(value)


def format_timing_bench(result: dict[str, object]) -> str:
    """A few human-readable lines of a `run_timing_bench` result."""
    straight = result["straight"]
    poly = result["polyline"]
    assert isinstance(straight, dict) and isinstance(poly, dict)
    return "\n".join([
        f"robot {result['robot']} ({result['group']}), {result['samples']} straight segments + "
        f"{result['samples']} polylines of {poly['waypoints']} waypoints, seed {result['seed']}",
        f"duration / closed-form optimum: mean {result['mean_ratio']:.5f}, max {result['max_ratio']:.5f} "
        f"(goal <= 1.01)",
        f"max overshoot: velocity {100 * _num(result['max_velocity_overshoot']):.3f} %, "
        f"acceleration {100 * _num(result['max_acceleration_overshoot']):.3f} % (goal <= 1 %)",
        f"polyline deviation: max {1e3 * poly['max_deviation']:.3f} mrad "
        f"(tolerance {1e3 * poly['path_tolerance']:.3f} mrad), time-scaled {poly['time_scaled']}",
        f"time per path: straight median {straight['median_ms']:.1f} ms, polyline median "
        f"{poly['median_ms']:.1f} ms (max {poly['max_ms']:.1f} ms)",
    ])


__all__ = ["format_timing_bench", "run_timing_bench"]
