"""A fast validity checker with exact verdicts: spheres fitted to the robot, a distance grid of the world,
exact distances to primitive objects, compiled per-edge queries (`manipctl.planning.kernels`), and for
the pairs the spheres cannot decide, a compiled convex test (`manipctl.planning.convex`), then coal for
the ties it leaves.

Why: a per-state Python callback into pinocchio + coal costs 16-100 us, and OMPL's RRTConnect plus path
shortcutting asks for thousands of states per query. Here one compiled call walks a whole edge (forward
kinematics of the sphere centers, grid lookups, exact distances, sphere pairs: ~2 us per state). The
construction below is numpy; it lays out the arrays the kernels read.

Soundness. A state is CLEAR (collision-free for the exact hull model), COLLIDES (in collision for it) or
MAYBE (coal decides):
- Each robot geometry (convex hull, box, sphere, cylinder as a circumscribed prism) is covered by spheres:
  k-means centers split the convex shape into Voronoi cells; each cell is a convex polytope, whose
  farthest point from any center is one of its vertices (computed exactly by half-space intersection);
  a sphere of radius max |vertex - center| therefore contains the whole cell. See `fit_spheres`.
- The world's static objects are sampled on a grid of spacing h as exact signed distances (boxes,
  cylinders, spheres; other shapes by their local bounding box, which contains them). Distance is
  1-Lipschitz, so a point p whose nearest grid node holds d is at least d - h*sqrt(3)/2 from every
  object. A sphere is cleared when that bound exceeds its radius plus the padding, or else when the exact
  distance to each primitive object does.
- Self-collision pairs are cleared by sphere-sphere distances (a bounding sphere per geometry first).
- CLEAR needs every sphere cleared. COLLIDES needs an inner ball (around a sphere center that lies inside
  its shape, with the center's depth as radius: inside the shape) within the padding of an object by its
  exact distance, or of another link's inner ball, by more than PROOF_MARGIN (far above coal's tolerance).
- Along an edge, a CLEAR state's margins also cover the next states while no sphere can have moved that
  far: each joint step moves a sphere by at most |dq| times its distance from the joint's axis, bounded
  over all configurations by the chain's link lengths (`_lever_arms`). Two spheres of a self-collision
  pair approach each other only through the joints below their frames' common ancestor.
- A MAYBE state's undecided pairs go to the convex test (GJK on the hulls and primitives), whose verdict
  is coal's outside a band around the padding; the pairs within it go to coal.
So the verdict equals the exact check's; the spheres and the convex test only decide how many states
reach coal.
"""

from __future__ import annotations

import contextlib
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError  # type: ignore[import-untyped]

from manipctl.cache import cache_dir, cache_key, write_atomic
from manipctl.planning import convex, kernels
from manipctl.planning.collision import CollisionWorld, GeometryInfo
from manipctl.robot.chain import UnsupportedModel, group_chain
from manipctl.robot.model import Group

Array = np.ndarray

DEFAULT_GRID_STEP = 0.02
"""Spacing of the world distance grid [m]. On the MotionBenchMaker problems 2 cm plans as fast as 1 cm
(the exact object distances take over near contact) and builds ~5x faster."""
GRID_BOUNDING_RADIUS = 0.25
"""The world distance grid reaches far enough to clear bounding spheres up to this radius [m] with one
lookup (the Panda's largest is ~0.19 m); a larger one is tested by the exact object distances instead.
The larger reach costs construction time (~1.3x the nodes) and pays at every state (MBM: -20 %)."""
DEFAULT_SPACING = 0.75
"""Sphere cell length as a multiple of a shape's thinnest extent."""
_ROUNDING = 1e-9
"""Added to every clearance the grid must prove [m]: covers rounding in the distances and lookups."""
PROOF_MARGIN = 1e-5
"""How much deeper than the padding an inner ball must reach into an object (or another inner ball) for
the spheres alone to report a collision [m]: far above the exact check's numerical tolerance, so the
verdict is the exact check's."""
_PRISM_SIDES = 16
_MIN_CELL = 0.03




@dataclass(frozen=True)
class SphereSet:
    """Spheres in a geometry's local frame: centers (k, 3) [m] and radii (k,) [m], whose union contains the
    shape, and `inner` (k,) [m]: how deep each center lies inside the shape (the radius of the largest
    ball around it that the shape contains; -inf when the center is not inside)."""

    centers: Array
    radii: Array
    inner: Array


# --- fitting ------------------------------------------------------------------------------------------
def _min_enclosing_centers(point_sets: Sequence[Array], iterations: int = 200) -> Array:
    """Approximate centers (k, 3) of the smallest balls around each of k point sets (Badoiu-Clarkson), all
    sets at once; any center is sound because the radius is then measured from it."""
    n = max(len(p) for p in point_sets)
    # pad each set with copies of its first point: a duplicate never changes which point is farthest
    P = np.stack([np.concatenate([p, np.repeat(p[:1], n - len(p), axis=0)]) for p in point_sets])
    c = np.stack([p.mean(axis=0) for p in point_sets])
    rows = np.arange(len(P))
    for i in range(1, iterations + 1):
        far = P[rows, np.argmax(np.sum((P - c[:, None, :]) ** 2, axis=2), axis=1)]
        c = c + (far - c) / (i + 1)
    return np.asarray(c)


def _min_enclosing_center(points: Array, iterations: int = 200) -> Array:
    """`_min_enclosing_centers` of one point set."""
    return np.asarray(_min_enclosing_centers([points], iterations)[0])


def _cell_vertices(equations: Array, centers: Array, j: int) -> Array:
    """Vertices of the hull's part closest to center j (hull facets plus Voronoi bisector planes)."""
    halfspaces = [equations]
    cj = centers[j]
    for i, ci in enumerate(centers):
        if i == j:
            continue
        normal = ci - cj
        mid = 0.5 * (ci + cj)
        halfspaces.append(np.r_[normal, -normal @ mid][None, :])
    H = np.vstack(halfspaces)
    try:
        return np.asarray(HalfspaceIntersection(H, cj).intersections, dtype=float)
    except QhullError:
        # a degenerate cell (center on the hull boundary): fall back to the whole hull
        return np.empty((0, 3))


_MAX_FACETS = 400
"""Hulls with more facets are replaced by an enclosing polytope of support planes before fitting."""
_SUPPORT_DIRECTIONS = 160


def _fibonacci_directions(n: int) -> Array:
    i = np.arange(n) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(1.0 - z * z)
    phi = math.pi * (3.0 - math.sqrt(5.0)) * i
    return np.asarray(np.c_[r * np.cos(phi), r * np.sin(phi), z], dtype=float)


