"""The look-ahead of manipulation sequences (manipctl/planning/sequence.py, manipctl/lookahead.py) and the cost
of a pick's candidate evaluation (manipctl/grasping/planner.py, `manipctl bench pick`).

Fixtures in tests/fixtures/lookahead/: a cube between two walls where only the 90-degree grasp yaw descends
(`narrow_gap`), a can to be set down between two walls (`place_between_walls`), and a side pick from a shelf
(`shelf_side_pick`).
"""

from __future__ import annotations

import json
import re
import time
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from manipctl.cli import app

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "tests" / "fixtures" / "lookahead"


def _tight_gap(tmp_path: Path) -> Path:
    """The narrow gap with the walls so close that no grasp yaw fits."""
    text = (FIXTURES / "narrow_gap.yaml").read_text(encoding="utf-8")
    text = text.replace("xyz: [0.5, 0.06, 0.05]", "xyz: [0.5, 0.035, 0.05]")
    text = text.replace("xyz: [0.5, -0.06, 0.05]", "xyz: [0.5, -0.035, 0.05]")
    path = tmp_path / "tight_gap.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def _at_ready(path: Path, approach: int = 2):  # type: ignore[no-untyped-def]
    """A run context and a dry run of `path`, both with the arm at the state the dry run reaches before step
    `approach` (the steps before it are a move and a gripper command), the fingers allowed on the cube."""
    from manipctl import deep
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext

    resolved = resolve_task(path)
    ctx = RunContext(resolved, np.random.default_rng(resolved.task.seed))
    dry = deep._DryRun(resolved, deep.DeepSession())
    assert dry.build_world()
    for i in range(approach):
        entry = resolved.task.steps[i]
        dry.step(("steps", i, entry.kind), entry.body)
    ctx.sim.set_configuration(dry.q)
    ctx.state.step_index = approach
    ctx.allow_fingers("cube")
    return resolved, ctx, dry


def test_dry_run_and_run_look_ahead_make_the_same_choice() -> None:
    """One code path: `validate --deep` and the run plan the narrow gap alike, on the same state."""
    from manipctl.planning.sequence import SequencePlan

    resolved, ctx, dry = _at_ready(FIXTURES / "narrow_gap.yaml")
    planned = ctx.look_ahead()
    assert isinstance(planned, SequencePlan)
    entry = resolved.task.steps[2]
    dry.step(("steps", 2, "approach"), entry.body)
    assert dry.findings == []
    assert dry.choices == [("steps[2].approach", "yaw 1.571")]
    assert ctx.state.plan[2].chosen == "yaw 1.571"
    assert [c.chosen for c in planned.choices] == [c.chosen for c in dry.look_ahead(2).choices]  # type: ignore[union-attr]
    q_goal = ctx.state.plan[2].q_goal
    assert q_goal is not None and np.array_equal(q_goal, dry.planned[2].q_goal)
    # the planned descent ends at the chosen grasp, and the retreat after it with the cube in the hand
    assert sorted(ctx.state.plan) == [2, 3, 4, 5]
    T = ctx.tcp_world(ctx.state.plan[3].q)
    assert np.allclose(T.translation, [0.5, 0.0, 0.02], atol=1e-4)
    # the rejected yaw: the fingers hit the walls on the way down
    (name, why), *_ = ctx.state.plan[2].rejected
    assert name == "yaw 0.000"
    assert re.match(r"descend#3: in collision \(panda_(left|right)finger - wall_[ab] ", why), why


def test_look_ahead_is_deterministic() -> None:
    """Same state and seed: the same choices and the same configurations, to the bit."""
    choices = []
    for _ in range(2):
        _, ctx, _ = _at_ready(FIXTURES / "narrow_gap.yaml")
        ctx.look_ahead()
        choices.append({i: (c.chosen, c.q.tobytes(), c.rejected) for i, c in ctx.state.plan.items()})
    assert choices[0] == choices[1]


