"""Grasp candidates from object shapes, the `pick` step with fallbacks, and force-controlled grasps."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np
import pytest
import yaml

from manipctl.grasping.candidates import (
    BoxShape,
    CylinderShape,
    GripperGeometry,
    SamplingOptions,
    pre_grasp_pose,
    sample_grasps,
)
from manipctl.grasping.planner import plan_grasps
from manipctl.grasps import GraspCandidate
from manipctl.interpreter import run_task
from manipctl.resolve import resolve_task
from manipctl.runtime import RunContext, StepError
from manipctl.spec.scene import SphereObject
from manipctl.spec.steps.pick import Pick
from manipctl.steps import pick

ROOT = Path(__file__).resolve().parents[1]
TASKS = ROOT / "tasks"
PANDA = GripperGeometry(approach_axis=(0.0, 0.0, 1.0), closing_axis=(0.0, 1.0, 0.0), max_width=0.08)


def _top_down(c: GraspCandidate) -> bool:
    return bool(np.allclose(c.rotation @ np.array([0.0, 0.0, 1.0]), [0.0, 0.0, -1.0], atol=1e-9))


def test_box_candidates_include_the_four_side_aligned_top_down_grasps() -> None:
    T = np.eye(4)
    T[:3, 3] = [0.5, -0.2, 0.02]
    grasps = sample_grasps(BoxShape((0.04, 0.04, 0.04)), T, PANDA, SamplingOptions(angle_step=math.pi / 8))
    top = [c for c in grasps if _top_down(c)]
    closing = [c.rotation @ np.array([0.0, 1.0, 0.0]) for c in top]
    for axis in ([1.0, 0.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, -1.0, 0.0]):
        matches = [i for i, k in enumerate(closing) if np.allclose(k, axis, atol=1e-9)]
        assert len(matches) == 1, axis
        c = top[matches[0]]
        assert c.width == pytest.approx(0.04)
        # a 4 cm cube is grasped at its center (the grasp depth reaches it)
        np.testing.assert_allclose(c.position, [0.5, -0.2, 0.02], atol=1e-12)
        np.testing.assert_allclose(pre_grasp_pose(c, PANDA.approach_axis)[:3, 3], [0.5, -0.2, 0.12], atol=1e-12)
    for c in grasps:
        R = c.rotation
        np.testing.assert_allclose(R.T @ R, np.eye(3), atol=1e-12)
        assert np.linalg.det(R) == pytest.approx(1.0)
        assert c.width + 0.01 <= PANDA.max_width
        # never from below
        assert float((R @ np.array([0.0, 0.0, 1.0]))[2]) <= 0.3


def test_sampler_drops_grasps_wider_than_the_open_jaws() -> None:
    grasps = sample_grasps(CylinderShape(radius=0.05, length=0.06), np.eye(4), PANDA)
    # 10 cm across: only along the 6 cm axis from the side
    assert grasps and all(c.width == pytest.approx(0.06) for c in grasps)
    assert all("along axis" in c.label for c in grasps)


def _context(name: str) -> RunContext:
    ctx = RunContext(resolve_task(TASKS / f"{name}.yaml"), np.random.default_rng(0))
    ctx.sim.reset(ctx.robot.named_configuration("ready", ctx.q()))
    return ctx


def test_ranked_grasps_are_reachable_and_collision_free() -> None:
    ctx = _context("grasp_planner")
    group = ctx.group(None)
    plan = plan_grasps(ctx, "can", group, SamplingOptions(angle_step=0.3927), max_candidates=16)
    assert len(plan.ranked) == 16
    scores = [g.candidate.score for g in plan.ranked]
    assert scores == sorted(scores, reverse=True)
    for g in plan.ranked:
        assert not ctx.world.in_collision(g.q_grasp)
        assert not ctx.world.in_collision(g.q_pre)
        T = ctx.tcp_world(g.q_grasp)
        np.testing.assert_allclose(T.translation, g.candidate.position, atol=1e-3)


def test_pick_falls_back_when_the_best_grasp_is_blocked() -> None:
    ctx = _context("grasp_planner")
    group = ctx.group(None)
    best = plan_grasps(ctx, "can", group, SamplingOptions(angle_step=0.3927), max_candidates=1).ranked[0]
    p_pre = pre_grasp_pose(best.candidate, (0.0, 0.0, 1.0))[:3, 3]
    # small enough to leave room for a short lift of the can under it
    ball = SphereObject.model_validate(
        {"shape": "sphere", "radius": 0.02, "static": True, "pose": {"xyz": [float(v) for v in p_pre]}}
    )
    ctx.add_object("blocker", ball)
    step = Pick.model_validate({"object": "can", "max_candidates": 16, "angle_step": 0.3927, "lift": 0.04})
    outcome = pick.run(step, ctx, "pick")
    assert "can" in ctx.sim.held_objects()
    picked = re.search(r"with #1 (.+?) \(score", outcome.message)
    assert picked is not None and picked.group(1) != best.candidate.label
    # the ball sits between the open jaws at the pre-grasp, so the hand hits it on the way down to the grasp
    assert re.search(re.escape(best.candidate.label) + r": (pre-)?grasp in collision", outcome.message)
    assert float(ctx.sim.object_pose("can").xyz[2]) > 0.06 + 0.03


def test_pick_reports_every_rejection_when_nothing_is_feasible() -> None:
    ctx = _context("grasp_planner")
    step = Pick.model_validate({"object": "can", "candidates": "detected"})
    with pytest.raises(StepError, match="no grasp detections stored under 'grasps'"):
        pick.run(step, ctx, "pick")
    far = np.eye(4)
    far[:3, 3] = [2.0, 0.0, 0.1]
    ctx.state.detections["grasps"] = [GraspCandidate(far, 0.05, 0.9, "detected", "far away")]
    with pytest.raises(StepError, match="far away: pre-grasp out of reach"):
        pick.run(step, ctx, "pick")


def test_force_grasp_stops_at_the_target_force(tmp_path: Path) -> None:
    spec = yaml.safe_load((TASKS / "force_grasp.yaml").read_text(encoding="utf-8"))
    kinds = [next(iter(s)) for s in spec["steps"]]
    spec["steps"] = spec["steps"][: kinds.index("grasp") + 1]
    spec["success"] = []
    task = tmp_path / "force_grasp_only.yaml"
    task.write_text(yaml.safe_dump(spec), encoding="utf-8")
    report, ctx = run_task(task)
    assert report.status == "succeeded", report.steps[-1].message
    force = ctx.sim.gripper_force("cup")
    assert force is not None and force == pytest.approx(5.0, rel=0.2)
    # the jaws stopped on the 6 cm cup, not closed through it
    width = ctx.sim.gripper_width()
    assert width is not None and 0.05 < width < 0.061
    assert "cup" in ctx.sim.held_objects()


def test_force_grasp_on_nothing_warns_fully_closed(tmp_path: Path) -> None:
    task = tmp_path / "empty.yaml"
    task.write_text(
        "name: empty\nrobot: panda\nworld: tabletop\nsteps:\n  - move: {named: ready}\n  - gripper: open\n"
        "  - grasp: {force: 5.0, max_effort: 20.0}\n",
        encoding="utf-8",
    )
    report, _ = run_task(task)
    assert report.status == "succeeded"
    assert "gripper fully closed: object missed or too small" in report.steps[-1].message


@pytest.mark.parametrize("name", ["grasp_planner", "force_grasp"])
def test_shipped_grasp_tasks_succeed(name: str) -> None:
    report, ctx = run_task(TASKS / f"{name}.yaml")
    assert report.log is None
    assert report.status == "succeeded", [(s.label, s.message) for s in report.steps]
    obj = "can" if name == "grasp_planner" else "cup"
    held = [s for s in report.steps if s.type == "check"]
    assert held and held[0].message.startswith(f"{obj} held (held: grip force")
    if name == "grasp_planner":
        msg = next(s.message for s in report.steps if s.type == "pick")
        mass = re.search(r"estimated mass (\d+) g \(model (\d+) g\)", msg)
        assert mass is not None and abs(int(mass.group(1)) - int(mass.group(2))) <= 10
        assert ctx.state.held is None


def test_pick_detects_an_object_slipping_out_during_the_lift() -> None:
    ctx = _context("grasp_planner")
    # 0.3 N of squeeze cannot carry a 100 g can (friction 1.0)
    step = Pick.model_validate({"object": "can", "max_candidates": 1, "force": 0.3, "lift": 0.05})
    with pytest.raises(StepError, match="lift: 'can' slipped out of the gripper"):
        pick.run(step, ctx, "pick")
    assert ctx.state.held is None


def test_bench_randomizes_the_grasped_object_about_z() -> None:
    from manipctl.bench.grasp import randomized, target_object

    data = yaml.safe_load((TASKS / "grasp_planner.yaml").read_text(encoding="utf-8"))
    assert target_object(data) == "can"
    moved = randomized(data, "can", 0.03, -0.02, 0.5)
    pose = moved["objects"]["can"]["pose"]
    np.testing.assert_allclose(pose["xyz"], [0.53, 0.08, 0.06], atol=1e-12)
    assert pose["rpy"] == [0.0, 0.0, 0.5]
    assert data["objects"]["can"]["pose"] == {"xyz": [0.5, 0.1, 0.06]}
    can = {**data["objects"]["can"], "pose": {"xyz": [0, 0, 0], "quat_xyzw": [0, 0, 0, 1]}}
    quat = {**data, "objects": {"can": can}}
    q = randomized(quat, "can", 0.0, 0.0, math.pi / 2)["objects"]["can"]["pose"]["quat_xyzw"]
    np.testing.assert_allclose(q, [0.0, 0.0, math.sin(math.pi / 4), math.cos(math.pi / 4)], atol=1e-12)
