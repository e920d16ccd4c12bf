"""`manipctl bench tasks`: run generated feasible tasks, report the success rate per category and failure causes.

Each task comes from `manipctl.bench.taskgen` (task i of seed S depends on (S, i) only), is written to a
temporary directory as a task file, validated, and run in-process through `manipctl.interpreter.run_task` (the
code `manipctl run` uses) without a log. A failure's cause is the failing step's type plus its message with the
numbers, quoted names and coordinates taken out, so alike failures group together; a run that raises is an
`error:` with the exception's type and message class.
"""

from __future__ import annotations

import re
import statistics
import tempfile
import time
from collections import Counter, defaultdict
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manipctl.bench.taskgen import GeneratedTask, RobotName, generate_task, write_task


@dataclass(frozen=True)
class TaskResult:
    """How one generated task went."""

    index: int
    name: str
    robot: str
    category: str
    tags: tuple[str, ...]
    succeeded: bool
    cause: str
    """Normalized failure cause ("" on success)."""
    message: str
    """The failing step's message or the failed checks, as reported."""
    failed_step: str
    planning_s: float
    """Sum of the steps' reported planning times [s]."""
    exec_s: float
    """Simulated execution time [s]."""
    wall_s: float
    """Wall time of the whole run [s]."""

    def to_json(self) -> dict[str, Any]:
        return {
            "index": self.index,
            "name": self.name,
            "robot": self.robot,
            "category": self.category,
            "tags": list(self.tags),
            "succeeded": self.succeeded,
            "cause": self.cause,
            "message": self.message,
            "failed_step": self.failed_step,
            "planning_s": round(self.planning_s, 4),
            "exec_s": round(self.exec_s, 4),
            "wall_s": round(self.wall_s, 4),
        }


_QUOTED = re.compile(r"'[^']*'")
_NUMBER = re.compile(r"[-+]?\d+(\.\d+)?(e[-+]?\d+)?")
_VECTOR = re.compile(r"\(\s*N(\s*,\s*N)+\s*\)|\[\s*N(\s*,\s*N)+\s*\]")


_PARENS = re.compile(r"\([^()]*\)")
_DETAILS = ("best error", "ignoring the limits")


def _clause(text: str) -> str:
    text = _QUOTED.sub("X", text)
    text = _NUMBER.sub("N", text)
    text = _VECTOR.sub("V", text)
    return re.sub(r"\s+", " ", text).strip(" .")


def normalize(message: str) -> str:
    """A message's class: its first clause and its innermost reason (the last clause), with names, numbers,
    vectors and parenthesized details replaced or dropped, so that alike failures compare equal."""
    text = message
    while _PARENS.search(text):
        text = _PARENS.sub("", text)
    parts = [_clause(p) for p in re.split(r": |; ", text) if _clause(p)]
    # measurements and restatements of the first clause say nothing about the class
    parts = parts[:1] + [p for p in parts[1:] if not p.startswith(_DETAILS) and "feasible for" not in p]
    if not parts:
        return _clause(message)
    first, last = parts[0], parts[-1]
    return first if first == last else f"{first} ... {last}"


_PREDICATES = ("in_region", "lifted", "held", "near", "unmoved", "upright", "robot_at")


def failure_cause(report: Any, success: list[dict[str, Any]] | None = None) -> tuple[str, str, str]:
    """(cause, message, failed step label) of a failed run report; `success`: the task's conditions, in order,
    to name a failed check by its predicate."""
    failed = next((s for s in report.steps if s.status == "failed"), None)
    if failed is not None:
        return f"{failed.type}: {normalize(failed.message)}", failed.message, failed.name
    bad = [(i, c) for i, c in enumerate(report.checks) if not c.passed]
    if bad:
        i, first = bad[0]
        cond = success[i] if success is not None and i < len(success) else {}
        predicate = next((k for k in _PREDICATES if k in cond), normalize(first.description))
        message = "; ".join(f"{c.description} ({c.detail})" if c.detail else c.description for _, c in bad)
        return f"check: {predicate}", message, ""
    return "unknown", "", ""


def run_one(task: GeneratedTask, directory: Path) -> TaskResult:
    """Write, validate and run one generated task (in this process)."""
    from manipctl.interpreter import run_task

    path = write_task(task, directory)
    t0 = time.perf_counter()
    common = dict(index=task.index, name=task.name, robot=task.robot, category=task.category, tags=task.tags)
    try:
        report, _ = run_task(path)
    except Exception as exc:  # a crash is a finding too: counted with its exception type
        first = str(exc).splitlines()[0] if str(exc) else ""
        cause = f"error: {type(exc).__name__}: {normalize(first)}"
        return TaskResult(**common, succeeded=False, cause=cause,  # type: ignore[arg-type]
                          message=f"{type(exc).__name__}: {first}", failed_step="",
                          planning_s=0.0, exec_s=0.0, wall_s=time.perf_counter() - t0)
    wall = time.perf_counter() - t0
    planning = sum(s.planning_s for s in report.steps)
    exec_s = sum(s.exec_s for s in report.steps)
    if report.status == "succeeded":
        return TaskResult(**common, succeeded=True, cause="", message="", failed_step="",  # type: ignore[arg-type]
                          planning_s=planning, exec_s=exec_s, wall_s=wall)
    cause, message, step = failure_cause(report, list(task.data.get("success", [])))
    return TaskResult(**common, succeeded=False, cause=cause, message=message, failed_step=step,  # type: ignore[arg-type]
                      planning_s=planning, exec_s=exec_s, wall_s=wall)


