"""A sweep's output directory: the durable journal of finished trials, the results table, the summary, the plot.

`results.jsonl` is the source of truth: one line per finished trial, flushed and fsynced before the next
trial is counted, so a sweep killed at any moment (SIGKILL included) loses at most the trials still running.
A torn last line (the write the kill interrupted) is cut off when the journal is opened again.
`results.parquet`, `summary.json` and `success.png` are derived from it.
"""

from __future__ import annotations

import json
import math
import os
from collections import Counter
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from manipctl.errors import UserError

JOURNAL = "results.jsonl"
MANIFEST = "sweep.json"


@dataclass(frozen=True)
class Interval:
    """A success rate with its Wilson score interval."""

    rate: float
    low: float
    high: float


def wilson(successes: int, n: int, z: float = 1.959963984540054) -> Interval:
    """The Wilson score interval (95 % by default) of a binomial proportion; (0, 0, 1) for n = 0."""
    if n == 0:
        return Interval(0.0, 0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    center = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return Interval(p, max(0.0, center - half), min(1.0, center + half))


class Journal:
    """The append-only record of finished trials in `out/results.jsonl`."""

    def __init__(self, out: Path) -> None:
        self.path = out / JOURNAL
        self._file: Any = None

    def read(self) -> dict[str, dict[str, Any]]:
        """Finished trials by id (the last record of an id wins; a torn last line is ignored)."""
        records: dict[str, dict[str, Any]] = {}
        if not self.path.exists():
            return records
        for line in self.path.read_bytes().split(b"\n"):
            if not line.strip():
                continue
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # a line cut short by a kill: that trial runs again
            if isinstance(record, dict) and isinstance(record.get("id"), str):
                records[record["id"]] = record
        return records

    def open(self) -> None:
        """Open for appending, cutting a torn last line off first."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if self.path.exists():
            data = self.path.read_bytes()
            keep = data.rfind(b"\n") + 1
            if keep != len(data):
                with self.path.open("r+b") as f:
                    f.truncate(keep)
        self._file = self.path.open("ab")

    def append(self, record: dict[str, Any]) -> None:
        assert self._file is not None
        self._file.write(json.dumps(record, sort_keys=True).encode("utf-8") + b"\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None


def check_manifest(out: Path, manifest: dict[str, Any], resume: bool) -> None:
    """Write (or, on --resume, compare) the sweep's identity; refuse to mix two sweeps in one directory."""
    path = out / MANIFEST
    if path.exists():
        old = json.loads(path.read_text(encoding="utf-8"))
        if not resume:
            raise UserError(f"{out} already holds a sweep: add --resume to continue it, or choose another --out")
        if old.get("digest") != manifest["digest"]:
            raise UserError(
                f"{out} holds another sweep (its sweep or task files changed since): choose another --out"
            )
        return
    if (out / JOURNAL).exists() and not resume:
        raise UserError(f"{out} already holds results: add --resume to continue, or choose another --out")
    out.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(manifest, indent=2, sort_keys=True) + "\n", encoding="utf-8")


