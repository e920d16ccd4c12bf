"""OMPL joint-space planning: the planner table against the bindings, request adapters, determinism,
exact re-checks of returned paths, Pilz-style PTP, and the `plan` / `bench mbm` commands."""

from __future__ import annotations

import itertools
import json

import numpy as np
import pytest
from mbm_problems import FIXTURES, mbm_problem, sphere_checker
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.failures import FailureReason
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.edges import edge_count
from manipctl.planning.joint import (
    COMPILED_RRTCONNECT,
    OMPL_CLASSES,
    PARAMETER_SETTERS,
    ExactChecker,
    JointPlanRequest,
    make_checker,
    path_is_valid,
    plan_joint,
    setter_name,
)
from manipctl.planning.spheres import SphereChecker
from manipctl.planning.types import PlanFailure, PlanSuccess
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.moveit_scene import load_planning_scene
from manipctl.spec.planning import PLANNER_PARAMETERS
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


def _states(robot: RobotModel, *names: str) -> list[np.ndarray]:
    group = robot.group()
    return [robot.named_configuration(n)[group.q_indices] for n in names]


def test_planner_table_matches_the_bindings() -> None:
    from ompl import base as ob
    from ompl import geometric as og

    assert set(OMPL_CLASSES) == set(PLANNER_PARAMETERS) - {COMPILED_RRTCONNECT}
    space = ob.RealVectorStateSpace(2)
    bounds = ob.RealVectorBounds(2)
    bounds.setLow(-1.0)
    bounds.setHigh(1.0)
    space.setBounds(bounds)
    si = ob.SpaceInformation(space)
    si.setStateValidityChecker(lambda state: True)
    si.setup()
    for planner_type, params in PLANNER_PARAMETERS.items():
        if planner_type == COMPILED_RRTCONNECT:
            continue
        planner = getattr(og, OMPL_CLASSES[planner_type])(si)
        for param in params:
            assert param in PARAMETER_SETTERS, (planner_type, param)
            assert hasattr(planner, setter_name(planner_type, param)), (planner_type, param)
        # AORRTC crashes when destroyed before its setup
        planner.setProblemDefinition(ob.ProblemDefinition(si))
        planner.setup()
        del planner


def test_rrtconnect_on_an_mbm_problem_is_valid_and_deterministic(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "box_0002")
    group = panda.group()
    checker = make_checker(world, group, q_base)
    request = JointPlanRequest(start, goal, params={"range": 1.0}, planning_time=10.0, seed=11)
    first = plan_joint(world, group, request, q_base=q_base, checker=checker)
    second = plan_joint(world, group, request, q_base=q_base)
    assert isinstance(first, PlanSuccess) and isinstance(second, PlanSuccess)
    assert np.array_equal(first.path.waypoints, second.path.waypoints)
    assert np.allclose(first.path.start, start) and np.allclose(first.path.goal, goal)
    assert path_is_valid(world, group, first.path, q_base, max_step=0.01)
    other = plan_joint(world, group, JointPlanRequest(start, goal, seed=12, planning_time=10.0), q_base=q_base,
                       checker=checker)
    assert isinstance(other, PlanSuccess)
    assert path_is_valid(world, group, other.path, q_base, max_step=0.01)