def _job(args: tuple[int, int, str | None, str | None]) -> TaskResult:
    seed, index, robot, keep = args
    task = generate_task(seed, index, robot)  # type: ignore[arg-type]
    if keep is not None:
        return run_one(task, Path(keep))
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-tasks-") as tmp:
        return run_one(task, Path(tmp))


def _rate(results: list[TaskResult]) -> dict[str, Any]:
    n = len(results)
    ok = sum(r.succeeded for r in results)
    causes = Counter(r.cause for r in results if not r.succeeded)
    return {
        "n": n,
        "succeeded": ok,
        "rate": round(ok / n, 4) if n else 0.0,
        "failures": dict(sorted(causes.items(), key=lambda kv: (-kv[1], kv[0]))),
    }


def _times(values: list[float]) -> dict[str, float]:
    if not values:
        return {"mean": 0.0, "median": 0.0, "p95": 0.0, "max": 0.0}
    ordered = sorted(values)
    return {
        "mean": round(statistics.fmean(ordered), 4),
        "median": round(statistics.median(ordered), 4),
        "p95": round(ordered[min(len(ordered) - 1, int(0.95 * len(ordered)))], 4),
        "max": round(ordered[-1], 4),
    }


def run_tasks_bench(
    n: int,
    seed: int,
    *,
    robot: RobotName | None = None,
    workers: int = 1,
    keep: Path | None = None,
) -> dict[str, Any]:
    """Generate tasks 0..n-1 of `seed` (all for `robot` if given) and run each; results as a JSON-able dict.

    `workers` > 1 runs them in that many processes (the results do not depend on it). `keep`: write the task files
    there instead of a temporary directory.
    """
    if keep is not None:
        keep.mkdir(parents=True, exist_ok=True)
    jobs = [(seed, i, robot, str(keep) if keep is not None else None) for i in range(n)]
    n_workers = max(1, min(n, workers))
    t0 = time.perf_counter()
    if n_workers == 1:
        results = [_job(j) for j in jobs]
    else:
        import multiprocessing

        with ProcessPoolExecutor(n_workers, mp_context=multiprocessing.get_context("spawn")) as pool:
            results = list(pool.map(_job, jobs))
    wall = time.perf_counter() - t0
    by_category: dict[str, list[TaskResult]] = defaultdict(list)
    by_tag: dict[str, list[TaskResult]] = defaultdict(list)
    by_robot: dict[str, list[TaskResult]] = defaultdict(list)
    for r in results:
        by_category[r.category].append(r)
        by_robot[r.robot].append(r)
        for tag in r.tags:
            by_tag[tag].append(r)
    overall = _rate(results)
    return {
        "generated": n,
        "seed": seed,
        "robot": robot,
        "workers": n_workers,
        "succeeded": overall["succeeded"],
        "success_rate": overall["rate"],
        "failures": overall["failures"],
        "by_category": {k: _rate(v) for k, v in sorted(by_category.items())},
        "by_robot": {k: _rate(v) for k, v in sorted(by_robot.items())},
        "by_tag": {k: _rate(v) for k, v in sorted(by_tag.items())},
        "times": {
            "planning_s": _times([r.planning_s for r in results]),
            "exec_s": _times([r.exec_s for r in results]),
            "wall_s": _times([r.wall_s for r in results]),
            "total_wall_s": round(wall, 2),
        },
        "slowest": [
            {"name": r.name, "category": r.category, "succeeded": r.succeeded, "wall_s": round(r.wall_s, 2),
             "planning_s": round(r.planning_s, 2)}
            for r in sorted(results, key=lambda r: -r.wall_s)[:5]
        ],
        "failed_tasks": [r.to_json() for r in results if not r.succeeded],
    }


def format_tasks_bench(result: dict[str, Any]) -> str:
    """A text summary: overall and per-category rates, then failure causes with counts."""
    robot = f", robot {result['robot']}" if result["robot"] else ""
    lines = [
        f"{result['succeeded']}/{result['generated']} generated tasks succeeded "
        f"({100.0 * result['success_rate']:.1f} %), seed {result['seed']}{robot}",
        "",
        f"{'category':<16} {'n':>4} {'ok':>4} {'rate':>7}",
    ]
    for name, row in result["by_category"].items():
        lines.append(f"{name:<16} {row['n']:>4} {row['succeeded']:>4} {100.0 * row['rate']:>6.1f}%")
    for name, row in result["by_robot"].items():
        lines.append(f"{'robot ' + name:<16} {row['n']:>4} {row['succeeded']:>4} {100.0 * row['rate']:>6.1f}%")
    if result["failures"]:
        lines += ["", "failures by cause:"]
        lines += [f"  {count:>3} x {cause}" for cause, count in result["failures"].items()]
    t = result["times"]
    lines += [
        "",
        f"planning per task: median {t['planning_s']['median']:.2f} s, p95 {t['planning_s']['p95']:.2f} s; "
        f"wall per task: median {t['wall_s']['median']:.2f} s, p95 {t['wall_s']['p95']:.2f} s; "
        f"total {t['total_wall_s']:.1f} s ({result['workers']} worker(s))",
    ]
    return "\n".join(lines)


__all__ = ["TaskResult", "failure_cause", "format_tasks_bench", "normalize", "run_one", "run_tasks_bench"]
