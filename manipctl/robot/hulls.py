"""Convex hulls of a robot's collision meshes, computed once and kept in an on-disk cache.

Why: both collision models replace every collision mesh by its convex hull (coal's `buildConvexHull` in the
collision world; MuJoCo always collides with a mesh's hull). Loading the full meshes only to throw them away
costs seconds (the SO-101's 20 MB of STL: pinocchio 1.3 s, MuJoCo 0.6 s). So the URDF given to pinocchio and
to MuJoCo names hull meshes instead: convex solids that contain their meshes (`enclosing_hull`: at most
~0.13 mm outside the exact hulls, a few hundred vertices each), stored in the cache under the original file
name (robot.yaml's `collision_overrides` name meshes by file name).

The cache key is the mesh file's content (sha256) and this module's source, so an edited mesh gets a new
hull. When a mesh cannot be read or the cache cannot be written, the URDF keeps the original file and both
loaders take its exact hull themselves.
"""

from __future__ import annotations

import xml.etree.ElementTree as ET
from functools import lru_cache
from pathlib import Path

import numpy as np

from manipctl.cache import cache_dir, cache_key, write_atomic
from manipctl.spec.files import UnreadableFile, read_regular
from manipctl.spec.meshes import MAX_MESH_BYTES
from manipctl.spec.resources import PACKAGE_PREFIX, resolve_uri

_BINARY_STL_HEADER = 84
_BINARY_STL_RECORD = 50
_STL_RECORD = np.dtype([("normal", "<f4", (3,)), ("vertices", "<f4", (3, 3)), ("attribute", "<u2")])


def read_stl_vertices(raw: bytes) -> np.ndarray:
    """Vertices (n, 3) of a binary or ASCII STL file's triangles (repeated per triangle) [file units]."""
    if len(raw) >= _BINARY_STL_HEADER:
        count = int.from_bytes(raw[80:84], "little")
        if len(raw) == _BINARY_STL_HEADER + _BINARY_STL_RECORD * count:
            records = np.frombuffer(raw, dtype=_STL_RECORD, count=count, offset=_BINARY_STL_HEADER)
            return np.asarray(records["vertices"].reshape(-1, 3), dtype=float)
    text = raw.decode("ascii", errors="strict")
    if not text.lstrip().startswith("solid"):
        raise ValueError("neither a binary nor an ASCII STL file")
    rows = [line.split()[1:4] for line in text.splitlines() if line.strip().startswith("vertex")]
    return np.asarray(rows, dtype=float).reshape(-1, 3)


HULL_TOLERANCE = 2e-5
"""How far [m] the simplified hull may lie outside the exact one (never inside)."""


def enclosing_hull(vertices: np.ndarray, tolerance: float = HULL_TOLERANCE) -> np.ndarray:
    """Vertices of a convex polytope that contains the convex hull of `vertices` and lies within about
    `tolerance` [m] outside it, with far fewer vertices.

    Why: a tessellated CAD part's hull has thousands of nearly coplanar facets (the SO-101's 13 meshes:
    31,687 hull vertices), which every loader and collision query pays for. qhull merges facets whose
    centrums lie within `tolerance` of their neighbours' planes; each merged facet's plane is then moved
    out to the farthest hull vertex along its normal, so the result contains every original point (a
    collision model may grow, never shrink). The SO-101's hulls keep 4,461 vertices, 0.08 mm at most
    outside the exact hulls.
    """
    from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError  # type: ignore[import-untyped]

    points = np.asarray(vertices, dtype=float)
    exact = np.asarray(points[ConvexHull(points).vertices], dtype=float)
    try:
        merged = ConvexHull(exact, qhull_options=f"Qt C-{tolerance:.9f}")
    except QhullError:
        return exact
    normals = np.unique(np.round(merged.equations[:, :3], 12), axis=0)
    normals /= np.linalg.norm(normals, axis=1, keepdims=True)
    offsets = np.max(exact @ normals.T, axis=0)
    inside = exact.mean(axis=0)
    try:
        corners = HalfspaceIntersection(np.c_[normals, -offsets], inside).intersections
    except QhullError:
        return exact
    # keep the exact hull where merging would not reduce it
    return np.asarray(corners if len(corners) < len(exact) else exact, dtype=float)


