"""CollisionWorld (self, world, attached objects, ACM, padding, distances) and the sphere checker."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manipctl.errors import UserError
from manipctl.planning import kernels
from manipctl.planning.collision import CollisionWorld, interpolate_path, world_from_reference
from manipctl.planning.spheres import SphereChecker, fit_spheres, geometry_spheres, shape_sdf, shape_vertices
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.moveit_scene import load_planning_scene
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject, SphereObject

FIXTURES = Path(__file__).parent / "fixtures" / "mbm"


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


def _box(xyz: tuple[float, float, float], size: tuple[float, float, float] = (0.05, 0.05, 0.05)) -> BoxObject:
    return BoxObject(shape="box", size=size, pose=Pose(xyz=xyz), static=True)


def _tcp(robot: RobotModel, q: np.ndarray) -> np.ndarray:
    return np.asarray(robot.fk(q).translation)


def test_neutral_is_free_and_an_object_at_the_tcp_is_reported(panda: RobotModel) -> None:
    world = CollisionWorld(panda)
    q = panda.neutral()
    assert not world.in_collision(q)
    world.add_object("block", _box(tuple(_tcp(panda, q))))
    assert world.in_collision(q)
    report = world.check(q)
    touching = {p.a for p in report.pairs}
    assert all(p.b == "block" for p in report.pairs)
    assert touching <= {"panda_hand", "panda_leftfinger", "panda_rightfinger"} and touching
    assert "block" in report.describe()
    for link in touching:
        world.allow(link, "block")
    assert not world.in_collision(q)
    world.allow("panda_leftfinger", "block", False)
    assert world.in_collision(q) == ("panda_leftfinger" in touching)


def test_distance_report_and_padding(panda: RobotModel) -> None:
    q = panda.neutral()
    p = _tcp(panda, q)
    world = CollisionWorld(panda)
    world.add_object("ball", SphereObject(shape="sphere", radius=0.02, pose=Pose(xyz=(p[0] + 0.15, p[1], p[2]))))
    report = world.distance_report(q)
    assert report is not None and report.b == "ball"
    assert 0.0 < report.distance < 0.15
    # the closest points are that far apart, and the one on the ball lies on its surface
    assert np.linalg.norm(report.p_world_a - report.p_world_b) == pytest.approx(report.distance, abs=1e-6)
    assert np.linalg.norm(report.p_world_b - [p[0] + 0.15, p[1], p[2]]) == pytest.approx(0.02, abs=1e-6)
    assert "mm from ball" in report.describe()
    assert not world.in_collision(q)
    world.padding = report.distance + 0.002
    assert world.in_collision(q)
    world.padding = max(report.distance - 0.002, 0.0)
    assert not world.in_collision(q)


def test_attached_object_moves_with_the_hand(panda: RobotModel) -> None:
    q = panda.neutral()
    p = _tcp(panda, q)
    world = CollisionWorld(panda)
    world.add_object("cube", _box((p[0], p[1], p[2] + 0.02), (0.03, 0.03, 0.03)))
    assert world.in_collision(q)
    world.attach("cube", "panda_hand", q, touch_links=["panda_leftfinger", "panda_rightfinger"])
    assert not world.in_collision(q)
    T_hand_cube = panda.fk(q, "panda_hand").actInv(world.object_pose("cube", q))
    q2 = q.copy()
    q2[0] += 0.8
    expected = panda.fk(q2, "panda_hand") * T_hand_cube
    assert np.allclose(world.object_pose("cube", q2).homogeneous, expected.homogeneous, atol=1e-9)
    # a small obstacle where the cube goes (inside it, clear of the fingers)
    where = world.object_pose("cube", q2).translation
    world.add_object("post", _box(tuple(where), (0.01, 0.01, 0.01)))
    report = world.check(q2)
    assert [(x.a, x.b) for x in report.pairs] == [("cube", "post")]
    world.detach("cube", q2)
    assert np.allclose(world.object_pose("cube").translation, where)
    world.remove_object("post")
    world.set_object_pose("cube", pin.SE3(np.eye(3), np.array([2.0, 2.0, 2.0])))
    assert not world.in_collision(q2)
    with pytest.raises(KeyError, match="did you mean 'cube'"):
        world.remove_object("cubes")


def test_srdf_pairs_start_allowed(panda: RobotModel) -> None:
    world = CollisionWorld(panda)
    assert world.allowed("panda_link0", "panda_link1")
    before = world.n_pairs
    world.allow("panda_link0", "panda_link2", False)
    assert world.n_pairs > before


def test_robot_base_placement(panda: RobotModel) -> None:
    q = panda.neutral()
    p = _tcp(panda, q)
    world = CollisionWorld(panda, T_world_base=pin.SE3(np.eye(3), np.array([1.0, 0.0, 0.0])))
    world.add_object("far", _box(tuple(p)))
    assert not world.in_collision(q)
    world.add_object("near", _box((p[0] + 1.0, p[1], p[2])))
    assert world.in_collision(q)


def test_batch_matches_single_and_path_check(panda: RobotModel) -> None:
    world = CollisionWorld(panda)
    world.add_objects(load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml"))
    rng = np.random.default_rng(3)
    Q = rng.uniform(panda.lower, panda.upper, size=(150, panda.nq))
    single = np.array([world.in_collision(q) for q in Q])
    assert 10 < single.sum() < 150
    assert np.array_equal(world.in_collision_batch(Q), single)
    free = Q[~single][:2]
    states, segment = interpolate_path(free, 0.01)
    assert np.max(np.abs(np.diff(states, axis=0))) <= 0.01 + 1e-12
    assert np.array_equal(states[[0, -1]], free)
    check = world.check_path(free, 0.01)
    assert check.valid == (not world.in_collision_batch(states).any())
    assert set(segment) == {0}


def test_world_from_reference(panda: RobotModel, tmp_path: Path) -> None:
    table = world_from_reference(panda, "tabletop")
    assert "table" in table.object_names
    assert not table.in_collision(panda.neutral())  # the base stands on the table top
    scene = world_from_reference(panda, str(FIXTURES / "box_panda" / "scene0002.yaml"))
    assert len(scene.object_names) == 7
    with pytest.raises(UserError, match="unknown world 'tabeltop' \\(did you mean 'tabletop'\\?\\)"):
        world_from_reference(panda, "tabeltop")
    with pytest.raises(UserError, match="world file not found"):
        world_from_reference(panda, str(tmp_path / "missing.yaml"))


# --- spheres ----------------------------------------------------------------------------------------------
def _inside_hull(vertices: np.ndarray, n: int, rng: np.random.Generator) -> np.ndarray:
    from scipy.spatial import ConvexHull  # type: ignore[import-untyped]

    eq = ConvexHull(vertices).equations
    P = rng.uniform(vertices.min(axis=0), vertices.max(axis=0), size=(n, 3))
    return P[np.all(P @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)]


def _covered(points: np.ndarray, centers: np.ndarray, radii: np.ndarray) -> np.ndarray:
    return np.asarray(np.any(np.linalg.norm(points[:, None] - centers[None], axis=2) <= radii[None] + 1e-9, axis=1))


def test_spheres_cover_every_robot_geometry(panda: RobotModel) -> None:
    rng = np.random.default_rng(0)
    for info in CollisionWorld(panda).snapshot().geometries:
        spheres = geometry_spheres(info.geometry)
        V = shape_vertices(info.geometry)
        assert V is not None
        assert _covered(V, spheres.centers, spheres.radii).all(), info.owner
        assert _covered(_inside_hull(V, 4000, rng), spheres.centers, spheres.radii).all(), info.owner


def test_fit_spheres_cover_a_random_polytope() -> None:
    rng = np.random.default_rng(1)
    V = rng.normal(size=(30, 3)) * [0.2, 0.05, 0.1]
    spheres = fit_spheres(V, seed=4)
    assert len(spheres.radii) > 1
    assert _covered(_inside_hull(V, 20000, rng), spheres.centers, spheres.radii).all()


def test_shape_sdf_is_exact_for_primitives() -> None:
    import coal

    box = coal.Box(2.0, 4.0, 6.0)
    P = np.array([[2.0, 0, 0], [0, 0, 0], [2.0, 3.0, 0], [0.5, 0, 0]])
    assert shape_sdf(box, P) == pytest.approx([1.0, -1.0, np.sqrt(2.0), -0.5])
    cyl = coal.Cylinder(1.0, 2.0)
    P = np.array([[2.0, 0, 0], [0, 0, 2.0], [2.0, 0, 2.0], [0, 0, 0]])
    assert shape_sdf(cyl, P) == pytest.approx([1.0, 1.0, np.sqrt(2.0), -1.0])
    assert shape_sdf(coal.Sphere(0.5), np.array([[1.0, 0, 0]])) == pytest.approx([0.5])


@pytest.mark.parametrize("padding", [0.0, 0.01])
def test_sphere_checker_agrees_with_the_exact_check(panda: RobotModel, padding: float) -> None:
    world = CollisionWorld(panda, padding)
    world.add_objects(load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml"))
    group = panda.group()
    q_base = panda.neutral()
    checker = SphereChecker(world, group, q_base)
    rng = np.random.default_rng(7)
    Qg = rng.uniform(group.lower, group.upper, size=(400, group.dof))
    exact = world.in_collision_batch(checker.full(Qg))
    verdicts = checker.sphere_verdicts(Qg)
    assert not np.any(exact & (verdicts == kernels.CLEAR)), "a colliding state was cleared by the spheres"
    assert np.all(exact[verdicts == kernels.COLLIDES]), "the spheres reported a collision coal does not see"
    assert np.sum(verdicts != kernels.CLEAR) < 1.5 * exact.sum() + 20  # the spheres are not hopelessly loose
    assert np.array_equal(checker.valid_states(Qg), ~exact)
    assert checker.valid(Qg[~exact][:5]) and not checker.valid(Qg[exact][:1])
    # sphere centers outside the grid read the cap (they are that far from every object)
    X = checker.centers(Qg)
    assert checker.grids
    for grid in checker.grids:
        outside = ~grid.inside(X)
        assert outside.any()
        assert np.all(grid.lookup(X)[outside] == grid.top)
