"""Where `place` sets an object down (planning/placement.py) and the support found in the collision world."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest

from manipctl.planning.collision import GROUND, CollisionWorld
from manipctl.planning.placement import (
    SUPPORT_MARGIN,
    extent_below,
    place_point,
    place_targets,
    snap_top_down,
    surface_top,
    symmetry_yaws,
    tcp_place_targets,
)
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject, CylinderObject, MeshObject, SphereObject


def _box(size: tuple[float, float, float], xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
         rpy: tuple[float, float, float] | None = None) -> BoxObject:
    return BoxObject(shape="box", size=size, pose=Pose(xyz=xyz, rpy=rpy), static=True)


def _cyl(radius: float, length: float, xyz: tuple[float, float, float] = (0.0, 0.0, 0.0),
         rpy: tuple[float, float, float] | None = None) -> CylinderObject:
    return CylinderObject(shape="cylinder", radius=radius, length=length, pose=Pose(xyz=xyz, rpy=rpy), static=True)


def _rpy(r: float, p: float, y: float) -> np.ndarray:
    return np.asarray(pin.rpy.rpyToMatrix(r, p, y))


def _lowest(points: np.ndarray, R: np.ndarray) -> float:
    return float(-np.min(points @ R.T[:, 2]))


def _box_corners(size: tuple[float, float, float]) -> np.ndarray:
    return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * 0.5 * np.asarray(size)


@pytest.mark.parametrize("rpy", [(0.0, 0.0, 0.0), (math.pi / 2, 0.0, 0.0), (0.3, -0.7, 1.1), (0.0, math.pi / 4, 0.0)])
def test_extent_below_is_the_lowest_point_of_the_shape_in_any_orientation(rpy: tuple[float, float, float]) -> None:
    R = _rpy(*rpy)
    size = (0.04, 0.06, 0.12)
    assert extent_below(_box(size), R) == pytest.approx(_lowest(_box_corners(size), R), abs=1e-12)
    # a mesh counts its vertices: the same box as a point set gives the same extent
    mesh = MeshObject(shape="mesh", file="x.stl", pose=Pose(xyz=(0.0, 0.0, 0.0)), static=True)
    assert extent_below(mesh, R, _box_corners(size)) == pytest.approx(_lowest(_box_corners(size), R), abs=1e-12)
    # a cylinder: its rim, sampled finely, never reaches lower than the exact extent and comes within 0.1 mm
    angles = np.linspace(0, 2 * np.pi, 2000)
    rim = np.array([[0.03 * math.cos(a), 0.03 * math.sin(a), h] for a in angles for h in (-0.05, 0.05)])
    exact = extent_below(_cyl(0.03, 0.1), R)
    assert _lowest(rim, R) <= exact + 1e-12
    assert _lowest(rim, R) == pytest.approx(exact, abs=1e-4)
    assert extent_below(SphereObject(shape="sphere", radius=0.025, pose=Pose(xyz=(0.0, 0.0, 0.0))), R) == 0.025


def test_upright_and_lying_extents() -> None:
    assert extent_below(_box((0.04, 0.04, 0.12)), np.eye(3)) == pytest.approx(0.06)
    assert extent_below(_box((0.04, 0.04, 0.12)), _rpy(math.pi / 2, 0, 0)) == pytest.approx(0.02)
    assert extent_below(_cyl(0.03, 0.1), np.eye(3)) == pytest.approx(0.05)
    assert extent_below(_cyl(0.03, 0.1), _rpy(0, math.pi / 2, 0)) == pytest.approx(0.03)


def test_surface_top_of_rotated_boxes_cylinders_and_spheres() -> None:
    flat = _box((0.2, 0.2, 0.04), xyz=(0.5, 0.0, 0.1))
    assert surface_top(flat, pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.1])), (0.55, 0.05)) == pytest.approx(0.12)
    assert surface_top(flat, pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.1])), (0.65, 0.0)) is None
    # a box turned 45 deg about x: the top of the line through its center is the edge at half the diagonal
    R = _rpy(math.pi / 4, 0, 0)
    top = surface_top(_box((0.1, 0.1, 0.1)), pin.SE3(R, np.zeros(3)), (0.0, 0.0))
    assert top == pytest.approx(0.05 * math.sqrt(2))
    # off center, the line meets the sloped face: z = 0.05 sqrt2 - |y|
    assert surface_top(_box((0.1, 0.1, 0.1)), pin.SE3(R, np.zeros(3)), (0.0, 0.02)) == pytest.approx(
        0.05 * math.sqrt(2) - 0.02)
    upright = _cyl(0.03, 0.1)
    assert surface_top(upright, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])), (0.02, 0.0)) == pytest.approx(0.1)
    assert surface_top(upright, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.05])), (0.04, 0.0)) is None
    lying = pin.SE3(_rpy(0, math.pi / 2, 0), np.array([0.0, 0.0, 0.03]))  # axis along world x
    assert surface_top(upright, lying, (0.04, 0.0)) == pytest.approx(0.06)
    assert surface_top(upright, lying, (0.0, 0.015)) == pytest.approx(0.03 + math.sqrt(0.03**2 - 0.015**2))
    assert surface_top(upright, lying, (0.06, 0.0)) is None
    ball = SphereObject(shape="sphere", radius=0.02, pose=Pose(xyz=(0.0, 0.0, 0.0)))
    assert surface_top(ball, pin.SE3(np.eye(3), np.array([0.1, 0.0, 0.02])), (0.1, 0.0)) == pytest.approx(0.04)


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return RobotModel(load_description("panda"))


def test_support_under_finds_the_highest_surface_below_the_ceiling(panda: RobotModel) -> None:
    world = CollisionWorld(panda)
    world.add_object("table", _box((1.2, 1.2, 0.04), xyz=(0.3, 0.0, -0.02)))
    world.add_object("low_board", _box((0.3, 0.3, 0.02), xyz=(0.5, 0.3, 0.20)))
    world.add_object("high_board", _box((0.3, 0.3, 0.02), xyz=(0.5, 0.3, 0.50)))
    world.add_object("cube", _box((0.04, 0.04, 0.04), xyz=(0.5, -0.3, 0.02)))
    assert world.support_under((0.5, 0.0)).name == "table"
    assert world.support_under((0.5, 0.0)).z == pytest.approx(0.0)
    assert world.support_under((0.5, -0.3)).name == "cube"  # stacking
    assert world.support_under((0.5, -0.3)).z == pytest.approx(0.04)
    assert world.support_under((0.5, -0.3), exclude=("cube",)).name == "table"
    # shelves: the ceiling picks the board
    assert world.support_under((0.5, 0.3)).name == "high_board"
    assert world.support_under((0.5, 0.3), z_max=0.4).name == "low_board"
    assert world.support_under((0.5, 0.3), z_max=0.4).z == pytest.approx(0.21)
    assert world.support_under((0.5, 0.3), z_max=0.1).name == "table"
    # a bare geometry counts by its bounding box: a 0.1 m cube turned 45 deg about z reaches 0.0707 m out
    import coal

    turned = pin.SE3(_rpy(0.0, 0.0, math.pi / 4), np.array([0.0, 0.6, 0.3]))
    world.add_geometry("crate", coal.Box(0.1, 0.1, 0.1), turned)
    assert world.support_under((0.065, 0.6)).name == "crate"
    assert world.support_under((0.065, 0.6)).z == pytest.approx(0.35)
    assert world.support_under((0.075, 0.6)).name == "table"
    # nothing under the point: the ground
    off = world.support_under((3.0, 3.0))
    assert (off.name, off.z) == (GROUND, 0.0)
    # an attached object is not a support
    q = panda.neutral()
    world.attach("cube", "panda_hand", q)
    assert world.support_under((0.5, -0.3)).name == "table"


def test_place_point_at_and_region() -> None:
    assert place_point((0.4, 0.1, 0.06)) == ((0.4, 0.1), pytest.approx(0.06 + SUPPORT_MARGIN))
    # a region: its center's x, y; surfaces up to its top
    region = place_point(None, (0.5, 0.25, 0.02), (0.12, 0.12, 0.06))
    assert region == ((0.5, 0.25), pytest.approx(0.05 + SUPPORT_MARGIN))


def _side_grasp() -> tuple[pin.SE3, pin.SE3]:
    """A tall box standing at (0.5, -0.2) and the TCP holding it from the side (approach along world +x)."""
    T_world_obj = pin.SE3(np.eye(3), np.array([0.5, -0.2, 0.06]))
    R_tcp = _rpy(0.0, math.pi / 2, 0.0)  # TCP z (approach) along world +x
    T_world_tcp = pin.SE3(R_tcp, np.array([0.49, -0.2, 0.07]))
    return T_world_tcp.actInv(T_world_obj), T_world_obj


def test_place_targets_rest_the_object_upright_on_the_support_after_a_side_grasp() -> None:
    tall = _box((0.04, 0.04, 0.12))
    T_tcp_obj, T_picked = _side_grasp()
    targets = place_targets(tall, T_tcp_obj, T_picked.rotation, (0.45, 0.2), 0.04, clearance=0.002)
    # a square footprint: quarter turns are symmetries, the smallest first
    assert [round(t.yaw, 6) for t in targets] == [0.0, round(-math.pi / 2, 6), round(math.pi / 2, 6),
                                                  round(math.pi, 6)]
    first = targets[0]
    np.testing.assert_allclose(first.T_world_object.translation, [0.45, 0.2, 0.04 + 0.06 + 0.002], atol=1e-12)
    np.testing.assert_allclose(first.T_world_object.rotation, np.eye(3), atol=1e-12)  # as picked: upright
    # the TCP holds it there through the grasp it holds
    np.testing.assert_allclose((first.T_world_tcp * T_tcp_obj).homogeneous, first.T_world_object.homogeneous,
                               atol=1e-12)
    # still horizontal: the approach axis stays along world x (no top-down involved)
    np.testing.assert_allclose(first.T_world_tcp.rotation[:, 2], [1.0, 0.0, 0.0], atol=1e-12)
    for t in targets:  # every yaw keeps it upright and at the same place
        assert t.T_world_object.rotation[2, 2] == pytest.approx(1.0)
        np.testing.assert_allclose(t.T_world_object.translation, first.T_world_object.translation, atol=1e-12)
    explicit = place_targets(tall, T_tcp_obj, T_picked.rotation, (0.45, 0.2), 0.0, yaw=0.3)
    assert len(explicit) == 1
    assert math.atan2(explicit[0].T_world_object.rotation[1, 0], explicit[0].T_world_object.rotation[0, 0]) == (
        pytest.approx(0.3))


def test_a_grasp_a_hair_off_top_down_is_made_exactly_top_down() -> None:
    R_td = np.diag([1.0, -1.0, -1.0])
    tilted = _rpy(0.004, -0.003, 0.0) @ R_td
    snapped = snap_top_down(tilted, R_td)
    np.testing.assert_allclose(snapped[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    side = _rpy(0.0, math.pi / 2, 0.0)
    np.testing.assert_allclose(snap_top_down(side, R_td), side)
    # the object still lands at the target, on its support
    cube = _box((0.03, 0.03, 0.03))
    T_tcp_obj = pin.SE3(np.eye(3), np.array([0.0, 0.012, 0.0]))
    R_picked = tilted @ T_tcp_obj.rotation
    t = place_targets(cube, T_tcp_obj, R_picked, (0.1, 0.2), 0.0, yaw=0.0, R_top_down=R_td)[0]
    np.testing.assert_allclose(t.T_world_tcp.rotation[:, 2], [0.0, 0.0, -1.0], atol=1e-12)
    np.testing.assert_allclose(t.T_world_object.translation[:2], [0.1, 0.2], atol=1e-12)
    assert t.T_world_object.translation[2] == pytest.approx(0.015 + 0.002, abs=1e-9)
    # a TCP position given directly: the TCP is there, in the orientation that keeps the object as picked
    direct = tcp_place_targets(cube, T_tcp_obj, np.eye(3), (0.3, 0.0, 0.2), yaw=0.5)
    np.testing.assert_allclose(direct[0].T_world_tcp.translation, [0.3, 0.0, 0.2])
    assert direct[0].T_world_object.rotation[2, 2] == pytest.approx(1.0)


def test_symmetry_yaws_follow_the_shape() -> None:
    prefer = 1.2
    square = symmetry_yaws(_box((0.04, 0.04, 0.04)), np.eye(3), prefer)
    assert square[0] == pytest.approx(math.pi / 2)  # the quarter turn closest to the preference
    assert len(square) == 5 and square[-1] == pytest.approx(prefer)  # the preference itself as the last resort
    oblong = symmetry_yaws(_box((0.04, 0.08, 0.02)), np.eye(3), prefer)
    assert sorted(round(y, 6) for y in oblong[:2]) == [0.0, round(math.pi, 6)]  # half turns first
    assert len(oblong) == 5
    standing = symmetry_yaws(_cyl(0.03, 0.1), np.eye(3), prefer)
    assert standing[0] == pytest.approx(prefer)
    assert len(standing) == 9
    lying = symmetry_yaws(_cyl(0.03, 0.1), _rpy(0, math.pi / 2, 0), prefer)
    assert sorted(round(y, 6) for y in lying[:2]) == [0.0, round(math.pi, 6)]
    mesh = MeshObject(shape="mesh", file="x.stl", pose=Pose(xyz=(0.0, 0.0, 0.0)), static=True)
    assert symmetry_yaws(mesh, np.eye(3), prefer) == [0.0, pytest.approx(prefer)]
    assert symmetry_yaws(mesh, np.eye(3), 0.0) == [0.0]


def test_azimuth_turn_is_the_turn_about_the_base_from_pick_to_place() -> None:
    from manipctl.planning.placement import azimuth_turn

    assert azimuth_turn((0.0, 0.0), (0.3, 0.0), (0.0, 0.3)) == pytest.approx(math.pi / 2)
    assert azimuth_turn((0.0, 0.0), (0.0, 0.3), (0.3, 0.0)) == pytest.approx(-math.pi / 2)
    assert azimuth_turn((0.1, 0.0), (0.2, 0.1), (0.2, -0.1)) == pytest.approx(-math.pi / 2)
