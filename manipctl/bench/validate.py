"""`manipctl bench validate`: how many files per second `manipctl validate` checks, without and with --deep.

Both figures are for `validate_paths` (`validate_deep` with --deep) over the same files (default: the shipped
tasks/, robots/ and worlds/). One untimed warm-up pass first loads the modules and fills the robot-description
cache, as a long-running process (an editor plugin, a CI job validating many files) would have them. Each timed
deep pass uses a fresh `DeepSession`, so it pays for building the robot models (~1.4 s for the SO-101) as one
`validate --deep` call does; robot descriptions stay cached between passes.
"""

from __future__ import annotations

import time
from collections.abc import Sequence
from pathlib import Path

from manipctl.spec.validate import collect, validate_paths


def run_validate_bench(paths: Sequence[Path] = (), repeat: int = 20, deep_repeat: int = 1) -> dict[str, object]:
    """Files per second of `validate_paths(paths)` over `repeat` passes, and of `validate_deep` over `deep_repeat`.

    Returns `{"files", "repeat", "deep_repeat", "files_per_s", "deep_files_per_s"}` (JSON-able); `deep_repeat=0`
    skips the deep passes (`deep_files_per_s` is then None).
    """
    if repeat < 1:
        raise ValueError(f"repeat must be >= 1, got {repeat}")
    if deep_repeat < 0:
        raise ValueError(f"deep_repeat must be >= 0, got {deep_repeat}")
    files = collect(list(paths))
    validate_paths(files)  # warm-up: imports, robot descriptions
    t0 = time.perf_counter()
    for _ in range(repeat):
        validate_paths(files)
    shallow_s = time.perf_counter() - t0
    deep_per_s: float | None = None
    if deep_repeat:
        from manipctl.deep import validate_deep  # pinocchio and coal: only for the deep passes

        t0 = time.perf_counter()
        for _ in range(deep_repeat):
            validate_deep(files)
        deep_per_s = len(files) * deep_repeat / (time.perf_counter() - t0)
    return {
        "files": len(files),
        "repeat": repeat,
        "deep_repeat": deep_repeat,
        "files_per_s": len(files) * repeat / shallow_s,
        "deep_files_per_s": deep_per_s,
    }


def format_validate_bench(result: dict[str, object]) -> str:
    """The text form of `run_validate_bench`'s result."""
    deep = result["deep_files_per_s"]
    deep_text = f"{deep:.1f} files/s" if isinstance(deep, float) else "not measured"
    return (
        f"validate: {result['files']} file(s) x {result['repeat']}: {result['files_per_s']:.0f} files/s\n"
        f"validate --deep: {result['files']} file(s) x {result['deep_repeat']}: {deep_text}"
    )


__all__ = ["format_validate_bench", "run_validate_bench"]
