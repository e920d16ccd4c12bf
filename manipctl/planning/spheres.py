"""A fast, conservative validity checker: spheres fitted to the robot, batched FK in numpy, a distance grid
of the world, and exact coal confirmation of every state the spheres cannot clear.

Why: a per-state Python callback into pinocchio + coal costs 16-100 us, and OMPL's RRTConnect plus path
shortcutting asks for thousands of states per query. Here one call checks a whole edge (all its states
at once) with a few dozen numpy operations.

Soundness (a state this checker calls valid is collision-free for the exact hull model):
- Each robot geometry (convex hull, box, sphere, cylinder as a circumscribed prism) is covered by spheres:
  k-means centers split the convex shape into Voronoi cells; each cell is a convex polytope, whose
  farthest point from any center is one of its vertices (computed exactly by half-space intersection);
  a sphere of radius max |vertex - center| therefore contains the whole cell. See `fit_spheres`.
- The world's static objects are sampled on a grid of spacing h as exact signed distances (boxes,
  cylinders, spheres; other shapes by their local bounding box, which contains them). Distance is
  1-Lipschitz, so a point p whose nearest grid node holds d is at least d - h*sqrt(3)/2 from every
  object. A sphere is cleared when that bound exceeds its radius plus the padding.
- Self-collision pairs are cleared by sphere-sphere distances (a bounding sphere per geometry first).
- Every state with a sphere that is not cleared is checked exactly (CollisionWorld's batched coal check).
So the verdict equals the exact check's; the spheres only decide how many states reach coal.
"""

from __future__ import annotations

import contextlib
import hashlib
import io
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
from scipy.spatial import ConvexHull, HalfspaceIntersection, QhullError  # type: ignore[import-untyped]

from manipctl.cache import cache_dir, write_atomic
from manipctl.planning.collision import CollisionWorld, GeometryInfo
from manipctl.robot.model import Group

Array = np.ndarray

DEFAULT_GRID_STEP = 0.01
"""Spacing of the world distance grid [m]."""
DEFAULT_SPACING = 0.75
"""Sphere cell length as a multiple of a shape's thinnest extent."""
_PRISM_SIDES = 16
_MIN_CELL = 0.03
_PACK = 12
_COARSE = 16


class UnsupportedModel(ValueError):
    """The robot or world has something the sphere checker cannot model (the exact checker still works)."""


@dataclass(frozen=True)
class SphereSet:
    """Spheres in a geometry's local frame: centers (k, 3) [m] and radii (k,) [m]."""

    centers: Array
    radii: Array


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


def _fit(vertices: Array, spacing: float, rng: np.random.Generator) -> SphereSet:
    hull = ConvexHull(vertices)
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
    return SphereSet(centers, np.asarray(radii))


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
    key = hashlib.sha256(raw + f"{n}/{spacing!r}/{seed}".encode() + Path(__file__).read_bytes()).hexdigest()[:32]
    path = cache_dir() / "spheres" / f"{key}.npy"
    try:
        packed = np.load(path, allow_pickle=False)
        if packed.ndim == 2 and packed.shape[1] == 4:
            return SphereSet(np.ascontiguousarray(packed[:, :3]), np.ascontiguousarray(packed[:, 3]))
    except (OSError, ValueError):
        pass
    V = np.frombuffer(raw, dtype=float).reshape(n, 3)
    spheres = _fit(V, spacing, np.random.default_rng(seed))
    buffer = io.BytesIO()
    np.save(buffer, np.c_[spheres.centers, spheres.radii], allow_pickle=False)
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
        return SphereSet(np.zeros((1, 3)), np.array([float(geometry.radius)]))
    V = shape_vertices(geometry)
    assert V is not None
    return fit_spheres(V, spacing)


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

    def inside(self, X: Array) -> Array:
        """Per point of X (shape (3, ...)): whether its nearest node is inside the grid."""
        u = (X.reshape(3, -1) - self.origin[:, None]) / self.step + 0.5
        return np.asarray(np.all(u >= 0.0, axis=0) & np.all(u < np.asarray(self.values.shape)[:, None], axis=0))

    @property
    def top(self) -> int:
        """The value of nodes at least `cap` from every object."""
        return int(self.values.max())

    def lookup(self, X: Array) -> Array:
        """Values of the nearest nodes of points X (shape (3, ...), xyz first), as uint8."""
        inv = 1.0 / self.step
        U = X * inv
        U += (0.5 - self.origin * inv).reshape((3,) + (1,) * (X.ndim - 1))
        # truncation is the floor for the non-negative coordinates inside the grid; points outside
        # (negative ones included) are clipped onto the border, which holds the cap
        idx = U.astype(np.intp)
        flat = np.ravel_multi_index((idx[0], idx[1], idx[2]), self.values.shape, mode="clip")
        return np.asarray(self.values.ravel().take(flat))

    def threshold(self, clearance: Array) -> Array:
        """Node values at or below which a sphere needing `clearance` [m] (radius + padding) is flagged."""
        return np.floor((np.asarray(clearance) + self.slack) / self.unit + 1e-9).astype(np.int16)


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
        axes = [lo[a] + step * np.arange(i0[a], i1[a]) for a in range(3)]
        P = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        P_local = (P - np.asarray(T.translation)) @ np.asarray(T.rotation)
        d = shape_sdf(geometry, P_local)
        q = np.floor(np.clip(d, 0.0, cap) / unit).astype(np.uint8)
        view = values[i0[0]:i1[0], i0[1]:i1[1], i0[2]:i1[2]]
        np.minimum(view, q, out=view)
    return DistanceGrid(lo, step, unit, values)


