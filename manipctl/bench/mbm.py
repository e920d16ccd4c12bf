"""`manipctl bench mbm`: the MotionBenchMaker Panda problems (Chamzas et al., RA-L 2022).

Each problem is a MoveIt PlanningScene (boxes and cylinders) and a MotionPlanRequest (start and joint
goal of `panda_arm`), read straight from the archive (`problems/<set>_panda/scene%04d.yaml`,
`request%04d.yaml`) with the strict loader.

Validity in our Panda model: the MBM robot had its fingers fixed at 0.065 m; ours opens to 0.04 m at
most, and the fingers are held at `finger_opening` (default 0.04, the open state). A problem is valid when
its start (after MoveIt's start-state bounds fix, 0.05 rad) and goal are inside the URDF joint limits and
collision-free for our model (convex hulls of the collision meshes, the SRDF's disabled pairs, no
padding). Invalid problems are counted by reason, not hidden.

Per valid problem: one planning query (`plan_joint`, seed derived from `--seed` and the problem) whose
time covers the request adapters, the OMPL solve, shortcutting and the response check; the world and
the sphere checker are built before the clock starts (their cost is reported as `setup_median_ms`).
Before the timed queries, the first valid problems are planned untimed (`warmup_ms`) until one has a
path of more than two waypoints (at most `_WARMUP_QUERIES`): the first queries of a process load the
planner's code (OMPL's bindings, the compiled planner's kernels, compiled on their first use, the
shortcutting's only for a path it can shorten), which is no part of planning a problem.
Every returned path is re-checked independently of the planner's checker: exact coal (hulls), every
state at most 0.01 rad apart per joint (`invalid_paths`).
"""

from __future__ import annotations

import tarfile
import time
from collections import Counter
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path, PurePosixPath
from typing import Any

import numpy as np

from manipctl.spec.loader import loads
from manipctl.spec.moveit_scene import motion_plan_request_from, planning_scene_from
from manipctl.spec.scene import SceneObject

MBM_SETS: tuple[str, ...] = (
    "bookshelf_small", "bookshelf_tall", "bookshelf_thin", "box", "cage", "table_pick", "table_under_pick",
)
DEFAULT_FINGER_OPENING = 0.04
"""Finger joint position [m] (each finger; the gap is twice this): the Panda's open state."""


@dataclass(frozen=True)
class MbmProblem:
    """One MBM problem: obstacles, and start and goal joint positions by name."""

    set_name: str
    index: int
    objects: dict[str, SceneObject]
    start: dict[str, float]
    goal: dict[str, float]


_WARMUP_QUERIES = 10
"""At most this many untimed warm-up queries (see the module docstring)."""


def _read_member(tar: tarfile.TarFile, name: str, archive: Path) -> str:
    member = tar.extractfile(name)
    if member is None:
        raise FileNotFoundError(f"{archive}: {name} is not a file")
    return member.read().decode("utf-8")


def load_problems(archive: Path, sets: Iterable[str] | None = None, per_set: int | None = None,
                  indices: Iterable[int] | None = None) -> dict[str, list[MbmProblem]]:
    """Problems by set from the MBM archive (a .tar.bz2 of `problems/<set>_panda/...`) or a directory
    holding `<set>_panda/` folders. Raises FileNotFoundError / ValueError for a bad archive or set name."""
    wanted = list(sets) if sets else list(MBM_SETS)
    unknown = [s for s in wanted if s not in MBM_SETS]
    if unknown:
        raise ValueError(f"unknown MBM set(s) {', '.join(unknown)}; sets: {', '.join(MBM_SETS)}")
    if not archive.exists():
        raise FileNotFoundError(f"MBM archive not found: {archive}")
    chosen = sorted(set(indices)) if indices is not None else None
    out: dict[str, list[MbmProblem]] = {}
    folders = {f"{s}_panda" for s in wanted}
    texts: dict[str, str] = {}
    if archive.is_dir():
        for path in sorted(archive.rglob("*.yaml")):
            if path.parent.name in folders:
                texts[path.relative_to(archive).as_posix()] = path.read_text(encoding="utf-8")
    else:
        with tarfile.open(archive, "r:*") as tar:
            for name in tar.getnames():
                if name.endswith(".yaml") and PurePosixPath(name).parent.name in folders:
                    texts[name] = _read_member(tar, name, archive)
    for set_name in wanted:
        files = {PurePosixPath(k).name: k for k in texts if PurePosixPath(k).parent.name == f"{set_name}_panda"}
        numbers = sorted(int(n[5:9]) for n in files if n.startswith("scene") and n.endswith(".yaml"))
        if chosen is not None:
            numbers = [n for n in numbers if n in chosen]
        if per_set is not None:
            numbers = numbers[:per_set]
        problems = []
        for i in numbers:
            scene_key = files.get(f"scene{i:04d}.yaml")
            request_key = files.get(f"request{i:04d}.yaml")
            if scene_key is None or request_key is None:
                raise ValueError(f"{archive}: {set_name} problem {i} lacks its scene or request file")
            scene = planning_scene_from(loads(texts[scene_key], f"{archive.name}:{scene_key}"))
            request = motion_plan_request_from(loads(texts[request_key], f"{archive.name}:{request_key}"))
            problems.append(MbmProblem(set_name, i, scene.objects, request.start, request.goal_positions()))
        if problems or sets:
            # a set asked for by name is reported even when empty; others only when present
            out[set_name] = problems
    return out


