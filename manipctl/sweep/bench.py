"""`manipctl bench sweep`: trials per second of a sweep on 1..N local workers (and on a Ray cluster), and the
cost of a trial in a warm worker against a separate `manipctl run` process."""

from __future__ import annotations

import dataclasses
import os
import statistics
import subprocess
import sys
import tempfile
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from manipctl.sweep.engine import SweepOptions, run_sweep
from manipctl.sweep.results import Journal
from manipctl.sweep.trials import load_sweep
from manipctl.sweep.worker import LogPolicy


def _load() -> str:
    try:
        return " ".join(f"{v:.2f}" for v in os.getloadavg())
    except OSError:
        return "n/a"


def _one(path: Path, trials: int, *, workers: int | None, ray: str | None, logs: LogPolicy) -> dict[str, Any]:
    plan, tasks = load_sweep(path)
    plan = dataclasses.replace(plan, sweep=plan.sweep.model_copy(update={"trials": trials}))
    jobs = list(plan.jobs(tasks))
    load_before = _load()
    finished: list[float] = []

    def progress(done: int, total: int, ok: int, ran: int, elapsed: float) -> None:
        finished.append(elapsed)

    with tempfile.TemporaryDirectory(prefix="manipctl-bench-sweep-") as tmp:
        out = Path(tmp)
        outcome = run_sweep(plan, jobs, SweepOptions(out=out, workers=workers, ray=ray, logs=logs),
                            progress=progress)
        # in completion order: the first trial of each worker pays its imports and caches
        walls = [r["wall_s"] for r in Journal(out).read().values() if r["status"] in ("succeeded", "failed")]
    warm = walls[outcome.workers:] if ray is None else walls[2:]
    return {
        "engine": outcome.engine,
        "workers": outcome.workers if ray is None else None,
        "trials": len(jobs),
        "successes": outcome.summary["successes"],
        "elapsed_s": round(outcome.elapsed_s, 3),
        "trials_per_s": round(len(jobs) / outcome.elapsed_s, 4),
        # after the first result: worker start-up and imports left out
        "steady_trials_per_s": (
            round((len(finished) - 1) / (finished[-1] - finished[0]), 4) if len(finished) > 2 else None
        ),
        "trial_wall_s": {
            "first": round(walls[0], 3) if walls else None,
            "median": round(statistics.median(walls), 3) if walls else None,
            "warm_median": round(statistics.median(warm), 3) if warm else None,
        },
        "load_before": load_before,
        "load_after": _load(),
    }


def _run_process(task: Path, repeat: int) -> dict[str, Any]:
    """Wall time of `manipctl run TASK --no-log` as a process of its own (interpreter start, imports, setup)."""
    times = []
    load_before = _load()
    for _ in range(repeat):
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "manipctl", "run", str(task), "--no-log", "--no-progress",
                        "--format", "json"], check=False, capture_output=True)
        times.append(time.perf_counter() - t0)
    return {"repeat": repeat, "median_s": round(statistics.median(times), 3), "load_before": load_before,
            "load_after": _load()}


def run_sweep_bench(
    sweep_file: Path, trials: int, workers: Sequence[int], *, ray: str | None = None, run_repeat: int = 2,
    logs: LogPolicy = "none",
) -> dict[str, Any]:
    """Throughput per worker count (and on Ray), speed-ups against one worker, and a warm worker's trial against
    a separate `manipctl run` process of the sweep's first task."""
    plan, _ = load_sweep(sweep_file)
    runs = [_one(sweep_file, trials, workers=w, ray=None, logs=logs) for w in workers]
    result: dict[str, Any] = {"sweep": plan.name, "cpu_count": os.cpu_count(), "local": runs}
    base = runs[0]["trials_per_s"] if runs else None
    if base:
        result["speedup"] = {str(r["workers"]): round(r["trials_per_s"] / base, 3) for r in runs}
        steady = runs[0]["steady_trials_per_s"]
        if steady:
            result["steady_speedup"] = {
                str(r["workers"]): round(r["steady_trials_per_s"] / steady, 3) for r in runs if r["steady_trials_per_s"]
            }
    if ray is not None:
        result["ray"] = _one(sweep_file, trials, workers=None, ray=ray, logs=logs)
        best = max((r for r in runs if r["workers"] == max(workers)), key=lambda r: r["trials_per_s"], default=None)
        if best is not None:
            result["ray_vs_local"] = round(result["ray"]["trials_per_s"] / best["trials_per_s"], 3)
    if run_repeat > 0:
        task = (sweep_file.parent / plan.sweep.task_files[0]).resolve()
        process = _run_process(task, run_repeat)
        result["run_process"] = process
        warm = runs[0]["trial_wall_s"]["warm_median"] if runs else None
        if warm:
            result["worker_trial_vs_run_process"] = round(warm / process["median_s"], 3)
    return result


def format_sweep_bench(result: dict[str, Any]) -> str:
    lines = [f"sweep {result['sweep']} ({result['cpu_count']} cores)"]
    for r in result["local"]:
        lines.append(f"  local, {r['workers']} worker(s): {r['trials']} trials in {r['elapsed_s']:.1f} s = "
                     f"{r['trials_per_s']:.3f} trials/s, {r['steady_trials_per_s']} after the first result "
                     f"(trial: first {r['trial_wall_s']['first']} s, warm median "
                     f"{r['trial_wall_s']['warm_median']} s; "
                     f"load {r['load_before']} -> {r['load_after']})")
    if "speedup" in result:
        lines.append("  speed-up: " + ", ".join(f"{w} workers {s:.2f}x" for w, s in result["speedup"].items()))
    if "steady_speedup" in result:
        lines.append("  after the first result: "
                     + ", ".join(f"{w} workers {s:.2f}x" for w, s in result["steady_speedup"].items()))
    if "ray" in result:
        r = result["ray"]
        lines.append(f"  ray: {r['trials']} trials in {r['elapsed_s']:.1f} s = {r['trials_per_s']:.3f} trials/s "
                     f"({result.get('ray_vs_local', 'n/a')}x the local engine; load {r['load_before']})")
    if "run_process" in result:
        p = result["run_process"]
        lines.append(f"  manipctl run as a process: {p['median_s']:.2f} s; a warm worker's trial is "
                     f"{result.get('worker_trial_vs_run_process', 'n/a')} of it (load {p['load_before']})")
    return "\n".join(lines)


__all__ = ["format_sweep_bench", "run_sweep_bench"]
