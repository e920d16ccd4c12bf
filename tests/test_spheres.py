"""The sphere checker's compiled kernels against independent references: per-state flags against a plain
numpy/pinocchio re-computation of the same tests, edge verdicts against the exact (coal) check."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from manipctl.planning import kernels
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.edges import edge_count, edge_states
from manipctl.planning.joint import ExactChecker
from manipctl.planning.spheres import SphereChecker, build_grid, pair_runs, shape_sdf
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.moveit_scene import load_planning_scene
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject

FIXTURES = Path(__file__).parent / "fixtures" / "mbm"


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


@pytest.fixture(scope="module", params=[0.0, 0.01])
def cluttered(panda: RobotModel, request: pytest.FixtureRequest) -> tuple[CollisionWorld, SphereChecker]:
    world = CollisionWorld(panda, request.param)
    world.add_objects(load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml"))
    return world, SphereChecker(world, panda.group(), panda.neutral())


def _reference_verdicts(panda: RobotModel, checker: SphereChecker, Qg: np.ndarray) -> np.ndarray:
    """The kernels' tests re-done in numpy, with sphere centers from pinocchio's forward kinematics and
    object distances from `shape_sdf` on the coal shapes."""
    (_, _, frame, center, reach, prove, geom, values, origin, index, grid_geoms, geom_clear, members, member_clear,
     member_prove, _, grid_objects, class_objects, pairs) = checker._model
    model = panda.model
    data = model.createData()
    joint_ids = sorted(int(model.getJointId(n)) for n in checker.group.joint_names)
    statics = checker._static_objects
    out = np.zeros(len(Qg), dtype=np.int8)
    for r, q in enumerate(checker.full(Qg)):
        pin.forwardKinematics(model, data, q)
        poses = [pin.SE3.Identity()] + [data.oMi[j] for j in joint_ids]
        X = np.array([poses[f].act(c) for f, c in zip(frame, center, strict=True)])

        def cleared(s: int, g: int, clear: float, fast: float, X: np.ndarray = X) -> bool:
            dims = index[g, :3]
            node = np.clip(np.floor((X[s] - origin[g, :3]) * origin[g, 3] + 0.5), 0, dims - 1).astype(int)
            d = values[index[g, 3] + (node[0] * dims[1] + node[1]) * dims[2] + node[2]] * origin[g, 5]
            gap = np.linalg.norm(X[s] - (origin[g, :3] + origin[g, 4] * node))
            return bool(d > fast or (d > clear and d - clear > gap))

        maybe = collides = False
        for g in range(len(index)):
            for row in range(index[g, 4], index[g, 5]):
                e = grid_geoms[row, 0]
                if cleared(geom[e, 0], g, *geom_clear[row, :2]):
                    continue
                for t in range(grid_geoms[row, 1], grid_geoms[row, 2]):
                    if cleared(members[t], g, *member_clear[t]):
                        continue
                    for k in class_objects[grid_objects[g, 0]:grid_objects[g, 1]]:
                        info = statics[k]
                        d = float(shape_sdf(info.geometry, info.placement.actInv(X[members[t]])))
                        collides |= d < member_prove[t]
                        maybe |= not d > member_clear[t, 0]
        for a, b, _ in pairs[:, :3]:
            ia, jb = np.arange(geom[a, 1], geom[a, 2]), np.arange(geom[b, 1], geom[b, 2])
            gaps = np.linalg.norm(X[ia][:, None] - X[jb][None], axis=2)
            maybe |= bool(np.any(gaps <= reach[ia][:, None] + reach[jb][None]))
            limit = prove[ia][:, None] + prove[jb][None]
            collides |= bool(np.any((limit > 0) & (gaps < limit)))
        out[r] = kernels.COLLIDES if collides else kernels.MAYBE if maybe else kernels.CLEAR
    return out


def test_state_verdicts_equal_a_reference_and_the_exact_check(
        panda: RobotModel, cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    world, checker = cluttered
    group = panda.group()
    Qg = np.random.default_rng(3).uniform(group.lower, group.upper, size=(300, group.dof))
    verdicts = checker.sphere_verdicts(Qg)
    assert np.array_equal(verdicts, _reference_verdicts(panda, checker, Qg))
    exact = world.in_collision_batch(checker.full(Qg))
    # sound both ways: CLEAR states are free, COLLIDES states collide
    assert not np.any(exact & (verdicts == kernels.CLEAR))
    assert np.all(exact[verdicts == kernels.COLLIDES])
    # and the spheres decide most states: the proofs catch most collisions without coal
    assert np.sum(verdicts == kernels.COLLIDES) > 0.5 * np.sum(exact)
    assert 0 < np.sum(verdicts == kernels.MAYBE) < 0.3 * len(Qg)


def test_undecided_pairs_hold_every_contact(panda: RobotModel,
                                            cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    """A MAYBE state's exact check looks only at the pairs the spheres left undecided: every pair in
    contact must be among them, so the restricted check gives the full check's verdict."""
    world, checker = cluttered
    group = panda.group()
    rng = np.random.default_rng(21)
    # states along random edges: many of them near contact
    A = rng.uniform(group.lower, group.upper, size=(60, group.dof))
    B = np.clip(A + rng.uniform(-0.3, 0.3, size=A.shape), group.lower, group.upper)
    Qg = np.vstack([a + (b - a) * t for a, b in zip(A, B, strict=True) for t in np.linspace(0, 1, 12)])
    verdicts = checker.sphere_verdicts(Qg)
    maybe = np.flatnonzero(verdicts == kernels.MAYBE)
    assert len(maybe) > 30
    n_pairs = world.n_pairs
    Q = checker.full(Qg)
    pending = checker.undecided_pairs(Qg)
    contacts = 0
    for r in maybe:
        ks = pending[r]
        assert ks is not None and 0 < len(ks) < n_pairs and np.all(ks >= 0)
        touching = {k for k in range(n_pairs) if world.pairs_in_collision(Q[r:r + 1], [np.array([k])])[0]}
        assert touching <= set(ks.tolist())
        contacts += bool(touching)
    assert 0 < contacts < len(maybe)  # both kinds are represented
    assert np.array_equal(checker.valid_states(Qg), ~world.in_collision_batch(Q))


