"""The compiled RRTConnect: its sphere edge verdicts against the exact (coal) check, and its paths on
MotionBenchMaker problems re-checked exactly at 0.01 rad, reproducible from the seed."""

from __future__ import annotations

import numpy as np
import pytest
from mbm_problems import FIXTURES, mbm_problem, sphere_checker

from manipctl.compiled import random_state, seed_stream
from manipctl.planning import kernels, rrtc
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.edges import edge_count
from manipctl.planning.joint import (
    COMPILED_RRTCONNECT,
    ExactChecker,
    JointPlanRequest,
    path_is_valid,
    plan_joint,
    resolve_planner_type,
)
from manipctl.planning.spheres import SphereChecker
from manipctl.planning.types import PlanSuccess
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.moveit_scene import load_planning_scene
from manipctl.spec.planning import PlannerConfig
from manipctl.trajectory import JointPath


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


@pytest.mark.parametrize("padding", [0.0, 0.01])
def test_edge_verdicts_are_sound(panda: RobotModel, padding: float) -> None:
    world = CollisionWorld(panda, padding)
    world.add_objects(load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml"))
    group = panda.group()
    checker = SphereChecker(world, group, panda.neutral())
    exact = ExactChecker(world, group, panda.neutral())
    rng = np.random.default_rng(5)
    A = rng.uniform(group.lower, group.upper, size=(1500, group.dof))
    B = np.clip(A + rng.uniform(-0.5, 0.5, size=A.shape), group.lower, group.upper)
    counts = {rrtc.FREE: 0, rrtc.BLOCKED: 0, rrtc.UNSURE: 0}
    stats = np.zeros(3, dtype=np.int64)
    undecided = np.empty((120, group.dof))
    pending = np.empty((120, kernels.PENDING_PAIRS + 1), dtype=np.int64)
    for k, (a, b) in enumerate(zip(A, B, strict=True)):
        # every other edge without room for undecided states: UNSURE at the first one, the whole edge to coal
        room = undecided if k % 2 else undecided[:0]
        verdict = rrtc.edge_free(a, b, 0.01, 0.05, stats, room, pending, *checker.kernel_model())
        counts[verdict] += 1
        n = edge_count(np.array((a, b)), 0.01, 0.05)
        free = exact.valid_edge(np.array((a, b)), n, 1)
        if verdict == rrtc.UNSURE and stats[2] >= 0:
            # free exactly when none of the undecided states collides, and then in one of its pending pairs
            assert stats[2] > 0 and room is undecided
            assert free == exact.valid(undecided[: stats[2]])
            assert free == checker.exact_free(undecided[: stats[2]], pending[: stats[2]])
        elif verdict != rrtc.UNSURE:
            assert free == (verdict == rrtc.FREE)
    assert stats[0] == len(A)
    # all three verdicts occur, and the spheres decide most edges
    assert counts[rrtc.FREE] > 100 and counts[rrtc.BLOCKED] > 100 and counts[rrtc.UNSURE] > 0
    assert counts[rrtc.UNSURE] < 0.2 * len(A)


def test_the_walks_motion_bounds_are_the_checkers_bit_for_bit(panda: RobotModel) -> None:
    # the edge walk builds the table from the lever arms transposed: the same sums, so the same clearances
    world = CollisionWorld(panda)
    world.add_objects(load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml"))
    group = panda.group()
    joint_reach, model, _ = SphereChecker(world, group, panda.neutral()).kernel_model()
    work = rrtc.edge_work(group.dof, 4, joint_reach, model)
    assert np.array_equal(work[11], joint_reach.T)
    rng = np.random.default_rng(3)
    for _ in range(50):
        a = rng.uniform(group.lower, group.upper)
        b = np.clip(a + rng.uniform(-1.0, 1.0, group.dof), group.lower, group.upper)
        still = int(rng.integers(group.dof))
        b[still] = a[still]  # a joint that does not move: its rows add zero
        ab = np.array((a, b))
        n = int(rng.integers(1, 200))
        motion = np.full_like(work[9], np.nan)
        rrtc._edge_motion_into(ab, n, model[1], work[11], motion)
        assert np.array_equal(motion, kernels._edge_motion(ab, n, model[1], joint_reach))


@pytest.mark.parametrize("name", ["box_0002", "table_pick_0001", "bookshelf_thin_0004"])
def test_compiled_paths_are_collision_free_and_reproducible(panda: RobotModel, name: str) -> None:
    world, start, goal, q_base = mbm_problem(panda, name)
    group = panda.group()
    request = JointPlanRequest(start, goal, planner=COMPILED_RRTCONNECT, params={"range": 1.0}, planning_time=20.0,
                               seed=3)
    first = plan_joint(world, group, request, q_base=q_base)
    assert isinstance(first, PlanSuccess), first
    assert np.allclose(first.path.start, start) and np.allclose(first.path.goal, goal)
    assert np.all(first.path.waypoints >= group.lower) and np.all(first.path.waypoints <= group.upper)
    assert path_is_valid(world, group, first.path, q_base, max_step=0.01)
    assert first.details["compiled_edges"] > 0
    # the same seed in a fresh world (a new checker): the same path
    again_world, *_ = mbm_problem(panda, name)
    second = plan_joint(again_world, group, request, q_base=q_base)
    assert isinstance(second, PlanSuccess)
    assert np.array_equal(first.path.waypoints, second.path.waypoints)


def test_undecided_edges_are_decided_by_the_convex_test_with_the_exact_verdicts(panda: RobotModel) -> None:
    """The narrow shelf needs motions close to contact. With the convex test declining every pair, the
    states the spheres leave undecided go to coal (round trips); with it, compiled code decides them and
    the paths are the same (the same verdicts), with few or no round trips left (the balanced trees with
    dynamic domains reach the goal without such motions from most seeds: eight make a few)."""
    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    paths: dict[bool, list[np.ndarray]] = {True: [], False: []}
    trips = {True: 0.0, False: 0.0}
    coal_states: dict[bool, int] = {}
    for decline in (True, False):
        checker = sphere_checker(world, group, q_base, decline=decline)
        for seed in range(8):
            request = JointPlanRequest(start, goal, planner=COMPILED_RRTCONNECT, params={"range": 1.0},
                                       planning_time=20.0, seed=seed)
            result = plan_joint(world, group, request, q_base=q_base, checker=checker)
            assert isinstance(result, PlanSuccess), result
            assert path_is_valid(world, group, result.path, q_base, max_step=0.01)
            paths[decline].append(result.path.waypoints)
            trips[decline] += result.details["exact_edges"]
        coal_states[decline] = checker.stats.exact_states
    assert all(np.array_equal(a, b) for a, b in zip(paths[True], paths[False], strict=True))
    assert trips[True] > 0 and coal_states[True] > 0
    assert trips[False] < 0.2 * trips[True] and coal_states[False] < 0.1 * coal_states[True]


def test_restarts_from_an_edge_budget_are_reproducible(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    request = JointPlanRequest(start, goal, planner=COMPILED_RRTCONNECT, params={"range": 1.0}, planning_time=20.0,
                               seed=1, restart_checks=40)
    first = plan_joint(world, group, request, q_base=q_base)
    second = plan_joint(world, group, request, q_base=q_base)
    assert isinstance(first, PlanSuccess) and isinstance(second, PlanSuccess)
    assert first.details["restarts"] > 0
    assert first.details["restarts"] == second.details["restarts"]
    assert np.array_equal(first.path.waypoints, second.path.waypoints)
    assert path_is_valid(world, group, first.path, q_base, max_step=0.01)


def test_the_planner_is_named_like_the_others() -> None:
    assert resolve_planner_type("CompiledRRTConnect") == COMPILED_RRTCONNECT
    assert resolve_planner_type(COMPILED_RRTCONNECT) == COMPILED_RRTCONNECT
    assert PlannerConfig.model_validate({"type": COMPILED_RRTCONNECT, "range": 0.5}).params == {"range": 0.5}
    with pytest.raises(ValueError, match="did you mean 'CompiledRRTConnect'"):
        resolve_planner_type("CompiledRRTConect")


def test_plan_and_bench_commands_take_the_compiled_planner(panda: RobotModel) -> None:
    import json

    from typer.testing import CliRunner

    from manipctl.cli import app

    goal = json.dumps({"joint_names": [f"panda_joint{k}" for k in range(1, 8)],
                       "positions": [1.2, 0.3, 0.2, -1.5, 0.1, 1.8, 0.5]})
    result = CliRunner().invoke(app, ["plan", "--robot", "panda", "--world", "tabletop", "--start", "home",
                                      "--goal", goal, "--planner", "CompiledRRTConnect", "--seed", "4"])
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["planner"] == COMPILED_RRTCONNECT
    assert np.allclose(data["points"][-1]["q"], json.loads(goal)["positions"], atol=1e-6)
    bench = CliRunner().invoke(app, ["bench", "mbm", "--archive", str(FIXTURES), "--sets", "box,table_pick",
                                     "--planner", "CompiledRRTConnect", "--format", "json"])
    assert bench.exit_code == 0, bench.output
    data = json.loads(bench.stdout)
    total = data["total"]
    assert total["valid"] == total["solved"] == 2 and total["invalid_paths"] == 0
    assert data["warmup_ms"] > 0 and data["warmup_queries"] in (1, 2)  # until a path was shortcut, or both


def test_a_group_the_spheres_cannot_model_gets_ompl(panda: RobotModel) -> None:
    # the hand's second finger mimics the first: no sphere model, so OMPL's RRTConnect plans with coal
    world = CollisionWorld(panda)
    hand = panda.group("hand")
    request = JointPlanRequest(np.array([0.0]), np.array([0.04]), planner=COMPILED_RRTCONNECT, seed=1)
    result = plan_joint(world, hand, request)
    assert isinstance(result, PlanSuccess), result
    assert result.details["ompl_fallback"] == 1.0 and result.details["compiled_edges"] == 0
    assert path_is_valid(world, hand, result.path, panda.neutral())


def _reference_shortcut(path: np.ndarray, random: np.ndarray, budget: int, model: tuple[np.ndarray, tuple[
        np.ndarray, ...]]) -> tuple[np.ndarray, int]:
    """The shortcutting as first written (every try checks its edges, a random shortcut's in path order), one
    edge at a time through `rrtc.edge_free`: (path, edges checked)."""
    from manipctl.compiled import uniform

    stats = np.zeros(3, dtype=np.int64)
    none = np.empty((0, path.shape[1]))
    no_pairs = np.empty((0, kernels.PENDING_PAIRS + 1), dtype=np.int64)

    def free(a: np.ndarray, b: np.ndarray) -> bool:
        return bool(rrtc.edge_free(np.ascontiguousarray(a), np.ascontiguousarray(b), 0.01, 0.05, stats, none,
                                   no_pairs, *model) == rrtc.FREE)

    m, used, i, keep = len(path), 0, 0, [0]
    while i < m - 1:
        j = m - 1
        while j > i + 1:
            if used >= budget:
                j = i + 1
                break
            used += 1
            if free(path[i], path[j]):
                break
            j -= 1
        keep.append(j)
        i = j
    P = path[keep]
    while used < budget and len(P) > 2:
        s = np.concatenate([[0.0], np.cumsum(np.sqrt(np.sum(np.diff(P, axis=0) ** 2, axis=1)))])
        u, v = uniform(random) * s[-1], uniform(random) * s[-1]
        u, v = min(u, v), max(u, v)
        ia = min(int(np.searchsorted(s, u, side="right")) - 1, len(P) - 2)
        ib = min(int(np.searchsorted(s, v, side="right")) - 1, len(P) - 2)
        used += 1
        if ib <= ia:
            continue
        a = P[ia] + (P[ia + 1] - P[ia]) * ((u - s[ia]) / max(s[ia + 1] - s[ia], 1e-12))
        b = P[ib] + (P[ib + 1] - P[ib]) * ((v - s[ib]) / max(s[ib + 1] - s[ib], 1e-12))
        if free(P[ia], a) and free(a, b) and free(b, P[ib + 1]):
            P = np.vstack([P[: ia + 1], a[None], b[None], P[ib + 1:]])
    return P, int(stats[0])


def _seeded(seed: int, attempt: int, stream: int) -> np.ndarray:
    """The xoshiro state `rrtc.search` seeds its stream `stream` (0: samples, 1: shortcuts) with."""
    state = np.zeros(4, dtype=np.uint64)
    seed_stream(state, np.uint64(seed), attempt, stream)
    return state


@pytest.mark.parametrize("name", ["box_0002", "table_pick_0001", "bookshelf_thin_0004"])
def test_the_shortcut_skips_known_verdicts_and_decides_the_same(panda: RobotModel, name: str) -> None:
    # the direct edge the search found blocked is not checked again, and a random shortcut's new edge is
    # checked before the pieces of the old ones: fewer checks, the same decisions, the same path
    world, start, goal, q_base = mbm_problem(panda, name)
    group = panda.group()
    checker = SphereChecker(world, group, q_base)
    model = checker.kernel_model()
    exact = ExactChecker(world, group, q_base)
    fewer = 0
    for seed in range(4):
        found = rrtc.solve(model, start, goal, group.lower, group.upper, 1.0, 0.01, 0.05, 20.0, seed, 0,
                           lambda ab: exact.valid_edge(ab, edge_count(ab, 0.01, 0.05), 1), checker.exact_free)
        assert found.solved and len(found.path) > 2 and found.raw_waypoints == len(found.path)
        # a path of more than two waypoints: the direct motion was not free by the spheres
        assert not found.direct_free
        stats = np.zeros(3, dtype=np.int64)
        no_room = np.empty((0, group.dof))
        assert rrtc.edge_free(found.path[0], found.path[-1], 0.01, 0.05, stats, no_room,
                              np.empty((0, kernels.PENDING_PAIRS + 1), dtype=np.int64), *model) != rrtc.FREE
        expected, checked = _reference_shortcut(found.path, random_state(np.random.default_rng(100 + seed)), 8,
                                                model)
        stats = np.zeros(3, dtype=np.int64)
        path = rrtc.shortcut(found.path, random_state(np.random.default_rng(100 + seed)), 8, 0.01, 0.05, stats, True,
                             *model)
        assert np.array_equal(path, expected)
        assert stats[0] < checked
        again = rrtc.shortcut(found.path, random_state(np.random.default_rng(100 + seed)), 8, 0.01, 0.05,
                              np.zeros(3, dtype=np.int64), False, *model)
        assert np.array_equal(again, expected)
        fewer += checked - int(stats[0])
        # asked to, the search shortens its path in the same call, with its own stream: the same path
        short = rrtc.solve(model, start, goal, group.lower, group.upper, 1.0, 0.01, 0.05, 20.0, seed, 0,
                           lambda ab: exact.valid_edge(ab, edge_count(ab, 0.01, 0.05), 1), checker.exact_free,
                           shortcut_tries=8)
        stats = np.zeros(3, dtype=np.int64)
        assert np.array_equal(short.path, rrtc.shortcut(found.path, _seeded(seed, 0, 1), 8, 0.01, 0.05, stats, True,
                                                        *model))
        assert short.raw_waypoints == len(found.path) and short.edges == found.edges
        assert (short.shortcut_edges, short.shortcut_states) == (stats[0], stats[1]) and stats[0] > 0
        assert path_is_valid(world, group, JointPath(tuple(group.joint_names), short.path), q_base, max_step=0.01)
    assert fewer >= 4


def test_a_free_direct_motion_is_the_path_and_is_not_shortened(panda: RobotModel) -> None:
    world, start, _, q_base = mbm_problem(panda, "box_0002")
    group = panda.group()
    checker = SphereChecker(world, group, q_base)
    goal = start + 0.02
    for tries in (None, 8):
        found = rrtc.solve(checker.kernel_model(), start, goal, group.lower, group.upper, 1.0, 0.01, 0.05, 5.0, 0, 0,
                           lambda ab: False, checker.exact_free, shortcut_tries=tries)
        assert found.solved and found.direct_free and found.edges == 1
        assert np.array_equal(found.path, np.array((start, goal)))
        assert found.raw_waypoints == 2 and found.shortcut_edges == found.shortcut_states == 0


def test_the_streams_are_seeded_from_the_seed_and_the_attempt(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "table_pick_0001")
    group = panda.group()
    checker = SphereChecker(world, group, q_base)
    model = checker.kernel_model()
    exact = ExactChecker(world, group, q_base)

    def path(seed: int, attempt: int) -> np.ndarray:
        found = rrtc.solve(model, start, goal, group.lower, group.upper, 1.0, 0.01, 0.05, 20.0, seed, attempt,
                           lambda ab: exact.valid_edge(ab, edge_count(ab, 0.01, 0.05), 1), checker.exact_free,
                           shortcut_tries=8)
        assert found.solved
        return found.path

    first = path(3, 0)
    assert np.array_equal(first, path(3, 0))
    assert not np.array_equal(first, path(4, 0)) and not np.array_equal(first, path(3, 1))


def test_the_joined_path_drops_the_repeated_join_node() -> None:
    rng = np.random.default_rng(3)
    trees = rng.uniform(-1.0, 1.0, size=(2, 12, 3))
    # start tree: 0 <- 1 <- 4 <- 7; goal tree: 0 <- 2 <- 5, node 5 at the start tree's node 7
    parents = np.full((2, 12), -1, dtype=np.int64)
    parents[0, [1, 4, 7]] = [0, 1, 4]
    parents[1, [2, 5]] = [0, 2]
    trees[1, 5] = trees[0, 7]
    path = rrtc.joined_path(trees, parents, 7, 5)
    assert np.array_equal(path, np.array([trees[0, 0], trees[0, 1], trees[0, 4], trees[0, 7], trees[1, 2],
                                          trees[1, 0]]))
    # the direct motion: both roots, and a single waypoint when they are the same configuration
    assert np.array_equal(rrtc.joined_path(trees, parents, 0, 0), np.array([trees[0, 0], trees[1, 0]]))
    trees[1, 0] = trees[0, 0]
    assert np.array_equal(rrtc.joined_path(trees, parents, 0, 0), trees[0, :1])


def test_a_two_waypoint_path_is_not_shortened(panda: RobotModel) -> None:
    world, start, _, q_base = mbm_problem(panda, "box_0002")
    model = SphereChecker(world, panda.group(), q_base).kernel_model()
    path = np.array((start, start + 0.02))
    random = random_state(np.random.default_rng(4))
    drawn = random.copy()
    stats = np.zeros(3, dtype=np.int64)
    out = rrtc.shortcut(path, random, 8, 0.01, 0.05, stats, False, *model)
    assert np.array_equal(out, path) and stats[0] == stats[1] == 0
    assert np.array_equal(random, drawn)  # no shortcut drawn


def test_growth_parameters_default_to_the_range_and_name_a_bad_value() -> None:
    growth = rrtc.Growth.of({}, 0.5)
    assert (growth.balance, growth.dynamic_domain, growth.tree_ratio) == (True, True, 1.0)
    assert (growth.domain_radius, growth.domain_min_radius, growth.domain_alpha) == (1.5, 0.5, 1e-4)
    growth = rrtc.Growth.of({"balance": False, "dynamic_domain": 0, "domain_radius": 2, "tree_ratio": 3}, 1.0)
    assert not growth.balance and not growth.dynamic_domain
    assert (growth.domain_radius, growth.domain_min_radius, growth.tree_ratio) == (2.0, 1.0, 3.0)
    assert np.array_equal(growth.array(), [0.0, 3.0, 0.0, 2.0, 1e-4, 1.0])
    for params, words in [({"balance": "maybe"}, "balance is a boolean"),
                          ({"domain_alpha": 2}, "domain_alpha is a fraction"),
                          ({"domain_radius": 0.0}, "domain_radius must be positive"),
                          ({"domain_min_radius": 4.0}, r"domain_min_radius \(4 rad\) exceeds domain_radius \(3 rad")]:
        with pytest.raises(ValueError, match=words):
            rrtc.Growth.of(params, 1.0)


def test_a_bad_growth_parameter_of_a_query_names_the_planner(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "box_0002")
    request = JointPlanRequest(start, goal, planner=COMPILED_RRTCONNECT, params={"range": 1.0, "tree_ratio": -1},
                               planning_time=5.0, seed=0)
    with pytest.raises(ValueError, match=r"^manipctl::CompiledRRTConnect: tree_ratio must be positive"):
        plan_joint(world, panda.group(), request, q_base=q_base)


def test_balancing_extends_the_smaller_tree_again_while_the_other_is_twice_as_large() -> None:
    assert rrtc._next_tree(0, np.array([10, 20]), True, 1.0) == 0
    assert rrtc._next_tree(0, np.array([10, 19]), True, 1.0) == 1
    assert rrtc._next_tree(1, np.array([10, 20]), True, 1.0) == 0  # the larger tree hands over
    assert rrtc._next_tree(0, np.array([10, 20]), False, 1.0) == 1  # unbalanced: in turns, as OMPL's
    assert rrtc._next_tree(0, np.array([10, 40]), True, 3.0) == 0
    assert rrtc._next_tree(0, np.array([10, 39]), True, 3.0) == 1
    assert rrtc._next_tree(0, np.array([10, 15]), True, 0.5) == 0
    assert rrtc._next_tree(0, np.array([10, 4]), True, 0.5) == 1  # never the larger one again


def test_a_dynamic_domain_starts_at_a_failure_then_shrinks_to_its_minimum_and_widens() -> None:
    radii = np.full((2, 3), np.inf)
    rrtc._adapt(radii, 1, 2, False, 3.0, 0.5, 1.0)
    assert radii[1, 2] == np.inf  # a success leaves a node without a domain as it is
    steps = []
    for trapped in (True, True, True, False):
        rrtc._adapt(radii, 1, 2, trapped, 3.0, 0.5, 1.0)
        steps.append(float(radii[1, 2]))
    assert steps == [3.0, 1.5, 1.0, 1.5]
    assert np.all(np.isinf(np.delete(radii.ravel(), 5)))


def test_samples_outside_the_dynamic_domains_cost_no_edge_check(panda: RobotModel) -> None:
    # without domains every iteration checks at least one edge; with them (the defaults) most samples of this
    # narrow shelf are dropped before any check, and the paths are still free when re-checked exactly
    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    checker = SphereChecker(world, group, q_base)
    exact = ExactChecker(world, group, q_base)
    counts = {}
    for name, params in [("off", {"dynamic_domain": False}), ("on", {})]:
        found = rrtc.solve(checker.kernel_model(), start, goal, group.lower, group.upper, 1.0, 0.01, 0.05, 20.0, 5, 0,
                           lambda ab: exact.valid_edge(ab, edge_count(ab, 0.01, 0.05), 1), checker.exact_free,
                           growth=rrtc.Growth.of(params, 1.0))
        assert found.solved
        assert path_is_valid(world, group, JointPath(tuple(group.joint_names), found.path), q_base, max_step=0.01)
        counts[name] = (found.iterations, found.edges)
    assert counts["off"][1] >= counts["off"][0]
    assert counts["on"][0] > 5 * counts["on"][1], counts


def test_the_growth_parameters_reach_the_search(panda: RobotModel) -> None:
    world, start, goal, q_base = mbm_problem(panda, "bookshelf_thin_0004")
    group = panda.group()
    paths = []
    for growth in ({}, {"balance": False, "dynamic_domain": False}):
        request = JointPlanRequest(start, goal, planner=COMPILED_RRTCONNECT, params={"range": 1.0, **growth},
                                   planning_time=20.0, seed=3)
        result = plan_joint(world, group, request, q_base=q_base)
        assert isinstance(result, PlanSuccess), result
        assert path_is_valid(world, group, result.path, q_base, max_step=0.01)
        paths.append(result.path.waypoints)
    assert not np.array_equal(paths[0], paths[1])
