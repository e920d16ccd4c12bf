"""The compiled convex test (`manipctl.planning.convex`) against coal: the same verdict for every pair it
decides (random shapes of each kind at random poses, and the pairs the sphere model leaves undecided on
MotionBenchMaker scenes), and ties within the band of the padding left to coal."""

from __future__ import annotations

from itertools import product

import coal
import numpy as np
import pinocchio as pin
import pytest
from mbm_problems import mbm_problem

from manipctl.planning import convex, kernels
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.spheres import SphereChecker, exact_bodies
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description

KINDS = ("box", "sphere", "cylinder", "capsule", "hull")
IDENTITY = np.array([[1.0, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0]])
"""The frame poses of bodies given in the base frame (frame 0)."""


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


@pytest.fixture(scope="module")
def hulls(panda: RobotModel) -> list[coal.CollisionGeometry]:
    """The Panda's link hulls (102-152 vertices each)."""
    return [g.geometry for g in CollisionWorld(panda).snapshot().geometries if isinstance(g.geometry, coal.ConvexBase)]


def _shape(kind: str, rng: np.random.Generator, hulls: list[coal.CollisionGeometry]) -> coal.CollisionGeometry:
    if kind == "box":
        return coal.Box(*rng.uniform(0.01, 0.3, 3))
    if kind == "sphere":
        return coal.Sphere(rng.uniform(0.005, 0.2))
    if kind == "cylinder":
        return coal.Cylinder(rng.uniform(0.005, 0.2), rng.uniform(0.01, 0.4))
    if kind == "capsule":
        return coal.Capsule(rng.uniform(0.005, 0.2), rng.uniform(0.01, 0.4))
    return hulls[int(rng.integers(len(hulls)))]


def _rotation(rng: np.random.Generator) -> np.ndarray:
    q = rng.normal(size=4)
    q /= np.linalg.norm(q)
    return np.asarray(pin.Quaternion(q[3], q[0], q[1], q[2]).toRotationMatrix())