def ordered(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    return sorted(records, key=lambda r: (r["task_index"], r["cell_index"], r["trial"]))


def _quantiles(values: Sequence[float]) -> dict[str, float]:
    if not values:
        return {}
    import numpy as np

    a = np.asarray(values, dtype=float)
    return {
        "mean": round(float(a.mean()), 6),
        **{f"p{q}": round(float(np.quantile(a, q / 100)), 6) for q in (50, 90, 99)},
        "max": round(float(a.max()), 6),
    }


def summarize(records: Sequence[dict[str, Any]], total: int, name: str) -> dict[str, Any]:
    """Success per cell (Wilson 95 %), failure causes ranked, timing quantiles of the trials that ran."""
    cells: dict[tuple[int, int], list[dict[str, Any]]] = {}
    for r in records:
        cells.setdefault((r["task_index"], r["cell_index"]), []).append(r)
    per_cell = []
    for (_, _), rs in sorted(cells.items()):
        ok = sum(r["status"] == "succeeded" for r in rs)
        iv = wilson(ok, len(rs))
        per_cell.append({
            "task": rs[0]["task"], "cell": rs[0]["cell"], "trials": len(rs), "successes": ok,
            "success_rate": round(iv.rate, 6), "wilson95": [round(iv.low, 6), round(iv.high, 6)],
            "statuses": dict(sorted(Counter(r["status"] for r in rs).items())),
            "causes": _ranked(rs),
        })
    ran = [r for r in records if r["status"] in ("succeeded", "failed")]
    ok = sum(r["status"] == "succeeded" for r in records)
    iv = wilson(ok, len(records))
    return {
        "sweep": name,
        "trials": total,
        "done": len(records),
        "complete": len(records) == total,
        "successes": ok,
        "success_rate": round(iv.rate, 6),
        "wilson95": [round(iv.low, 6), round(iv.high, 6)],
        "statuses": dict(sorted(Counter(r["status"] for r in records).items())),
        "causes": _ranked(records),
        "cells": per_cell,
        "timing_s": {key: _quantiles([r[key] for r in ran]) for key in ("wall_s", "planning_s", "exec_s")},
    }


def _ranked(records: Iterable[dict[str, Any]]) -> list[dict[str, Any]]:
    causes = Counter(r["cause"] for r in records if r["status"] != "succeeded")
    return [{"cause": c, "count": n} for c, n in sorted(causes.items(), key=lambda kv: (-kv[1], kv[0]))]


def table_rows(records: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """One flat row per trial: sampled parameters as `param.<name>`, final poses as `final.<object>.<axis>`."""
    rows = []
    for r in records:
        row = {k: v for k, v in r.items() if k not in ("params", "objects")}
        for key, value in sorted(r["params"].items()):
            row[f"param.{key}"] = value
        for obj, pose in sorted(r["objects"].items()):
            for axis, value in zip(("x", "y", "z", "qx", "qy", "qz", "qw"), pose, strict=True):
                row[f"final.{obj}.{axis}"] = value
        rows.append(row)
    return rows


def write_parquet(path: Path, records: Sequence[dict[str, Any]]) -> None:
    import pyarrow as pa  # type: ignore[import-untyped]
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    rows = table_rows(records)
    columns: dict[str, None] = {}
    for row in rows:
        columns.update(dict.fromkeys(row))
    table = pa.Table.from_pylist([{c: row.get(c) for c in columns} for row in rows])
    tmp = path.with_name(path.name + ".tmp")
    pq.write_table(table, tmp)
    os.replace(tmp, path)


def write_plot(path: Path, summary: dict[str, Any]) -> None:
    """Success rate per cell with its Wilson 95 % interval."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    cells = summary["cells"]
    labels = [f"{c['task']}\n{c['cell']}" for c in cells]
    rates = [c["success_rate"] for c in cells]
    low = [c["success_rate"] - c["wilson95"][0] for c in cells]
    high = [c["wilson95"][1] - c["success_rate"] for c in cells]
    fig, ax = plt.subplots(figsize=(max(4.0, 1.2 * len(cells) + 2), 3.5))
    ax.bar(range(len(cells)), rates, yerr=[low, high], capsize=4, color="#4c78a8")
    ax.set_xticks(range(len(cells)), labels, fontsize=7)
    ax.set_ylim(0, 1)
    ax.set_ylabel("success rate (Wilson 95 %)")
    ax.set_title(f"{summary['sweep']}: {summary['done']}/{summary['trials']} trials")
    fig.tight_layout()
    tmp = path.with_name(path.name + ".tmp.png")
    fig.savefig(tmp, dpi=100, metadata={"Software": None})
    plt.close(fig)
    os.replace(tmp, path)


def write_outputs(out: Path, records: Sequence[dict[str, Any]], total: int, name: str) -> dict[str, Any]:
    """results.parquet, summary.json and success.png from the finished trials; returns the summary."""
    records = ordered(records)
    summary = summarize(records, total, name)
    write_parquet(out / "results.parquet", records)
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(summary, indent=2) + "\n", encoding="utf-8")
    os.replace(tmp, out / "summary.json")
    if records:
        write_plot(out / "success.png", summary)
    return summary


__all__ = ["Interval", "Journal", "check_manifest", "summarize", "table_rows", "wilson", "write_outputs"]