def test_narrow_shelf_problem(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    # the budget is generous because it holds the sphere tier's first compile (~25 s alone, more on a loaded
    # machine) when no earlier test has compiled the current kernels; the search itself takes ~0.1 s
    result = plan_joint(world, group, JointPlanRequest(start, goal, params={"range": 1.0}, seed=2,
                                                       planning_time=180.0), q_base=q_base)
    assert isinstance(result, PlanSuccess), result
    assert path_is_valid(world, group, result.path, q_base, max_step=0.01)


@pytest.mark.parametrize("planner", ["RRT", "KPIECE", "BKPIECE", "LBKPIECE", "PRM", "RRTstar", "BITstar",
                                     "InformedRRTstar", "SORRTstar", "AORRTC"])
def test_other_planners_in_a_tabletop_world(panda: RobotModel, planner: str) -> None:
    world = CollisionWorld(panda)
    world.add_object("table", BoxObject(shape="box", size=(1.2, 1.2, 0.04), pose=Pose(xyz=(0.3, 0.0, -0.02)),
                                        static=True))
    start, goal = _states(panda, "home", "ready")
    goal = goal.copy()
    goal[0] = 1.2
    result = plan_joint(world, panda.group(), JointPlanRequest(start, goal, planner=planner, planning_time=5.0,
                                                               seed=1))
    assert isinstance(result, PlanSuccess), result
    assert path_is_valid(world, panda.group(), result.path, panda.neutral())


def test_ptp_free_and_blocked(panda: RobotModel) -> None:
    group = panda.group()
    start, goal = _states(panda, "home", "ready")
    world = CollisionWorld(panda)
    free = plan_joint(world, group, JointPlanRequest(start, goal, planner="PTP"))
    assert isinstance(free, PlanSuccess)
    assert np.array_equal(free.path.waypoints, np.vstack([start, goal]))
    q_mid = panda.neutral()
    q_mid[group.q_indices] = 0.5 * (start + goal)
    p = panda.fk(q_mid).translation
    world.add_object("block", BoxObject(shape="box", size=(0.05, 0.05, 0.05), pose=Pose(xyz=tuple(p)), static=True))
    blocked = plan_joint(world, group, JointPlanRequest(start, goal, planner="PTP"))
    assert isinstance(blocked, PlanFailure)
    assert blocked.reason is FailureReason.COLLISION
    assert "blocked" in blocked.message and "block" in blocked.message


def test_request_adapters(panda: RobotModel) -> None:
    group = panda.group()
    world = CollisionWorld(panda)
    start, goal = _states(panda, "home", "ready")
    k = group.joint_names.index("panda_joint4")
    nudged = start.copy()
    nudged[k] = group.upper[k] + 0.01
    fixed = plan_joint(world, group, JointPlanRequest(nudged, goal, seed=1))
    assert isinstance(fixed, PlanSuccess)
    assert fixed.path.start[k] == group.upper[k]
    far = start.copy()
    far[k] = group.upper[k] + 0.2
    out = plan_joint(world, group, JointPlanRequest(far, goal))
    assert isinstance(out, PlanFailure) and out.reason is FailureReason.START_OUT_OF_BOUNDS
    assert "panda_joint4" in out.message
    bad_goal = goal.copy()
    bad_goal[k] = group.upper[k] + 0.001
    out = plan_joint(world, group, JointPlanRequest(start, bad_goal))
    assert isinstance(out, PlanFailure) and out.reason is FailureReason.GOAL_OUT_OF_BOUNDS
    q = panda.neutral()
    q[group.q_indices] = goal
    tcp = tuple(panda.fk(q).translation)
    world.add_object("block", BoxObject(shape="box", size=(0.05, 0.05, 0.05), pose=Pose(xyz=tcp), static=True))
    out = plan_joint(world, group, JointPlanRequest(start, goal))
    assert isinstance(out, PlanFailure) and out.reason is FailureReason.GOAL_IN_COLLISION
    assert "block" in out.message
    out = plan_joint(world, group, JointPlanRequest(goal, start))
    assert isinstance(out, PlanFailure) and out.reason is FailureReason.START_IN_COLLISION
    with pytest.raises(ValueError, match="did you mean 'RRTConnect'"):
        plan_joint(world, group, JointPlanRequest(start, goal, planner="RRTConect"))
    with pytest.raises(ValueError, match="unknown parameter 'rang'"):
        plan_joint(world, group, JointPlanRequest(start, goal, params={"rang": 1.0}))


def test_the_compiled_planner_fails_on_colliding_ends_as_the_request_adapters_do(panda: RobotModel) -> None:
    # it checks the start and the goal in its search's first kernel call, not before: the same reasons and
    # messages as the adapters give for OMPL's planners
    group = panda.group()
    world = CollisionWorld(panda)
    start, goal = _states(panda, "home", "ready")
    q = panda.neutral()
    q[group.q_indices] = goal
    block = BoxObject(shape="box", size=(0.05, 0.05, 0.05), pose=Pose(xyz=tuple(panda.fk(q).translation)), static=True)
    world.add_object("block", block)
    for a, b, reason in [(start, goal, FailureReason.GOAL_IN_COLLISION),
                         (goal, start, FailureReason.START_IN_COLLISION)]:
        compiled = plan_joint(world, group, JointPlanRequest(a, b, planner=COMPILED_RRTCONNECT, seed=2))
        ompl = plan_joint(world, group, JointPlanRequest(a, b, seed=2))
        assert isinstance(compiled, PlanFailure) and isinstance(ompl, PlanFailure)
        assert (compiled.reason, compiled.message) == (reason, ompl.message) and "block" in compiled.message
    assert isinstance(plan_joint(world, group, JointPlanRequest(start, start, planner=COMPILED_RRTCONNECT)),
                      PlanSuccess)


def test_the_compiled_searchs_end_verdicts_are_the_exact_ones(panda: RobotModel) -> None:
    # goals clear of the shelf, near contact (the spheres leave them to the convex test) and in it: the search
    # reports a colliding end exactly when coal finds it in collision; with the convex test declining every
    # pair, the ends near contact go to coal through the search's round trip, with the same verdicts
    from manipctl.planning import rrtc
    from manipctl.planning.kernels import CLEAR, COLLIDES, MAYBE

    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    exact = ExactChecker(world, group, q_base)
    for decline in (False, True):
        spheres = sphere_checker(world, group, q_base, decline=decline)
        ends_to_coal = [0]

        def exact_states(Q: np.ndarray, pending: np.ndarray, end: np.ndarray, spheres: SphereChecker = spheres,
                         ends_to_coal: list[int] = ends_to_coal) -> bool:
            ends_to_coal[0] += len(Q) == 1 and np.array_equal(Q[0], end)
            return spheres.exact_free(Q, pending)

        rng = np.random.default_rng(12)
        seen = {CLEAR: 0, MAYBE: 0, COLLIDES: 0}
        blocked = 0
        for k in range(240):
            g = np.clip(goal + rng.normal(0.0, 0.02 + 0.3 * (k % 4) / 3, group.dof), group.lower, group.upper)
            a, b, end = (g, start, 0) if k % 2 else (start, g, 1)
            seen[int(spheres.sphere_verdicts(g[None, :])[0])] += 1
            # one edge, then the time is up: the ends and the direct motion are all the search does
            found = rrtc.solve(spheres.kernel_model(), a, b, group.lower, group.upper, 1.0, 0.01, 0.05, 0.0, k, 0,
                               lambda ab: exact.valid_edge(ab, edge_count(ab, 0.01, 0.05), 1),
                               lambda Q, pending, g=g: exact_states(Q, pending, g), restart_edges=1)
            q = q_base.copy()
            q[group.q_indices] = g
            collides = world.in_collision(q)
            assert found.blocked_end == (end if collides else -1), (decline, k)
            blocked += collides
        assert min(seen.values()) > 10, seen
        assert 20 < blocked < 220
        assert (ends_to_coal[0] > 10) == decline, ends_to_coal


def test_the_sphere_checkers_start_and_goal_verdicts_are_the_exact_ones(panda: RobotModel) -> None:
    # prepare with the sphere checker (spheres, the convex test for what they leave, coal for the rest) against
    # prepare with coal alone: the same clamped states, failure reasons and messages, for goals clear of the
    # shelf, near contact and in it, and starts on, inside and just outside their bounds
    from manipctl.planning.joint import prepare
    from manipctl.planning.kernels import CLEAR, COLLIDES, MAYBE

    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    spheres = make_checker(world, group, q_base, eager=True)
    rng = np.random.default_rng(11)
    seen = {CLEAR: 0, MAYBE: 0, COLLIDES: 0}
    failures = set()
    for k in range(400):
        g = np.clip(goal + rng.normal(0.0, 0.02 + 0.3 * (k % 4) / 3, group.dof), group.lower, group.upper)
        s = start.copy()
        if k % 5 == 0:
            j = k % group.dof
            s[j] = (group.upper if k % 2 else group.lower)[j] + (0.01 if k % 2 else -0.01)
        request = JointPlanRequest(s, g)
        seen[int(spheres.sphere_verdicts(g[None, :])[0])] += 1
        fast = prepare(world, group, request, q_base, spheres)
        exact = prepare(world, group, request, q_base)
        assert type(fast) is type(exact)
        if isinstance(exact, PlanFailure):
            assert isinstance(fast, PlanFailure)
            assert (fast.reason, fast.message) == (exact.reason, exact.message)
            failures.add(exact.reason)
        else:
            assert not isinstance(fast, PlanFailure)
            assert np.array_equal(fast.start, exact.start) and np.array_equal(fast.goal, exact.goal)
            assert fast.start_clamp == exact.start_clamp
    assert min(seen.values()) > 10, seen
    assert FailureReason.GOAL_IN_COLLISION in failures


def test_plan_command_prints_a_timed_trajectory() -> None:
    result = CliRunner().invoke(app, ["plan", "--robot", "panda", "--world", "tabletop", "--start", "home",
                                      "--goal", "ready", "--seed", "1"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["joint_names"][0] == "panda_joint1"
    t = [p["t"] for p in data["points"]]
    assert t[0] == 0.0 and all(b > a for a, b in itertools.pairwise(t))
    assert all(set(p) == {"t", "q", "qd", "qdd"} for p in data["points"][:3])
    bad = CliRunner().invoke(app, ["plan", "--robot", "panda", "--world", "tabletop", "--start", "{oops",
                                   "--goal", "ready"])
    assert bad.exit_code == 2
    assert "bad joint state JSON" in bad.output
    assert "Traceback" not in bad.output


def test_bench_mbm_on_the_fixtures() -> None:
    result = CliRunner().invoke(app, ["bench", "mbm", "--archive", str(FIXTURES), "--sets", "table_pick,cage",
                                      "--param", "range=1.0", "--format", "json"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["planner"] == "geometric::RRTConnect"
    table, cage = data["sets"]["table_pick"], data["sets"]["cage"]
    assert (table["problems"], table["valid"], table["solved"], table["invalid_paths"]) == (1, 1, 1, 0)
    assert (cage["problems"], cage["valid"]) == (1, 0)
    assert cage["invalid"] == {"goal_in_collision": 1}
    assert data["total"]["solved"] == 1 and data["total"]["median_ms"] > 0
    assert data["warmup_ms"] > 0  # the first valid problem, planned once before the timed ones
    text = CliRunner().invoke(app, ["bench", "mbm", "--archive", str(FIXTURES), "--sets", "table_pick"])
    assert text.exit_code == 0, text.output
    assert "table_pick" in text.stdout and "warm-up query before the timed ones" in text.stdout
    bad = CliRunner().invoke(app, ["bench", "mbm", "--archive", str(FIXTURES), "--sets", "boxes"])
    assert bad.exit_code == 2 and "unknown MBM set(s) boxes" in bad.output


def test_mimic_followers_fall_back_to_the_exact_checker(panda: RobotModel) -> None:
    from manipctl.planning.joint import ExactChecker
    from manipctl.planning.spheres import SphereChecker

    world = CollisionWorld(panda)
    assert isinstance(make_checker(world, panda.group("hand"), panda.neutral(), eager=True), ExactChecker)
    assert isinstance(make_checker(world, panda.group(), panda.neutral(), eager=True), SphereChecker)
    hand = panda.group("hand")
    result = plan_joint(world, hand, JointPlanRequest(np.array([0.0]), np.array([0.04]), planner="PTP"))
    assert isinstance(result, PlanSuccess)


def test_the_checker_is_shared_until_the_world_changes(panda: RobotModel) -> None:
    world = CollisionWorld(panda)
    group = panda.group()
    q = panda.neutral()
    first = make_checker(world, group, q)
    assert make_checker(world, group, q) is first
    eager = make_checker(world, group, q, eager=True)
    assert eager is not first and make_checker(world, group, q, eager=True) is eager
    world.add_object("box", BoxObject(shape="box", size=(0.1, 0.1, 0.1), pose=Pose(xyz=(0.5, 0.0, 0.2)), static=True))
    second = make_checker(world, group, q)
    assert second is not first
    assert not eager.is_current() and make_checker(world, group, q, eager=True).is_current()  # type: ignore[attr-defined]


def test_tiered_checker_moves_to_spheres_without_changing_a_result(panda: RobotModel) -> None:
    """Exact checks first, the sphere checker after `tier_up` states: the same verdicts, so the same path
    as a query answered by the sphere checker alone."""
    from manipctl.planning.joint import TieredChecker
    from manipctl.planning.spheres import SphereChecker

    world = CollisionWorld(panda)
    world.add_objects(load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml"))
    group = panda.group()
    q = panda.neutral()
    tiered = TieredChecker(world, group, q, tier_up=300)
    fast = SphereChecker(world, group, q)
    rng = np.random.default_rng(2)
    Qg = rng.uniform(group.lower, group.upper, size=(200, group.dof))
    assert np.array_equal(tiered.valid_states(Qg), fast.valid_states(Qg))
    assert not tiered.tiered_up
    assert np.array_equal(tiered.valid_states(Qg), fast.valid_states(Qg))  # 400 states: past the tier
    assert tiered.tiered_up
    request = JointPlanRequest(group.mid - 0.3, group.mid + 0.3, params={"range": 1.0}, seed=4)
    a = plan_joint(world, group, request, q_base=q, checker=TieredChecker(world, group, q, tier_up=500))
    b = plan_joint(world, group, request, q_base=q, checker=SphereChecker(world, group, q))
    assert isinstance(a, PlanSuccess) and isinstance(b, PlanSuccess)
    assert np.array_equal(a.path.waypoints, b.path.waypoints)


def test_restarts_are_counted_and_reproducible(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "box_0002")
    group = panda.group()
    request = JointPlanRequest(start, goal, params={"range": 1.0}, planning_time=20.0, seed=3, restart_checks=3)
    first = plan_joint(world, group, request, q_base=q_base)
    second = plan_joint(world, group, request, q_base=q_base)
    assert isinstance(first, PlanSuccess) and isinstance(second, PlanSuccess)
    assert first.details["restarts"] == second.details["restarts"] > 0
    assert np.array_equal(first.path.waypoints, second.path.waypoints)
    assert path_is_valid(world, group, first.path, q_base)


def test_a_bad_parameter_value_is_an_error_for_every_planner(panda: RobotModel) -> None:
    # AORRTC crashes the process when destroyed before its setup: a bad value must unwind cleanly
    start, goal = _states(panda, "home", "ready")
    world = CollisionWorld(panda)
    for planner in ("AORRTC", "RRTConnect"):
        with pytest.raises(ValueError):
            plan_joint(world, panda.group(), JointPlanRequest(start, goal, planner=planner, params={"range": "far"}))


def test_an_attempts_generator_is_numpys_default_for_its_seed() -> None:
    from manipctl.planning.joint import _attempt_rng

    for seed, attempt in [(0, 0), (1, 0), (7, 2), (2**32 + 5, 1), (2**31 - 1, 0), (-3, 1)]:
        expected = np.random.default_rng([seed & 0xFFFFFFFF, attempt, 1])
        got = _attempt_rng(seed, attempt)
        assert np.array_equal(got.bit_generator.random_raw(16), expected.bit_generator.random_raw(16))
        assert got.uniform() == expected.uniform()
