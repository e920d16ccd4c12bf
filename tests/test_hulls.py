"""Collision meshes as cached enclosing convex hulls (solids around the meshes, read faster); the sphere-fit cache."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from manipctl.planning import spheres
from manipctl.robot.hulls import (
    HULL_TOLERANCE,
    collision_hull_urdf,
    enclosing_hull,
    hull_file,
    hull_stl,
    read_stl_vertices,
)
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.resources import share_dirs


def _directions(n: int, rng: np.random.Generator) -> np.ndarray:
    d = rng.normal(size=(n, 3))
    return np.asarray(d / np.linalg.norm(d, axis=1, keepdims=True))


def test_hull_stl_is_closed_outward_and_contains_the_points() -> None:
    rng = np.random.default_rng(3)
    points = rng.normal(size=(500, 3)) * [0.05, 0.02, 0.01]
    tri = read_stl_vertices(hull_stl(points)).reshape(-1, 3, 3)
    normals = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    center = points.mean(axis=0)
    # outward winding: each face's normal points away from an interior point
    assert np.all(np.einsum("ij,ij->i", normals, tri[:, 0] - center) > 0)
    # closed surface: the divergence theorem gives a positive volume (MuJoCo computes it the same way)
    volume = np.einsum("ij,ij->i", tri[:, 0], np.cross(tri[:, 1], tri[:, 2])).sum() / 6.0
    assert volume > 0
    # every input point is inside (float32 rounding of the file aside)
    unit = normals / np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.einsum("ij,ij->i", unit, tri[:, 0])
    assert np.max(points @ unit.T - offsets) < 1e-6


def test_ascii_and_binary_stl_give_the_same_vertices() -> None:
    binary = hull_stl(np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1]], dtype=float))
    tri = read_stl_vertices(binary).reshape(-1, 3, 3)
    lines = ["solid t"]
    for t in tri:
        lines += ["facet normal 0 0 0", "outer loop", *(f"vertex {x} {y} {z}" for x, y, z in t), "endloop", "endfacet"]
    ascii_stl = ("\n".join([*lines, "endsolid t"]) + "\n").encode()
    np.testing.assert_array_equal(read_stl_vertices(ascii_stl), tri.reshape(-1, 3))
    with pytest.raises(ValueError, match="STL"):
        read_stl_vertices(b"not a mesh at all")


def test_enclosing_hull_contains_the_points_with_fewer_vertices() -> None:
    rng = np.random.default_rng(6)
    # a finely tessellated ellipsoid: thousands of hull vertices on a smooth surface
    d = rng.normal(size=(20000, 3))
    points = d / np.linalg.norm(d, axis=1, keepdims=True) * [0.05, 0.03, 0.02]
    E = enclosing_hull(points)
    assert len(E) < 0.5 * len(points)
    directions = _directions(500, rng)
    excess = np.max(E @ directions.T, axis=0) - np.max(points @ directions.T, axis=0)
    assert excess.min() > -1e-12 and excess.max() < 10 * HULL_TOLERANCE


def test_hull_model_has_the_same_solids_and_mesh_names_as_the_urdf() -> None:
    description = load_description("so101")
    robot = RobotModel(description)
    original = pin.buildGeomFromUrdf(robot.model, str(description.urdf_path), pin.COLLISION,
                                     package_dirs=[str(s) for s in share_dirs()])
    ours = robot.collision_model.geometryObjects
    theirs = original.geometryObjects
    assert [g.name for g in ours] == [g.name for g in theirs]
    directions = _directions(200, np.random.default_rng(0))
    counts = [0, 0]
    for a, b in zip(ours, theirs, strict=True):
        # robot.yaml names meshes by file name (collision_overrides): the hull keeps it
        assert Path(a.meshPath).name == Path(b.meshPath).name
        assert a.parentFrame == b.parentFrame
        np.testing.assert_allclose(a.placement.homogeneous, b.placement.homogeneous)
        Va = np.asarray(a.geometry.vertices(), dtype=float)
        Vb = np.asarray(b.geometry.vertices(), dtype=float)
        counts[0] += len(Va)
        counts[1] += len(Vb)
        # a convex body around the mesh, at most HULL_TOLERANCE-ish outside its exact hull: support in every
        # direction at least the mesh's, and hardly more
        excess = np.max(Va @ directions.T, axis=0) - np.max(Vb @ directions.T, axis=0)
        assert excess.min() > -1e-9
        assert excess.max() < 10 * HULL_TOLERANCE
    assert counts[0] < 0.1 * counts[1]


def test_hull_cache_is_keyed_by_content_and_optional(tmp_path: Path) -> None:
    mesh = tmp_path / "part.stl"
    mesh.write_bytes(hull_stl(np.random.default_rng(1).normal(size=(50, 3))))
    cache = tmp_path / "cache"
    first = hull_file(mesh, cache)
    assert first.name == "part.stl" and first.is_file()
    assert hull_file(mesh, cache) == first
    mesh.write_bytes(hull_stl(np.random.default_rng(2).normal(size=(50, 3))))
    second = hull_file(mesh, cache)
    assert second != first and second.name == "part.stl"
    # an unusable cache (a file where the directory should be) keeps the original meshes
    blocked = tmp_path / "blocked"
    blocked.write_text("")
    urdf = tmp_path / "r.urdf"
    urdf.write_text('<robot name="r"><link name="a"><collision><geometry><mesh filename="part.stl"/></geometry>'
                    '</collision></link></robot>')
    assert f'filename="{mesh}"' in collision_hull_urdf(urdf, blocked)
    assert f'filename="{second}"' in collision_hull_urdf(urdf, cache)


def test_sphere_fits_are_read_back_from_the_disk_cache(monkeypatch: pytest.MonkeyPatch) -> None:
    V = np.random.default_rng(4).normal(size=(80, 3)) * [0.1, 0.03, 0.02]
    spheres._fit_cached.cache_clear()
    fitted = spheres.fit_spheres(V)
    spheres._fit_cached.cache_clear()

    def no_fitting(*_: object) -> spheres.SphereSet:
        raise AssertionError("fitted again instead of reading the cache")

    monkeypatch.setattr(spheres, "_fit", no_fitting)
    cached = spheres.fit_spheres(V)
    np.testing.assert_array_equal(cached.centers, fitted.centers)
    np.testing.assert_array_equal(cached.radii, fitted.radii)
    spheres._fit_cached.cache_clear()