def _enclosing_polytope(vertices: Array, hull: ConvexHull) -> Array:
    """Vertices of a polytope that contains the hull: its support planes in fixed directions plus its own
    axis-aligned bounding planes. Cell vertices of a 10k-facet hull cost seconds; of this, milliseconds.
    Soundness is kept: the spheres cover a superset of the hull (a little larger, never smaller)."""
    V = vertices[hull.vertices]
    normals = np.vstack([_fibonacci_directions(_SUPPORT_DIRECTIONS), np.eye(3), -np.eye(3)])
    offsets = np.max(V @ normals.T, axis=0)
    halfspaces = np.c_[normals, -offsets]
    inside = V.mean(axis=0)
    return np.asarray(HalfspaceIntersection(halfspaces, inside).intersections, dtype=float)


def _depth(equations: Array, P: Array) -> Array:
    """Distance [m] of points P (k, 3) inside a convex polytope (facet equations n.x + d <= 0, n unit) to
    its boundary: the minimum over the facet planes; -inf for points not inside."""
    depth = -np.max(P @ equations[:, :3].T + equations[:, 3], axis=1)
    return np.asarray(np.where(depth > 0.0, depth, -np.inf))


def _fit(vertices: Array, spacing: float, rng: np.random.Generator) -> SphereSet:
    hull = ConvexHull(vertices)
    shape_equations = hull.equations
    if len(hull.equations) > _MAX_FACETS:
        vertices = _enclosing_polytope(vertices, hull)
        hull = ConvexHull(vertices)
    eq = hull.equations
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    pts = rng.uniform(lo, hi, size=(6000, 3))
    pts = pts[np.all(pts @ eq[:, :3].T + eq[:, 3] <= 0.0, axis=1)]
    if len(pts) < 50:
        pts = np.vstack([pts, vertices, vertices.mean(axis=0)[None]])
    # seeds: centroids of a grid over the principal axes, cells about `spacing` x the thinnest extent
    # long, so the Voronoi cells are slabs (or tiles) across the shape and their spheres stay tight
    mu = pts.mean(axis=0)
    _, _, axes = np.linalg.svd(pts - mu, full_matrices=False)
    L = (pts - mu) @ axes.T
    lo_l, ext = L.min(axis=0), np.maximum(L.max(axis=0) - L.min(axis=0), 1e-9)
    # the cell length has a floor so that tiny parts (finger pads) get one or a few spheres
    thin = max(float(ext.min()), _MIN_CELL)
    counts = [1 if e <= thin * (1 + 1e-6) else max(1, math.ceil(e / (spacing * thin))) for e in ext]
    cell = [np.clip(((L[:, a] - lo_l[a]) / ext[a] * counts[a]).astype(int), 0, counts[a] - 1) for a in range(3)]
    key = (cell[0] * counts[1] + cell[1]) * counts[2] + cell[2]
    C = np.asarray([pts[key == k].mean(axis=0) for k in np.unique(key)])
    # seeds must lie strictly inside the hull (they are the interior points of their cells)
    for j in range(len(C)):
        while np.any(eq[:, :3] @ C[j] + eq[:, 3] > -1e-7):
            C[j] = 0.8 * C[j] + 0.2 * mu
    cells = []
    for j in range(len(C)):
        verts = _cell_vertices(eq, C, j)
        cells.append(verts if len(verts) else vertices)
    centers = _min_enclosing_centers(cells)
    radii = [float(np.sqrt(np.max(np.sum((v - c) ** 2, axis=1)))) + 1e-9 for v, c in zip(cells, centers, strict=True)]
    # depth in the shape itself, not in an enclosing polytope that replaced it above
    return SphereSet(centers, np.asarray(radii), _depth(shape_equations, centers))


def fit_spheres(vertices: Array, spacing: float = DEFAULT_SPACING, seed: int = 0) -> SphereSet:
    """Spheres whose union contains the convex hull of `vertices` (shape (n, 3)) [m].

    `spacing` sets the cell length as a multiple of the shape's thinnest extent (smaller: more, tighter
    spheres). Deterministic for a given seed.
    """
    V = np.asarray(vertices, dtype=float)
    if V.ndim != 2 or V.shape[1] != 3 or len(V) < 4:
        raise ValueError("need at least 4 vertices of shape (n, 3)")
    return _fit_cached(V.tobytes(), len(V), float(spacing), int(seed))


@lru_cache(maxsize=256)
def _fit_cached(raw: bytes, n: int, spacing: float, seed: int) -> SphereSet:
    # fitting a link costs tens of milliseconds; the on-disk cache keeps fits across processes. Its key
    # holds the input, the parameters and this module's source, so a changed fit never reads an old entry.
    key = cache_key(raw + f"{n}/{spacing!r}/{seed}".encode(), __file__)
    path = cache_dir() / "spheres" / f"{key}.npy"
    try:
        packed = np.load(path, allow_pickle=False)
        if packed.ndim == 2 and packed.shape[1] == 5:
            return SphereSet(np.ascontiguousarray(packed[:, :3]), np.ascontiguousarray(packed[:, 3]),
                             np.ascontiguousarray(packed[:, 4]))
    except (OSError, ValueError):
        pass
    V = np.frombuffer(raw, dtype=float).reshape(n, 3)
    spheres = _fit(V, spacing, np.random.default_rng(seed))
    buffer = io.BytesIO()
    np.save(buffer, np.c_[spheres.centers, spheres.radii, spheres.inner], allow_pickle=False)
    with contextlib.suppress(OSError):
        write_atomic(path, buffer.getvalue())
    return spheres


def _box_vertices(half: Array) -> Array:
    signs = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)], dtype=float)
    return np.asarray(signs * half)


def _prism_vertices(radius: float, half_length: float) -> Array:
    # a regular polygon circumscribing the circle contains the cylinder
    n = _PRISM_SIDES
    r = radius / math.cos(math.pi / n)
    a = 2 * math.pi * np.arange(n) / n
    ring = np.c_[r * np.cos(a), r * np.sin(a)]
    return np.vstack([np.c_[ring, np.full(n, -half_length)], np.c_[ring, np.full(n, half_length)]])


def shape_vertices(geometry: coal.CollisionGeometry) -> Array | None:
    """Vertices whose convex hull contains the shape (None for a sphere, which is its own cover)."""
    if isinstance(geometry, coal.Sphere):
        return None
    if isinstance(geometry, coal.Box):
        return _box_vertices(np.asarray(geometry.halfSide, dtype=float))
    if isinstance(geometry, coal.Cylinder):
        return _prism_vertices(float(geometry.radius), float(geometry.halfLength))
    if isinstance(geometry, coal.Capsule):
        r, h = float(geometry.radius), float(geometry.halfLength)
        return _prism_vertices(r, h + r)
    if isinstance(geometry, coal.ConvexBase):
        return np.asarray(geometry.points(), dtype=float)
    if isinstance(geometry, coal.BVHModelBase):
        return np.asarray(geometry.vertices(), dtype=float)
    raise UnsupportedModel(f"no sphere model for {type(geometry).__name__}")