def test_without_a_feasible_yaw_the_look_ahead_says_why_for_each(tmp_path: Path) -> None:
    from manipctl.deep import dry_run
    from manipctl.planning.sequence import SequenceFailure
    from manipctl.resolve import resolve_task

    path = _tight_gap(tmp_path)
    _, ctx, _ = _at_ready(path)
    failed = ctx.look_ahead()
    assert isinstance(failed, SequenceFailure)
    assert ctx.state.plan == {}
    for yaw in ("0.000", "1.571"):
        assert f"yaw {yaw}" in failed.message, failed.message
    # the failing stage is named once, before the yaws and their collisions
    assert failed.message.startswith("descend#3: yaw 0.000: in collision ("), failed.message
    assert failed.message.count("descend#3") == 1
    # validate --deep reports it at the approach, the step that would have chosen
    report = dry_run(resolve_task(path))
    first = report.findings[0]
    assert first.path == ("steps", 2, "approach", "object")
    assert first.message.startswith("no feasible plan: descend#3: yaw 0.000"), first.message


@pytest.mark.slow
def test_narrow_gap_run_takes_the_yaw_that_fits() -> None:
    from manipctl.interpreter import run_task

    report, ctx = run_task(FIXTURES / "narrow_gap.yaml")
    assert report.status == "succeeded", report.abort_message
    approach = report.steps[2]
    assert "yaw 1.571 chosen; yaw 0.000: descend#3: in collision (" in approach.message
    assert "wall_" in approach.message
    assert float(ctx.sim.object_pose("cube").xyz[2]) > 0.1


@pytest.mark.slow
def test_no_feasible_yaw_fails_before_the_approach_moves(tmp_path: Path) -> None:
    from manipctl.interpreter import run_task

    report, _ = run_task(_tight_gap(tmp_path))
    assert report.status == "failed" and report.aborted_at == "approach#2"
    approach = report.steps[2]
    assert approach.exec_s == 0.0
    assert approach.message.startswith("no feasible plan from here: ")


@pytest.mark.slow
def test_pick_skips_a_candidate_that_cannot_be_placed(monkeypatch: pytest.MonkeyPatch) -> None:
    """The best-ranked grasp's yaw does not fit between the walls at the place: a lower-ranked one is taken,
    and the pick's planning time includes the candidate evaluation."""
    import manipctl.grasping.execute as execute
    from manipctl.interpreter import run_task

    spent: list[float] = []
    original = execute.plan_grasps

    def timed(*args, **kwargs):  # type: ignore[no-untyped-def]
        t0 = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent.append(time.perf_counter() - t0)

    monkeypatch.setattr(execute, "plan_grasps", timed)
    report, _ = run_task(FIXTURES / "place_between_walls.yaml")
    assert report.status == "succeeded", report.abort_message
    pick = report.steps[1]
    rank = re.search(r"picked 'can' with #(\d+) ", pick.message)
    assert rank is not None and int(rank[1]) > 1, pick.message
    chosen = re.search(r"look-ahead: (#\d+ top angle=[\d.]+) chosen; place#2: descent to the place pose: #1 top angle=",
                       pick.message)
    assert chosen is not None, pick.message
    assert pick.message.count("descent to the place pose") == 1 and "in collision (" in pick.message
    assert len(spent) == 1 and pick.planning_s >= spent[0]


@pytest.mark.slow
def test_the_place_yaw_is_a_choice_of_the_look_ahead(tmp_path: Path) -> None:
    """Without `yaw`, the can between the walls is set down turned: the look-ahead backtracks over the place's
    yaws (planning.placement's order), keeps the best-ranked grasp, and place executes its choice."""
    from manipctl.interpreter import run_task

    text = (FIXTURES / "place_between_walls.yaml").read_text(encoding="utf-8")
    text = text.replace("yaw: 0.0, ", "")
    path = tmp_path / "walls_free.yaml"
    path.write_text(text, encoding="utf-8")
    report, _ = run_task(path)
    assert report.status == "succeeded", report.abort_message
    pick, place = report.steps[1], report.steps[2]
    assert pick.message.startswith("picked 'can' with #1 "), pick.message
    # the stage and phase the rejected yaws share are said once, before them
    chosen = re.search(r"; (yaw [+-]\d+ deg) chosen; place#2: descent to the place pose: [^;]*yaw \+0 deg[^;]*: in "
                       r"collision \(", place.message)
    assert chosen is not None, place.message
    assert chosen[1] != "yaw +0 deg"
    turned = re.search(r"turned ([+-]\d+) deg", place.message)
    assert turned is not None and f"yaw {turned[1]} deg" == chosen[1], place.message


