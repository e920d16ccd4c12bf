"""Run a sweep's missing trials on local worker processes or as Ray tasks; journal each result as it arrives.

Both engines run the same `run_trial` on the same `TrialJob`s, so a trial's record (timings aside) and its log
bytes do not depend on the engine, the number of workers or the order in which trials finish.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manipctl.errors import UserError
from manipctl.sweep.results import Journal, check_manifest, write_outputs
from manipctl.sweep.trials import SweepPlan, TrialJob
from manipctl.sweep.worker import LogPolicy, TrialOutput, crashed, ignore_sigint, run_trial

ProgressFn = Callable[[int, int, int, int, float], None]
"""(trials done, total, successes so far, trials run by this invocation, seconds since it started)."""


@dataclass(frozen=True)
class SweepOptions:
    out: Path
    workers: int | None = None
    """Local worker processes (default: one per core)."""
    ray: str | None = None
    """`auto`, `ray://host:port` or `host:port`: run on that Ray cluster instead."""
    logs: LogPolicy = "failed"
    resume: bool = False


@dataclass(frozen=True)
class SweepOutcome:
    summary: dict[str, Any]
    ran: int
    """Trials run by this invocation."""
    interrupted: bool
    engine: str
    workers: int
    elapsed_s: float
    nodes: tuple[str, ...] = ()
    """Ray: the addresses of the cluster's nodes."""


MAX_CRASHES = 2
"""A trial in flight when a worker process dies this often is recorded as an error instead of run again."""


def _local(jobs: Sequence[TrialJob], workers: int, logs: LogPolicy, command: tuple[str, ...]) -> Iterator[TrialOutput]:
    """Results in completion order from `workers` spawned processes (fork and MuJoCo/OMPL/numba state don't mix);
    at most 2 trials per worker are queued, so an interrupt leaves little behind. A worker that dies (a crash in
    native code, the OOM killer) breaks the pool: the trials in flight run again on a new one."""
    import multiprocessing
    from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
    from concurrent.futures.process import BrokenProcessPool

    def new_pool() -> ProcessPoolExecutor:
        return ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn"), initializer=ignore_sigint)

    pending: dict[Future[TrialOutput], TrialJob] = {}
    retry: list[TrialJob] = []
    crashes: dict[str, int] = {}
    queue = iter(jobs)
    pool = new_pool()
    try:
        while True:
            while len(pending) < 2 * workers:
                job = retry.pop(0) if retry else next(queue, None)
                if job is None:
                    break
                pending[pool.submit(run_trial, job, logs, command)] = job
            if not pending:
                return
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            broken = False
            for future in done:
                job = pending.pop(future)
                try:
                    output = future.result()
                except BrokenProcessPool:
                    broken = True
                    crashes[job.id] = crashes.get(job.id, 0) + 1
                    if crashes[job.id] >= MAX_CRASHES:
                        yield crashed(job), None
                    else:
                        retry.append(job)
                    continue
                yield output
            if broken:
                retry += pending.values()  # every future of a broken pool fails: run them again
                pending.clear()
                pool.shutdown(wait=True, cancel_futures=True)
                pool = new_pool()
    finally:
        # on an interrupt: drop the queued trials, let the running ones finish (their processes ignore SIGINT)
        for future in pending:
            future.cancel()
        pool.shutdown(wait=True, cancel_futures=True)


def _ray_trial(job: TrialJob, logs: LogPolicy, command: tuple[str, ...]) -> TrialOutput:
    return run_trial(job, logs, command)


def ray_runtime_env() -> dict[str, Any]:
    """What every Ray worker gets: the manipctl package and the project's robots/, worlds/ and tasks/ (shipped
    through Ray's GCS as a working directory, no shared filesystem needed)."""
    from manipctl.spec.resources import project_root

    root = project_root()
    return {
        "working_dir": str(root),
        "excludes": [".git", ".venv", "runs", "*.mcap", "*.parquet", "__pycache__", ".mypy_cache", ".ruff_cache",
                     ".pytest_cache"],
    }


