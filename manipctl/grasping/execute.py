"""The `pick` step: rank grasp candidates, then try them in order with recovery between attempts.

Policy after a failed attempt (documented in `manipctl.steps.pick.run`): an attempt that failed before reaching
the pre-grasp needs no undo (the next plan starts from wherever the robot is). One that failed later reopens
the gripper, lets go of the object and moves the TCP straight back along its approach axis by the pre-grasp
distance. The pick stops when that retreat fails or when the object moved more than the step's disturbance
tolerance since the pick began (the remaining candidates were computed for the old pose). The step handler
passes its model and tolerances down; nothing here imports a step handler.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, replace

import numpy as np
import pinocchio as pin

from manipctl.grasping.candidates import SamplingOptions
from manipctl.grasping.hold import FULLY_CLOSED, close_to_force, hold_state
from manipctl.grasping.planner import RankedGrasp, evaluate, plan_grasps
from manipctl.grasps import CandidateState, CandidateStatus, GraspCandidate, PickCandidates
from manipctl.planning.sequence import SequenceFailure
from manipctl.robot.model import Group
from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.sim.hold import HoldState, slip
from manipctl.spec.steps.base import CartesianOptions
from manipctl.spec.steps.pick import Pick

SETTLE = 0.3
"""Time the grasp settles after closing and after the lift [s]."""
MAX_LISTED = 12
"""Rejected candidates listed in a step message."""
UNCHECKED = "not checked: enough feasible candidates were found first"


@dataclass(frozen=True)
class PickTolerances:
    """How much a pick lets the object move."""

    slip: float
    """Largest move of the object in the hand during the lift that still counts as a firm grasp [m]."""
    disturbed: float
    """A failed attempt that moved the object farther than this [m] ends the pick: the candidates are stale."""


class _AttemptFailed(Exception):
    def __init__(self, stage: str, message: str, past_pre_grasp: bool) -> None:
        super().__init__(f"{stage}: {message}")
        self.past_pre_grasp = past_pre_grasp


@dataclass(frozen=True)
class PickAttempt:
    """A successful attempt's measurements."""

    width: float
    """Jaw gap on the object [m]."""
    before_lift: HoldState
    after_lift: HoldState
    lifted: float
    """Height the object rose [m]."""


def _se3(T: np.ndarray) -> pin.SE3:
    return pin.SE3(np.asarray(T[:3, :3], dtype=float), np.asarray(T[:3, 3], dtype=float))


def _nearest_object(ctx: RunContext, p_world: np.ndarray) -> str:
    movable = list(ctx.sim.object_poses())
    if not movable:
        raise StepError("no movable object to pick")
    return min(movable, key=lambda n: float(np.linalg.norm(np.asarray(ctx.object_pose(n).xyz) - p_world)))


_Rejected = list[tuple[GraspCandidate, str]]


def _candidates(step: Pick, ctx: RunContext, group: Group) -> tuple[list[tuple[str, RankedGrasp]], _Rejected, str]:
    """Feasible (object, grasp) pairs best first, the rejected (and unchecked) candidates with why, and where they
    came from."""
    if step.candidates == "planner":
        assert step.object is not None
        options = SamplingOptions(angle_step=step.angle_step, pre_grasp=step.pre_grasp)
        plan = plan_grasps(
            ctx, step.object, group, options, max_candidates=step.max_candidates, score_threshold=step.score_threshold
        )
        name = step.object
        unchecked = [(c, UNCHECKED) for c in plan.unchecked]
        return [(name, g) for g in plan.ranked], list(plan.rejected) + unchecked, f"{plan.sampled} sampled"
    stored = ctx.state.detections.get(step.detections)
    if stored is None:
        raise StepError(f"no grasp detections stored under '{step.detections}' (run detect_grasps first)")
    ranked: list[tuple[str, RankedGrasp]] = []
    rejected: _Rejected = []
    ctx.sync_world()
    for c in sorted(stored, key=lambda g: -g.score):
        if len(ranked) >= step.max_candidates:
            break
        label = c.label or f"detected score={c.score:.2f}"
        c = replace(c, pre_grasp=step.pre_grasp, label=label)
        if c.score < step.score_threshold:
            rejected.append((c, f"score {c.score:.2f} below threshold {step.score_threshold:.2f}"))
            continue
        name = step.object or _nearest_object(ctx, c.position)
        ctx.allow_fingers(name)
        result = evaluate(ctx, name, c, group)
        if isinstance(result, str):
            rejected.append((c, result))
        else:
            ranked.append((name, result))
    return ranked, rejected, f"{len(stored)} detected"


def _close(step: Pick, ctx: RunContext, name: str) -> tuple[float, bool]:
    """Close on the object; returns (duration [s], fully closed)."""
    cfg = ctx.resolved.robot.config.gripper
    assert cfg is not None
    if step.force is not None:
        forced = close_to_force(ctx, name, step.force, cfg.max_effort)
        return forced.duration, forced.fully_closed
    if step.width is not None:
        result = ctx.sim.move_gripper(step.width, cfg.max_effort)
    else:
        result = ctx.sim.gripper_to_state(cfg.closed_state, cfg.max_effort)
    width = ctx.sim.gripper_width() or 0.0
    return result.duration, width < 1e-3


