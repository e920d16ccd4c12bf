"""The steps of a task as the stages of `manipctl.planning.sequence`: what a run plans ahead, and `validate --deep`.

A manipulation sequence starts at an `approach`, a `pick`, or (when a run re-plans) a `descend` or `place`, and
runs through the steps whose motions are goal states and straight lines: `descend`, `grasp`, `retreat`,
`place`, `release`, and the steps that do not move the arm (`gripper`, `wait`, `check`). It ends before any
other step (a `move`, a `cartesian` path, the next `approach` or `pick`).

The run (`manipctl.runtime.RunContext.look_ahead`) plans it on the simulated state, `manipctl.deep` on the
dry run's state; both call `plan_steps` with a generator from `lookahead_seed`, so the same state gives the
same choices.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from manipctl.planning.sequence import (
    Candidates,
    GraspChoice,
    Hold,
    Kinematics,
    KinState,
    Let,
    Line,
    LineSettings,
    PlaceDown,
    PlaceFunction,
    PreGrasp,
    SequenceFailure,
    SequencePlan,
    SequencePlanner,
    Stage,
)
from manipctl.resolve import ResolvedTask
from manipctl.spec.steps.approach import Approach
from manipctl.spec.steps.base import CartesianOptions, MotionOptions
from manipctl.spec.steps.descend import Descend
from manipctl.spec.steps.grasp import Grasp
from manipctl.spec.steps.place import Place
from manipctl.spec.steps.release import Release
from manipctl.spec.steps.retreat import Retreat
from manipctl.spec.task import StepEntryBase

LOOKAHEAD_STREAM = 0x10CA
"""Mixed into the seed of a look-ahead's generator, so that it never shares a stream with the run's."""
PASSIVE = ("gripper", "wait", "check")
"""Steps inside a sequence that do not move the arm."""

PlaceTargets = Callable[[Place], PlaceFunction | None]
"""The place alternatives of a `place` step as a function of a look-ahead's state (the run's and the dry run's
`place_function`, both `planning.placement.place_setup`, its point in the world through the step's frame;
None: the frame is not known here)."""
PoseTarget = Callable[[Approach], pin.SE3 | None]
"""`T_world_tcp` of an `approach` to a pose (None: not known here)."""
PointWorld = Callable[[Sequence[float], str], np.ndarray | None]
"""A point [m] given in a frame, in the world (`RunContext.point_world`; None: the frame is not known here)."""


@dataclass(frozen=True)
class StepStages:
    """The stages of a sequence and, for each, the index of its step in the task."""

    stages: tuple[Stage, ...]
    steps: tuple[int, ...]


def lookahead_seed(seed: int, step: int, replans: int) -> list[int]:
    """The entropy of the generator of one look-ahead: the task's seed, the step it starts at, how many
    look-aheads started there before (a re-plan)."""
    return [int(seed), LOOKAHEAD_STREAM, int(step), int(replans)]


def draws(seed: Sequence[int]) -> Callable[[], int]:
    """Seeds of IK queries, one per call, from a generator of `seed`."""
    rng = np.random.default_rng(list(seed))
    return lambda: int(rng.integers(0, 2**31 - 1))


def _line(resolved: ResolvedTask, step: CartesianOptions, group: str) -> LineSettings:
    tolerance = resolved.motion(step, group).start_state_max_bounds_error if isinstance(step, MotionOptions) else (
        LineSettings().start_state_max_bounds_error)
    return LineSettings(step.eef_step, step.jump_threshold, step.min_fraction, tolerance)


def _lin(resolved: ResolvedTask, step: MotionOptions, group: str) -> bool:
    return resolved.motion(step, group).planner.type == "LIN"


def sequence_stages(
    resolved: ResolvedTask,
    steps: Sequence[StepEntryBase],
    start: int,
    place_target: PlaceTargets,
    pose_target: PoseTarget,
    point_world: PointWorld,
    *,
    pick: Candidates | None = None,
    lift: float = 0.0,
) -> StepStages:
    """The stages of the sequence that starts at step `start` (with `pick`: the candidates of that pick step,
    then its grasp and lift).

    Points and poses written in frames reach the stages in the world, through the caller's frame resolution
    (`pose_target`, `point_world`, `place_target`); a step whose frame is not known there ends the sequence
    before it (the run plans again when it gets there)."""
    arm = resolved.robot.config.arm_group
    stages: list[Stage] = []
    index: list[int] = []
    i = start
    if pick is not None:
        stages += [pick, Hold(pick.label, pick.object), Line(pick.label, pick.group, "up", distance=lift)]
        index += [start, start, start]
        i += 1
    for j in range(i, len(steps)):
        entry = steps[j]
        label = entry.name or f"{entry.kind}#{j}"
        body = entry.body
        if j > start and entry.kind in ("approach", "pick"):
            break
        if isinstance(body, Approach):
            group = body.group or arm
            if body.object is not None:
                stage: Stage = PreGrasp(
                    label, group, body.distance, object=body.object, shape=resolved.objects[body.object],
                    geometry=body, lin=_lin(resolved, body, group),
                )
            else:
                T = pose_target(body)
                if T is None:
                    break
                stage = PreGrasp(label, group, body.distance, pose=T, lin=_lin(resolved, body, group))
        elif isinstance(body, Descend):
            group = body.group or arm
            if body.object is not None:
                stage = Line(label, group, "grasp", _line(resolved, body, group), object=body.object,
                             shape=resolved.objects[body.object], geometry=body)
            elif body.to is not None:
                to = point_world(body.to, body.frame)
                if to is None:
                    break
                stage = Line(label, group, "to", _line(resolved, body, group),
                             to=(float(to[0]), float(to[1]), float(to[2])))
            else:
                assert body.distance is not None
                stage = Line(label, group, "down", _line(resolved, body, group), distance=body.distance)
        elif isinstance(body, Grasp):
            if body.object is None:
                continue
            stage = Hold(label, body.object)
        elif isinstance(body, Retreat):
            group = body.group or arm
            stage = Line(label, group, body.direction, _line(resolved, body, group), distance=body.distance)
        elif isinstance(body, Place):
            group = body.group or arm
            target = place_target(body)
            if target is None:
                break
            stage = PlaceDown(label, group, target, body.approach, _line(resolved, body, group),
                              lin=_lin(resolved, body, group))
        elif isinstance(body, Release):
            stage = Let(label, body.object)
        elif entry.kind in PASSIVE:
            continue
        else:
            break
        stages.append(stage)
        index.append(j)
    return StepStages(tuple(stages), tuple(index))


def plan_steps(
    kin: Kinematics, stages: StepStages, start: KinState, seed: Sequence[int]
) -> SequencePlan | SequenceFailure:
    """Plan the stages from `start`, drawing IK seeds from a generator of `seed` (see `lookahead_seed`)."""
    return SequencePlanner(kin, draws(seed)).plan(stages.stages, start)


def pick_choices(label: str, group: str, name: str, ranked: Sequence[tuple[str, np.ndarray, np.ndarray, pin.SE3]],
                 ) -> Candidates:
    """The `Candidates` stage of a pick: (label, q_pre, q_grasp, T_grasp) per candidate, in rank order."""
    return Candidates(label, group, name, tuple(GraspChoice(lab, qp, qg, T) for lab, qp, qg, T in ranked))


__all__ = [
    "LOOKAHEAD_STREAM",
    "StepStages",
    "draws",
    "lookahead_seed",
    "pick_choices",
    "plan_steps",
    "sequence_stages",
]