def geometry_spheres(geometry: coal.CollisionGeometry, spacing: float = DEFAULT_SPACING) -> SphereSet:
    """Conservative spheres of a coal shape in its local frame."""
    if isinstance(geometry, coal.Sphere):
        r = float(geometry.radius)
        return SphereSet(np.zeros((1, 3)), np.array([r]), np.array([r]))
    V = shape_vertices(geometry)
    assert V is not None
    spheres = fit_spheres(V, spacing)
    if isinstance(geometry, (coal.Cylinder, coal.Capsule)):
        # the fit covers a circumscribed prism: depths must be measured in the round shape itself
        depth = -shape_sdf(geometry, spheres.centers)
        return SphereSet(spheres.centers, spheres.radii, np.where(depth > 0.0, depth, -np.inf))
    return spheres


# --- exact bodies ----------------------------------------------------------------------------------------
def body_shape(geometry: coal.CollisionGeometry) -> tuple[int, list[float], Array]:
    """A coal shape as `manipctl.planning.convex` takes it: its kind, three parameters and its vertices
    (a hull's, else none); NONE for a shape without a support function there."""
    if isinstance(geometry, coal.Box):
        return convex.BOX, [float(x) for x in np.asarray(geometry.halfSide, dtype=float)], np.zeros((0, 3))
    if isinstance(geometry, coal.Sphere):
        return convex.SPHERE, [float(geometry.radius), 0.0, 0.0], np.zeros((0, 3))
    if isinstance(geometry, coal.Cylinder):
        return convex.CYLINDER, [float(geometry.radius), float(geometry.halfLength), 0.0], np.zeros((0, 3))
    if isinstance(geometry, coal.Capsule):
        return convex.CAPSULE, [float(geometry.radius), float(geometry.halfLength), 0.0], np.zeros((0, 3))
    if isinstance(geometry, coal.ConvexBase):
        # coal's GJK treats a convex shape as the solid hull of its points, whose support is the best point
        return convex.HULL, [0.0, 0.0, 0.0], np.asarray(geometry.points(), dtype=float).reshape(-1, 3)
    return convex.NONE, [0.0, 0.0, 0.0], np.zeros((0, 3))


def exact_bodies(bodies: Sequence[tuple[coal.CollisionGeometry, int, pin.SE3]], self_pairs: Sequence[tuple[int, int]],
                 padding: float) -> convex.Exact:
    """The arrays of `manipctl.planning.convex` for bodies (shape, frame, pose in that frame) and the
    self-collision pairs (two body indices each)."""
    body: list[list[int]] = []
    params: list[list[float]] = []
    poses: list[Array] = []
    vertices: list[Array] = []
    count = 0
    for geometry, frame, pose in bodies:
        kind, param, V = body_shape(geometry)
        body.append([kind, count, count + len(V), frame])
        params.append(param)
        poses.append(np.c_[np.asarray(pose.rotation, dtype=float), np.asarray(pose.translation, dtype=float)].ravel())
        vertices.append(V)
        count += len(V)
    return (np.array(body, dtype=np.int64).reshape(-1, 4),
            np.array(params, dtype=np.float64).reshape(-1, 3),
            np.ascontiguousarray(np.array(poses, dtype=np.float64).reshape(-1, 12)),
            np.ascontiguousarray(np.concatenate([np.zeros((0, 3)), *vertices]), dtype=np.float64),
            np.array(self_pairs, dtype=np.int64).reshape(-1, 2),
            np.array([padding, convex.BAND], dtype=np.float64))


# --- world distance grid --------------------------------------------------------------------------------
def _box_sdf(P: Array, half: Array) -> Array:
    q = np.abs(P) - half
    outside = np.linalg.norm(np.maximum(q, 0.0), axis=-1)
    inside = np.minimum(np.max(q, axis=-1), 0.0)
    return np.asarray(outside + inside)


def shape_sdf(geometry: coal.CollisionGeometry, P_local: Array) -> Array:
    """Signed distance [m] from points (…, 3) in the shape's frame: exact for box, sphere, cylinder and
    capsule; for other shapes the distance to their local bounding box (a lower bound)."""
    if isinstance(geometry, coal.Box):
        return _box_sdf(P_local, np.asarray(geometry.halfSide, dtype=float))
    if isinstance(geometry, coal.Sphere):
        return np.asarray(np.linalg.norm(P_local, axis=-1) - float(geometry.radius))
    if isinstance(geometry, coal.Cylinder):
        radial = np.linalg.norm(P_local[..., :2], axis=-1) - float(geometry.radius)
        axial = np.abs(P_local[..., 2]) - float(geometry.halfLength)
        q = np.stack([radial, axial], axis=-1)
        return np.asarray(np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(np.max(q, axis=-1), 0.0))
    if isinstance(geometry, coal.Capsule):
        z = np.clip(P_local[..., 2], -float(geometry.halfLength), float(geometry.halfLength))
        d = P_local.copy()
        d[..., 2] -= z
        return np.asarray(np.linalg.norm(d, axis=-1) - float(geometry.radius))
    geometry.computeLocalAABB()
    box = geometry.aabb_local
    lo, hi = np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)
    return _box_sdf(P_local - 0.5 * (lo + hi), 0.5 * (hi - lo))


def _object_row(geometry: coal.CollisionGeometry, T_base_object: pin.SE3) -> list[float]:
    """A static object as the kernels' row: kind, three parameters, rotation (row-major), translation."""
    if isinstance(geometry, coal.Box):
        head = [kernels.BOX, *np.asarray(geometry.halfSide, dtype=float)]
    elif isinstance(geometry, coal.Sphere):
        head = [kernels.SPHERE, float(geometry.radius), 0.0, 0.0]
    elif isinstance(geometry, coal.Cylinder):
        head = [kernels.CYLINDER, float(geometry.radius), float(geometry.halfLength), 0.0]
    elif isinstance(geometry, coal.Capsule):
        head = [kernels.CAPSULE, float(geometry.radius), float(geometry.halfLength), 0.0]
    else:
        head = [kernels.OTHER, 0.0, 0.0, 0.0]  # no exact distance: the grid's bound decides
    return [*head, *np.asarray(T_base_object.rotation, dtype=float).ravel(), *np.asarray(T_base_object.translation)]