def _attempt(step: Pick, ctx: RunContext, label: str, group: Group, name: str, g: RankedGrasp,
             slip_tolerance: float) -> PickAttempt:
    line = CartesianOptions()
    # on the way to the pre-grasp the hand must keep clear of the object; from there on it may touch it
    ctx.allow_fingers(name, False)
    try:
        ctx.move_joints(label, g.q_pre, group, step)
    except StepError as exc:
        raise _AttemptFailed("approach", str(exc), False) from None
    finally:
        ctx.allow_fingers(name, True)
    T_grasp = _se3(g.candidate.T_world_tcp)
    try:
        ctx.move_line(label, [T_grasp], group, step, line)
    except StepError as exc:
        raise _AttemptFailed("descend", str(exc), True) from None
    z0 = float(ctx.object_pose(name).xyz[2])
    _, fully_closed = _close(step, ctx, name)
    ctx.sim.step(SETTLE)
    width = ctx.sim.gripper_width() or 0.0
    if name not in ctx.sim.held_objects():
        why = FULLY_CLOSED if fully_closed else "jaws stopped without both touching it"
        raise _AttemptFailed("grasp", f"'{name}' is not between the fingers ({why}, width {width * 1e3:.1f} mm)", True)
    ctx.attach(name)
    before = hold_state(ctx, name)
    T_up = ctx.offset_tcp((0.0, 0.0, step.lift), (0.0, 0.0, 0.0), "world")
    try:
        ctx.move_line(label, [T_up], group, step, line)
    except StepError as exc:
        raise _AttemptFailed("lift", str(exc), True) from None
    finally:
        ctx.forbid_supports()
    ctx.sim.step(SETTLE)
    after = hold_state(ctx, name)
    lifted = float(ctx.object_pose(name).xyz[2]) - z0
    if not after.held:
        raise _AttemptFailed("lift", f"'{name}' slipped out of the gripper (rose {lifted:.3f} m)", True)
    moved, _ = slip(before, after)
    if moved > slip_tolerance:
        raise _AttemptFailed(
            "lift", f"'{name}' slipped {moved * 1e3:.1f} mm in the hand (tolerance {slip_tolerance * 1e3:.0f} mm)", True
        )
    return PickAttempt(width, before, after, lifted)


def _recover(step: Pick, ctx: RunContext, label: str, group: Group, name: str) -> None:
    """Undo a failed attempt that got past the pre-grasp: reopen, let go, straight back along the approach axis."""
    cfg = ctx.resolved.robot.config.gripper
    assert cfg is not None
    ctx.sim.gripper_to_state(cfg.open_state)
    ctx.sim.step(0.1)
    ctx.detach(name)
    ctx.forbid_supports()
    ctx.allow_fingers(name)
    T_back = ctx.along_approach(ctx.tcp_world(), -step.pre_grasp)
    try:
        ctx.move_line(label, [T_back], group, step, CartesianOptions(min_fraction=0.5))
    except StepError as exc:
        raise StepError(f"retreat after a failed attempt: {exc}") from None


def pick_object(step: Pick, ctx: RunContext, label: str, tolerances: PickTolerances) -> StepOutcome:
    """Carry out a `pick` step (see `manipctl.steps.pick.run`)."""
    cfg = ctx.resolved.robot.config.gripper
    if cfg is None:
        raise StepError("the robot has no gripper")
    if step.force is not None and step.force > cfg.max_effort:
        raise StepError(f"force {step.force:.1f} N exceeds the gripper's max_effort {cfg.max_effort:.1f} N")
    group = ctx.group(step.group)
    planning_s0 = ctx.state.planning_s
    # the candidates' collision checks assume open jaws
    ctx.sim.gripper_to_state(cfg.open_state)
    t0 = time.perf_counter()
    ranked, rejections, origin = _candidates(step, ctx, group)
    # the candidates' IK and lines are planning: the step's planning time includes them
    ctx.state.pending_planning_s += time.perf_counter() - t0
    outcomes: dict[int, tuple[CandidateStatus, str]] = {}
    _report(step, ctx, label, ranked, rejections, origin, outcomes, False)
    try:
        return _try_in_order(step, ctx, label, group, ranked, rejections, origin, outcomes, planning_s0, tolerances)
    finally:
        _report(step, ctx, label, ranked, rejections, origin, outcomes, True)