def test_a_place_whose_object_is_known_only_at_the_grasp_is_left_to_the_run(tmp_path: Path) -> None:
    """`grasp` without `object`: what is held is known only when the gripper closes, so the look-ahead plans
    up to the place (approach, descend, retreat) and leaves the place, and what follows it, to the run; run and
    dry run alike. With the object named, the place and the retreat after it are planned too."""
    from manipctl.planning.sequence import SequencePlan

    text = (FIXTURES / "narrow_gap.yaml").read_text(encoding="utf-8")
    steps = text[text.index("steps:"):text.index("success:")]
    named = steps.split("\n")[0] + "\n" + "\n".join([
        "  - move: {named: ready}",
        "  - gripper: open",
        "  - approach: {object: cube, distance: 0.08}",
        "  - descend: {object: cube}",
        "  - grasp: {object: cube}",
        "  - retreat: {distance: 0.08}",
        "  - place: {at: [0.4, 0.3, 0.02]}",
        "  - release: cube",
        "  - retreat: {distance: 0.05}",
    ]) + "\n"
    for grasp, planned in (("  - grasp: {object: cube}", set(range(2, 9))), ("  - grasp: {}", {2, 3, 5})):
        path = tmp_path / "unnamed.yaml"
        path.write_text(text.replace(steps, named.replace("  - grasp: {object: cube}", grasp)), encoding="utf-8")
        _, ctx, dry = _at_ready(path)
        result = ctx.look_ahead()
        assert isinstance(result, SequencePlan)
        assert set(ctx.state.plan) == planned
        assert isinstance(dry.look_ahead(2), SequencePlan)
        assert set(dry.planned) == planned


def test_hand_alone_rejections_are_exact() -> None:
    """A candidate rejected because the hand alone collides has no collision-free configuration at all:
    every IK solution of its pose (found without collision checks) is in collision."""
    from manipctl.grasping.candidates import SamplingOptions, pre_grasp_pose, sample_grasps
    from manipctl.grasping.planner import gripper_geometry, prefilter, shape_of
    from manipctl.resolve import resolve_task
    from manipctl.robot.kinematics import IkSuccess
    from manipctl.runtime import RunContext

    resolved = resolve_task(FIXTURES / "shelf_side_pick.yaml")
    ctx = RunContext(resolved, np.random.default_rng(0))
    ctx.sim.set_configuration(ctx.robot.named_configuration("ready", ctx.q()))
    group = ctx.group(None)
    sampled = sample_grasps(
        shape_of(resolved.objects["can"], FIXTURES), ctx.frame_pose("can").homogeneous, gripper_geometry(ctx),
        SamplingOptions(),
    )
    reasons = prefilter(ctx, "can", sampled, group)
    hand = [c for c, why in zip(sampled, reasons, strict=True) if why and "the hand alone" in why]
    assert len(hand) >= 20
    approach = resolved.robot.config.tcp.approach_axis
    checked = 0
    for c, why in zip(sampled, reasons, strict=True):
        if not why or "the hand alone" not in why:
            continue
        pre = why.startswith("pre-grasp")
        T = pre_grasp_pose(c, approach) if pre else c.T_world_tcp
        import pinocchio as pin

        ctx.allow_fingers("can", not pre)
        ik = ctx.solve_ik(pin.SE3(T[:3, :3], T[:3, 3]), group, collision_free=False)
        if isinstance(ik, IkSuccess):
            assert ctx.world.in_collision(ik.q), why
            checked += 1
    ctx.allow_fingers("can", True)
    assert checked >= 10