def _transform(T: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(np.asarray(T.rotation), np.asarray(T.translation))


def _coal_distance(a: coal.CollisionGeometry, Ta: pin.SE3, b: coal.CollisionGeometry, Tb: pin.SE3) -> float:
    request = coal.DistanceRequest()
    request.enable_signed_distance = True
    return float(coal.distance(a, _transform(Ta), b, _transform(Tb), request, coal.DistanceResult()))


def _coal_collides(a: coal.CollisionGeometry, Ta: pin.SE3, b: coal.CollisionGeometry, Tb: pin.SE3,
                   padding: float) -> bool:
    # the request of CollisionWorld's pairs (see CollisionWorld._configure)
    request = coal.CollisionRequest()
    request.security_margin = padding
    request.enable_contact = True
    request.num_max_contacts = 1
    return bool(coal.collide(a, _transform(Ta), b, _transform(Tb), request, coal.CollisionResult()))


def _verdict(a: coal.CollisionGeometry, Ta: pin.SE3, b: coal.CollisionGeometry, Tb: pin.SE3, padding: float) -> int:
    return int(convex.pair_verdict(exact_bodies([(a, 0, Ta), (b, 0, Tb)], [], padding), IDENTITY, 0, 1))


def _at_distance(a: coal.CollisionGeometry, Ta: pin.SE3, b: coal.CollisionGeometry, R: np.ndarray, u: np.ndarray,
                 target: float) -> pin.SE3:
    """b's pose with rotation R, moved from a's origin along u until coal's distance is `target`."""
    lo, hi = 0.0, 2.0
    for _ in range(50):
        mid = 0.5 * (lo + hi)
        if _coal_distance(a, Ta, b, pin.SE3(R, Ta.translation + mid * u)) < target:
            lo = mid
        else:
            hi = mid
    return pin.SE3(R, Ta.translation + hi * u)


@pytest.mark.parametrize("padding", [0.0, 0.01])
def test_decided_pairs_have_coals_verdict_for_every_kind(hulls: list[coal.CollisionGeometry], padding: float) -> None:
    rng = np.random.default_rng(11)
    compared = far = far_undecided = 0
    for ka, kb in product(KINDS, KINDS):
        decided = {convex.FREE: 0, convex.COLLIDES: 0}
        for k in range(24):
            a, b = _shape(ka, rng, hulls), _shape(kb, rng, hulls)
            Ta = pin.SE3(_rotation(rng), rng.uniform(-0.1, 0.1, 3))
            u = rng.normal(size=3)
            u /= np.linalg.norm(u)
            # separated, touching and penetrating: distances from 2 cm to 1 um of the padding, both sides
            offset = (1.0 if k % 2 else -1.0) * 0.02 * 10.0 ** rng.uniform(-4.5, 0.0)
            Tb = _at_distance(a, Ta, b, _rotation(rng), u, padding + offset)
            verdict = _verdict(a, Ta, b, Tb, padding)
            d = _coal_distance(a, Ta, b, Tb)
            far += abs(d - padding) > 2 * convex.BAND
            if verdict == convex.UNDECIDED:
                far_undecided += abs(d - padding) > 2 * convex.BAND
                continue
            compared += 1
            decided[verdict] += 1
            assert (verdict == convex.COLLIDES) == _coal_collides(a, Ta, b, Tb, padding), (ka, kb, d)
        assert decided[convex.FREE] > 0 and decided[convex.COLLIDES] > 0, (ka, kb)
    # a quarter of the pairs lie within the band (ties): coal's. Of the others, nearly all are decided
    assert compared > 0.6 * len(KINDS) ** 2 * 24
    assert far_undecided < 0.05 * far


def test_far_and_deep_pairs_are_decided(hulls: list[coal.CollisionGeometry]) -> None:
    rng = np.random.default_rng(2)
    for ka, kb in product(KINDS, KINDS):
        a, b = _shape(ka, rng, hulls), _shape(kb, rng, hulls)
        Ta = pin.SE3(_rotation(rng), np.zeros(3))
        far = pin.SE3(_rotation(rng), np.array([2.0, 0.0, 0.0]))
        assert _verdict(a, Ta, b, far, 0.0) == convex.FREE
        assert not _coal_collides(a, Ta, b, far, 0.0)
        # both around nearly one point: deep in each other (around exactly one point, two symmetric shapes
        # can put the origin on GJK's simplex, a tie for coal)
        same = pin.SE3(_rotation(rng), rng.uniform(-0.005, 0.005, 3))
        assert _verdict(a, Ta, b, same, 0.0) == convex.COLLIDES
        assert _coal_collides(a, Ta, b, same, 0.0)


@pytest.mark.parametrize("padding", [0.0, 0.01])
def test_the_band_sends_ties_to_coal(hulls: list[coal.CollisionGeometry], padding: float) -> None:
    rng = np.random.default_rng(4)
    shapes = [(coal.Box(0.1, 0.2, 0.3), coal.Box(0.05, 0.05, 0.05)), (coal.Sphere(0.1), coal.Sphere(0.05)),
              (hulls[1], coal.Box(0.1, 0.1, 0.1)), (hulls[2], hulls[3]),
              (coal.Cylinder(0.05, 0.3), coal.Capsule(0.02, 0.1))]
    for a, b in shapes:
        Ta = pin.SE3(_rotation(rng), np.zeros(3))
        R = _rotation(rng)
        u = rng.normal(size=3)
        u /= np.linalg.norm(u)
        for gap, expected in ((0.0, convex.UNDECIDED), (0.4, convex.UNDECIDED), (-0.4, convex.UNDECIDED),
                              (3.0, convex.FREE), (-3.0, convex.COLLIDES)):
            Tb = _at_distance(a, Ta, b, R, u, padding + gap * convex.BAND)
            verdict = _verdict(a, Ta, b, Tb, padding)
            assert verdict == expected, (a, b, gap)
            if verdict != convex.UNDECIDED:
                assert (verdict == convex.COLLIDES) == _coal_collides(a, Ta, b, Tb, padding)


def _pair_distance(world: CollisionWorld, q: np.ndarray, k: int) -> float:
    """coal's signed distance of checked pair k at full configuration q."""
    built = world._build()
    pin.updateGeometryPlacements(world.robot.model, built.data, built.gmodel, built.gdata, q)
    i, j = built.pairs[k]
    gi, gj = built.gmodel.geometryObjects[i].geometry, built.gmodel.geometryObjects[j].geometry
    Ti, Tj = built.gdata.oMg[i], built.gdata.oMg[j]
    return _coal_distance(gi, Ti, gj, Tj)


@pytest.mark.parametrize(("name", "padding"), [("bookshelf_thin_0004", 0.0), ("box_0002", 0.0),
                                               ("cage_0001", 0.01), ("table_pick_0001", 0.01)])
def test_undecided_pairs_on_mbm_scenes_get_coals_verdict(panda: RobotModel, name: str, padding: float) -> None:
    """Every pair the spheres leave undecided, at states near contact: the convex test's verdict (per
    pair) is coal's wherever it decides, and it decides all but the ties."""
    world, _, _, q_base = mbm_problem(panda, name)
    world.padding = padding
    group = panda.group()
    checker = SphereChecker(world, group, q_base)
    rng = np.random.default_rng(8)
    A = rng.uniform(group.lower, group.upper, size=(150, group.dof))
    B = np.clip(A + rng.uniform(-0.3, 0.3, size=A.shape), group.lower, group.upper)
    Qg = np.vstack([a + (b - a) * t for a, b in zip(A, B, strict=True) for t in np.linspace(0, 1, 10)])
    verdicts, pending = checker._verdicts(Qg)
    maybe = np.flatnonzero(verdicts == kernels.MAYBE)
    rows = [(r, int(c)) for r in maybe if pending[r, 0] > 0 for c in pending[r, 1:pending[r, 0] + 1]]
    assert len(rows) > 100
    single = np.zeros((len(rows), kernels.PENDING_PAIRS + 1), dtype=np.int64)
    single[:, 0] = 1
    single[:, 1] = [c for _, c in rows]
    model, exact = checker._model, checker._exact_model
    ours = convex.decide_states(np.ascontiguousarray(Qg[[r for r, _ in rows]]), single, model[0], model[1],
                                len(model[6]), len(model[15]), exact)
    Q = checker.full(Qg)
    counts = {convex.FREE: 0, convex.COLLIDES: 0, convex.UNDECIDED: 0}
    for (r, c), verdict in zip(rows, ours, strict=True):
        counts[int(verdict)] += 1
        k = int(checker._pair_of_code[c])
        theirs = bool(world.pairs_in_collision(Q[r:r + 1], [np.array([k])])[0])
        if verdict == convex.UNDECIDED:
            assert abs(_pair_distance(world, Q[r], k) - padding) < 1e-3  # near contact, never far
        else:
            assert (verdict == convex.COLLIDES) == theirs, (r, c)
    assert counts[convex.FREE] > 0 and counts[convex.COLLIDES] > 0
    assert counts[convex.UNDECIDED] < 0.02 * len(rows)
    # the checker's verdicts with the convex test in front of coal: still the exact ones, with few states
    # left to coal
    assert np.array_equal(checker.valid_states(Qg), ~world.in_collision_batch(Q))
    assert checker.stats.exact_states <= max(2, 0.02 * len(maybe))