def _distance_row(geometry: coal.CollisionGeometry, T_base_object: pin.SE3) -> list[float]:
    """The object row of `shape_sdf`'s distance: the shape's own, or its local bounding box's."""
    row = _object_row(geometry, T_base_object)
    if row[0] != kernels.OTHER:
        return row
    lo, hi = _local_aabb(geometry)
    center = T_base_object.act(0.5 * (lo + hi))
    return [kernels.BOX, *(0.5 * (hi - lo)), *np.asarray(T_base_object.rotation, dtype=float).ravel(), *center]


def pair_runs(pairs: Array, geom_index: Array, longest: int = 64) -> Array:
    """The self-collision pairs (P, 3: geometries a, b and their common frame) with the end of each one's
    run (see `manipctl.planning.kernels`, pair_index): the rows from it on that pair its geometry a, seen
    from its frame, with the next geometries b, b + 1, ... whose bounding spheres (`geom_index`) are
    consecutive too, at most `longest` rows (64: a run's bits fit one word); (P, 5) int64: a, b, frame,
    the run's end geometry and end row. Why: the kernels test a run's bounding spheres in one vector pass
    of contiguous loads (`kernels._pair_run`)."""
    out = np.zeros((len(pairs), 5), dtype=np.int64)
    out[:, :3] = pairs
    end = len(pairs)
    for p in range(len(pairs) - 1, -1, -1):
        a, b, frame = (int(x) for x in pairs[p])
        if not (p + 1 < end and out[p + 1, 0] == a and out[p + 1, 2] == frame and out[p + 1, 1] == b + 1
                and geom_index[b + 1, 0] == geom_index[b, 0] + 1 and out[p + 1, 4] - p <= longest):
            end = p + 1
        out[p, 3], out[p, 4] = b + (end - p), end
    return out


def _local_aabb(geometry: coal.CollisionGeometry) -> tuple[Array, Array]:
    geometry.computeLocalAABB()
    box = geometry.aabb_local
    return np.asarray(box.min_, dtype=float), np.asarray(box.max_, dtype=float)


@dataclass(frozen=True)
class DistanceGrid:
    """Lower bounds of the signed distance to a set of static objects, on a regular grid.

    Node (i, j, k) sits at `origin + step * (i, j, k)` and holds floor(min(d, cap) / unit) as uint8, with
    d the exact distance there (negative inside: 0). The grid spans the box of the objects' AABBs grown by
    `cap` (cut to the robot's reach): any point outside it is at least `cap` from every object, and a
    lookup there is clipped onto the border, whose nodes hold the cap.
    """

    origin: Array
    step: float
    unit: float
    """Distance quantum [m]: a node value v means d >= v * unit."""
    values: Array

    @property
    def slack(self) -> float:
        """How much lower the distance at a point can be than at its nearest node [m]."""
        return self.step * math.sqrt(3.0) / 2.0

    def inside(self, P: Array) -> Array:
        """Per point of P (shape (..., 3)) [m]: whether its nearest node is inside the grid."""
        u = (np.asarray(P, dtype=float).reshape(-1, 3) - self.origin) / self.step + 0.5
        return np.asarray(np.all(u >= 0.0, axis=1) & np.all(u < np.asarray(self.values.shape), axis=1))

    @property
    def top(self) -> int:
        """The value of nodes at least `cap` from every object."""
        return int(self.values.max())

    def lookup(self, P: Array) -> Array:
        """Values of the nearest nodes of points P (shape (..., 3)) [m], as uint8 (shape (k,)); points
        outside the grid read its border (the query kernels' lookup, see `manipctl.planning.kernels`)."""
        index = np.array([[*self.values.shape, 0, 0, 0]], dtype=np.int64)
        origin = np.array([[*self.origin, 1.0 / self.step]], dtype=np.float64)
        points = np.ascontiguousarray(np.asarray(P, dtype=np.float64).reshape(-1, 3))
        return np.asarray(kernels.grid_lookup(points, np.ascontiguousarray(self.values).reshape(-1), origin, index, 0))


def build_grid(objects: Sequence[tuple[coal.CollisionGeometry, pin.SE3]], cap: float, step: float,
               bounds: tuple[Array, Array]) -> DistanceGrid | None:
    """A DistanceGrid of `objects` (shape, pose in the base frame) over the box `bounds` (lo, hi) [m].

    Only nodes within `cap` [m] of an object's bounding box are computed; the rest hold the cap.
    """
    if not objects:
        return None
    boxes = []
    for geometry, T in objects:
        blo_l, bhi_l = _local_aabb(geometry)
        corners = _box_vertices(0.5 * (bhi_l - blo_l)) + 0.5 * (bhi_l + blo_l)
        world = corners @ np.asarray(T.rotation).T + np.asarray(T.translation)
        boxes.append((world.min(axis=0) - cap - step, world.max(axis=0) + cap + step))
    # the grid spans the objects' bands only (small and cache-friendly); lookups clip onto its border,
    # whose nodes are at least `cap` from every object (or lie where no sphere can reach)
    lo = np.maximum(np.min([b[0] for b in boxes], axis=0), np.asarray(bounds[0], dtype=float)) - step
    hi = np.minimum(np.max([b[1] for b in boxes], axis=0), np.asarray(bounds[1], dtype=float)) + step
    if np.any(hi <= lo):
        return None
    dims = np.ceil((hi - lo) / step).astype(int) + 2
    unit = max(cap / 250.0, 1e-4)
    top = int(np.floor(cap / unit))
    values = np.full(tuple(int(d) for d in dims), top, dtype=np.uint8)
    for (geometry, T), (blo, bhi) in zip(objects, boxes, strict=True):
        i0 = np.clip(np.floor((blo - lo) / step).astype(int), 0, dims)
        i1 = np.clip(np.ceil((bhi - lo) / step).astype(int) + 1, 0, dims)
        if np.any(i1 <= i0):
            continue
        # compiled: ~10x faster than numpy's temporaries (the grid is most of the checker's construction)
        kernels.fill_grid(values, lo, step, unit, cap, np.array([_distance_row(geometry, T)], dtype=np.float64), 0,
                          i0.astype(np.int64), i1.astype(np.int64))
    return DistanceGrid(lo, step, unit, values)


# --- the checker ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class CheckerStats:
    """Counters of one checker's work (for benchmarks)."""

    calls: int
    states: int
    """States of the checked edges and batches."""
    exact_states: int
    """States sent to coal."""
    visited_states: int
    """Edge states the kernels evaluated (the others: covered by a clear state's clearance, or after a
    certain collision)."""