def hull_stl(vertices: np.ndarray) -> bytes:
    """A binary STL of a convex hull around `vertices` (`enclosing_hull`), triangles wound outwards
    (MuJoCo computes volume and inertia from the winding)."""
    from scipy.spatial import ConvexHull

    # STL repeats each vertex per triangle; qhull copes with that faster than np.unique would remove it
    points = np.asarray(enclosing_hull(np.asarray(vertices, dtype=np.float32).astype(float)), dtype=float)
    hull = ConvexHull(points)
    tri = points[hull.simplices]  # (m, 3, 3)
    normals = hull.equations[:, :3]
    winding = np.einsum("ij,ij->i", np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]), normals)
    flip = winding < 0
    tri[flip] = tri[flip][:, ::-1]
    records = np.zeros(len(tri), dtype=_STL_RECORD)
    records["normal"] = normals
    records["vertices"] = tri
    header = b"convex hull (manipctl)".ljust(80, b" ")
    return header + len(tri).to_bytes(4, "little") + records.tobytes()


def hull_file(mesh: Path, root: Path | None = None) -> Path:
    """The cached hull of a mesh file (an STL with the same file name), computed on first use.

    Raises OSError when the mesh or the cache cannot be read / written and ValueError when the file is not
    a mesh this module reads (STL); callers then keep the original mesh.
    """
    try:
        raw = read_regular(mesh, MAX_MESH_BYTES)
    except UnreadableFile as exc:
        raise OSError(f"{mesh}: {exc.reason}") from None
    # this module's source is part of the key: a change of how hulls are made never reads an old one
    digest = cache_key(raw, __file__)
    target = (root if root is not None else cache_dir()) / "hulls" / digest / mesh.name
    if target.is_file():
        return target
    if mesh.suffix.lower() != ".stl":
        raise ValueError(f"{mesh.name}: only STL meshes are replaced by hulls")
    write_atomic(target, hull_stl(read_stl_vertices(raw)))
    return target


def collision_hull_urdf(
    urdf_path: Path, root: Path | None = None, package_roots: tuple[Path, ...] | None = None
) -> str:
    """The URDF's text with every collision mesh replaced by its cached hull (absolute paths).

    Meshes that cannot be replaced keep their original reference, resolved to an absolute path (`package://`
    URIs through `package_roots`, default `resources.package_roots()`); so do visual meshes.
    """
    stat = urdf_path.stat()
    return _hull_urdf(urdf_path.resolve(), stat.st_mtime_ns, stat.st_size,
                      (root if root is not None else cache_dir()).resolve(), package_roots)


@lru_cache(maxsize=16)
def _hull_urdf(urdf_path: Path, mtime_ns: int, size: int, root: Path, package_roots: tuple[Path, ...] | None) -> str:
    # one URDF is read by pinocchio and by every MuJoCo scene build of a run: hash its meshes once
    del mtime_ns, size  # part of the memo key only
    tree = ET.parse(urdf_path)
    for mesh in tree.getroot().iterfind("link/visual/geometry/mesh"):
        name = mesh.get("filename")
        if name and name.startswith(PACKAGE_PREFIX):
            mesh.set("filename", str(resolve_uri(name, urdf_path.parent, package_roots)))
    for mesh in tree.getroot().iterfind("link/collision/geometry/mesh"):
        name = mesh.get("filename")
        if not name:
            continue
        original = resolve_uri(name, urdf_path.parent, package_roots)
        try:
            mesh.set("filename", str(hull_file(original, root)))
        except (OSError, ValueError):
            mesh.set("filename", str(original))
    return ET.tostring(tree.getroot(), encoding="unicode")


__all__ = ["HULL_TOLERANCE", "collision_hull_urdf", "enclosing_hull", "hull_file", "hull_stl", "read_stl_vertices"]
