"""Compiled (numba) exact verdicts for the pairs the sphere model leaves undecided: a convex-convex
distance test (GJK) on support functions, with the same answer as coal's collision check wherever the
distance is not within `BAND` of the padding.

Why: the compiled planner returned to Python for every edge with a state near contact, and coal decided
the state's undecided pairs there (~20 us a round trip, 2 round trips at the median MotionBenchMaker
problem, 20-35 at the 95th percentile). Both shapes of every pair are convex (the robot's collision meshes
are replaced by their convex hulls, scene meshes too; boxes, spheres, cylinders and capsules are convex),
so GJK decides them in compiled code and only ties go to coal.

The test. coal counts a pair as colliding when its distance minus the padding (the security margin) is
at most ~0 (`distance - security_margin <= collision_distance_threshold`, with the distance from GJK, or
EPA when the shapes overlap). GJK (Gilbert, Johnson & Keerthi 1988; Ericson, Real-Time Collision
Detection, ch. 9) runs on the Minkowski difference M = A - B of the two shapes' cores (a sphere is its
center and a capsule its segment, their radius r added back at the end, as coal does), through their
support functions. Every iteration gives two bounds of the true signed distance d:
- an upper bound: |v| - r, with v the point closest to the origin of the simplex of support points (it
  lies in M, so the cores are at most |v| apart);
- a lower bound: v.w / |v| - r, with w M's support point in direction -v (the plane through w normal to
  v has all of M on one side).
When the origin ends up inside a tetrahedron of support points, the cores overlap at least by its
distance to the tetrahedron's faces (a ball of that radius lies in M), so d <= -depth - r.
The pair is decided COLLIDES once d < padding - BAND for sure, FREE once d > padding + BAND for sure, and
left UNDECIDED (for coal) when the bounds meet inside the band, after MAX_ITERATIONS, or when the
overlap is too shallow to prove.

Why the band is exact. coal's GJK stops when its distance is within tol * (1 + distance) of the true one
(its default tolerance is 1e-6, from above: coal's distance is never below the true one), calls the
shapes in contact once they are closer than tol, and its EPA depth is within tol * (1 + |w|) of the true
penetration. For shapes of at most a few metres that is at most ~5e-6 m either way; BAND = 1e-5 m covers
it twice, and the bounds here are exact up to rounding (~1e-15 m). So outside the band coal's verdict
is this one, whatever its iterations did.

The bodies (built by `SphereChecker`): first the geometries that move with the group, in the order of
the kernels' geometries (`geom_index`), then the static objects in the order of the kernels' object rows.
The arrays, in `Exact` order:
- body (NB, 4) int64: shape kind (HULL, BOX, SPHERE, CYLINDER, CAPSULE or NONE: no support function here,
  such pairs stay undecided), first and end row of its vertices (a hull), and its frame (the kernels'
  frame numbering: 0 the base, k + 1 joint k);
- body_param (NB, 3) float64 [m]: box half sizes; sphere radius; cylinder and capsule radius, half length
  (along z);
- body_pose (NB, 12) float64: its pose in its frame (3x4, row-major);
- vertices (NV, 3) float64 [m]: the hulls' vertices in their bodies' frames;
- self_pairs (P, 2) int64: the two bodies of each self-collision pair (the kernels' pair order);
- limits (2,) float64 [m]: the padding and the band.
A pending code (see `manipctl.planning.kernels._verdict`) c < NE * NO is the pair of geometry c // NO and
object c % NO; c >= NE * NO is self-collision pair c - NE * NO.
"""

from __future__ import annotations

import math

import numpy as np

from manipctl.compiled import borrowed, chain_frames, kernel, leaf, sine_scratch

Array = np.ndarray
Exact = tuple[Array, Array, Array, Array, Array, Array]
"""The bodies' arrays (body ... limits, in the order above) as one tuple."""

HULL, BOX, SPHERE, CYLINDER, CAPSULE, NONE = 0, 1, 2, 3, 4, -1
"""Shape kinds in the first column of `body`."""
FREE, COLLIDES, UNDECIDED = 0, 1, 2
"""Pair verdicts."""
BAND = 1e-5
"""Distances closer than this to the padding [m] are left to coal (see the module docstring)."""
MAX_ITERATIONS = 64
"""GJK iterations before a pair is left to coal (the hulls here converge in ~5-15)."""
_CONVERGED = 1e-12
"""[m] When the bounds of the cores' distance are this close, more iterations cannot decide."""