class SphereChecker:
    """Checks configurations of `group` in `world` (other joints held at `q_base`), many states per call.

    Built from a snapshot of the world: rebuild it after the world changes (`is_current`).
    """

    def __init__(self, world: CollisionWorld, group: Group, q_base: Array, *,
                 grid_step: float = DEFAULT_GRID_STEP, spacing: float = DEFAULT_SPACING) -> None:
        self.world = world
        self.group = group
        self.q_base = np.asarray(q_base, dtype=float).copy()
        snap = world.snapshot()
        self._snapshot = snap
        robot = world.robot
        model = robot.model
        data = model.createData()
        pin.forwardKinematics(model, data, self.q_base)
        # joints that mimic a group joint move with it: the locked-joint model below would be wrong
        followers = [j.name for j in robot.description.joints.values() if j.mimic in group.joint_names]
        if followers:
            raise UnsupportedModel(f"mimic joints {', '.join(followers)} follow joints of group {group.name}")
        chain = group_chain(model, data, group)
        joint_ids = list(chain.joint_ids)
        ancestor = chain.ancestor
        self._slot_cols = chain.slot_cols
        self._parent_slot: list[int] = list(chain.parent_slot)
        self._C = chain.C
        self._prismatic = list(chain.prismatic)
        self._axes = chain.axes
        joint_terms, joint_links = chain.joint_terms, chain.joint_links
        # spheres of every geometry that moves with the group (robot links and attached objects)
        frames: list[list[tuple[Array, float, int, float]]] = [[] for _ in range(len(joint_ids) + 1)]
        geom_frame: dict[int, int] = {}
        geom_T: dict[int, pin.SE3] = {}
        frame_pose: dict[int, pin.SE3] = {}  # a moving geometry's pose in its frame
        moving_geoms: list[GeometryInfo] = []
        static_objects: list[GeometryInfo] = []
        for info in snap.geometries:
            f = ancestor[info.parent_joint] if info.parent_joint > 0 else -1
            T_base_geom = data.oMi[info.parent_joint] * info.placement
            T_frame_geom = data.oMi[joint_ids[f]].actInv(T_base_geom) if f >= 0 else T_base_geom
            geom_frame[info.index] = f + 1
            geom_T[info.index] = T_base_geom
            if info.is_robot or info.parent_joint > 0:
                moving_geoms.append(info)
                frame_pose[info.index] = T_frame_geom
                spheres = geometry_spheres(info.geometry, spacing)
                centers = spheres.centers @ np.asarray(T_frame_geom.rotation).T + np.asarray(T_frame_geom.translation)
                for c, r, depth in zip(centers, spheres.radii, spheres.inner, strict=True):
                    frames[f + 1].append((c, float(r), info.index, float(depth)))
            else:
                static_objects.append(info)
        self._static_objects = static_objects
        # one flat list of spheres (frame, center in it, radius): every geometry's spheres, then a bounding
        # sphere per geometry (for the self-collision pre-test)
        sphere_frame: list[int] = []
        sphere_center: list[Array] = []
        radii: list[float] = []
        depths: list[float] = []
        spheres_of: dict[int, list[int]] = {}
        for f, entries in enumerate(frames):
            for c, r, g, depth in entries:
                spheres_of.setdefault(g, []).append(len(radii))
                sphere_frame.append(f)
                sphere_center.append(c)
                radii.append(r)
                depths.append(depth)
        self._n_spheres = len(radii)
        bound_of: dict[int, int] = {}
        geom_of = {g: e for e, g in enumerate(spheres_of)}
        for g, members in spheres_of.items():
            assert members == list(range(members[0], members[-1] + 1))  # the kernels take ranges
            cs = np.asarray([sphere_center[s] for s in members])
            center = _min_enclosing_center(cs) if len(cs) > 1 else cs[0]
            bound_of[g] = len(radii)
            sphere_frame.append(sphere_frame[members[0]])
            sphere_center.append(center)
            radii.append(max(float(np.linalg.norm(sphere_center[s] - center)) + radii[s] for s in members))
            depths.append(-math.inf)  # bounding spheres prove nothing
        radius = np.asarray(radii, dtype=float)
        depth = np.asarray(depths, dtype=float)
        self._joint_reach = self._lever_arms(sphere_frame, sphere_center)
        padding = snap.padding
        # world objects: spheres grouped by the set of static objects their geometry is checked against
        reach = self._reach_bound(frames)
        # the grid's cap: every sphere's clearance below it, and the bounding spheres' up to a size
        r_max = float(np.max(radius[radius <= GRID_BOUNDING_RADIUS], initial=0.0))
        r_max = max(r_max, float(np.max(radius[:self._n_spheres], initial=0.0)))
        cap = r_max + padding + grid_step * math.sqrt(3.0) / 2.0 + grid_step
        static_index = {o.index for o in static_objects}
        against: dict[int, list[int]] = {}
        self._static_collision: list[tuple[int, int]] = []
        moving_set = {g.index for g in moving_geoms}
        pairs_self: list[tuple[int, int]] = []
        world_pair: dict[tuple[int, int], int] = {}  # (moving geometry, static object): its index in snap.pairs
        self_pair: list[int] = []  # index in snap.pairs of each pair of pairs_self
        for k, (i, j) in enumerate(snap.pairs):
            gi, gj = (i, j) if i in moving_set else (j, i)
            if gj in static_index:
                if geom_frame[gi] == 0:
                    self._static_collision.append((gi, gj))
                else:
                    against.setdefault(gi, []).append(gj)
                    world_pair[gi, gj] = k
            elif geom_frame[gi] == geom_frame[gj]:
                self._static_collision.append((gi, gj))
            else:
                pairs_self.append((gi, gj))
                self_pair.append(k)
        self._always_exact = self._constant_pairs_collide(geom_T)
        classes: dict[tuple[int, ...], list[int]] = {}
        for g, objs in against.items():
            classes.setdefault(tuple(sorted(objs)), []).append(g)
        infos = {o.index: o for o in static_objects}
        # the grids, concatenated for the kernels; each looks up the geometries of its class (bounding
        # sphere first, then the geometry's spheres). Clearances get a margin for rounding [m].
        self._grids: list[DistanceGrid] = []
        values: list[Array] = []
        grid_origin: list[list[float]] = []
        grid_index: list[list[int]] = []
        grid_geoms: list[tuple[int, int, int]] = []
        grid_geom_clear: list[tuple[float, float, float]] = []
        grid_members: list[int] = []
        member_clear: list[tuple[float, float]] = []
        member_prove: list[float] = []
        # the static objects as rows for the exact distance, and each grid's objects
        object_row = {o.index: k for k, o in enumerate(static_objects)}
        objects = np.array([_object_row(o.geometry, geom_T[o.index]) for o in static_objects],
                           dtype=np.float64).reshape(-1, 16)
        grid_objects: list[tuple[int, int, int]] = []
        class_objects: list[int] = []
        offset = 0
        for obj_ids, geoms in classes.items():
            grid = build_grid([(infos[o].geometry, geom_T[o]) for o in obj_ids], cap, grid_step,
                              (-np.full(3, reach), np.full(3, reach)))
            if grid is None:
                continue
            exact = all(objects[object_row[o], 0] != kernels.OTHER for o in obj_ids)
            grid_objects.append((len(class_objects), len(class_objects) + len(obj_ids), int(exact)))
            class_objects += [object_row[o] for o in obj_ids]
            grid_index.append([*grid.values.shape, offset, len(grid_geoms), len(grid_geoms) + len(geoms)])
            grid_origin.append([*grid.origin, 1.0 / grid.step, grid.step, grid.unit, float(grid.top)])
            for g in geoms:
                clear = float(radius[bound_of[g]]) + padding + _ROUNDING
                # a bounding sphere the grid cannot clear (beyond the cap) is not worth a lookup
                fast = clear + grid.slack if clear + grid.slack < grid.top * grid.unit else math.inf
                grid_geoms.append((geom_of[g], len(grid_members), len(grid_members) + len(spheres_of[g])))
                grid_geom_clear.append((clear if math.isfinite(fast) else math.inf, fast, clear))
                for i in spheres_of[g]:
                    grid_members.append(i)
                    c = float(radius[i]) + padding + _ROUNDING
                    member_clear.append((c, c + grid.slack))
                    # the inner ball certainly reaches within the padding of an object closer than this
                    member_prove.append(float(depth[i]) + padding - PROOF_MARGIN)
            values.append(grid.values.ravel())
            offset += grid.values.size
            self._grids.append(grid)
        geom_index = np.array([(bound_of[g], m[0], m[-1] + 1) for g, m in spheres_of.items()],
                              dtype=np.int64).reshape(-1, 3)
        self._model: tuple[Array, ...] = (
            joint_terms,
            joint_links,
            np.array(sphere_frame, dtype=np.int64),
            np.ascontiguousarray(np.asarray(sphere_center, dtype=np.float64).reshape(-1, 3)),
            # half the padding on each side: two spheres are apart when the sum exceeds their distance
            radius + 0.5 * padding + _ROUNDING,
            # and two inner balls certainly collide when closer than their sum
            depth + 0.5 * (padding - PROOF_MARGIN),
            geom_index,
            np.concatenate(values) if values else np.zeros(0, dtype=np.uint8),
            np.array(grid_origin, dtype=np.float64).reshape(-1, 7),
            np.array(grid_index, dtype=np.int64).reshape(-1, 6),
            np.array(grid_geoms, dtype=np.int64).reshape(-1, 3),
            np.array(grid_geom_clear, dtype=np.float64).reshape(-1, 3),
            np.array(grid_members, dtype=np.int64),
            np.array(member_clear, dtype=np.float64).reshape(-1, 2),
            np.array(member_prove, dtype=np.float64),
            objects,
            np.array(grid_objects, dtype=np.int64).reshape(-1, 3),
            np.array(class_objects, dtype=np.int64),
            # self-collision pairs of geometries on different frames, and the deepest common ancestor of the
            # two frames (only the joints below it move one relative to the other)
            pair_runs(np.array([(geom_of[a], geom_of[b], self._common_ancestor(geom_frame[a], geom_frame[b]))
                                for a, b in pairs_self], dtype=np.int64).reshape(-1, 3), geom_index),
        )
        """The kernels' model arrays, in their argument order (see manipctl.planning.kernels)."""
        # the pair (index in snap.pairs) of each code of an undecided pair (see kernels._verdict)
        n_objects = len(static_objects)
        self._pair_of_code = np.full(len(spheres_of) * n_objects + len(pairs_self), -1, dtype=np.int64)
        for (gi, gj), k in world_pair.items():
            self._pair_of_code[geom_of[gi] * n_objects + object_row[gj]] = k
        self._pair_of_code[len(spheres_of) * n_objects:] = self_pair
        # the convex test's bodies: the geometries in the kernels' order, then the static objects in theirs
        geometry_of = {g.index: g.geometry for g in snap.geometries}
        self._exact_model = exact_bodies(
            [(geometry_of[g], geom_frame[g], frame_pose[g]) for g in spheres_of]
            + [(o.geometry, 0, geom_T[o.index]) for o in static_objects],
            [(geom_of[a], geom_of[b]) for a, b in pairs_self], padding)
        self._q_index = np.asarray(group.q_indices, dtype=np.int64)
        self._calls = 0
        self._states = 0
        self._exact = 0
        self._visited = 0

    # --- construction helpers ---------------------------------------------------------------------------
    def _link_offset(self, k: int) -> float:
        """A bound on the distance of joint slot k's frame origin from its parent frame's origin over all
        configurations [m]: the fixed offset, plus the travel of a prismatic joint."""
        offset = float(np.linalg.norm(self._C[k][:3, 3]))
        if self._prismatic[k]:
            col = int(self._slot_cols[k])
            offset += float(max(abs(self.group.lower[col]), abs(self.group.upper[col])))
        return offset

    def _reach_bound(self, frames: list[list[tuple[Array, float, int, float]]]) -> float:
        """A half-width of a box around the base origin that contains every sphere center at any
        configuration: the chain's link offsets added up, plus the center offset."""
        dist = [0.0] * (len(self._parent_slot) + 1)  # bound on the distance of frame f's origin from the base
        for k, p in enumerate(self._parent_slot):
            dist[k + 1] = (dist[p + 1] if p >= 0 else 0.0) + self._link_offset(k)
        reach = 0.0
        for f, entries in enumerate(frames):
            for c, _, _, _ in entries:
                reach = max(reach, dist[f] + float(np.linalg.norm(c)))
        return reach + 0.02

    def _lever_arms(self, sphere_frame: list[int], sphere_center: list[Array]) -> Array:
        """Per sphere and joint: how far the sphere's center can be from the joint's axis at any
        configuration [m] (1 for a prismatic joint: its travel moves it one for one; 0 for a joint that
        does not move it), shape (S, G). A joint step dq then moves sphere s no more than
        sum_j |dq_j| * arms[s, j].

        Along the chain below a revolute joint, a point's distance from the axis is at most the distance
        of the first point fixed in the joint's own frame (a child joint's origin, or the center of a
        sphere on that frame) from the axis, which the joint's rotation keeps, plus the lengths of the
        links after it (the projection off the axis shortens no vector)."""
        G = len(self._parent_slot)
        arms = np.zeros((len(sphere_frame), G))
        frame = np.asarray(sphere_frame)
        centers = np.asarray(sphere_center, dtype=float).reshape(-1, 3)
        norm = np.linalg.norm(centers, axis=1)
        lengths = [self._link_offset(m) for m in range(G)]
        for k in range(G):
            u = self._axes[k]
            offset = list(lengths)
            if not self._prismatic[k]:
                for m in range(G):
                    if self._parent_slot[m] == k:  # fixed in joint k's frame: counts by its distance off the axis
                        t = self._C[m][:3, 3]
                        offset[m] += float(np.linalg.norm(t - (t @ u) * u) - np.linalg.norm(t))
            # bounds on the distance of each frame's origin from joint k's axis (inf: not moved by it)
            dist = np.full(G + 1, np.inf)
            dist[k + 1] = 0.0
            for m in range(k + 1, G):
                parent = self._parent_slot[m] + 1
                if math.isfinite(dist[parent]):
                    dist[m + 1] = dist[parent] + offset[m]
            moved = np.isfinite(dist[frame])
            if self._prismatic[k]:
                arms[moved, k] = 1.0
                continue
            off_axis = np.linalg.norm(centers - np.outer(centers @ u, u), axis=1)
            bound = np.where(frame == k + 1, off_axis, dist[np.where(moved, frame, 0)] + norm)
            arms[moved, k] = bound[moved]
        return np.ascontiguousarray(arms)

    def _common_ancestor(self, fa: int, fb: int) -> int:
        """The deepest frame that is frame fa or an ancestor of it, and frame fb or an ancestor of it (frames:
        0 base, k + 1 joint k; a frame's ancestors have smaller numbers)."""
        def ancestors(f: int) -> set[int]:
            out = {f}
            while f > 0:
                f = self._parent_slot[f - 1] + 1
                out.add(f)
            return out

        return max(ancestors(fa) & ancestors(fb))

    def _constant_pairs_collide(self, geom_T: dict[int, pin.SE3]) -> bool:
        """Whether a pair whose relative pose never changes (static vs static, or on one moving frame) is
        in contact: then every state goes to the exact check, which reports it."""
        if not self._static_collision:
            return False
        req = coal.CollisionRequest()
        req.security_margin = self._snapshot.padding
        geoms = {g.index: g.geometry for g in self._snapshot.geometries}
        for i, j in self._static_collision:
            res = coal.CollisionResult()
            Ti, Tj = geom_T[i], geom_T[j]
            ti = coal.Transform3s(np.asarray(Ti.rotation), np.asarray(Ti.translation))
            tj = coal.Transform3s(np.asarray(Tj.rotation), np.asarray(Tj.translation))
            if coal.collide(geoms[i], ti, geoms[j], tj, req, res):
                return True
        return False

    # --- queries --------------------------------------------------------------------------------------
    def is_current(self) -> bool:
        """False once the world changed after this checker was built."""
        return self.world.version == self._snapshot.version

    @property
    def n_spheres(self) -> int:
        return self._n_spheres

    @property
    def decides(self) -> bool:
        """Whether the spheres can decide states at all (False when a pair whose pose never changes is in
        contact: then every state goes to the exact check)."""
        return not self._always_exact

    def kernel_model(self) -> tuple[Array, tuple[Array, ...], convex.Exact]:
        """What the compiled planner (`manipctl.planning.rrtc`) takes: the lever arms, the kernels' model
        arrays and the convex test's bodies."""
        return self._joint_reach, self._model, self._exact_model

    def exact_free(self, Qg: Array, pending: Array) -> bool:
        """Whether the group configurations Qg (k, dof), states the spheres and the convex test left undecided
        (the compiled planner's, `rrtc.edge_free`), are all collision-free by coal; `pending`: their
        undecided pairs (see `kernels._verdict`), those the convex test left. It would leave them undecided
        again (the same test on the same pairs), so they go straight to coal. Any state may come here: coal's
        verdict is the exact one."""
        return len(Qg) == 0 or not self._coal_collides(self.full(Qg), pending)

    def count(self, calls: int, visited: int) -> None:
        """Add edges checked and states evaluated with `kernel_model` elsewhere (the compiled planner) to
        `stats`."""
        self._calls += calls
        self._visited += visited

    @property
    def stats(self) -> CheckerStats:
        return CheckerStats(self._calls, self._states, self._exact, self._visited)

    @property
    def grids(self) -> tuple[DistanceGrid, ...]:
        """The world distance grids (one per set of static objects that geometries are checked against)."""
        return tuple(self._grids)

    def full(self, Qg: Array) -> Array:
        """Full configurations (m, nq) for group configurations Qg (m, dof)."""
        Q = np.repeat(self.q_base[None, :], len(Qg), axis=0)
        Q[:, self.group.q_indices] = Qg
        return Q

    def centers(self, Qg: Array) -> Array:
        """Centers [m] in the base frame of every sphere, per state of Qg (m, dof): shape (m, S, 3). The
        first `n_spheres` are the geometries' spheres, the rest one bounding sphere per geometry."""
        Q = np.ascontiguousarray(np.atleast_2d(Qg), dtype=np.float64)
        return np.asarray(kernels.sphere_centers(Q, *self._model[:4]))

    def sphere_verdicts(self, Qg: Array) -> Array:
        """Per state of Qg (m, dof): kernels.CLEAR (no sphere can touch anything), MAYBE (the exact check
        must decide) or COLLIDES (an inner ball reaches into an object or another link: certain), int8."""
        return self._sphere_checks(Qg)[0]

    def undecided_pairs(self, Qg: Array) -> list[Array | None]:
        """Per state of Qg (m, dof): the pairs (indices into the world's `snapshot().pairs`) the spheres
        leave to the exact check (empty for a CLEAR or COLLIDES state), or None: all of them."""
        verdicts, pending = self._verdicts(Qg)
        return [self._pairs(p) if v == kernels.MAYBE else np.zeros(0, dtype=np.int64)
                for v, p in zip(verdicts, pending, strict=True)]

    def sphere_flags(self, Qg: Array) -> Array:
        """Per state: whether the spheres leave it to the exact check (True) or decide it (False)."""
        return np.asarray(self._verdicts(Qg)[0] == kernels.MAYBE)

    def _sphere_checks(self, Qg: Array) -> tuple[Array, Array]:
        Q = np.ascontiguousarray(np.atleast_2d(Qg), dtype=np.float64)
        verdicts, pending = kernels.state_verdicts(Q, self._model)
        return np.asarray(verdicts), np.asarray(pending)

    def _verdicts(self, Qg: Array) -> tuple[Array, Array]:
        if self._always_exact:
            m = len(np.atleast_2d(Qg))
            return (np.full(m, kernels.MAYBE, dtype=np.int8),
                    np.full((m, kernels.PENDING_PAIRS + 1), -1, dtype=np.int64))
        return self._sphere_checks(Qg)

    def _pairs(self, pending: Array) -> Array | None:
        """The pairs (indices into snap.pairs) of one state's `pending` row; None: all of them."""
        count = int(pending[0])
        return None if count < 0 else self._pair_of_code[pending[1:count + 1]]

    def _split(self, pending: Array) -> tuple[list[int], list[Array], list[int]]:
        """The rows of `pending` with their pairs known (and those pairs), and the rows with all of them."""
        some: list[int] = []
        pairs: list[Array] = []
        rest: list[int] = []
        for r, row in enumerate(pending):
            ks = self._pairs(row)
            if ks is None:
                rest.append(r)
            else:
                some.append(r)
                pairs.append(ks)
        return some, pairs, rest

    def _convex(self, Q: Array, pending: Array) -> tuple[Array, Array]:
        """The convex test's verdicts (`convex.FREE`, COLLIDES or UNDECIDED, int8 (k,)) of full configurations
        Q (k, nq) in their undecided pairs, and those pairs cut down to the ones left for coal."""
        left = np.ascontiguousarray(pending, dtype=np.int64).copy()
        Qg = np.ascontiguousarray(Q[:, self._q_index], dtype=np.float64)
        verdicts = convex.decide_states(Qg, left, self._model[0], self._model[1], len(self._model[6]),
                                        len(self._model[15]), self._exact_model)
        return np.asarray(verdicts), left

    def _coal_states(self, Q: Array, pending: Array) -> Array:
        """coal's verdicts (True: collides) of full configurations Q (k, nq) in their `pending` pairs."""
        self._exact += len(Q)
        some, pairs, rest = self._split(pending)
        out = np.zeros(len(Q), dtype=bool)
        if some:
            out[some] = self.world.pairs_in_collision(Q[some], pairs)
        if rest:
            out[rest] = self.world.in_collision_batch(Q[rest])
        return out

    def _collides(self, Q: Array, pending: Array) -> bool:
        """Exact check of full configurations Q (k, nq) in their undecided pairs: whether any collides (the
        convex test first, coal for what it leaves)."""
        verdicts, pending = self._convex(Q, pending)
        if np.any(verdicts == convex.COLLIDES):
            return True
        left = verdicts == convex.UNDECIDED
        return bool(left.any()) and self._coal_collides(Q[left], pending[left])

    def _coal_collides(self, Q: Array, pending: Array) -> bool:
        """coal's check of full configurations Q (k, nq) in their `pending` pairs: whether any collides."""
        self._exact += len(Q)
        some, pairs, rest = self._split(pending)
        if some and self.world.pairs_in_collision(Q[some], pairs, stop_at_first=True).any():
            return True
        return bool(rest) and bool(self.world.in_collision_batch(Q[rest], stop_at_first=True).any())

    def valid_edge(self, ab: Array, n: int, first: int) -> bool:
        """Whether every state ab[0] + (ab[1] - ab[0]) * j / n, j = first..n, is collision-free (exact
        verdict); ab: (2, dof) float64, C-contiguous.

        Coarse to fine (see `kernels.edge_pass`): a blocked edge is usually rejected after a sixteenth of
        the work, and without the exact check when an inner ball proves the collision. Only the states
        the spheres cannot decide go to coal.
        """
        self._calls += 1
        self._states += n - first + 1
        Q, pending, status, visited = kernels.edge_pass(ab, n, first, 0, self._always_exact, self.q_base,
                                                        self._q_index, self._joint_reach, self._model)
        self._visited += visited
        if status == kernels.COLLIDES or (len(Q) and self._collides(Q, pending)):
            return False
        if status == kernels.DONE:
            return True
        Q, pending, status, visited = kernels.edge_pass(ab, n, first, 1, self._always_exact, self.q_base,
                                                        self._q_index, self._joint_reach, self._model)
        self._visited += visited
        return not (status == kernels.COLLIDES or (len(Q) and self._collides(Q, pending)))

    def valid(self, Qg: Array) -> bool:
        """Whether every state of Qg (shape (m, dof)) is collision-free (exact verdict)."""
        Qg = np.ascontiguousarray(np.atleast_2d(Qg), dtype=np.float64)
        self._calls += 1
        self._states += len(Qg)
        verdicts, pending = self._verdicts(Qg)
        if np.any(verdicts == kernels.COLLIDES):
            return False
        maybe = verdicts == kernels.MAYBE
        return not (maybe.any() and self._collides(self.full(Qg[maybe]), pending[maybe]))

    def valid_states(self, Qg: Array) -> Array:
        """Per-state verdicts (True = collision-free), exact.

        A planning query's start and goal come here, and their fixed cost counts at the median: the
        undecided states go to the convex test as they are (group configurations; full ones only for what
        it leaves to coal), and a batch the spheres decide skips the rest (~7 of ~10 us, measured)."""
        Qg = np.ascontiguousarray(Qg if np.ndim(Qg) == 2 else np.atleast_2d(Qg), dtype=np.float64)
        verdicts, pending = self._verdicts(Qg) if self._always_exact else kernels.state_verdicts(Qg, self._model)
        out: Array = verdicts == kernels.CLEAR
        if np.count_nonzero(verdicts) == 0:
            return out
        maybe = np.flatnonzero(verdicts == kernels.MAYBE)
        if len(maybe):
            left = pending[maybe]  # a copy: the convex test cuts its rows down in place
            decided = np.asarray(convex.decide_states(Qg[maybe], left, self._model[0], self._model[1],
                                                      len(self._model[6]), len(self._model[15]), self._exact_model))
            out[maybe] = decided == convex.FREE
            rest = np.flatnonzero(decided == convex.UNDECIDED)
            if len(rest):
                out[maybe[rest]] = ~self._coal_states(self.full(Qg[maybe[rest]]), left[rest])
        return out


__all__ = [
    "DEFAULT_GRID_STEP",
    "DEFAULT_SPACING",
    "GRID_BOUNDING_RADIUS",
    "CheckerStats",
    "DistanceGrid",
    "SphereChecker",
    "SphereSet",
    "build_grid",
    "fit_spheres",
    "geometry_spheres",
    "shape_sdf",
    "shape_vertices",
]
