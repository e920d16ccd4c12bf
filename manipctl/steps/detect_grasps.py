"""`detect_grasps`: grasps from a depth camera's point cloud."""

from __future__ import annotations

from manipctl.runtime import RunContext, StepError, StepOutcome
from manipctl.spec.steps.detect_grasps import DetectGrasps


def run(step: DetectGrasps, ctx: RunContext, label: str) -> StepOutcome:
    """Render the camera now, store the grasps above the threshold (world TCP poses, best first) for `pick`.

    The detections are a snapshot: nothing updates them while later steps move the robot.
    """
    from manipctl.perception.camera import PerceptionError
    from manipctl.perception.pipeline import detect

    try:
        result = detect(ctx, step.camera, score_threshold=step.score_threshold, max_grasps=step.max_grasps,
                        region=step.region)
    except PerceptionError as exc:
        raise StepError(str(exc)) from exc
    if ctx.events.on_detection is not None:
        ctx.events.on_detection(label, result)
    if not result.candidates:
        raise StepError(
            f"no grasp scores at least {step.score_threshold:.2f} in camera '{step.camera}' "
            f"({result.n_detected} grasps found in {result.n_points} points)"
        )
    ctx.state.detections[step.store] = result.candidates
    best = result.candidates[0]
    # the wall time of rendering and detecting is the step's planning time (the message goes into the log,
    # which holds no wall-clock value)
    return StepOutcome(
        f"{len(result.candidates)} grasps stored as '{step.store}' ({result.n_detected} found in "
        f"{result.n_points} points); best: {best.label}, width {best.width * 1e3:.1f} mm",
        result.seconds,
    )
