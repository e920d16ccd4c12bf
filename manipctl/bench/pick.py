"""`manipctl bench pick`: what the candidate evaluation of a task's first `pick` costs.

The steps before the pick run as in `manipctl run` (planned and simulated), then the pick's candidates are
sampled, pre-filtered and checked by IK exactly as the step does (`manipctl.grasping.planner.plan_grasps`),
without executing any. Reported: candidates sampled and evaluated, how many the pre-filter rejected without
IK, IK solver calls, and the evaluation's wall and CPU time (the CPU time is the steadier number on a loaded
machine).
"""

from __future__ import annotations

import time
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.errors import UserError


def run_pick_bench(task: Path, seed: int | None = None, repeat: int = 1) -> dict[str, Any]:
    """Evaluate the candidates of the task's first `pick` `repeat` times from the same state."""
    from manipctl.grasping.candidates import SamplingOptions
    from manipctl.grasping.planner import PREFILTER_REASONS, plan_grasps
    from manipctl.interpreter import refuse_unexecutable
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext
    from manipctl.spec.steps.pick import Pick
    from manipctl.steps.registry import HANDLERS

    resolved = resolve_task(task)
    refuse_unexecutable(resolved)
    steps = resolved.task.steps
    index = next((i for i, e in enumerate(steps) if e.kind == "pick"), None)
    if index is None:
        raise UserError(f"{task}: the task has no pick step")
    pick = steps[index].body
    assert isinstance(pick, Pick)
    if pick.candidates != "planner" or pick.object is None:
        raise UserError(f"{task}: steps[{index}]: bench pick measures planner candidates (`candidates: planner`)")
    run_seed = resolved.task.seed if seed is None else seed
    ctx = RunContext(resolved, np.random.default_rng(run_seed), seed=run_seed)
    for i in range(index):
        entry = steps[i]
        handler = HANDLERS[entry.kind]
        ctx.state.step_index = i
        handler(entry.body, ctx, entry.name or f"{entry.kind}#{i}")
    ctx.state.step_index = index
    gripper = resolved.robot.config.gripper
    if gripper is not None:
        ctx.sim.gripper_to_state(gripper.open_state)
    group = ctx.group(pick.group)
    options = SamplingOptions(angle_step=pick.angle_step, pre_grasp=pick.pre_grasp)
    walls: list[float] = []
    cpus: list[float] = []
    plan = None
    ik = 0
    for _ in range(repeat):
        ik0 = ctx.kin.ik_queries
        wall0, cpu0 = time.perf_counter(), time.process_time()
        plan = plan_grasps(
            ctx, pick.object, group, options, max_candidates=pick.max_candidates, score_threshold=pick.score_threshold
        )
        walls.append(time.perf_counter() - wall0)
        cpus.append(time.process_time() - cpu0)
        ik = ctx.kin.ik_queries - ik0
    assert plan is not None
    reasons = Counter(why for _, why in plan.rejected)
    prefiltered = sum(n for why, n in reasons.items() if why.startswith(PREFILTER_REASONS))
    return {
        "task": resolved.task.name,
        "step": f"steps[{index}].pick",
        "seed": run_seed,
        "sampled": plan.sampled,
        "evaluated": len(plan.ranked) + len(plan.rejected),
        "feasible": len(plan.ranked),
        "rejected_without_ik": prefiltered,
        "ik_queries": ik,
        "repeat": repeat,
        "candidate_evaluation_s": float(np.median(walls)),
        "candidate_evaluation_cpu_s": float(np.median(cpus)),
        "rejections": dict(sorted(reasons.items(), key=lambda kv: (-kv[1], kv[0]))),
    }


def format_pick_bench(result: dict[str, Any]) -> str:
    lines = [
        f"{result['task']} {result['step']} (seed {result['seed']}): {result['sampled']} sampled, "
        f"{result['evaluated']} evaluated, {result['feasible']} feasible",
        f"  rejected without IK: {result['rejected_without_ik']}, IK calls: {result['ik_queries']}",
        f"  candidate evaluation: {result['candidate_evaluation_s']:.3f} s wall, "
        f"{result['candidate_evaluation_cpu_s']:.3f} s CPU (median of {result['repeat']})",
    ]
    lines += [f"  {n} x {why}" for why, n in result["rejections"].items()]
    return "\n".join(lines)


__all__ = ["format_pick_bench", "run_pick_bench"]