def test_sphere_centers_match_pinocchio(panda: RobotModel, cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    _, checker = cluttered
    group = panda.group()
    Qg = np.random.default_rng(4).uniform(group.lower, group.upper, size=(20, group.dof))
    X = checker.centers(Qg)
    frame, center = checker._model[2], checker._model[3]
    data = panda.model.createData()
    joint_ids = sorted(int(panda.model.getJointId(n)) for n in group.joint_names)
    for q, Xq in zip(checker.full(Qg), X, strict=True):
        pin.forwardKinematics(panda.model, data, q)
        poses = [pin.SE3.Identity()] + [data.oMi[j] for j in joint_ids]
        ref = np.array([poses[f].act(c) for f, c in zip(frame, center, strict=True)])
        assert np.allclose(Xq, ref, atol=1e-12)


def _chain_ancestors(panda: RobotModel, joint_ids: list[int], f: int) -> set[int]:
    """Frame f of the group's chain (0: base, k + 1: joint k) and the chain frames above it, from pinocchio's
    joint tree."""
    out = {0, f}
    if f > 0:
        j = joint_ids[f - 1]
        while j > 0:
            if j in joint_ids:
                out.add(joint_ids.index(j) + 1)
            j = int(panda.model.parents[j])
    return out


def test_edge_motion_bounds_each_sphere_seen_from_its_frames(panda: RobotModel,
                                                             cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    # motion[f, s] bounds how far sphere s moves between consecutive states of an edge in the coordinates of
    # frame f, for f its own frame or any frame above it: a pair's spheres approach each other by no more
    # than the sum of their motions seen from a common ancestor (large steps: the bound is not first order)
    _, checker = cluttered
    group = panda.group()
    joint_links, frame = checker._model[1], checker._model[2]
    data = panda.model.createData()
    joint_ids = sorted(int(panda.model.getJointId(n)) for n in group.joint_names)
    above = [_chain_ancestors(panda, joint_ids, int(f)) for f in frame]
    rng = np.random.default_rng(11)
    worst = 0.0
    for _ in range(30):
        a = rng.uniform(group.lower, group.upper)
        b = np.clip(a + rng.uniform(-1.5, 1.5, group.dof), group.lower, group.upper)
        n = int(rng.integers(1, 5))
        ab = np.array((a, b))
        motion = kernels._edge_motion(ab, n, joint_links, checker._joint_reach)
        local = []  # per state: each sphere's center in the coordinates of every chain frame, (G + 1, S, 3)
        for q in checker.full(edge_states(ab, n, 0)):
            pin.forwardKinematics(panda.model, data, q)
            poses = [pin.SE3.Identity()] + [data.oMi[j] for j in joint_ids]
            X = np.array([poses[f].act(c) for f, c in zip(frame, checker._model[3], strict=True)])
            local.append(np.array([(X - P.translation) @ P.rotation for P in poses]))
        for t in range(n):
            step = np.linalg.norm(local[t + 1] - local[t], axis=2)
            for s, frames in enumerate(above):
                for f in frames:
                    assert step[f, s] <= motion[f, s] + 1e-12
                    worst = max(worst, step[f, s] / motion[f, s] if motion[f, s] > 0 else 0.0)
    assert worst > 0.5  # the bound is not vacuous


def test_lever_arms_bound_the_distance_from_each_axis(panda: RobotModel) -> None:
    # sound: no configuration puts a sphere's center farther from a joint's axis than its lever arm; and
    # close: the largest distance seen over random configurations is most of it (for spheres on the
    # joint's own link it is the distance itself, which the joint's rotation keeps)
    group = panda.group()
    checker = SphereChecker(CollisionWorld(panda), group, panda.neutral())
    arms, frame, center = checker._joint_reach, checker._model[2], checker._model[3]
    data = panda.model.createData()
    joint_ids = sorted(int(panda.model.getJointId(n)) for n in group.joint_names)
    seen = np.zeros(arms.shape)
    for q in checker.full(np.random.default_rng(3).uniform(group.lower, group.upper, size=(600, group.dof))):
        pin.forwardKinematics(panda.model, data, q)
        poses = [pin.SE3.Identity()] + [data.oMi[j] for j in joint_ids]
        X = np.array([poses[f].act(c) for f, c in zip(frame, center, strict=True)])
        for k in range(group.dof):
            axis = poses[k + 1].rotation @ checker._axes[k]
            v = X - poses[k + 1].translation
            seen[:, k] = np.maximum(seen[:, k], np.linalg.norm(v - np.outer(v @ axis, axis), axis=1))
    moved = arms > 0
    assert np.all(seen[moved] <= arms[moved] + 1e-12)
    own = frame[:, None] == np.arange(1, group.dof + 1)[None, :]
    assert np.allclose(seen[own & moved], arms[own & moved], rtol=1e-9, atol=1e-12)
    assert np.median(seen[moved] / arms[moved]) > 0.8


def test_pairs_carry_the_deepest_common_ancestor(panda: RobotModel,
                                                 cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    _, checker = cluttered
    frame, geom, pairs = checker._model[2], checker._model[6], checker._model[18]
    joint_ids = sorted(int(panda.model.getJointId(n)) for n in panda.group().joint_names)
    assert len(pairs) > 10
    for a, b, f in pairs[:, :3]:
        common = (_chain_ancestors(panda, joint_ids, int(frame[geom[a, 0]]))
                  & _chain_ancestors(panda, joint_ids, int(frame[geom[b, 0]])))
        assert f == max(common)


def test_edge_verdicts_equal_the_exact_check(panda: RobotModel,
                                             cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    world, checker = cluttered
    group = panda.group()
    exact = ExactChecker(world, group, panda.neutral())
    rng = np.random.default_rng(11)
    A = rng.uniform(group.lower, group.upper, size=(2000, group.dof))
    B = np.clip(A + rng.uniform(-0.4, 0.4, size=A.shape), group.lower, group.upper)
    verdicts = []
    reference = []
    for k, (a, b) in enumerate(zip(A, B, strict=True)):
        ab = np.array((a, b))
        n = edge_count(ab, 0.01, 0.05)
        first = k % 2  # with and without the start state
        verdicts.append(checker.valid_edge(ab, n, first))
        reference.append(exact.valid_edge(ab, n, first))
    verdicts_a, reference_a = np.array(verdicts), np.array(reference)
    assert 200 < reference_a.sum() < 1800  # both kinds of edges are well represented
    assert np.array_equal(verdicts_a, reference_a)


def test_kernel_states_are_the_edge_cut(cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    """The kernel interpolates an edge itself: bit for bit the states of `edges.edge_states`, which is
    numpy's a + (b - a) * (j / n) with as many states as edge_count says."""
    _, checker = cluttered
    rng = np.random.default_rng(5)
    for _ in range(50):
        ab = rng.uniform(-3, 3, size=(2, 7))
        n = edge_count(ab, 0.01, 0.05)
        d = ab[1] - ab[0]
        assert n == max(1, int(np.ceil(np.max(np.abs(d)) / 0.01 - 1e-12)),
                        int(np.ceil(np.linalg.norm(d) / 0.05 - 1e-12)))
        t = np.arange(1, n + 1, dtype=float) / n
        assert np.array_equal(edge_states(ab, n, 1), ab[0] + d * t[:, None])
        # with every state left to the exact check, the kernel returns all of them, in order
        model = (checker.q_base, checker._q_index, checker._joint_reach, checker._model)
        Q, _, status, _ = kernels.edge_pass(ab, n, 0, 0, True, *model)
        rows = Q if status == kernels.DONE else np.vstack([Q, kernels.edge_pass(ab, n, 0, 1, True, *model)[0]])
        expected = checker.full(edge_states(ab, n, 0))
        assert np.array_equal(rows[np.lexsort(rows.T)], expected[np.lexsort(expected.T)])


def test_coarse_pass_returns_undecided_states_first(panda: RobotModel,
                                                   cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    """edge_pass: the coarse states (every ceil(m / 16)-th from the end) first, then the rest; together
    the MAYBE states of the edge, as full configurations, unless a state certainly collides. The fine walk
    skips the states a clear state's clearance covers: those it leaves out are free."""
    world, checker = cluttered
    group = panda.group()
    rng = np.random.default_rng(8)
    statuses = set()
    skipped = 0
    for _ in range(300):
        a = rng.uniform(group.lower, group.upper, size=group.dof)
        ab = np.array([a, np.clip(a + rng.uniform(-0.6, 0.6, size=group.dof), group.lower, group.upper)])
        n = edge_count(ab, 0.01, np.inf)
        states = edge_states(ab, n, 1)
        verdicts = checker.sphere_verdicts(states)
        model = (checker.q_base, checker._q_index, checker._joint_reach, checker._model)
        Q0, _, status, _ = kernels.edge_pass(ab, n, 1, 0, False, *model)
        statuses.add(status)
        got = Q0
        if status == kernels.CONTINUE:
            Q1, _, status, _ = kernels.edge_pass(ab, n, 1, 1, False, *model)
            assert status != kernels.CONTINUE
            got = np.vstack([Q0, Q1])
        if status == kernels.COLLIDES:
            assert np.any(verdicts == kernels.COLLIDES)
            continue
        assert not np.any(verdicts == kernels.COLLIDES)
        maybe = {row.tobytes() for row in checker.full(states[verdicts == kernels.MAYBE])}
        returned = {row.tobytes() for row in got}
        assert len(returned) == len(got) and returned <= maybe
        left = [np.frombuffer(b) for b in maybe - returned]
        skipped += len(left)
        if left:
            assert not world.in_collision_batch(np.array(left)).any()
    assert statuses == {kernels.DONE, kernels.CONTINUE, kernels.COLLIDES}


def test_clearance_skips_most_states_in_free_space(panda: RobotModel) -> None:
    """Far from everything, a clear state's clearance covers the states after it: fewer are evaluated, and
    the verdicts stay exact."""
    world = CollisionWorld(panda)
    world.add_object("post", BoxObject(shape="box", size=(0.1, 0.1, 1.0), pose=Pose(xyz=(-0.6, 0.0, 0.5)),
                                       static=True))
    group = panda.group()
    checker = SphereChecker(world, group, panda.neutral())
    exact = ExactChecker(world, group, panda.neutral())
    rng = np.random.default_rng(12)
    states = 0
    for _ in range(40):
        a = np.clip(group.mid + rng.uniform(-0.3, 0.3, size=group.dof), group.lower, group.upper)
        ab = np.array([a, np.clip(a + rng.uniform(-0.5, 0.5, size=group.dof), group.lower, group.upper)])
        n = edge_count(ab, 0.01, np.inf)
        states += n
        assert checker.valid_edge(ab, n, 1) == exact.valid_edge(ab, n, 1)
    # without the skip every state is evaluated; the coarse pass (16 states of each longer edge) still is
    assert checker.stats.visited_states < 0.7 * states


def test_grid_nodes_hold_the_quantized_distance() -> None:
    """Each node holds floor(min(d, cap) / unit) for d the distance to the nearest object (shape_sdf: exact
    for primitives, the bounding box of other shapes), so v * unit is a lower bound of the distance."""
    rot = pin.utils.rotate("z", 0.4) @ pin.utils.rotate("x", 0.3)
    objects = [
        (coal.Box(0.3, 0.2, 0.1), pin.SE3(rot, np.array([0.3, 0.0, 0.2]))),
        (coal.Cylinder(0.05, 0.3), pin.SE3(np.eye(3), np.array([-0.2, 0.1, 0.3]))),
        (coal.Capsule(0.04, 0.2), pin.SE3(rot.T, np.array([0.0, -0.3, 0.1]))),
        (coal.Sphere(0.08), pin.SE3(np.eye(3), np.array([0.1, 0.3, 0.5]))),
        (coal.Ellipsoid(0.05, 0.1, 0.07), pin.SE3(rot, np.array([-0.3, -0.2, 0.4]))),  # its box's distance
    ]
    cap = 0.12
    grid = build_grid(objects, cap, 0.02, (-np.ones(3), np.ones(3)))
    assert grid is not None
    axes = [grid.origin[a] + grid.step * np.arange(grid.values.shape[a]) for a in range(3)]
    P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
    d = np.min([shape_sdf(g, (P - T.translation) @ T.rotation) for g, T in objects], axis=0)
    expected = np.floor(np.clip(d, 0.0, cap) / grid.unit)
    assert np.max(np.abs(grid.values - expected)) <= 1  # rounding at a quantum's edge
    assert np.mean(grid.values == expected) > 0.999
    assert np.all(grid.values * grid.unit <= np.maximum(d, 0.0) + 1e-12)
    assert grid.top == int(np.floor(cap / grid.unit)) and np.any(grid.values == 0)


def test_a_constant_contact_sends_every_state_to_the_exact_check(panda: RobotModel) -> None:
    """An attached object that overlaps its own link (no touch links) is in contact at every configuration:
    the spheres then decide nothing, and every verdict is coal's over all pairs."""
    world = CollisionWorld(panda)
    q = panda.neutral()
    tcp = tuple(float(v) for v in panda.fk(q).translation)
    world.add_object("held", BoxObject(shape="box", size=(0.08, 0.08, 0.08), pose=Pose(xyz=tcp), static=False))
    world.attach("held", "panda_hand", q)
    group = panda.group()
    checker = SphereChecker(world, group, q)
    assert not checker.decides
    Qg = np.random.default_rng(12).uniform(group.lower, group.upper, size=(40, group.dof))
    assert np.all(world.in_collision_batch(checker.full(Qg)))
    assert not checker.valid_states(Qg).any() and not checker.valid(Qg[:1])
    assert checker.undecided_pairs(Qg[:1]) == [None]  # all of them
    ab = np.ascontiguousarray(Qg[:2])
    assert not checker.valid_edge(ab, edge_count(ab, 0.01, 0.05), 1)


def _verdict_scratch(model: tuple[np.ndarray, ...]) -> tuple[np.ndarray, ...]:
    """`kernels._verdict`'s scratch (T, A, X, done, clearance, deferred) and room for a state's pending pairs."""
    return (*kernels._scratch(model[0], model[2], model[6], model[10], model[12]),
            np.empty(kernels.PENDING_PAIRS + 1, dtype=np.int64))


def _short_edge_states(checker: SphereChecker, group: Group, rng: np.random.Generator, count: int,
                       most_states: int) -> Iterator[tuple[int, np.ndarray, np.ndarray]]:
    """`count` random edges that move each joint by up to 0.3 rad, cut into 1 to most_states - 1 steps: each
    one's step count m, its motion bounds (`kernels._edge_motion`) and a random state on it."""
    model = checker._model
    for _ in range(count):
        a = rng.uniform(group.lower, group.upper)
        ab = np.array((a, np.clip(a + rng.uniform(-0.3, 0.3, group.dof), group.lower, group.upper)))
        m = int(rng.integers(1, most_states))
        motion = kernels._edge_motion(ab, m, model[1], checker._joint_reach)
        yield m, motion, ab[0] + (ab[1] - ab[0]) * rng.random()


def test_the_clearance_cap_keeps_what_a_clear_state_covers(panda: RobotModel,
                                                           cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    """`_verdict` computes the clearance only up to the cap it is given (a walk of m states passes m + 1,
    the bisection of `rrtc._edge_free` c + 1 for a state c states from the far end of its run): the verdict
    is the same as without a cap, and so are the states a clear state covers (all m from m steps on, else
    ceil(steps) - 1) up to c, while the capped count never exceeds the cap."""
    _, checker = cluttered
    group = panda.group()
    model = checker._model
    T, A, X, done, clearance, deferred, pending = _verdict_scratch(model)

    def cover(steps: float, m: int) -> int:
        return m if steps >= m else max(0, int(np.ceil(steps)) - 1)

    rng = np.random.default_rng(21)
    clear = below = run_below = 0
    for m, motion, q in _short_edge_states(checker, group, rng, 600, 10):
        c = int(rng.integers(0, m + 1))
        found = []
        for cap in (np.inf, m + 1.0, c + 1.0):
            clearance[0] = cap
            verdict = kernels._verdict(q, T, A, X, done, clearance, motion, *model, True, pending, deferred)
            found.append((verdict, float(clearance[0])))
        (verdict, free), (capped_verdict, capped), (run_verdict, run_capped) = found
        assert verdict == capped_verdict == run_verdict
        if verdict == kernels.CLEAR:
            clear += 1
            below += free < m
            run_below += free < c
            assert capped <= m + 1.0 and run_capped <= c + 1.0
            assert cover(capped, m) == cover(free, m)
            assert min(cover(run_capped, m), c) == min(cover(free, m), c)
    assert clear > 150 and 0 < below < clear and 0 < run_below < clear  # both sides of the caps occur


def test_pair_runs_cut_the_pairs_into_runs_of_consecutive_bounding_spheres(
        cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    """Each row's run (its end geometry and row): the same first geometry and frame, consecutive second
    geometries with consecutive bounding spheres, at most `longest` rows; the kernels jump from run to run."""
    _, checker = cluttered
    geom, pairs = checker._model[6], checker._model[18]

    def check(runs: np.ndarray, longest: int) -> int:
        count, p = 0, 0
        while p < len(runs):
            end = int(runs[p, 4])
            assert p < end <= min(len(runs), p + longest)
            assert np.all(runs[p:end, 0] == runs[p, 0]) and np.all(runs[p:end, 2] == runs[p, 2])
            assert np.array_equal(runs[p:end, 1], runs[p, 1] + np.arange(end - p))
            assert np.array_equal(geom[runs[p:end, 1], 0], geom[runs[p, 1], 0] + np.arange(end - p))
            assert runs[p, 3] == runs[p, 1] + (end - p)
            p, count = end, count + 1
        return count

    assert np.array_equal(pair_runs(pairs[:, :3], geom), pairs)
    assert check(pairs, 64) < len(pairs) // 4  # the Panda's pairs: a few long runs
    assert check(pair_runs(pairs[:, :3], geom, longest=5), 5) > check(pairs, 64)
    ones = pair_runs(pairs[:, :3], geom, longest=1)
    assert check(ones, 1) == len(pairs) and np.array_equal(ones[:, 4], np.arange(1, len(pairs) + 1))
    # a second geometry whose bounding sphere does not follow the previous one's starts a new run
    moved = geom.copy()
    moved[pairs[1, 1], 0] = moved[pairs[0, 1], 0] + 2
    assert pair_runs(pairs[:, :3], moved)[0, 4] == 1


def test_pair_runs_leave_verdicts_clearances_and_pairs_as_pair_by_pair(
        panda: RobotModel, cluttered: tuple[CollisionWorld, SphereChecker]) -> None:
    """`_verdict` with the pairs in runs (one vector pass a run) and with every pair its own run: the same
    verdicts, undecided pairs and clearances, bit for bit, on states near contact and in free space."""
    _, checker = cluttered
    group = panda.group()
    model = checker._model
    single = (*model[:18], pair_runs(model[18][:, :3], model[6], longest=1))
    T, A, X, done, clearance, deferred, pending = _verdict_scratch(model)
    rng = np.random.default_rng(5)
    seen = {kernels.CLEAR: 0, kernels.MAYBE: 0, kernels.COLLIDES: 0}
    lowered = 0
    for m, motion, q in _short_edge_states(checker, group, rng, 1500, 40):
        found = []
        for arrays in (model, single):
            for want in (True, False):
                clearance[0] = m + 1.0
                verdict = kernels._verdict(q, T, A, X, done, clearance, motion, *arrays, want, pending, deferred)
                live = pending[1:pending[0] + 1].tolist() if pending[0] > 0 else []
                steps = float(clearance[0]) if verdict == kernels.CLEAR else None
                found.append((verdict, steps, int(pending[0]), live))
        assert found[:2] == found[2:]
        seen[found[0][0]] += 1
        lowered += found[0][1] is not None and found[0][1] < m + 1.0
    assert min(seen.values()) > 20 and lowered > 100