@kernel
def borrowed_exact(exact: Exact) -> Exact:
    """The arrays of `exact`, each `borrowed` (see `manipctl.planning.kernels.borrowed_model`)."""
    return (borrowed(exact[0]), borrowed(exact[1]), borrowed(exact[2]), borrowed(exact[3]), borrowed(exact[4]),
            borrowed(exact[5]))


@leaf
def _place(T: Array, body: Array, body_pose: Array, i: int, P: Array, row: int) -> None:
    """P[row] (12) = pose of body i in the base frame (T: the frames' poses, see `chain_frames`)."""
    f = body[i, 3]
    for r in range(3):
        t0, t1, t2 = T[f, 4 * r], T[f, 4 * r + 1], T[f, 4 * r + 2]
        for c in range(4):
            P[row, 4 * r + c] = t0 * body_pose[i, c] + t1 * body_pose[i, 4 + c] + t2 * body_pose[i, 8 + c]
        P[row, 4 * r + 3] += T[f, 4 * r + 3]


@leaf
def _support(body: Array, body_param: Array, vertices: Array, i: int, P: Array, row: int, dx: float, dy: float,
             dz: float, out: Array, k: int) -> None:
    """out[k] = the point of body i's core (pose P[row]) farthest in direction (dx, dy, dz), base frame."""
    # the direction in the body's frame: R^T d
    lx = P[row, 0] * dx + P[row, 4] * dy + P[row, 8] * dz
    ly = P[row, 1] * dx + P[row, 5] * dy + P[row, 9] * dz
    lz = P[row, 2] * dx + P[row, 6] * dy + P[row, 10] * dz
    kind = body[i, 0]
    sx = sy = sz = 0.0
    if kind == HULL:
        best = -math.inf
        for v in range(body[i, 1], body[i, 2]):
            s = vertices[v, 0] * lx + vertices[v, 1] * ly + vertices[v, 2] * lz
            if s > best:
                best = s
                sx, sy, sz = vertices[v, 0], vertices[v, 1], vertices[v, 2]
    elif kind == BOX:
        sx = body_param[i, 0] if lx >= 0.0 else -body_param[i, 0]
        sy = body_param[i, 1] if ly >= 0.0 else -body_param[i, 1]
        sz = body_param[i, 2] if lz >= 0.0 else -body_param[i, 2]
    elif kind == CYLINDER:
        n = math.sqrt(lx * lx + ly * ly)
        if n > 0.0:
            sx = body_param[i, 0] * lx / n
            sy = body_param[i, 0] * ly / n
        sz = body_param[i, 1] if lz >= 0.0 else -body_param[i, 1]
    elif kind == CAPSULE:
        sz = body_param[i, 1] if lz >= 0.0 else -body_param[i, 1]
    # SPHERE: its center
    out[k, 0] = P[row, 0] * sx + P[row, 1] * sy + P[row, 2] * sz + P[row, 3]
    out[k, 1] = P[row, 4] * sx + P[row, 5] * sy + P[row, 6] * sz + P[row, 7]
    out[k, 2] = P[row, 8] * sx + P[row, 9] * sy + P[row, 10] * sz + P[row, 11]


@leaf
def _radius(body: Array, body_param: Array, i: int) -> float:
    """The radius around body i's core (sphere, capsule) [m], else 0."""
    kind = body[i, 0]
    return float(body_param[i, 0]) if kind in (SPHERE, CAPSULE) else 0.0


@leaf
def _dot(W: Array, i: int, j: int) -> float:
    return float(W[i, 0] * W[j, 0] + W[i, 1] * W[j, 1] + W[i, 2] * W[j, 2])


@leaf
def _keep(W: Array, n: int, a: int, b: int, c: int) -> int:
    """Reduce the simplex W to its rows a, b, c (those >= 0, in that order): the new size."""
    m = 0
    for s in (a, b, c):
        if s >= 0:
            for e in range(3):
                W[4 + m, e] = W[s, e]
            m += 1
    for r in range(m):
        for e in range(3):
            W[r, e] = W[4 + r, e]
    return m


@leaf
def _closest_segment(W: Array, a: int, b: int, v: Array) -> tuple[int, int, int]:
    """The point of segment W[a] W[b] closest to the origin into v; the rows of its smallest face."""
    ex, ey, ez = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
    den = ex * ex + ey * ey + ez * ez
    t = -(W[a, 0] * ex + W[a, 1] * ey + W[a, 2] * ez)
    if t <= 0.0 or den <= 0.0:
        v[0], v[1], v[2] = W[a, 0], W[a, 1], W[a, 2]
        return a, -1, -1
    if t >= den:
        v[0], v[1], v[2] = W[b, 0], W[b, 1], W[b, 2]
        return b, -1, -1
    t /= den
    v[0], v[1], v[2] = W[a, 0] + t * ex, W[a, 1] + t * ey, W[a, 2] + t * ez
    return a, b, -1