def test_bench_pick_reports_the_candidate_evaluation() -> None:
    result = CliRunner().invoke(app, ["bench", "pick", str(FIXTURES / "shelf_side_pick.yaml"), "--format", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["sampled"] == data["evaluated"] == 48
    assert data["rejected_without_ik"] >= 20
    # one IK per candidate that passed the pre-filter (the descent to the grasp is a straight line, no IK)
    assert data["ik_queries"] <= 2 * (data["evaluated"] - data["rejected_without_ik"])
    assert data["feasible"] >= 1 and data["candidate_evaluation_s"] > 0.0
    assert sum(data["rejections"].values()) == data["evaluated"] - data["feasible"]


def test_an_object_that_moved_makes_the_next_step_plan_again() -> None:
    """The plan assumed the cube where it was; moved by 1 cm (it slipped, something pushed it), the descent
    is planned again from the simulated state and aims at where the cube is now."""
    from manipctl.geometry import RigidPose

    _, ctx, _ = _at_ready(FIXTURES / "narrow_gap.yaml")
    ctx.look_ahead()
    planned = ctx.state.plan[3]
    q_pre = ctx.state.plan[2].q_goal
    assert q_pre is not None and planned.target is not None
    ctx.sim.set_configuration(q_pre)
    ctx.state.step_index = 3
    assert ctx.plan_here() is planned  # nothing moved: the plan holds
    cube = ctx.sim.object_pose("cube")
    moved = np.asarray(cube.xyz) + np.array([0.01, 0.0, 0.0])
    ctx.sim.set_object_pose("cube", RigidPose(xyz=moved, quat_xyzw=cube.quat_xyzw))
    assert ctx.planned() is None
    again = ctx.plan_here()
    assert ctx.state.lookaheads[3] == 1
    assert again.target is not None
    assert np.allclose(again.target.translation - planned.target.translation, [0.01, 0.0, 0.0], atol=1e-6)


def test_pick_look_ahead_puts_a_placeable_candidate_first() -> None:
    """Kinematically, without simulating the pick: the ranking's first grasp cannot be set down between the
    walls, the look-ahead moves the first one that can be to the front, and the world is left as it was."""
    import manipctl.grasping.execute as execute
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext
    from manipctl.spec.steps.pick import Pick

    resolved = resolve_task(FIXTURES / "place_between_walls.yaml")
    ctx = RunContext(resolved, np.random.default_rng(0))
    ctx.sim.set_configuration(ctx.robot.named_configuration("ready", ctx.q()))
    ctx.state.step_index = 1
    step = resolved.task.steps[1].body
    assert isinstance(step, Pick)
    group = ctx.group(None)
    ranked, _, origin = execute._candidates(step, ctx, group)
    acm = ctx.world.save().acm
    order, ranks, chosen = execute._look_ahead(step, ctx, "pick#1", group, ranked, origin)
    assert ranks[0] > 1 and sorted(ranks) == list(range(1, len(ranked) + 1))
    assert order[0] is ranked[ranks[0] - 1]
    assert chosen.startswith(f"#{ranks[0]} ") and " chosen; " in chosen and "#1 " in chosen
    # the stage and phase of the rejections are said once, however many collisions differ in depth
    assert chosen.count("place#2: descent to the place pose: ") == 1 and "in collision (" in chosen, chosen
    # the place step has its planned IK goal above the place; the world is back as it was
    assert ctx.state.plan[2].q_goal is not None
    assert ctx.world.attached_objects() == {} and ctx.world.save().acm == acm


def test_rejections_say_their_shared_stage_once_and_ik_its_no_solution_once() -> None:
    from manipctl.planning.sequence import ik_failure, summarize

    text = summarize({
        "#1": "place#2: descent to the place pose: in collision (a - b (3.5 mm deep)) at 65 % of the line",
        "#2": "place#2: descent to the place pose: in collision (a - b (3.5 mm deep)) at 65 % of the line",
        "#3": "place#2: descent to the place pose: in collision (a - b (1.5 mm deep)) at 95 % of the line",
    })
    assert text == (
        "place#2: descent to the place pose: #1, #2: in collision (a - b (3.5 mm deep)) at 65 % of the line; "
        "#3: in collision (a - b (1.5 mm deep)) at 95 % of the line"
    )
    # different stages keep their own names
    assert summarize({"yaw 0.000": "descend#3: x", "yaw 1.571": "place#5: y"}) == (
        "yaw 0.000: descend#3: x; yaw 1.571: place#5: y"
    )
    assert ik_failure("no IK solution", "no solution within 40 iterations (2 restarts); error 3 mm") == (
        "no IK solution within 40 iterations (2 restarts); error 3 mm"
    )
    assert ik_failure("IK has no solution", "target 1.3 m from the shoulder") == (
        "IK has no solution: target 1.3 m from the shoulder"
    )
