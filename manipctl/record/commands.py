"""The bodies of `manipctl replay` and of `manipctl run`'s logging options, as typed results for cli.py.

Exit codes of `replay`: 0 shown (a damaged or cut log too, with warnings), 1 `--verify` found deviations
beyond the tolerance, 2 not an MCAP file / not a manipctl log / a bad option, 3 a damaged or incomplete log
with `--strict` (or one too damaged for what was asked, e.g. `--verify` without the attachments).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from manipctl.errors import ExitCode
from manipctl.spec.diagnostics import printable

DEFAULT_LOG_DIR = Path("runs")


def default_log_path(task: Path, now: float | None = None) -> Path:
    """`runs/<task file stem>-<UTC date-time>.mcap` (with `-2`, `-3`, ... if that exists)."""
    stamp = time.strftime("%Y%m%d-%H%M%S", time.gmtime(time.time() if now is None else now))
    base = DEFAULT_LOG_DIR / f"{task.stem}-{stamp}"
    path = base.with_name(base.name + ".mcap")
    n = 2
    while path.exists() or path.with_name(path.name + ".part").exists():
        path = base.with_name(f"{base.name}-{n}.mcap")
        n += 1
    return path


@dataclass(frozen=True)
class ReplayRequest:
    verify: bool = False
    tolerance: float | None = None
    """[rad or m]; None: replay.DEFAULT_TOLERANCE."""
    video: Path | None = None
    png: Path | None = None
    plot: Path | None = None
    strict: bool = False
    camera: str | None = None
    fps: float = 30.0
    width: int = 640
    height: int = 480
    overlay: Literal["none", "perception"] = "none"
    """`perception`: draw the logged clouds and grasps into the PNG and the video."""
    time: float | None = None
    """Simulated time of the PNG [s]; default the end, or with the perception overlay the last detection (else the
    last pick's ranking)."""


@dataclass(frozen=True)
class ReplayOutcome:
    code: int
    json: dict[str, object] = field(default_factory=dict)
    lines: list[str] = field(default_factory=list)
    warnings: list[str] = field(default_factory=list)
    """For stderr."""
    error: str | None = None
    """For stderr, when the replay stopped."""


def replay_log(path: Path, request: ReplayRequest) -> ReplayOutcome:
    """Read, summarize and (as requested) verify and render a log. Never raises for a bad file."""
    from manipctl.record import schemas as S
    from manipctl.record.reader import LogError, read_log
    from manipctl.record.replay import summarize

    rendering = request.verify or request.png is not None or request.video is not None or request.plot is not None
    try:
        # a summary decodes every step event and the result, and of the other topics only their last message
        log = read_log(path, keep=None if rendering else (S.TOPIC_STEPS, S.TOPIC_RESULT))
    except LogError as exc:
        return ReplayOutcome(int(ExitCode.INVALID_INPUT), error=str(exc))
    summary = summarize(log)
    warnings = [f"damaged log: {w}" for w in summary.warnings]
    if warnings and request.strict:
        return ReplayOutcome(int(ExitCode.DAMAGED_LOG), warnings=warnings,
                             error=f"{path}: the log is damaged or incomplete (--strict)")
    out = summary.to_json()
    lines = summary.lines()
    code = int(ExitCode.OK)
    wrote: dict[str, str] = {}
    try:
        if request.verify:
            from manipctl.record.replay import DEFAULT_TOLERANCE, verify

            result = verify(log, DEFAULT_TOLERANCE if request.tolerance is None else request.tolerance)
            out["verify"] = result.to_json()
            lines += result.lines()
            if not result.passed:
                code = int(ExitCode.TASK_FAILED)
        if request.png or request.video or request.plot:
            from manipctl.record.render import RenderOptions, write_plot, write_png, write_video

            options = RenderOptions(width=request.width, height=request.height, fps=request.fps,
                                    camera=request.camera, overlay=request.overlay)
            if request.png is not None:
                at = request.time
                if at is None and request.overlay == "perception":
                    from manipctl.record.overlay import PerceptionOverlay

                    at = PerceptionOverlay(log).moment
                wrote["png"] = str(write_png(log, request.png, options, time=at))
            if request.video is not None:
                frames = write_video(log, request.video, options)
                wrote["video"] = str(request.video)
                lines.append(f"video: {frames} frames at {request.fps:g} fps")
            if request.plot is not None:
                wrote["plot"] = str(write_plot(log, request.plot))
    except Exception as exc:
        # a log that passed its CRCs can still lack what is asked (cut before the attachments, ...)
        from manipctl.record.replay import ReplayError

        if isinstance(exc, ReplayError) or warnings:
            return ReplayOutcome(int(ExitCode.DAMAGED_LOG), out, lines, warnings,
                                 error=f"{path}: {exc}")
        raise
    for kind, file in wrote.items():
        lines.append(f"wrote {kind}: {file}")
    if wrote:
        out["wrote"] = wrote
    # a log written before strings were checked may hold lone surrogates: the terminal cannot print them
    return ReplayOutcome(code, out, [printable(line) for line in lines], [printable(w) for w in warnings])


__all__ = ["DEFAULT_LOG_DIR", "ReplayOutcome", "ReplayRequest", "default_log_path", "replay_log"]