@leaf
def _closest_triangle(W: Array, a: int, b: int, c: int, v: Array) -> tuple[int, int, int]:
    """The point of triangle W[a] W[b] W[c] closest to the origin into v (Voronoi regions, Ericson 5.1.5);
    the rows of its smallest face."""
    abx, aby, abz = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
    acx, acy, acz = W[c, 0] - W[a, 0], W[c, 1] - W[a, 1], W[c, 2] - W[a, 2]
    d1 = -(abx * W[a, 0] + aby * W[a, 1] + abz * W[a, 2])
    d2 = -(acx * W[a, 0] + acy * W[a, 1] + acz * W[a, 2])
    if d1 <= 0.0 and d2 <= 0.0:
        v[0], v[1], v[2] = W[a, 0], W[a, 1], W[a, 2]
        return a, -1, -1
    d3 = -(abx * W[b, 0] + aby * W[b, 1] + abz * W[b, 2])
    d4 = -(acx * W[b, 0] + acy * W[b, 1] + acz * W[b, 2])
    if d3 >= 0.0 and d4 <= d3:
        v[0], v[1], v[2] = W[b, 0], W[b, 1], W[b, 2]
        return b, -1, -1
    vc = d1 * d4 - d3 * d2
    if vc <= 0.0 and d1 >= 0.0 and d3 <= 0.0:
        t = d1 / (d1 - d3)
        v[0], v[1], v[2] = W[a, 0] + t * abx, W[a, 1] + t * aby, W[a, 2] + t * abz
        return a, b, -1
    d5 = -(abx * W[c, 0] + aby * W[c, 1] + abz * W[c, 2])
    d6 = -(acx * W[c, 0] + acy * W[c, 1] + acz * W[c, 2])
    if d6 >= 0.0 and d5 <= d6:
        v[0], v[1], v[2] = W[c, 0], W[c, 1], W[c, 2]
        return c, -1, -1
    vb = d5 * d2 - d1 * d6
    if vb <= 0.0 and d2 >= 0.0 and d6 <= 0.0:
        t = d2 / (d2 - d6)
        v[0], v[1], v[2] = W[a, 0] + t * acx, W[a, 1] + t * acy, W[a, 2] + t * acz
        return a, c, -1
    va = d3 * d6 - d5 * d4
    if va <= 0.0 and d4 - d3 >= 0.0 and d5 - d6 >= 0.0:
        t = (d4 - d3) / ((d4 - d3) + (d5 - d6))
        v[0] = W[b, 0] + t * (W[c, 0] - W[b, 0])
        v[1] = W[b, 1] + t * (W[c, 1] - W[b, 1])
        v[2] = W[b, 2] + t * (W[c, 2] - W[b, 2])
        return b, c, -1
    den = va + vb + vc
    if not den > 0.0:  # degenerate (a flat or repeated triangle): its best edge
        return _closest_segment(W, a, b, v)
    s = vb / den
    t = vc / den
    v[0] = W[a, 0] + s * abx + t * acx
    v[1] = W[a, 1] + s * aby + t * acy
    v[2] = W[a, 2] + s * abz + t * acz
    return a, b, c


@leaf
def _plane_side(W: Array, a: int, b: int, c: int, d: int) -> tuple[float, float, float]:
    """For the plane through W[a], W[b], W[c]: (the origin's signed offset, W[d]'s signed offset, the
    normal's length), offsets along the unnormalized normal."""
    abx, aby, abz = W[b, 0] - W[a, 0], W[b, 1] - W[a, 1], W[b, 2] - W[a, 2]
    acx, acy, acz = W[c, 0] - W[a, 0], W[c, 1] - W[a, 1], W[c, 2] - W[a, 2]
    nx = aby * acz - abz * acy
    ny = abz * acx - abx * acz
    nz = abx * acy - aby * acx
    origin = -(nx * W[a, 0] + ny * W[a, 1] + nz * W[a, 2])
    other = nx * (W[d, 0] - W[a, 0]) + ny * (W[d, 1] - W[a, 1]) + nz * (W[d, 2] - W[a, 2])
    return origin, other, math.sqrt(nx * nx + ny * ny + nz * nz)