def _stats(times_ms: list[float]) -> dict[str, float | None]:
    if not times_ms:
        return {"median_ms": None, "mean_ms": None, "p95_ms": None}
    a = np.asarray(times_ms)
    return {
        "median_ms": round(float(np.median(a)), 3),
        "mean_ms": round(float(np.mean(a)), 3),
        "p95_ms": round(float(np.percentile(a, 95)), 3),
    }


def _summary(counts: Counter[str], times: list[float], solve: list[float], setup: list[float],
             reasons: Counter[str]) -> dict[str, Any]:
    """The JSON of a set (or of all sets): counts, planning times [ms], solve and setup medians [ms]."""
    return {
        "problems": counts["problems"],
        "valid": counts["valid"],
        "solved": counts["solved"],
        "invalid_paths": counts["invalid_paths"],
        **_stats(times),
        "solve_median_ms": round(float(np.median(solve)), 3) if solve else None,
        "setup_median_ms": round(float(np.median(setup)), 1) if setup else None,
        "invalid": dict(sorted(reasons.items())),
    }


def base_configuration(model: Any, finger_opening: float = DEFAULT_FINGER_OPENING) -> np.ndarray:
    """The full configuration that the joints outside the arm group are held at: neutral, the gripper's
    joints at `finger_opening`. Shared by planning (`run_mbm`) and re-checking (`bench recheck`), so that
    both judge a path with the same fingers."""
    q_base: np.ndarray = model.neutral()
    hand = model.description.config.gripper
    if hand is not None:
        for joint in hand.joints:
            q_base[model.joint_index(joint)] = finger_opening
    return q_base


def problem_world(model: Any, problem: MbmProblem) -> Any:
    """A CollisionWorld of the robot with the problem's obstacles (no padding): the exact model a path is
    judged in."""
    from manipctl.planning.collision import CollisionWorld

    world = CollisionWorld(model)
    world.add_objects(problem.objects)
    return world


def _problem_seed(seed: int, set_name: str, index: int) -> int:
    return int(np.random.default_rng([seed & 0xFFFFFFFF, MBM_SETS.index(set_name), index]).integers(0, 2**31 - 1))


