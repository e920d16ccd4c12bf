"""`manipctl bench grasp` as a sweep: the task's grasped object moved by up to +-`position` in x and y and turned
by up to +-`yaw` about z, on the sweep engine (same draws, same workers, same records as `manipctl sweep`)."""

from __future__ import annotations

import math
import tempfile
from collections import Counter
from pathlib import Path
from typing import Any

import yaml

from manipctl.bench.grasp import target_object
from manipctl.errors import UserError
from manipctl.sweep.engine import SweepOptions, run_sweep
from manipctl.sweep.results import Journal, ordered
from manipctl.sweep.trials import load_sweep


def grasp_sweep_text(task: Path, obj: str, trials: int, seed: int, position: float, yaw: float) -> str:
    """The sweep file that `bench grasp` runs."""
    sweep = {
        "name": f"bench-grasp-{task.stem}",
        "task": str(task.resolve()),
        "trials": trials,
        "seed": seed,
        "randomize": {"objects": {obj: {"x": [-position, position], "y": [-position, position], "yaw": [-yaw, yaw]}}},
    }
    return yaml.safe_dump(sweep, sort_keys=False)


def run_grasp_bench(
    task: Path,
    trials: int,
    seed: int,
    *,
    workers: int | None = None,
    obj: str | None = None,
    position: float = 0.05,
    yaw: float = math.pi / 4,
) -> dict[str, Any]:
    """Run `trials` randomized copies of `task` on the sweep engine's local workers (default: one per core).

    Returns {"task", "trials", "successes", "success_rate", "failures": {cause: count}} plus "object", "seed",
    "workers" and "failed_trials" (index and cause of each failure).
    """
    if not task.is_file():
        raise UserError(f"task file not found: {task}")
    from manipctl.resolve import resolve_task

    resolved = resolve_task(task)  # invalid tasks fail here once, with their diagnostics
    data = yaml.safe_load(task.read_text(encoding="utf-8"))
    name = obj or target_object(data)
    if name not in resolved.task.objects:
        raise UserError(f"'{name}' is not an object of the task (only task objects can be moved)")
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-grasp-") as tmp:
        sweep_path = Path(tmp) / "grasp.sweep.yaml"
        sweep_path.write_text(grasp_sweep_text(task, name, trials, seed, position, yaw), encoding="utf-8")
        plan, tasks = load_sweep(sweep_path)
        jobs = list(plan.jobs(tasks))
        out = Path(tmp) / "out"
        outcome = run_sweep(plan, jobs, SweepOptions(out=out, workers=workers, logs="none"))
        if outcome.interrupted:
            raise KeyboardInterrupt
        records = ordered(Journal(out).read().values())
    failed = [r for r in records if r["status"] != "succeeded"]
    successes = len(records) - len(failed)
    failures = Counter(r["cause"] for r in failed)
    return {
        "task": resolved.task.name,
        "trials": trials,
        "successes": successes,
        "success_rate": successes / trials if trials else 0.0,
        "failures": dict(sorted(failures.items(), key=lambda kv: (-kv[1], kv[0]))),
        "object": name,
        "seed": seed,
        "workers": outcome.workers,
        "failed_trials": [{"trial": r["trial"], "reason": r["cause"]} for r in failed],
    }


__all__ = ["grasp_sweep_text", "run_grasp_bench"]