@leaf
def _closest_tetrahedron(W: Array, v: Array, u: Array) -> tuple[int, int, int, float]:
    """The point of tetrahedron W[0..3] closest to the origin into v (Ericson 5.1.6), the rows of its
    smallest face and, when the origin is inside (rows -1), its distance to the faces; u: scratch (3,)."""
    best = math.inf
    ra, rb, rc = -1, -1, -1
    depth = math.inf
    for f in range(4):
        a, b, c, d = (1, 2, 3, 0) if f == 0 else (0, 2, 3, 1) if f == 1 else (0, 1, 3, 2) if f == 2 else (0, 1, 2, 3)
        origin, other, norm = _plane_side(W, a, b, c, d)
        if origin * other < 0.0 or other == 0.0:
            # the origin is beyond this face (or the tetrahedron is flat): the face's closest point
            s0, s1, s2 = _closest_triangle(W, a, b, c, u)
            dist = u[0] * u[0] + u[1] * u[1] + u[2] * u[2]
            if dist < best:
                best = dist
                ra, rb, rc = s0, s1, s2
                v[0], v[1], v[2] = u[0], u[1], u[2]
            depth = -1.0
        elif depth >= 0.0:
            depth = min(depth, abs(origin) / norm) if norm > 0.0 else -1.0
    if ra < 0:
        v[0] = v[1] = v[2] = 0.0
        return -1, -1, -1, depth
    return ra, rb, rc, -1.0


@leaf
def _gjk(body: Array, body_param: Array, vertices: Array, i: int, j: int, P: Array, W: Array, v: Array,
         u: Array, padding: float, band: float) -> int:
    """FREE, COLLIDES or UNDECIDED for bodies i and j (poses P[0], P[1]) against the padding (see the
    module docstring); W (8, 3), v (3,), u (3,): scratch."""
    r = _radius(body, body_param, i) + _radius(body, body_param, j)
    lo = padding - band + r  # the cores' distance below which the pair collides for sure
    hi = padding + band + r  # and above which it is free for sure
    # the first direction: between the two bodies' origins
    dx, dy, dz = P[0, 3] - P[1, 3], P[0, 7] - P[1, 7], P[0, 11] - P[1, 11]
    if dx * dx + dy * dy + dz * dz == 0.0:
        # no axis: symmetric shapes around one point would put the origin on the simplex's boundary
        dx, dy, dz = 1.0, 0.37, 0.19
    _support(body, body_param, vertices, i, P, 0, -dx, -dy, -dz, W, 0)
    _support(body, body_param, vertices, j, P, 1, dx, dy, dz, W, 7)
    for e in range(3):
        W[0, e] -= W[7, e]
        v[e] = W[0, e]
    n = 1
    lower = -math.inf
    for _ in range(MAX_ITERATIONS):
        vv = v[0] * v[0] + v[1] * v[1] + v[2] * v[2]
        vn = math.sqrt(vv)
        if vn < lo:
            return COLLIDES
        if vn == 0.0:
            return UNDECIDED  # the origin on the simplex's boundary: touching cores
        # M's support in direction -v
        _support(body, body_param, vertices, i, P, 0, -v[0], -v[1], -v[2], W, n)
        _support(body, body_param, vertices, j, P, 1, v[0], v[1], v[2], W, 7)
        for e in range(3):
            W[n, e] -= W[7, e]
        omega = (v[0] * W[n, 0] + v[1] * W[n, 1] + v[2] * W[n, 2]) / vn
        lower = max(lower, omega)
        if lower > hi:
            return FREE
        if vn - lower <= _CONVERGED * (1.0 + vn):
            return UNDECIDED  # converged within the band
        n += 1
        if n == 2:
            s0, s1, s2 = _closest_segment(W, 0, 1, v)
            n = _keep(W, n, s0, s1, s2)
        elif n == 3:
            s0, s1, s2 = _closest_triangle(W, 0, 1, 2, v)
            n = _keep(W, n, s0, s1, s2)
        else:
            s0, s1, s2, depth = _closest_tetrahedron(W, v, u)
            if s0 < 0:
                # the origin is inside: the cores overlap by at least `depth`
                return COLLIDES if -depth < lo else UNDECIDED
            n = _keep(W, n, s0, s1, s2)
        if v[0] * v[0] + v[1] * v[1] + v[2] * v[2] >= vv:
            return UNDECIDED  # no progress (rounding): the bounds are as tight as they get
    return UNDECIDED


