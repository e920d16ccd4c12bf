"""One trial in a worker process: write its task file, run it as `manipctl run` does, report a plain record.

A worker (a local process or a Ray worker) imports manipctl once and runs many trials; the task runner's
in-process caches (robot models, hulls, compiled kernels) stay warm from one trial to the next.
"""

from __future__ import annotations

import os
import re
import tempfile
import time
from pathlib import Path
from typing import Any, Literal

from manipctl.report import RunReport
from manipctl.spec.diagnostics import DiagnosticError
from manipctl.sweep.trials import TrialJob, cell_name, job_digest

LogPolicy = Literal["none", "failed", "all"]
TrialStatus = Literal["succeeded", "failed", "infeasible", "error", "interrupted"]
"""`infeasible`: the draw is physically impossible or the drawn task does not validate (it did not run);
`error`: the run raised (a bug); `interrupted`: stopped by Ctrl-C (not recorded, so `--resume` runs it again)."""

TrialOutput = tuple[dict[str, Any], bytes | None]
"""A trial's record (JSON-able) and its MCAP log bytes when the log policy keeps it."""


def trial_root() -> Path:
    """Where workers write trial task files: the same path for the same trial on every machine."""
    return Path(tempfile.gettempdir()) / "manipctl-sweep"


def cause_of(report: RunReport) -> tuple[str, str, str, str]:
    """(failing step, its type, failure cause class, message): the cause groups alike failures (numbers as N)."""
    failed = next((s for s in report.steps if s.status == "failed"), None)
    if failed is not None:
        head = re.split(r"[:(;]", failed.message, maxsplit=1)[0].strip()
        return failed.name, failed.type, re.sub(r"\d+(\.\d+)?", "N", f"{failed.type}: {head}"), failed.message
    bad = [c for c in report.checks if not c.passed]
    if bad:
        return "", "", f"check failed: {bad[0].description}", bad[0].detail or bad[0].description
    return "", "", "", ""


def _write_task(job: TrialJob) -> Path:
    path = trial_root() / job.file_name
    data = job.task_yaml.encode("utf-8")
    if path.exists() and path.read_bytes() == data:
        return path
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_bytes(data)
    os.replace(tmp, path)
    return path


def _record(job: TrialJob, status: TrialStatus, wall_s: float, **extra: Any) -> dict[str, Any]:
    out: dict[str, Any] = {
        "id": job.id,
        "task_index": job.task_index,
        "task": job.task_name,
        "cell_index": job.cell_index,
        "cell": cell_name(job.cell),
        "trial": job.index,
        "run_seed": job.run_seed,
        "params": dict(job.params),
        "status": status,
        "failing_step": "",
        "failing_type": "",
        "cause": "",
        "message": "",
        "planning_s": 0.0,
        "exec_s": 0.0,
        "wall_s": round(wall_s, 6),
        "objects": {},
        "log": "",
        "digest": job_digest(job),
    }
    out.update(extra)
    return out


def run_trial(job: TrialJob, logs: LogPolicy = "failed", command: tuple[str, ...] = ()) -> TrialOutput:
    """Run one trial here. Never raises for a failing or impossible trial: that is its recorded outcome."""
    t0 = time.perf_counter()
    if job.infeasible is not None:
        return _record(job, "infeasible", 0.0, cause="infeasible draw", message=job.infeasible), None
    from manipctl.interpreter import RunOptions, run_task

    task_path = _write_task(job)
    options = RunOptions(seed=job.run_seed)
    log_path: Path | None = None
    try:
        if logs == "none":
            report, _ = run_task(task_path, options)
        else:
            from manipctl.record.recorder import RecordOptions, record_run

            log_path = task_path.with_name(f"{task_path.stem}.{os.getpid()}.mcap")
            report, _ = record_run(task_path, log_path, options,
                                   RecordOptions(command_line=(*command, "--trial", job.id)))
    except DiagnosticError as exc:
        first = exc.diagnostics[0]
        message = f"{first.path}: {first.message}" if first.path else first.message
        return _record(job, "infeasible", time.perf_counter() - t0, cause="drawn task invalid",
                       message=message), None
    except KeyboardInterrupt:
        _drop(log_path)
        return _record(job, "interrupted", time.perf_counter() - t0), None
    except Exception as exc:  # a bug in a run must not end the sweep: it is recorded with its type
        _drop(log_path)
        return _record(job, "error", time.perf_counter() - t0, cause=f"error: {type(exc).__name__}",
                       message=str(exc)[:500]), None
    finally:
        task_path.unlink(missing_ok=True)  # written again (same bytes) if the trial runs again
    wall = time.perf_counter() - t0
    step, kind, cause, message = cause_of(report)
    status: TrialStatus = "succeeded" if report.status == "succeeded" else "failed"
    record = _record(
        job, status, wall,
        failing_step=step, failing_type=kind, cause=cause, message=message,
        planning_s=round(sum(s.planning_s for s in report.steps), 6),
        exec_s=round(sum(s.exec_s for s in report.steps), 6),
        objects={name: [*pose.xyz, *pose.quat_xyzw] for name, pose in sorted(report.objects.items())},
    )
    data: bytes | None = None
    if log_path is not None:
        if log_path.exists() and (logs == "all" or status != "succeeded"):
            data = log_path.read_bytes()
        _drop(log_path)
    return record, data


def crashed(job: TrialJob) -> dict[str, Any]:
    """The record of a trial whose worker process died under it (more than once)."""
    return _record(job, "error", 0.0, cause="error: worker process died",
                   message="the worker process running this trial died (a crash in native code or a kill)")


def _drop(path: Path | None) -> None:
    if path is not None:
        for p in (path, path.with_name(path.name + ".part")):
            p.unlink(missing_ok=True)


def ignore_sigint() -> None:
    """Worker initializer: Ctrl-C is the driver's to handle (it lets the running trials finish)."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)


__all__ = [
    "LogPolicy", "TrialOutput", "TrialStatus", "cause_of", "crashed", "ignore_sigint", "run_trial", "trial_root",
]