# --- the checker ----------------------------------------------------------------------------------------
_REVOLUTE_AXES = {"JointModelRX": (1.0, 0.0, 0.0), "JointModelRY": (0.0, 1.0, 0.0), "JointModelRZ": (0.0, 0.0, 1.0)}
_PRISMATIC_AXES = {"JointModelPX": (1.0, 0.0, 0.0), "JointModelPY": (0.0, 1.0, 0.0), "JointModelPZ": (0.0, 0.0, 1.0)}


def _joint_axis(joint: pin.JointModel) -> tuple[str, Array]:
    name = joint.shortname()
    if name in _REVOLUTE_AXES:
        return "revolute", np.asarray(_REVOLUTE_AXES[name])
    if name in _PRISMATIC_AXES:
        return "prismatic", np.asarray(_PRISMATIC_AXES[name])
    if name == "JointModelRevoluteUnaligned":
        return "revolute", np.asarray(joint.extract().axis, dtype=float)
    if name == "JointModelPrismaticUnaligned":
        return "prismatic", np.asarray(joint.extract().axis, dtype=float)
    raise UnsupportedModel(f"joint type {name} is not supported by the sphere checker")


def _skew(u: Array) -> Array:
    return np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])


@dataclass(frozen=True)
class CheckerStats:
    """Counters of one checker's work (for benchmarks)."""

    calls: int
    states: int
    exact_states: int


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
        # group joints in pinocchio (topological) order
        joint_ids = sorted(int(model.getJointId(n)) for n in group.joint_names)
        # column of Qg (group order) that drives each slot (pinocchio order)
        self._slot_cols = np.array([group.joint_names.index(model.names[j]) for j in joint_ids], dtype=int)
        slot = {j: k for k, j in enumerate(joint_ids)}
        ancestor = [-1] * model.njoints  # nearest group joint at or above each joint (slot index)
        for j in range(1, model.njoints):
            ancestor[j] = slot[j] if j in slot else ancestor[model.parents[j]]
        self._parent_slot: list[int] = []
        C, K1, K2, K3 = [], [], [], []
        for j in joint_ids:
            kind, axis = _joint_axis(model.joints[j])
            p = ancestor[model.parents[j]]
            T_ref = data.oMi[joint_ids[p]] if p >= 0 else pin.SE3.Identity()
            Cj = (T_ref.actInv(data.oMi[model.parents[j]]) * model.jointPlacements[j]).homogeneous
            k1 = np.zeros((4, 4))
            k2 = np.zeros((4, 4))
            k3 = np.zeros((4, 4))
            if kind == "revolute":
                S = _skew(axis / np.linalg.norm(axis))
                k1[:3, :3] = S
                k2[:3, :3] = S @ S
            else:
                k3[:3, 3] = axis / np.linalg.norm(axis)
            C.append(Cj)
            K1.append(Cj @ k1)
            K2.append(Cj @ k2)
            K3.append(Cj @ k3)
            self._parent_slot.append(p)
        G = len(joint_ids)
        self._C = np.asarray(C)
        self._C16 = self._C.reshape(G, 1, 16)
        self._prismatic = bool(np.any(np.asarray(K3)))
        K = [np.asarray(K1), np.asarray(K2)] + ([np.asarray(K3)] if self._prismatic else [])
        self._K = np.stack(K, axis=1).reshape(G, len(K), 16)
        self._slot_identity = bool(np.array_equal(self._slot_cols, np.arange(G)))
        # spheres of every geometry that moves with the group (robot links and attached objects)
        frames: list[list[tuple[Array, float, int]]] = [[] for _ in range(G + 1)]
        geom_frame: dict[int, int] = {}
        geom_T: dict[int, pin.SE3] = {}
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
                spheres = geometry_spheres(info.geometry, spacing)
                centers = spheres.centers @ np.asarray(T_frame_geom.rotation).T + np.asarray(T_frame_geom.translation)
                for c, r in zip(centers, spheres.radii, strict=True):
                    frames[f + 1].append((c, float(r), info.index))
            else:
                static_objects.append(info)
        self._static_objects = static_objects
        # a bounding sphere per geometry (for the self-collision pre-test), after its spheres in the frame
        bounds: dict[int, tuple[int, int]] = {}
        for f, entries in enumerate(frames):
            by_geom: dict[int, list[tuple[Array, float]]] = {}
            for c, r, g in entries:
                by_geom.setdefault(g, []).append((c, r))
            for g, members in by_geom.items():
                cs = np.asarray([m[0] for m in members])
                center = _min_enclosing_center(cs) if len(cs) > 1 else cs[0]
                bound_radius = max(float(np.linalg.norm(c - center)) + r for c, r in members)
                bounds[g] = (f, len(entries))
                entries.append((center, bound_radius, -1 - g))
        # pack the spheres into "virtual frames" of at most _PACK slots (a frame with many spheres takes
        # several), so one stacked matmul computes them all with little padding
        virtual: list[tuple[int, list[tuple[Array, float, int]]]] = []
        slot_of: dict[tuple[int, int], tuple[int, int]] = {}
        for f, entries in enumerate(frames):
            for start in range(0, len(entries), _PACK):
                for s_, _ in enumerate(entries[start:start + _PACK]):
                    slot_of[(f, start + s_)] = (len(virtual), s_)
                virtual.append((f, entries[start:start + _PACK]))
        smax = max(1, max((len(e) for _, e in virtual), default=1))
        self._frames_used = np.array([f for f, _ in virtual], dtype=np.intp)
        self._uses_base_frame = bool(np.any(self._frames_used == 0))
        self._eye = np.eye(4)
        F = len(virtual)
        Cpad = np.zeros((F, 4, smax))
        Cpad[:, 3, :] = 1.0
        radius = np.full(F * smax, -np.inf)
        owner_geom = np.full(F * smax, -1, dtype=int)
        is_bound = np.zeros(F * smax, dtype=bool)
        flat_of: dict[tuple[int, int], int] = {}
        for fi, (_, entries) in enumerate(virtual):
            for s_, (c, r, g) in enumerate(entries):
                Cpad[fi, :3, s_] = c
                radius[fi * smax + s_] = r
                owner_geom[fi * smax + s_] = g if g >= 0 else -1 - g
                is_bound[fi * smax + s_] = g < 0
        for key, (fi, s_) in slot_of.items():
            flat_of[key] = fi * smax + s_
        self._Cpad = Cpad
        self._smax = smax
        self._radius = radius
        self._n_spheres = int(np.sum(np.isfinite(radius) & ~is_bound))
        padding = snap.padding
        # world objects: spheres grouped by the set of static objects their geometry is checked against
        reach = self._reach_bound(joint_ids, frames)
        r_max = float(np.max(radius[np.isfinite(radius) & ~is_bound])) if self._n_spheres else 0.0
        self._grid_step = grid_step
        cap = r_max + padding + grid_step * math.sqrt(3.0) / 2.0 + grid_step
        static_index = {o.index for o in static_objects}
        against: dict[int, list[int]] = {}
        self._static_collision: list[tuple[int, int]] = []
        moving_set = {g.index for g in moving_geoms}
        pairs_self: list[tuple[int, int]] = []
        for i, j in snap.pairs:
            gi, gj = (i, j) if i in moving_set else (j, i)
            if gj in static_index:
                if geom_frame[gi] == 0:
                    self._static_collision.append((gi, gj))
                else:
                    against.setdefault(gi, []).append(gj)
            elif geom_frame[gi] == geom_frame[gj]:
                self._static_collision.append((gi, gj))
            else:
                pairs_self.append((gi, gj))
        self._always_exact = self._constant_pairs_collide(geom_T)
        classes: dict[tuple[int, ...], list[int]] = {}
        for g, objs in against.items():
            classes.setdefault(tuple(sorted(objs)), []).append(g)
        infos = {o.index: o for o in static_objects}
        sphere_slot = np.isfinite(radius) & ~is_bound
        self._grids: list[tuple[DistanceGrid, Array | None, Array]] = []
        for obj_ids, geoms in classes.items():
            grid = build_grid([(infos[o].geometry, geom_T[o]) for o in obj_ids], cap, grid_step,
                              (-np.full(3, reach), np.full(3, reach)))
            if grid is None:
                continue
            if len(classes) == 1:
                # every slot is looked up; slots of spheres not in the class (and padding) never flag
                thr = np.full(len(radius), -1, dtype=np.int16)
                members = np.isin(owner_geom, geoms) & sphere_slot
                thr[members] = grid.threshold(radius[members] + padding)
                self._grids.append((grid, None, thr))
            else:
                idx = np.flatnonzero(np.isin(owner_geom, geoms) & sphere_slot)
                self._grids.append((grid, idx, grid.threshold(radius[idx] + padding)))
        self._reach = reach
        # self-collision: geometry bounding spheres first, then the spheres of the flagged geometry pairs
        bound_slot = {g: flat_of[bounds[g]] for g in bounds}
        self._pair_geoms = np.array(pairs_self, dtype=int).reshape(-1, 2)
        self._bound_i = np.array([bound_slot[a] for a, _ in pairs_self], dtype=int)
        self._bound_j = np.array([bound_slot[b] for _, b in pairs_self], dtype=int)
        self._bound_thr2 = (radius[self._bound_i] + radius[self._bound_j] + padding) ** 2
        slots_of: dict[int, Array] = {
            g: np.flatnonzero((owner_geom == g) & ~is_bound & np.isfinite(radius)) for g in bounds
        }
        sp_i: list[Array] = []
        sp_j: list[Array] = []
        for a, b in pairs_self:
            ia, ib = np.meshgrid(slots_of[a], slots_of[b], indexing="ij")
            sp_i.append(ia.ravel())
            sp_j.append(ib.ravel())
        self._sp_len = np.array([len(x) for x in sp_i], dtype=np.intp)
        self._sp_start = np.concatenate([[0], np.cumsum(self._sp_len)[:-1]]).astype(np.intp)
        self._sp_i = np.concatenate(sp_i) if sp_i else np.zeros(0, dtype=np.intp)
        self._sp_j = np.concatenate(sp_j) if sp_j else np.zeros(0, dtype=np.intp)
        self._sp_thr2 = (radius[self._sp_i] + radius[self._sp_j] + padding) ** 2
        self._calls = 0
        self._states = 0
        self._exact = 0

    # --- construction helpers ---------------------------------------------------------------------------
    def _reach_bound(self, joint_ids: list[int], frames: list[list[tuple[Array, float, int]]]) -> float:
        """A half-width of a box around the base origin that contains every sphere center at any
        configuration: the chain's link offsets (plus prismatic travel) added up, plus the center offset."""
        dist = [0.0] * (len(joint_ids) + 1)  # bound on the distance of frame f's origin from the base
        for k in range(len(joint_ids)):
            p = self._parent_slot[k]
            base = dist[p + 1] if p >= 0 else 0.0
            offset = float(np.linalg.norm(self._C[k][:3, 3]))
            kind, _ = _joint_axis(self.world.robot.model.joints[joint_ids[k]])
            if kind == "prismatic":
                col = int(self._slot_cols[k])
                offset += float(max(abs(self.group.lower[col]), abs(self.group.upper[col])))
            dist[k + 1] = base + offset
        reach = 0.0
        for f, entries in enumerate(frames):
            for c, _, _ in entries:
                reach = max(reach, dist[f] + float(np.linalg.norm(c)))
        return reach + 0.02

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
    def stats(self) -> CheckerStats:
        return CheckerStats(self._calls, self._states, self._exact)

    def full(self, Qg: Array) -> Array:
        """Full configurations (m, nq) for group configurations Qg (m, dof)."""
        Q = np.repeat(self.q_base[None, :], len(Qg), axis=0)
        Q[:, self.group.q_indices] = Qg
        return Q

    def _centers(self, Qg: Array) -> Array:
        """Sphere slot centers, shape (3, m, F * smax) (xyz first), in the base frame."""
        m = len(Qg)
        # joints (and frames) lead the arrays: numpy's stacked matmul is fastest with few, larger matrices
        Qt = (Qg if self._slot_identity else Qg[:, self._slot_cols]).T
        if self._prismatic:
            feats = np.stack([np.sin(Qt), 1.0 - np.cos(Qt), Qt], axis=-1)  # (G, m, 3)
        else:
            feats = np.stack([np.sin(Qt), 1.0 - np.cos(Qt)], axis=-1)
        A = (feats @ self._K + self._C16).reshape(len(Qt), m, 4, 4)
        T = np.empty((len(Qt) + 1, m, 4, 4))
        if self._uses_base_frame:
            T[0] = self._eye
        for k, p in enumerate(self._parent_slot):
            if p < 0:
                T[k + 1] = A[k]
            else:
                np.matmul(T[p + 1], A[k], out=T[k + 1])
        Tf = T[self._frames_used, :, :3, :].reshape(len(self._frames_used), m * 3, 4)
        Y = (Tf @ self._Cpad).reshape(len(self._frames_used), m, 3, self._smax)
        return np.ascontiguousarray(Y.transpose(2, 1, 0, 3)).reshape(3, m, -1)

    def sphere_flags(self, Qg: Array) -> Array:
        """Per state: whether some sphere may touch something (True) or all are cleared (False)."""
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        X = self._centers(Qg)
        flagged = np.zeros(len(Qg), dtype=bool)
        for grid, members, thr in self._grids:
            vals = grid.lookup(X if members is None else X[:, :, members])
            flagged |= np.any(vals <= thr, axis=1)
        if len(self._bound_i):
            d = X[:, :, self._bound_i] - X[:, :, self._bound_j]
            close = np.einsum("cmp,cmp->mp", d, d) <= self._bound_thr2
            close &= ~flagged[:, None]
            if close.any():
                # every sphere pair of every (state, geometry pair) whose bounding spheres overlap
                rows, pairs = np.nonzero(close)
                lengths = self._sp_len[pairs]
                total = int(lengths.sum())
                starts = np.repeat(self._sp_start[pairs] - np.cumsum(lengths) + lengths, lengths)
                k = starts + np.arange(total)
                state = np.repeat(rows, lengths)
                dd = X[:, state, self._sp_i[k]] - X[:, state, self._sp_j[k]]
                hit = np.einsum("cn,cn->n", dd, dd) <= self._sp_thr2[k]
                flagged[state[hit]] = True
        return flagged

    def _valid_block(self, Qg: Array) -> bool:
        self._calls += 1
        self._states += len(Qg)
        flagged = np.ones(len(Qg), dtype=bool) if self._always_exact else self.sphere_flags(Qg)
        if not flagged.any():
            return True
        Q = self.full(Qg[flagged])
        self._exact += len(Q)
        return not bool(self.world.in_collision_batch(Q, stop_at_first=True).any())

    def valid(self, Qg: Array) -> bool:
        """Whether every state of Qg (shape (m, dof)) is collision-free (exact verdict).

        Long batches (an edge's states in order) are checked coarse to fine: every k-th state first, so a
        blocked edge is usually rejected after a sixteenth of the work.
        """
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        m = len(Qg)
        if m <= 2 * _COARSE:
            return self._valid_block(Qg)
        stride = -(-m // _COARSE)
        coarse = np.zeros(m, dtype=bool)
        coarse[m - 1::-stride] = True
        if not self._valid_block(Qg[coarse]):
            return False
        return self._valid_block(Qg[~coarse])

    def valid_states(self, Qg: Array) -> Array:
        """Per-state verdicts (True = collision-free), exact."""
        Qg = np.atleast_2d(np.asarray(Qg, dtype=float))
        flagged = np.ones(len(Qg), dtype=bool) if self._always_exact else self.sphere_flags(Qg)
        out = np.ones(len(Qg), dtype=bool)
        if flagged.any():
            out[flagged] = ~self.world.in_collision_batch(self.full(Qg[flagged]))
        return out


__all__ = [
    "DEFAULT_GRID_STEP",
    "DEFAULT_SPACING",
    "CheckerStats",
    "DistanceGrid",
    "SphereChecker",
    "SphereSet",
    "UnsupportedModel",
    "build_grid",
    "fit_spheres",
    "geometry_spheres",
    "shape_sdf",
    "shape_vertices",
]