def run_mbm(archive: Path, *, sets: Iterable[str] | None = None, per_set: int | None = None,
            indices: Iterable[int] | None = None, planner: str = "RRTConnect",
            params: Mapping[str, float | int | bool | str] | None = None, seed: int = 0,
            planning_time: float = 5.0, finger_opening: float = DEFAULT_FINGER_OPENING, robot: str = "panda",
            restart_checks: int | None = None, progress: Callable[[str], None] | None = None,
            on_path: Callable[[MbmProblem, np.ndarray | None, float | None], None] | None = None) -> dict[str, Any]:
    """Run the benchmark; a JSON-able dict (see the module docstring for what is measured).

    `on_path` gets every valid problem's outcome: the returned path of the arm group's joints (shape (n, d),
    None when unsolved) and its planning time [ms], for writing the paths out (`bench mbm --paths-out`)."""
    from manipctl.planning.joint import JointPlanRequest, make_checker, plan_joint, prepare
    from manipctl.planning.types import PlanFailure, PlanSuccess
    from manipctl.robot.model import RobotModel
    from manipctl.spec.description import load_description

    problems = load_problems(archive, sets, per_set, indices)
    model = RobotModel(load_description(robot))
    group = model.group()
    q_base = base_configuration(model, finger_opening)
    planner_type, planner_params = _planner(model, planner)
    planner_params = {**planner_params, **(params or {})}
    result_sets: dict[str, dict[str, Any]] = {}
    all_times: list[float] = []
    all_solve: list[float] = []
    all_setup: list[float] = []
    totals: Counter[str] = Counter()
    all_reasons: Counter[str] = Counter()

    def query(set_name: str, problem: MbmProblem) -> tuple[Any, Any]:
        world = problem_world(model, problem)
        start = np.array([problem.start[j] for j in group.joint_names])
        goal = np.array([problem.goal[j] for j in group.joint_names])
        return world, JointPlanRequest(
            start, goal, planner=planner_type, params=planner_params, planning_time=planning_time,
            seed=_problem_seed(seed, set_name, problem.index), restart_checks=restart_checks,
        )

    warmup_ms = 0.0
    warmups = 0
    for set_name, problem in ((n, p) for n, items in problems.items() for p in items):
        world, request = query(set_name, problem)
        if isinstance(prepare(world, group, request, q_base), PlanFailure):
            continue
        checker = make_checker(world, group, q_base, eager=True)
        t0 = time.perf_counter()
        warm = plan_joint(world, group, request, q_base=q_base, checker=checker)
        warmup_ms += (time.perf_counter() - t0) * 1e3
        warmups += 1
        # a path found as the direct motion is never shortcut: its kernels would then compile (tens of
        # seconds) inside the first timed query with a longer path
        if warmups >= _WARMUP_QUERIES or (isinstance(warm, PlanSuccess) and warm.details.get("raw_waypoints", 0) > 2):
            break
    for set_name, items in problems.items():
        times: list[float] = []
        solve: list[float] = []
        setup: list[float] = []
        reasons: Counter[str] = Counter()
        unsolved: list[int] = []
        counts: Counter[str] = Counter()
        for problem in items:
            counts["problems"] += 1
            t0 = time.perf_counter()
            world, request = query(set_name, problem)
            prepared = prepare(world, group, request, q_base)
            if isinstance(prepared, PlanFailure):
                reasons[prepared.reason.value] += 1
                continue
            counts["valid"] += 1
            # the sphere checker from the start: its construction is setup, timed apart from planning
            checker = make_checker(world, group, q_base, eager=True)
            setup.append((time.perf_counter() - t0) * 1e3)
            result = plan_joint(world, group, request, q_base=q_base, checker=checker)
            if isinstance(result, PlanSuccess):
                counts["solved"] += 1
                times.append(result.planning_time * 1e3)
                solve.append(result.details.get("solve_time", 0.0) * 1e3)
                full = np.repeat(q_base[None, :], len(result.path.waypoints), axis=0)
                full[:, group.q_indices] = result.path.waypoints
                if not world.check_path(full, 0.01).valid:
                    counts["invalid_paths"] += 1
                if on_path is not None:
                    on_path(problem, result.path.waypoints, result.planning_time * 1e3)
            else:
                unsolved.append(problem.index)
                reasons[f"unsolved_{result.reason.value}"] += 1
                if on_path is not None:
                    on_path(problem, None, None)
        if progress is not None:
            progress(f"{set_name}: {counts['solved']}/{counts['valid']} solved of {counts['problems']}")
        result_sets[set_name] = {**_summary(counts, times, solve, setup, reasons), "unsolved": unsolved}
        all_times += times
        all_solve += solve
        all_setup += setup
        totals.update(counts)
        all_reasons.update(reasons)
    return {
        "planner": planner_type,
        "params": dict(planner_params),
        "seed": seed,
        "finger_opening": finger_opening,
        "planning_time_limit_s": planning_time,
        "restart_checks": restart_checks,
        "warmup_ms": round(warmup_ms, 1),
        "warmup_queries": warmups,
        "sets": result_sets,
        "total": _summary(totals, all_times, all_solve, all_setup, all_reasons),
    }


def _planner(model: Any, name: str) -> tuple[str, dict[str, float | int | bool | str]]:
    """A planner config of the robot (by name), else a planner type / short name / PTP."""
    from manipctl.planning.joint import resolve_planner_type
    from manipctl.spec.planning import PlanningConfig

    config = PlanningConfig.model_validate(model.description.planning)
    if name in config.all_planner_configs:
        cfg = config.all_planner_configs[name]
        return cfg.type, cfg.settable_params()
    return resolve_planner_type(name), {}


def format_mbm(result: Mapping[str, Any]) -> str:
    """A text table of a run_mbm result."""
    def fmt(v: float | None) -> str:
        return "-" if v is None else f"{v:.1f}"

    lines = [f"planner {result['planner']} {result.get('params') or ''}, fingers at {result['finger_opening']} m",
             f"{'set':<18} {'problems':>8} {'valid':>6} {'solved':>6} {'invalid':>8} {'median':>8} {'mean':>8} "
             f"{'p95':>8}  (ms)"]
    rows = [*result["sets"].items(), ("total", result["total"])]
    for name, r in rows:
        lines.append(
            f"{name:<18} {r['problems']:>8} {r['valid']:>6} {r['solved']:>6} {r['invalid_paths']:>8} "
            f"{fmt(r['median_ms']):>8} {fmt(r['mean_ms']):>8} {fmt(r['p95_ms']):>8}"
        )
    reasons = result["total"].get("invalid") or {}
    if reasons:
        lines.append("not valid / not solved: " + ", ".join(f"{k} {v}" for k, v in reasons.items()))
    if result.get("warmup_ms"):
        lines.append(f"warm-up query before the timed ones (loads the planner's code): {result['warmup_ms']:.0f} ms")
    return "\n".join(lines)


__all__ = ["DEFAULT_FINGER_OPENING", "MBM_SETS", "MbmProblem", "base_configuration", "format_mbm", "load_problems",
           "problem_world", "run_mbm"]