def check_ray(address: str) -> None:
    """Refuse before anything is written: Ray missing, or a loopback address that Ray would rewrite."""
    try:
        import ray  # noqa: F401
        from ray._private import ray_constants
    except ImportError:
        raise UserError("--ray needs Ray: pip install 'manipctl[ray]'") from None
    host = address.removeprefix("ray://").rsplit(":", 1)[0]
    if host in ("127.0.0.1", "localhost", "::1") and ray_constants.ENABLE_RAY_CLUSTER:
        # Ray would replace the loopback address by the node's default-route IP and connect there
        raise UserError(f"--ray {address}: a loopback cluster needs RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER=0 in the "
                        "environment (of the cluster and of this command)")


def _ray(
    jobs: Sequence[TrialJob], address: str, logs: LogPolicy, command: tuple[str, ...], nodes: list[str]
) -> Iterator[TrialOutput]:
    """Results in completion order from Ray tasks (one CPU each; a task lost with its node is retried).
    `nodes` receives the addresses of the cluster's live nodes."""
    import logging

    import ray

    ray.init(address=address, runtime_env=ray_runtime_env(), log_to_driver=False, logging_level=logging.WARNING)
    pending: list[Any] = []
    try:
        nodes += sorted({str(n["NodeManagerAddress"]) for n in ray.nodes() if n.get("Alive")})  # type: ignore[no-untyped-call]
        remote = ray.remote(num_cpus=1, max_retries=3)(_ray_trial)
        pending = [remote.remote(job, logs, command) for job in jobs]
        while pending:
            # up to 32 at a time: one wait per finished trial over 10^4 pending references would be quadratic
            done, pending = ray.wait(pending, num_returns=min(32, len(pending)), timeout=0.5)
            for ref in done:
                yield ray.get(ref)
    finally:
        for ref in pending:
            ray.cancel(ref, force=True)
        ray.shutdown()


def run_sweep(
    plan: SweepPlan,
    jobs: Sequence[TrialJob],
    options: SweepOptions,
    *,
    progress: ProgressFn | None = None,
    command: tuple[str, ...] = (),
) -> SweepOutcome:
    """Run the trials of `jobs` that `options.out` has no result for; write the outputs (also on Ctrl-C)."""
    out = options.out
    total = len(jobs)
    if options.ray is not None:
        check_ray(options.ray)
    check_manifest(out, {"sweep": plan.name, "file": str(plan.path), "digest": plan.digest, "trials": total},
                     options.resume)
    journal = Journal(out)
    ids = {j.id for j in jobs}
    records = {k: v for k, v in journal.read().items() if k in ids}
    todo = [j for j in jobs if j.id not in records]
    workers = max(1, min(len(todo) or 1, options.workers or os.cpu_count() or 1))
    engine = "ray" if options.ray is not None else "local"
    nodes: list[str] = []
    results = (
        _ray(todo, options.ray, options.logs, command, nodes) if options.ray is not None
        else _local(todo, workers, options.logs, command)
    )
    journal.open()
    t0 = time.perf_counter()
    ran = 0
    interrupted = False
    successes = sum(r["status"] == "succeeded" for r in records.values())
    try:
        for record, log in results:
            if record["status"] == "interrupted":
                interrupted = True
                continue
            if log is not None:
                path = out / "logs" / f"{record['id']}.mcap"
                path.parent.mkdir(parents=True, exist_ok=True)
                tmp = path.with_name(path.name + ".part")
                tmp.write_bytes(log)
                os.replace(tmp, path)
                record["log"] = str(path.relative_to(out))
            journal.append(record)
            records[record["id"]] = record
            ran += 1
            successes += record["status"] == "succeeded"
            if progress is not None:
                progress(len(records), total, successes, ran, time.perf_counter() - t0)
    except KeyboardInterrupt:
        interrupted = True
    finally:
        journal.close()
        summary = write_outputs(out, list(records.values()), total, plan.name)
    return SweepOutcome(summary, ran, interrupted, engine, workers, time.perf_counter() - t0, tuple(nodes))


__all__ = ["SweepOptions", "SweepOutcome", "run_sweep"]