@leaf
def _decide_code(code: int, T: Array, body: Array, body_param: Array, body_pose: Array, vertices: Array,
                 self_pairs: Array, limits: Array, n_geoms: int, n_objects: int, P: Array, W: Array, v: Array,
                 u: Array) -> int:
    """FREE, COLLIDES or UNDECIDED for the pair of pending code `code` (see the module docstring) at the
    frame poses T."""
    if code < n_geoms * n_objects:
        i, j = code // n_objects, n_geoms + code % n_objects
    else:
        i, j = self_pairs[code - n_geoms * n_objects, 0], self_pairs[code - n_geoms * n_objects, 1]
    if body[i, 0] == NONE or body[j, 0] == NONE:
        return UNDECIDED
    _place(T, body, body_pose, i, P, 0)
    _place(T, body, body_pose, j, P, 1)
    return _gjk(body, body_param, vertices, i, j, P, W, v, u, limits[0], limits[1])


@leaf
def decide_state(q: Array, pending: Array, joint_terms: Array, joint_links: Array, T: Array, A: Array,
                 body: Array, body_param: Array, body_pose: Array, vertices: Array, self_pairs: Array,
                 limits: Array, n_geoms: int, n_objects: int, P: Array, W: Array, v: Array, u: Array) -> int:
    """The verdict of group configuration q in its undecided pairs `pending` (count, codes; see
    `kernels._verdict`): COLLIDES when one of them certainly collides, FREE when all are certainly apart,
    else UNDECIDED with `pending` cut down to the pairs left (a count of -1, every pair, stays). T, A: the
    scratch of `chain_frames` (frame poses, `sine_scratch`); P, W, v, u: `exact_scratch`."""
    count = pending[0]
    if count < 0:
        return UNDECIDED
    chain_frames(q, joint_terms, joint_links, T, A)
    left = 0
    for k in range(1, count + 1):
        c = pending[k]
        verdict = _decide_code(c, T, body, body_param, body_pose, vertices, self_pairs, limits, n_geoms, n_objects,
                               P, W, v, u)
        if verdict == COLLIDES:
            return COLLIDES
        if verdict == UNDECIDED:
            left += 1
            pending[left] = c
    pending[0] = left
    return UNDECIDED if left > 0 else FREE


@kernel
def exact_scratch() -> tuple[Array, Array, Array, Array]:
    """The scratch of `decide_state`: two poses (2, 12), the simplex (8, 3) and two points (3,)."""
    return np.empty((2, 12)), np.empty((8, 3)), np.empty(3), np.empty(3)


@kernel
def decide_states(Qg: Array, pending: Array, joint_terms: Array, joint_links: Array, n_geoms: int, n_objects: int,
                  exact: Exact) -> Array:
    """`decide_state` for each row of Qg (m, dof) and of `pending` (m, PENDING_PAIRS + 1, cut down in
    place): int8 (m,) of FREE, COLLIDES or UNDECIDED."""
    body, body_param, body_pose, vertices, self_pairs, limits = borrowed_exact(exact)
    T = np.empty((joint_terms.shape[0] + 1, 12))
    A = sine_scratch(Qg.shape[1])
    P, W, v, u = exact_scratch()
    out = np.empty(Qg.shape[0], dtype=np.int8)
    for r in range(Qg.shape[0]):
        out[r] = decide_state(Qg[r], pending[r], joint_terms, joint_links, T, A, body, body_param, body_pose,
                              vertices, self_pairs, limits, n_geoms, n_objects, P, W, v, u)
    return out


@kernel
def pair_verdict(exact: Exact, T: Array, i: int, j: int) -> int:
    """FREE, COLLIDES or UNDECIDED for bodies i and j at the frame poses T (G + 1, 12)."""
    body, body_param, body_pose, vertices, _, limits = borrowed_exact(exact)
    P, W, v, u = exact_scratch()
    if body[i, 0] == NONE or body[j, 0] == NONE:
        return UNDECIDED
    _place(T, body, body_pose, i, P, 0)
    _place(T, body, body_pose, j, P, 1)
    return _gjk(body, body_param, vertices, i, j, P, W, v, u, limits[0], limits[1])


__all__ = [
    "BAND",
    "BOX",
    "CAPSULE",
    "COLLIDES",
    "CYLINDER",
    "FREE",
    "HULL",
    "MAX_ITERATIONS",
    "NONE",
    "SPHERE",
    "UNDECIDED",
    "Exact",
    "borrowed_exact",
    "decide_state",
    "decide_states",
    "exact_scratch",
    "pair_verdict",
]