def _try_in_order(step: Pick, ctx: RunContext, label: str, group: Group, ranked: list[tuple[str, RankedGrasp]],
                  rejections: _Rejected, origin: str, outcomes: dict[int, tuple[CandidateStatus, str]],
                  planning_s0: float, tolerances: PickTolerances) -> StepOutcome:
    """Attempt the ranked grasps in the look-ahead's order until one works; `outcomes` gets what became of each
    one tried (by its index in `ranked`)."""
    rejected = [f"{c.label}: {why}" for c, why in rejections if why != UNCHECKED]
    start = {n: np.asarray(p.xyz, dtype=float) for n, p in ctx.sim.object_poses().items()}
    if not ranked:
        listed = "; ".join(rejected[:MAX_LISTED]) or "no candidate fits between the jaws"
        raise StepError(f"no feasible grasp ({origin}): {listed}")
    ordered, ranks, chosen = _look_ahead(step, ctx, label, group, ranked, origin)
    failures: list[str] = []
    for rank, (name, g) in zip(ranks, ordered, strict=True):
        tag = f"#{rank} {g.candidate.label} (score {g.candidate.score:.2f})"
        try:
            result = _attempt(step, ctx, label, group, name, g, tolerances.slip)
        except _AttemptFailed as exc:
            failures.append(f"{tag}: {exc}")
            outcomes[rank - 1] = ("failed", str(exc))
            if exc.past_pre_grasp:
                _recover(step, ctx, label, group, name)
            moved = float(np.linalg.norm(np.asarray(ctx.object_pose(name).xyz) - start.get(name, 0.0)))
            if name in start and moved > tolerances.disturbed:
                raise StepError(
                    f"stopped after {len(failures)} attempt(s): the object moved {moved * 1e3:.0f} mm; "
                    + "; ".join(failures)
                ) from None
            continue
        text = _message(ctx, name, tag, result, failures, rejected, origin, len(ranked))
        outcomes[rank - 1] = ("executed", "")
        return StepOutcome(
            text + (f"; look-ahead: {chosen}" if chosen else ""),
            ctx.state.planning_s - planning_s0,
            0.0,
        )
    raise StepError(f"all {len(ranked)} feasible grasps failed ({origin}): " + "; ".join(failures))


def _look_ahead(
    step: Pick, ctx: RunContext, label: str, group: Group, ranked: list[tuple[str, RankedGrasp]], origin: str
) -> tuple[list[tuple[str, RankedGrasp]], list[int], str]:
    """Plan the pick with the steps after it (descent, lift, place, ...): the first candidate whose whole
    sequence is feasible goes first, the others keep their order behind it as fallbacks. Returns the new
    order, the candidates' ranks (1 = best score) in it, and what the look-ahead chose and rejected (empty
    when the best candidate was fine)."""
    from manipctl.lookahead import pick_choices

    names = {name for name, _ in ranked}
    if len(names) != 1:
        # detected grasps on several objects: each attempt is planned on its own
        return ranked, list(range(1, len(ranked) + 1)), ""
    tags = [f"#{i + 1} {g.candidate.label}" for i, (_, g) in enumerate(ranked)]
    choices = pick_choices(
        label,
        group.name,
        ranked[0][0],
        [(tag, g.q_pre, g.q_grasp, _se3(g.candidate.T_world_tcp)) for tag, (_, g) in zip(tags, ranked, strict=True)],
    )
    result = ctx.look_ahead(pick=choices, lift=step.lift)
    if isinstance(result, SequenceFailure):
        raise StepError(f"no grasp makes the sequence feasible ({len(ranked)} feasible, {origin}): {result.message}")
    choice = ctx.state.plan[ctx.planned_step]
    k = tags.index(choice.chosen)
    order = [k, *range(k), *range(k + 1, len(ranked))]
    return [ranked[j] for j in order], [j + 1 for j in order], choice.describe()


def _report(step: Pick, ctx: RunContext, label: str, ranked: list[tuple[str, RankedGrasp]], rejections: _Rejected,
            origin: str, outcomes: dict[int, tuple[CandidateStatus, str]], finished: bool) -> None:
    """Tell the run's recorder about the candidates (feasible ones in the order tried, then the rejected ones)."""
    hook = ctx.events.on_grasp_candidates
    if hook is None:
        return
    states = [CandidateState(g.candidate, *outcomes.get(i, ("untried" if finished else "feasible", "")))
              for i, (_, g) in enumerate(ranked)]
    states += [CandidateState(c, "unchecked" if why == UNCHECKED else "rejected", why) for c, why in rejections]
    hook(label, PickCandidates(step.object, step.candidates, origin, tuple(states), finished))


def _message(
    ctx: RunContext,
    name: str,
    tag: str,
    result: PickAttempt,
    failures: list[str],
    rejected: list[str],
    origin: str,
    feasible: int,
) -> str:
    after = result.after_lift
    mass = ctx.scene.objects[name].mass if name in ctx.scene.objects else 0.0
    parts = [
        f"picked '{name}' with {tag} of {feasible} feasible ({origin})",
        f"width {result.width * 1e3:.1f} mm, grip force {after.grip_force:.2f} N",
        f"lifted {result.lifted:.3f} m, slip {slip(result.before_lift, after)[0] * 1e3:.1f} mm",
        f"estimated mass {after.mass_estimate * 1e3:.0f} g (model {mass * 1e3:.0f} g)",
    ]
    text = ", ".join(parts)
    if failures:
        text += "; failed attempts: " + "; ".join(failures)
    if rejected:
        more = f" (+{len(rejected) - MAX_LISTED} more)" if len(rejected) > MAX_LISTED else ""
        text += "; rejected: " + "; ".join(rejected[:MAX_LISTED]) + more
    return text


__all__ = ["PickAttempt", "PickTolerances", "pick_object"]
