"""`manipctl bench record`: what logging costs (wall time, bytes) and how exactly a log re-simulates."""

from __future__ import annotations

import hashlib
import statistics
import tempfile
import time
from pathlib import Path

from manipctl.interpreter import run_task
from manipctl.record.reader import read_log
from manipctl.record.recorder import RecordOptions, record_run
from manipctl.record.replay import verify


def run_record_bench(task: Path, repeat: int = 3) -> dict[str, object]:
    """Run `task` `repeat` times without and with a log (alternating, after one warm-up run); verify the last
    log. Wall times are medians [s]."""
    plain: list[float] = []
    logged: list[float] = []
    digests: set[str] = set()
    run_task(task)  # warm-up: imports, caches
    with tempfile.TemporaryDirectory(prefix="manipctl-bench-") as tmp:
        path = Path(tmp) / "run.mcap"
        for _ in range(repeat):
            t0 = time.perf_counter()
            run_task(task)
            plain.append(time.perf_counter() - t0)
            t0 = time.perf_counter()
            report, _ = record_run(task, path, record=RecordOptions(command_line=("bench",)))
            logged.append(time.perf_counter() - t0)
            digests.add(hashlib.sha256(path.read_bytes()).hexdigest())
        size = path.stat().st_size
        t0 = time.perf_counter()
        log = read_log(path)
        read_s = time.perf_counter() - t0
        t0 = time.perf_counter()
        result = verify(log)
        verify_s = time.perf_counter() - t0
        counts = {topic: len(messages) for topic, messages in sorted(log.messages.items())}
        sim_s = max(m[-1].log_time for m in log.messages.values() if m) * 1e-9
    p, lg = statistics.median(plain), statistics.median(logged)
    return {
        "task": str(task),
        "status": report.status,
        "repeat": repeat,
        "simulated_s": round(sim_s, 3),
        "run_s": round(p, 3),
        "run_logged_s": round(lg, 3),
        "overhead_s": round(lg - p, 3),
        "overhead_per_simulated_s": round((lg - p) / sim_s, 4) if sim_s > 0 else None,
        "log_bytes": size,
        "log_bytes_per_simulated_s": round(size / sim_s) if sim_s > 0 else None,
        "messages": counts,
        "identical_logs": len(digests) == 1,
        "read_s": round(read_s, 3),
        "verify_s": round(verify_s, 3),
        "verify": result.to_json(),
    }


def format_record_bench(result: dict[str, object]) -> str:
    v = result["verify"]
    assert isinstance(v, dict)
    return "\n".join([
        f"{result['task']}: {result['status']}, {result['simulated_s']} s simulated",
        f"run {result['run_s']} s, with log {result['run_logged_s']} s (overhead {result['overhead_s']} s, "
        f"{result['overhead_per_simulated_s']} s per simulated s)",
        f"log {result['log_bytes']} bytes ({result['log_bytes_per_simulated_s']} B per simulated s); "
        f"identical across runs: {result['identical_logs']}",
        f"read {result['read_s']} s, verify {result['verify_s']} s: {'PASS' if v['passed'] else 'FAIL'}, "
        f"max joint deviation {v['max_joint_deviation']}, final object deviation {v['final_object_deviation']} m",
    ])


__all__ = ["format_record_bench", "run_record_bench"]
