"""Run a task: build the run context, carry out the steps in order, evaluate the success conditions."""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from manipctl.report import CheckReport, ObjectPose, RunReport, StepReport
from manipctl.resolve import ResolvedTask, resolve_task
from manipctl.runtime import DEFAULT_MAX_SIM_TIME, RunContext, RunEvents, StepError
from manipctl.spec.diagnostics import DiagnosticError
from manipctl.spec.loader import load_file
from manipctl.spec.steps.registry import STEPS
from manipctl.steps.registry import HANDLERS

ProgressFn = Callable[[str, str, "StepReport | None"], None]
"""(step label, step type, report or None at the start of the step)."""

# What each step type is (its registry entry): steps during which an object just released may still touch
# the opened fingers, and the arm motions after which a support allowed for a lift is forbidden again.
_KEEP_RELEASED = frozenset(name for name, spec in STEPS.items() if spec.keeps_released)
_MOTIONS = frozenset(name for name, spec in STEPS.items() if spec.moves_arm)


@dataclass(frozen=True)
class RunOptions:
    seed: int | None = None
    """Overrides the task's seed."""
    max_sim_time: float = DEFAULT_MAX_SIM_TIME
    """Simulated time the run may take [s]; the step that would exceed it fails."""


def refuse_unexecutable(resolved: ResolvedTask) -> None:
    """Steps that validate but have no handler in this version are refused before anything moves (exit 2)."""
    loaded = load_file(resolved.path)
    diagnostics = []
    for i, entry in enumerate(resolved.task.steps):
        if entry.kind not in HANDLERS:
            diagnostics.append(
                loaded.diagnostic(
                    ("steps", i, entry.kind),
                    f"step type '{entry.kind}' is validated but cannot be run by this version of manipctl",
                )
            )
    if diagnostics:
        raise DiagnosticError(diagnostics)


def run_task(
    path: Path,
    options: RunOptions | None = None,
    *,
    progress: ProgressFn | None = None,
    events: RunEvents | None = None,
    log: str | None = None,
) -> tuple[RunReport, RunContext]:
    """Plan and execute every step of the task file at `path` in simulation. Raises DiagnosticError if invalid."""
    options = options or RunOptions()
    resolved = resolve_task(path)
    refuse_unexecutable(resolved)
    seed = resolved.task.seed if options.seed is None else options.seed
    ctx = RunContext(resolved, np.random.default_rng(seed), events, seed=seed, max_sim_time=options.max_sim_time)
    if ctx.events.on_start is not None:
        ctx.events.on_start(ctx)
    reports: list[StepReport] = []
    aborted: str | None = None
    abort_message = ""
    steps = resolved.task.steps
    for i, entry in enumerate(steps):
        label = entry.name or f"{entry.kind}#{i}"
        if aborted is not None:
            reports.append(StepReport(label, entry.kind, "skipped", 0.0, 0.0, ""))
            continue
        if progress is not None:
            progress(label, entry.kind, None)
        if ctx.state.released is not None and entry.kind not in _KEEP_RELEASED:
            ctx.allow_fingers(ctx.state.released, False)
            ctx.state.released = None
        handler = HANDLERS[entry.kind]
        ctx.state.step_index = i
        ctx.state.pending_planning_s = 0.0
        sim_t0 = ctx.sim.time
        wall_t0 = time.perf_counter()
        try:
            outcome = handler(entry.body, ctx, label)
        except StepError as exc:
            report = StepReport(
                label, entry.kind, "failed", time.perf_counter() - wall_t0, ctx.sim.time - sim_t0, str(exc)
            )
            aborted, abort_message = label, str(exc)
        else:
            planning_s = outcome.planning_s + ctx.state.pending_planning_s
            report = StepReport(label, entry.kind, "succeeded", planning_s, ctx.sim.time - sim_t0, outcome.message)
            if ctx.state.supports and entry.kind in _MOTIONS:
                ctx.forbid_supports()
        reports.append(report)
        if progress is not None:
            progress(label, entry.kind, report)
    checks = tuple(CheckReport(cond.describe(), *ctx.evaluate(cond)) for cond in resolved.task.success)
    objects = {
        name: ObjectPose(
            tuple(float(v) for v in pose.xyz),  # type: ignore[arg-type]
            tuple(float(v) for v in pose.quat_xyzw),  # type: ignore[arg-type]
        )
        for name, pose in ctx.sim.object_poses().items()
    }
    run_report = RunReport(
        task=resolved.task.name,
        seed=seed,
        log=log,
        steps=tuple(reports),
        checks=checks,
        objects=objects,
        aborted_at=aborted,
        abort_message=abort_message,
        robot_world_contacts=tuple(ctx.state.robot_world_contacts),
    )
    return run_report, ctx
