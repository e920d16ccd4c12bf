"""Compiled (numba) query kernels of the sphere checker: forward kinematics of the sphere centers, the
distance-grid test, exact distances to primitive objects, the sphere-sphere self-collision test, the
inner-ball collision proofs and the coarse-to-fine walk along an edge.

Why: the checker's numpy version spent ~50 us per edge in ~30 numpy calls whose per-call overhead
dominates for the few dozen states of an edge. A compiled walk costs ~0.8-1.0 us per evaluated state on
MotionBenchMaker edges (~1.0-1.3 us before the vectorized sines and pair test, measured back to back) and
~5 us per call. Every state gets one of three verdicts: CLEAR (no sphere can
touch anything), MAYBE (the exact check decides) or COLLIDES (certain, see `manipctl.planning.spheres`
for why each is sound).

Compiled on first use and cached on disk (numba's `cache=True`, in manipctl's cache directory, see
`manipctl.compiled.compiled_cache`), so only the first run after a change of the compiled code pays the compile (~25 s).
`nogil=True` lets threads run kernels in parallel; the kernels allocate their outputs per call and keep
no state.

The model arrays (built by `SphereChecker`, C-contiguous; S spheres, NE geometries, G joints, NG grids,
NO static objects, P pairs), in the kernels' argument order:
- joint_terms (G, 4, 12) float64: the rows 0..2 (3x4, row-major) of C, K1, K2, K3 of each joint, whose
  transform in its parent frame is A(q) = C + sin(q) K1 + (1 - cos(q)) K2 + q K3 (revolute: K3 = 0;
  prismatic: K1 = K2 = 0). Joints come in topological order.
- joint_links (G, 3) int64: the parent frame (0: the base, k + 1: joint k), the column of the group
  configuration that drives the joint, and 1 for a prismatic joint (0: revolute).
- sphere_frame (S,) int64, sphere_center (S, 3) float64 [m]: each sphere's frame and center there;
  sphere_reach (S,) float64 [m]: its radius plus half the padding (two spheres may touch when their
  centers are at most the sum of their reaches apart); sphere_prove (S,) float64 [m]: the depth of its
  center in its own shape plus half of (padding - PROOF_MARGIN), -inf when the center is not inside (two
  inner balls certainly collide when their centers are closer than the sum).
- geom_index (NE, 3) int64: a geometry's bounding sphere (which contains all its spheres) and its first
  and end sphere (a geometry's spheres are consecutive). Bounding spheres are tested first; the centers
  of a geometry's own spheres are computed only when its bounding sphere is not cleared.
- grid_values (V,) uint8: every grid's node values, concatenated, each grid in C order; a value v
  means the distance there is at least v * unit.
- grid_origin (NG, 7) float64: a grid's origin xyz [m], 1 / step [1/m], step [m], unit [m] and the cap
  value (nodes at least the cap from every object hold it).
- grid_index (NG, 6) int64: a grid's node counts xyz, its offset in grid_values, and the first and end
  row of its geometries in grid_geoms.
- grid_geoms (GG, 3) int64: a geometry looked up in the grid, and the first and end row of its spheres
  in grid_members; grid_geom_clear (GG, 3) float64 [m]: the clearance its bounding sphere needs (radius
  + padding + a rounding margin; inf: too large for the grid, no bound test), that plus the grid's slack,
  and the clearance itself.
- grid_members (GM,) int64, member_clear (GM, 2) float64 [m]: a sphere and its clearances (as above);
  member_prove (GM,) float64 [m]: an exact object distance below which the sphere's inner ball certainly
  collides (depth + padding - PROOF_MARGIN, -inf when the center is not inside its shape).
- objects (NO, 16) float64: each static object's kind (BOX, SPHERE, CYLINDER, CAPSULE or OTHER: no exact
  distance), three parameters (half sizes; radius; radius and half length), its rotation (row-major)
  and translation in the base frame; grid_objects (NG, 3) int64: the first and end row of a grid's
  objects in class_objects (NC,) int64 (rows of `objects`), and 1 when all of them have exact distances.
- pair_index (P, 5) int64: the two geometries of a self-collision pair, the deepest frame that is an
  ancestor of (or equal to) both of their frames, and the end (geometry, row) of its run: the rows from
  this one to the end pair the same geometry, seen from the same frame, with consecutive geometries whose
  bounding spheres are consecutive too (at most 64, see `manipctl.planning.spheres.pair_runs`). The
  bounding spheres of a run are tested first, in one vector pass (`_pair_run`), then, for a pair they
  leave undecided, each sphere of the first against the bounding sphere of the second, then against its
  spheres.

A sphere with center p and clearance c is cleared by a grid when v * unit - |p - n| > c for p's nearest
node n (distance is 1-Lipschitz); v * unit > c + slack (slack = step * sqrt(3) / 2 >= |p - n|) clears it
without the distance, and points outside the grid read its border, which holds the cap (see
`manipctl.planning.spheres.DistanceGrid`). A sphere the grid cannot clear is tested against the exact
distance of each object of the grid.
"""

from __future__ import annotations

import math

import numpy as np

from manipctl.compiled import borrowed, chain_frames, from_ordered_key, kernel, leaf, ordered_key, sine_scratch

Array = np.ndarray
Model = tuple[Array, ...]
"""The model arrays (joint_terms ... pair_index, in the order above) as one tuple."""

COARSE = 16
"""An edge of more than 2 * COARSE states is checked at every ceil(m / COARSE)-th state first."""

PENDING_PAIRS = 24
"""Room for the undecided pairs of a state (more: all of its pairs go to the exact check)."""
CLEAR, MAYBE, COLLIDES = 0, 1, 2
"""State verdicts: no sphere can touch anything; the exact check must decide; a collision is certain."""
DONE, CONTINUE = 0, 1
"""Edge statuses besides COLLIDES (see `edge_pass`)."""
BOX, SPHERE, CYLINDER, CAPSULE, OTHER = 0.0, 1.0, 2.0, 3.0, -1.0
"""Object kinds in the first column of the `objects` rows."""


@kernel
def borrowed_model(model: Model) -> Model:
    """The model arrays, each `borrowed` (a kernel unpacks them once; the per-state verdict takes them one
    by one, as a call with a tuple would copy it)."""
    return (borrowed(model[0]), borrowed(model[1]), borrowed(model[2]), borrowed(model[3]), borrowed(model[4]),
            borrowed(model[5]), borrowed(model[6]), borrowed(model[7]), borrowed(model[8]), borrowed(model[9]),
            borrowed(model[10]), borrowed(model[11]), borrowed(model[12]), borrowed(model[13]), borrowed(model[14]),
            borrowed(model[15]), borrowed(model[16]), borrowed(model[17]), borrowed(model[18]))


# --- helpers (compiled into the kernels that call them) ------------------------------------------------
@leaf
def _center(T: Array, sphere_frame: Array, sphere_center: Array, i: int, X: Array) -> None:
    """X[i] = center of sphere i in the base frame [m]."""
    f = sphere_frame[i]
    cx, cy, cz = sphere_center[i, 0], sphere_center[i, 1], sphere_center[i, 2]
    for r in range(3):
        X[i, r] = T[f, 4 * r] * cx + T[f, 4 * r + 1] * cy + T[f, 4 * r + 2] * cz + T[f, 4 * r + 3]


@leaf
def _geometry_centers(e: int, T: Array, sphere_frame: Array, sphere_center: Array, geom_index: Array, X: Array,
                      done: Array) -> None:
    """Centers of geometry e's spheres, once per state (done[e] marks them done)."""
    if done[e]:
        return
    done[e] = True
    for i in range(geom_index[e, 1], geom_index[e, 2]):
        _center(T, sphere_frame, sphere_center, i, X)


Grid = tuple[float, float, float, float, float, float, float, float, float, int, int, int]
"""One grid's lookup constants (`_grid`), read once a state instead of once a lookup."""


@leaf
def _grid(grid_origin: Array, grid_index: Array, g: int) -> Grid:
    """Grid g's origin xyz, 1 / step, step, unit, its last node per axis (as floats), and its node counts
    y, z and offset in grid_values. Why: read per lookup, the compiler reloads them after every store
    (it cannot tell the model arrays from the scratch), ~15 % of a lookup (measured on MBM states)."""
    return (grid_origin[g, 0], grid_origin[g, 1], grid_origin[g, 2], grid_origin[g, 3], grid_origin[g, 4],
            grid_origin[g, 5], float(grid_index[g, 0] - 1), float(grid_index[g, 1] - 1), float(grid_index[g, 2] - 1),
            grid_index[g, 1], grid_index[g, 2], grid_index[g, 3])


@leaf
def _node(u: float, top: float) -> int:
    # the nearest node along one axis (u is in node units, shifted by 0.5; top: the last node); points
    # outside the grid are clipped onto its border (branch-free: min/max, then truncation, which is the
    # floor for u >= 0)
    return int(min(max(u, 0.0), top))


@leaf
def _margin(X: Array, s: int, clear: float, fast: float, grid_values: Array, grid: Grid) -> float:
    """A lower bound of (distance to the objects of the grid `grid` (`_grid`) - `clear`) for sphere s
    (center X[s]) [m]; positive: the grid clears the sphere (`fast`: clear + the grid's slack)."""
    x, y, z = X[s, 0], X[s, 1], X[s, 2]
    ox, oy, oz, inv, step, unit, top_x, top_y, top_z, ny, nz, offset = grid
    i = _node((x - ox) * inv + 0.5, top_x)
    j = _node((y - oy) * inv + 0.5, top_y)
    k = _node((z - oz) * inv + 0.5, top_z)
    d = grid_values[offset + (i * ny + j) * nz + k] * unit
    if d > fast:
        return float(d - fast)
    if d <= clear:
        return float(d - clear)
    dx = x - (ox + step * i)
    dy = y - (oy + step * j)
    dz = z - (oz + step * k)
    return float(d - clear - math.sqrt(dx * dx + dy * dy + dz * dz))


@leaf
def _object_distance(objects: Array, o: int, x: float, y: float, z: float) -> float:
    """Signed distance [m] from the point (x, y, z) (base frame) to object row o (see the module
    docstring); nan for an object without an exact distance."""
    dx, dy, dz = x - objects[o, 13], y - objects[o, 14], z - objects[o, 15]
    # the point in the object's frame: R^T (p - t)
    px = objects[o, 4] * dx + objects[o, 7] * dy + objects[o, 10] * dz
    py = objects[o, 5] * dx + objects[o, 8] * dy + objects[o, 11] * dz
    pz = objects[o, 6] * dx + objects[o, 9] * dy + objects[o, 12] * dz
    kind = objects[o, 0]
    if kind == BOX:
        qx, qy, qz = abs(px) - objects[o, 1], abs(py) - objects[o, 2], abs(pz) - objects[o, 3]
        ox, oy, oz = max(qx, 0.0), max(qy, 0.0), max(qz, 0.0)
        return float(math.sqrt(ox * ox + oy * oy + oz * oz) + min(max(qx, max(qy, qz)), 0.0))
    if kind == SPHERE:
        return float(math.sqrt(px * px + py * py + pz * pz) - objects[o, 1])
    if kind == CYLINDER:
        a = math.sqrt(px * px + py * py) - objects[o, 1]
        b = abs(pz) - objects[o, 2]
        oa, ob = max(a, 0.0), max(b, 0.0)
        return float(math.sqrt(oa * oa + ob * ob) + min(max(a, b), 0.0))
    if kind == CAPSULE:
        h = objects[o, 2]
        zc = pz - min(max(pz, -h), h)
        return float(math.sqrt(px * px + py * py + zc * zc) - objects[o, 1])
    return math.nan


@leaf
def _exact_margin(X: Array, s: int, g: int, clear: float, objects: Array, grid_objects: Array,
                  class_objects: Array) -> float:
    """min over grid g's objects of (exact distance - clear) for sphere s [m] (all of them have one)."""
    m = math.inf
    for r in range(grid_objects[g, 0], grid_objects[g, 1]):
        m = min(m, _object_distance(objects, class_objects[r], X[s, 0], X[s, 1], X[s, 2]) - clear)
    return m


@leaf
def _apart(X: Array, i: int, j: int, sphere_reach: Array, motion: Array, frame: int, clearance: Array) -> bool:
    """Whether spheres i and j (of a self-collision pair) are farther apart than their reaches; if so,
    clearance[0] is lowered to the steps it takes them to close the gap. `frame`: a common ancestor of
    their frames. Seen from it, each moves only through the joints below it (the ones above move both
    rigidly, which keeps their distance), so their distance shrinks by at most motion[frame, i] +
    motion[frame, j] a step (see `_edge_motion`).

    Squared distances first: the square root is taken only for a pair close enough to lower the
    clearance (gap < clearance * motion); most pairs of a state are farther. Comparing squares instead
    of distances moves the decision by a rounding error (~1e-16 relative), far inside the reaches'
    rounding margin (`spheres._ROUNDING`, 1e-9 m a sphere), so both stay sound."""
    dx = X[i, 0] - X[j, 0]
    dy = X[i, 1] - X[j, 1]
    dz = X[i, 2] - X[j, 2]
    d2 = dx * dx + dy * dy + dz * dz
    reach = sphere_reach[i] + sphere_reach[j]
    if not d2 > reach * reach:
        return False
    motion_ij = motion[frame, i] + motion[frame, j]
    far = reach + clearance[0] * motion_ij  # inf * 0 (a pair that does not move) is nan: no bound
    if d2 < far * far:
        clearance[0] = min(clearance[0], _steps(math.sqrt(d2) - reach, motion_ij))
    return True


@leaf
def _steps(margin: float, motion: float) -> float:
    """How many edge steps of `motion` [m] fit in `margin` [m] (inf for a sphere that does not move)."""
    return margin / motion if motion > 0.0 else math.inf


@leaf
def _note(pending: Array, code: int) -> None:
    """Add pair `code` to the state's undecided pairs (pending[0] of them in pending[1:]); -1 in
    pending[0]: too many, every pair is undecided."""
    count = pending[0]
    if count < 0:
        return
    for k in range(1, count + 1):
        if pending[k] == code:
            return
    if count + 1 >= pending.shape[0]:
        pending[0] = -1
        return
    pending[count + 1] = code
    pending[0] = count + 1


@leaf
def _refine(X: Array, s: int, g: int, clear: float, prove: float, objects: Array, grid_objects: Array,
            class_objects: Array, clearance: Array, motion: Array, code: int, pending: Array) -> int:
    """Sphere s, not cleared by grid g, against the exact distance of each of the grid's objects:
    COLLIDES when its inner ball is within the padding of one (`prove`: inner depth + padding - margin),
    else CLEAR when it keeps `clear` from all of them (clearance[0] lowered to its smallest margin, in
    steps of motion[0, s]), else MAYBE, with the pairs it cannot decide noted in `pending` (codes: `code`
    + the object's row)."""
    out = CLEAR
    # the center, the motion and the clearance in locals: kept in memory, every store to `pending` or
    # `clearance` would reload them, and the clearance would chain each object's minimum through memory
    x, y, z = X[s, 0], X[s, 1], X[s, 2]
    per_step = motion[0, s]
    steps = clearance[0]
    for r in range(grid_objects[g, 0], grid_objects[g, 1]):
        o = class_objects[r]
        d = _object_distance(objects, o, x, y, z)
        if d < prove:
            clearance[0] = steps
            return COLLIDES
        if d > clear:
            steps = min(steps, _steps(d - clear, per_step))
        else:  # within reach, or no exact distance (nan)
            out = MAYBE
            _note(pending, code + o)
    clearance[0] = steps
    return out


@leaf
def _overlap(X: Array, i: int, j: int, sphere_prove: Array) -> bool:
    """Whether the inner balls of spheres i and j are certainly within the padding of each other
    (sphere_prove: inner depth plus half of padding - margin; -inf for a center outside its shape)."""
    r = sphere_prove[i] + sphere_prove[j]
    if not r > 0.0:
        return False
    dx = X[i, 0] - X[j, 0]
    dy = X[i, 1] - X[j, 1]
    dz = X[i, 2] - X[j, 2]
    return bool(dx * dx + dy * dy + dz * dz < r * r)


@leaf
def _gap2(xi: float, yi: float, zi: float, xs: Array, ys: Array, zs: Array, k: int) -> float:
    """The squared distance from (xi, yi, zi) to the k-th of the points by coordinate xs, ys, zs [m^2]."""
    dx = xi - xs[k]
    dy = yi - ys[k]
    dz = zi - zs[k]
    return float(dx * dx + dy * dy + dz * dz)


@leaf
def _pair_run(X: Array, bounds: Array, motion: Array, sphere_reach: Array, geom_index: Array, a: int, b0: int,
              b1: int, frame: int, clearance: float) -> tuple[np.uint64, float]:
    """The bounding-sphere level of a run of pairs (geometry a against the consecutive geometries
    b0..b1 - 1, see `pair_index`) in one branch-free pass: a bit mask of the pairs whose bounding spheres
    are not apart (bit b - b0; their spheres decide, `_pair_spheres`), and the fewest steps (`_apart`) of
    the pairs that are apart and close enough to lower `clearance`.

    Why: the 44 Panda pairs a state one by one cost ~200 ns a state, while ~0.4 of them need their
    spheres. With the bounding centers by coordinate in `bounds` (3, NE) and a run's reaches and motions
    consecutive, the loads are contiguous and the compiler runs 8 pairs a step in vector registers (square
    roots, divisions and an integer minimum, `ordered_key`); gathered from X, the same pass cost more than
    the scalar loop.

    The same bound as `_apart` pair by pair: the minimum of each pair's steps, each computed as there, over
    the pairs whose gap is below `clearance` steps. `_apart` compares a pair with the clearance lowered by
    the pairs before it instead; a pair it skips is at least that many steps apart (up to the rounding of
    a square), so it cannot set the minimum. Either way the clearance is a lower bound of each pair's steps."""
    i, s0 = geom_index[a, 0], geom_index[b0, 0]
    n = b1 - b0
    # slices: indices from 0 are known not to be negative, so the loads are contiguous (not gathers)
    xs, ys, zs = bounds[0, b0:b1], bounds[1, b0:b1], bounds[2, b0:b1]
    reaches, motions = sphere_reach[s0:s0 + n], motion[frame, s0:s0 + n]
    xi, yi, zi, reach_i, motion_i = X[i, 0], X[i, 1], X[i, 2], sphere_reach[i], motion[frame, i]
    # first the masks alone (no square root, no division): in the bisection of `rrtc._edge_free` the cap
    # is a few steps, and often no pair of the run is close enough to lower it
    near = np.uint64(0)
    close = np.uint64(0)
    for k in range(n):
        d2 = _gap2(xi, yi, zi, xs, ys, zs, k)
        reach = reach_i + reaches[k]
        far = reach + clearance * (motion_i + motions[k])
        apart = d2 > reach * reach
        close |= np.uint64(apart & (d2 < far * far)) << np.uint64(k)
        near |= np.uint64(not apart) << np.uint64(k)
    if close == 0:
        return near, math.inf
    low = ordered_key(math.inf)
    for k in range(n):
        d2 = _gap2(xi, yi, zi, xs, ys, zs, k)
        reach = reach_i + reaches[k]
        motion_ij = motion_i + motions[k]
        far = reach + clearance * motion_ij
        moving = motion_ij > 0.0
        steps = (math.sqrt(d2) - reach) / (motion_ij if moving else 1.0)
        apart = d2 > reach * reach
        key = ordered_key(steps) if apart & moving & (d2 < far * far) else ordered_key(math.inf)
        low = min(low, key)
    return near, from_ordered_key(low)


@leaf
def _pair_spheres(p: int, T: Array, X: Array, done: Array, clearance: Array, motion: Array, sphere_frame: Array,
                  sphere_center: Array, sphere_reach: Array, sphere_prove: Array, geom_index: Array,
                  pair_index: Array, n_objects: int, pending: Array) -> int:
    """Self-collision pair p, whose bounding spheres are not apart, by its spheres: each sphere of the first
    geometry against the bounding sphere of the second, then against its spheres (clearance[0] lowered as
    in `_apart`). COLLIDES when two inner balls overlap, MAYBE (the pair noted in `pending`) when two
    spheres are not apart, else CLEAR."""
    a, b, frame = pair_index[p, 0], pair_index[p, 1], pair_index[p, 2]
    bb = geom_index[b, 0]
    out = CLEAR
    _geometry_centers(a, T, sphere_frame, sphere_center, geom_index, X, done)
    for i in range(geom_index[a, 1], geom_index[a, 2]):
        if _apart(X, i, bb, sphere_reach, motion, frame, clearance):
            continue
        _geometry_centers(b, T, sphere_frame, sphere_center, geom_index, X, done)
        for j in range(geom_index[b, 1], geom_index[b, 2]):
            if _apart(X, i, j, sphere_reach, motion, frame, clearance):
                continue
            if _overlap(X, i, j, sphere_prove):
                return COLLIDES
            out = MAYBE
            _note(pending, geom_index.shape[0] * n_objects + p)
    return out


@leaf
def _verdict(q: Array, T: Array, A: Array, X: Array, done: Array, clearance: Array, motion: Array,
             joint_terms: Array, joint_links: Array, sphere_frame: Array, sphere_center: Array, sphere_reach: Array,
             sphere_prove: Array, geom_index: Array, grid_values: Array, grid_origin: Array, grid_index: Array,
             grid_geoms: Array, grid_geom_clear: Array, grid_members: Array, member_clear: Array,
             member_prove: Array, objects: Array, grid_objects: Array, class_objects: Array,
             pair_index: Array, want_clearance: bool, pending: Array, deferred: Array) -> int:
    """CLEAR, MAYBE or COLLIDES for the state q; for CLEAR, clearance[0] is lowered from its value on entry
    (the cap: a count of steps at and above which the caller's coverage is the same, e.g. inf) to a lower
    bound of how many edge steps it takes any sphere to touch an object or a sphere of another link: its
    margin [m] over its motion per step (`motion` [m], per frame and sphere, see `_edge_motion`; for two
    spheres of a self-collision pair, see `_apart`). Nothing is made tight above the cap: a walk covers
    at most the whole edge, so a cap of its states + 1 spares exact distances and square roots that could
    not change what a clear state covers (measured on MBM edges: 1095 -> 1040 ns a state). Without
    `want_clearance` clearance[0] is not computed (0). The model arrays are described in the module docstring; T, A, X,
    done, deferred are scratch (frame poses (G + 1, 12), the sines of `chain_frames`, sphere centers and
    then the geometries' bounding centers by coordinate (S + NE, 3), centers done per geometry (NE,), the
    spheres whose margins are made tight at the end (GG + GM, 2)).
    Arrays are passed one by one, not in tuples: unpacking a tuple of arrays per state costs reference
    counting of each. Inlined into its callers (the walks of `edge_pass`, `rrtc._edge_free`): a call
    passing ~30 arrays cost ~15 % of a state (measured on MBM edges: 1256 -> 1095 ns a state). It takes
    29 arguments, and no more can be added: Python passes a call of 30 or more as a tuple (*args), which
    numba does not inline (scratch for the pairs lives in X's last rows for that reason).

    A MAYBE does not end the scan: a later sphere may still prove a collision, which spares the exact
    check. `want_clearance`: make the clearance tight. The grid's margin of a sphere it clears is a lower
    bound (the grid's slack, its cap and its quantization are taken off), so those spheres are deferred, and
    at the end, fewest steps first, the ones that would set the clearance get their exact distances (when
    all of the grid's objects have one) until the smallest margin is exact. A clear state then covers
    more of its neighbours, at the cost of a few exact distances.

    For MAYBE, `pending` holds the pairs the spheres could not decide (see `_note`; codes: geometry e
    against object row o is e * NO + o, self-collision pair p is NE * NO + p): the others are free, so the
    exact check needs only these."""
    if not want_clearance:
        clearance[0] = 0.0  # not asked for: no constraint lowers it
    pending[0] = 0
    for c in range(q.shape[0]):
        if not math.isfinite(q[c]):
            pending[0] = -1
            return MAYBE  # no bound holds for such a state: the exact check decides
    chain_frames(q, joint_terms, joint_links, T, A)
    done[:] = False
    out = CLEAR
    n_deferred = 0
    n_grids = grid_index.shape[0]
    n_rows = grid_geoms.shape[0]
    # the bounding centers, also by coordinate for the pairs (`_pair_run`), in the rows of X after the spheres'
    bounds = X[sphere_frame.shape[0]:sphere_frame.shape[0] + geom_index.shape[0]].reshape((3, geom_index.shape[0]))
    for e in range(geom_index.shape[0]):
        b = geom_index[e, 0]
        _center(T, sphere_frame, sphere_center, b, X)
        bounds[0, e], bounds[1, e], bounds[2, e] = X[b, 0], X[b, 1], X[b, 2]
    for g in range(n_grids):
        tighten = want_clearance and grid_objects[g, 2]
        grid = _grid(grid_origin, grid_index, g)
        for r in range(grid_index[g, 4], grid_index[g, 5]):
            e = grid_geoms[r, 0]
            b = geom_index[e, 0]
            m = _margin(X, b, grid_geom_clear[r, 0], grid_geom_clear[r, 1], grid_values, grid)
            if tighten and not m > 0.0 and not math.isfinite(grid_geom_clear[r, 0]):
                # the bounding sphere is too large for the grid: the exact distances can clear it
                m = max(m, _exact_margin(X, b, g, grid_geom_clear[r, 2], objects, grid_objects, class_objects))
            elif tighten and m > 0.0:
                # the bounding sphere contains the geometry's spheres: their margins are at least its margin
                deferred[n_deferred, 0] = r * n_grids + g
                deferred[n_deferred, 1] = _steps(m, motion[0, b])
                n_deferred += 1
                continue
            if m > 0.0:
                clearance[0] = min(clearance[0], _steps(m, motion[0, b]))
                continue
            _geometry_centers(e, T, sphere_frame, sphere_center, geom_index, X, done)
            for t in range(grid_geoms[r, 1], grid_geoms[r, 2]):
                s = grid_members[t]
                m = _margin(X, s, member_clear[t, 0], member_clear[t, 1], grid_values, grid)
                if tighten and m > 0.0:
                    deferred[n_deferred, 0] = (n_rows + t) * n_grids + g
                    deferred[n_deferred, 1] = _steps(m, motion[0, s])
                    n_deferred += 1
                    continue
                if m > 0.0:
                    clearance[0] = min(clearance[0], _steps(m, motion[0, s]))
                    continue
                v = _refine(X, s, g, member_clear[t, 0], member_prove[t], objects, grid_objects, class_objects,
                            clearance, motion, e * objects.shape[0], pending)
                if v == COLLIDES:
                    return COLLIDES
                if v == MAYBE:
                    out = MAYBE
    p = 0
    while p < pair_index.shape[0]:
        b0, b1, end = pair_index[p, 1], pair_index[p, 3], pair_index[p, 4]
        near, low = _pair_run(X, bounds, motion, sphere_reach, geom_index, pair_index[p, 0], b0, b1,
                              pair_index[p, 2], clearance[0])
        clearance[0] = min(clearance[0], low)
        if near != 0:
            for k in range(end - p):
                if (near >> np.uint64(k)) & np.uint64(1):
                    v = _pair_spheres(p + k, T, X, done, clearance, motion, sphere_frame, sphere_center,
                                      sphere_reach, sphere_prove, geom_index, pair_index, objects.shape[0], pending)
                    if v == COLLIDES:
                        return COLLIDES
                    if v == MAYBE:
                        out = MAYBE
        p = end
    if out == CLEAR:
        # the deferred spheres, fewest steps by the grid first. Their exact steps are at least the grid's
        # (`low`), and a clear state covers ceil(steps) - 1 neighbours: once ceil(low) >= the clearance,
        # the smallest steps lie between low and ceil(low), whatever the exact ones, so low is as good.
        # With a cap of m + 1 for a walk of m states: low > m covers all of them, as the exact steps would
        while n_deferred > 0:
            k = 0
            for c in range(1, n_deferred):
                if deferred[c, 1] < deferred[k, 1]:
                    k = c
            low = deferred[k, 1]
            if not (low < clearance[0] and math.ceil(low) < clearance[0]):
                clearance[0] = min(clearance[0], low)
                break
            code = int(deferred[k, 0])
            r, g = code // n_grids, code % n_grids
            if r < n_rows:
                s, clear = geom_index[grid_geoms[r, 0], 0], grid_geom_clear[r, 2]
            else:
                s, clear = grid_members[r - n_rows], member_clear[r - n_rows, 0]
            exact = _steps(_exact_margin(X, s, g, clear, objects, grid_objects, class_objects), motion[0, s])
            clearance[0] = min(clearance[0], max(deferred[k, 1], exact))
            n_deferred -= 1
            deferred[k, 0] = deferred[n_deferred, 0]
            deferred[k, 1] = deferred[n_deferred, 1]
    return out


@kernel
def _edge_state(ab: Array, n: int, j: int, q: Array) -> None:
    # the same arithmetic as numpy's a + (b - a) * (j / n), so both give bit-identical states
    t = j / n
    for c in range(ab.shape[1]):
        q[c] = ab[0, c] + (ab[1, c] - ab[0, c]) * t


@kernel
def _write_full(q: Array, q_base: Array, q_index: Array, out: Array) -> None:
    out[:] = q_base
    for c in range(q_index.shape[0]):
        out[q_index[c]] = q[c]


@kernel
def _scratch(joint_terms: Array, sphere_frame: Array, geom_index: Array, grid_geoms: Array,
             grid_members: Array) -> tuple[Array, Array, Array, Array, Array, Array]:
    """The per-state scratch of `_verdict`: T, A, X, done, clearance, deferred."""
    return (np.empty((joint_terms.shape[0] + 1, 12)), sine_scratch(joint_terms.shape[0]),
            np.empty((sphere_frame.shape[0] + geom_index.shape[0], 3)),
            np.zeros(geom_index.shape[0], dtype=np.bool_), np.empty(1),
            np.empty((grid_geoms.shape[0] + grid_members.shape[0], 2)))


@kernel
def _edge_motion(ab: Array, n: int, joint_links: Array, joint_reach: Array) -> Array:
    """Bounds on each sphere's motion [m] from one state of the edge ab cut in n to the next, seen from
    each frame f: motion[f, s] = sum over joints k >= f of |dq_k| * joint_reach[s, k], shape (G + 1, S).
    Row 0 (the base) is the sphere's motion. A joint k >= f that moves sphere s lies between frame f and
    the sphere when f is an ancestor of the sphere's frame (frames come in topological order, and joint
    k's child frame is k + 1), so seen from f the sphere moves by those joints only."""
    motion = np.empty((joint_links.shape[0] + 1, joint_reach.shape[0]))
    _edge_motion_into(ab, n, joint_links, joint_reach, motion)
    return motion


@leaf
def _edge_motion_into(ab: Array, n: int, joint_links: Array, joint_reach: Array, motion: Array) -> None:
    """`_edge_motion` into `motion` (G + 1, S)."""
    G = joint_links.shape[0]
    motion[G, :] = 0.0
    for k in range(G - 1, -1, -1):
        dq = abs(ab[1, joint_links[k, 1]] - ab[0, joint_links[k, 1]]) / n
        for i in range(motion.shape[1]):
            motion[k, i] = motion[k + 1, i] + dq * joint_reach[i, k]


# --- kernels ---------------------------------------------------------------------------------------------
@kernel
def edge_pass(ab: Array, n: int, first: int, phase: int, flag_all: bool, q_base: Array, q_index: Array,
              joint_reach: Array, model: Model) -> tuple[Array, Array, int, int]:
    """Walk the edge `edges.edge_states(ab, n, first)` (the same states, bit for bit) with the model arrays
    `model`: (the MAYBE states as full configurations (k, nq), their undecided pairs (k, PENDING_PAIRS + 1),
    see `_verdict`; status; how many states were evaluated).

    Status COLLIDES: a state certainly collides (the edge is invalid, nothing to confirm). DONE: the
    edge is valid unless one of the returned states collides. An edge of m > 2 * COARSE states is walked
    coarse to fine: phase 0 visits every ceil(m / COARSE)-th state counted from the end (a blocked edge
    is usually caught after a sixteenth of the work); when some of them are MAYBE it returns those with
    status CONTINUE: after their exact check, phase 1 visits the other states. `flag_all` makes every
    state MAYBE (a constant pair is in contact: only the exact check can answer).

    The fine walk skips states that a CLEAR state's clearance covers: between consecutive states sphere
    s moves no more than sum_j |dq_j| * joint_reach[s, j] (joint_reach (S, G): how far the sphere's center
    can be from joint j's axis [m], 1 for a prismatic joint, 0 for a joint that does not move it; two
    spheres approach each other by no more than their motions seen from a common ancestor frame, see
    `_edge_motion`), so while every motion stays below its margin, nothing can touch: those states are
    free without being visited.
    """
    ab, q_base, q_index, joint_reach = borrowed(ab), borrowed(q_base), borrowed(q_index), borrowed(joint_reach)
    (joint_terms, joint_links, sphere_frame, sphere_center, sphere_reach, sphere_prove, geom_index, grid_values,
     grid_origin, grid_index, grid_geoms, grid_geom_clear, grid_members, member_clear, member_prove, objects,
     grid_objects, class_objects, pair_index) = borrowed_model(model)
    T, A, X, done, clearance, deferred = _scratch(joint_terms, sphere_frame, geom_index, grid_geoms, grid_members)
    rows = n - first + 1
    q = np.empty(ab.shape[1])
    out = np.empty((rows, q_base.shape[0]))
    pend = np.empty((rows, PENDING_PAIRS + 1), dtype=np.int64)
    k = 0
    visited = 0
    stride = 1 if rows <= 2 * COARSE else -(-rows // COARSE)
    motion = _edge_motion(ab, n, joint_links, joint_reach)
    for sweep in range(2):
        if stride == 1 and sweep == 1:
            break
        if sweep == 0 and phase == 1:
            continue
        fine = stride == 1 or sweep == 1
        r = 0
        while r < rows:
            coarse = stride == 1 or (rows - 1 - r) % stride == 0
            if stride > 1 and coarse == fine:  # coarse states in the fine sweep were seen in phase 0
                r += 1
                continue
            _edge_state(ab, n, first + r, borrowed(q))
            visited += 1
            v = MAYBE
            pend[k, 0] = -1
            # the cap: a clearance of `rows` steps or more covers the rest of the edge (rows + 1, so that
            # ceil(steps) - 1 reaches `rows` too, see `_verdict`)
            clearance[0] = rows + 1.0
            if not flag_all:
                v = _verdict(borrowed(q), borrowed(T), borrowed(A), borrowed(X), borrowed(done), borrowed(clearance),
                             borrowed(motion), joint_terms, joint_links, sphere_frame,
                             sphere_center, sphere_reach, sphere_prove, geom_index, grid_values, grid_origin,
                             grid_index, grid_geoms, grid_geom_clear, grid_members, member_clear, member_prove,
                             objects, grid_objects, class_objects, pair_index, fine, borrowed(pend[k]),
                             borrowed(deferred))
            if v == COLLIDES:
                return out[:0], pend[:0], COLLIDES, visited
            if v == MAYBE:
                _write_full(borrowed(q), q_base, q_index, borrowed(out[k]))
                k += 1
            r += 1
            if fine and v == CLEAR:
                # the next states while (steps) * motion < margin, for every sphere, are covered
                steps = clearance[0]
                r = rows if steps >= rows else r + max(0, math.ceil(steps) - 1)
        if sweep == 0 and k > 0 and stride > 1:
            return out[:k], pend[:k], CONTINUE, visited
    return out[:k], pend[:k], DONE, visited


@kernel
def state_verdicts(Q: Array, model: Model) -> tuple[Array, Array]:
    """Per row of Q (m, dof): CLEAR, MAYBE or COLLIDES (int8 (m,)), and the pairs a MAYBE state leaves
    undecided ((m, PENDING_PAIRS + 1), see `_verdict`); `model`: the model arrays."""
    Q = borrowed(Q)
    (joint_terms, joint_links, sphere_frame, sphere_center, sphere_reach, sphere_prove, geom_index, grid_values,
     grid_origin, grid_index, grid_geoms, grid_geom_clear, grid_members, member_clear, member_prove, objects,
     grid_objects, class_objects, pair_index) = borrowed_model(model)
    T, A, X, done, clearance, deferred = _scratch(joint_terms, sphere_frame, geom_index, grid_geoms, grid_members)
    motion = np.ones((joint_terms.shape[0] + 1, sphere_frame.shape[0]))  # unused: no clearance is asked for
    out = np.empty(Q.shape[0], dtype=np.int8)
    pend = np.empty((Q.shape[0], PENDING_PAIRS + 1), dtype=np.int64)
    for r in range(Q.shape[0]):
        out[r] = _verdict(Q[r], borrowed(T), borrowed(A), borrowed(X), borrowed(done), borrowed(clearance),
                          borrowed(motion), joint_terms, joint_links, sphere_frame,
                          sphere_center, sphere_reach, sphere_prove, geom_index, grid_values, grid_origin,
                          grid_index, grid_geoms, grid_geom_clear, grid_members, member_clear, member_prove,
                          objects, grid_objects, class_objects, pair_index, False, borrowed(pend[r]),
                          borrowed(deferred))
    return out, pend


@kernel
def sphere_centers(Q: Array, joint_terms: Array, joint_links: Array, sphere_frame: Array,
                   sphere_center: Array) -> Array:
    """Centers of every sphere [m] in the base frame for each row of Q (m, dof): shape (m, S, 3)."""
    T = np.empty((joint_terms.shape[0] + 1, 12))
    A = sine_scratch(Q.shape[1])
    out = np.empty((Q.shape[0], sphere_frame.shape[0], 3))
    for r in range(Q.shape[0]):
        chain_frames(Q[r], joint_terms, joint_links, T, A)
        for i in range(sphere_frame.shape[0]):
            _center(T, sphere_frame, sphere_center, i, out[r])
    return out


@kernel
def fill_grid(values: Array, lo: Array, step: float, unit: float, cap: float, objects: Array, o: int,
              first: Array, end: Array) -> None:
    """Lower the nodes first..end - 1 (per axis) of the grid `values` (uint8 (nx, ny, nz), node (i, j, k) at
    lo + step * (i, j, k) [m]) to floor(min(d, cap) / unit), with d the signed distance (negative inside:
    0) to object row o of `objects` (an exact kind)."""
    for i in range(first[0], end[0]):
        x = lo[0] + step * i
        for j in range(first[1], end[1]):
            y = lo[1] + step * j
            for k in range(first[2], end[2]):
                d = _object_distance(objects, o, x, y, lo[2] + step * k)
                v = math.floor(min(max(d, 0.0), cap) / unit)
                if v < values[i, j, k]:
                    values[i, j, k] = v


@kernel
def grid_lookup(P: Array, grid_values: Array, grid_origin: Array, grid_index: Array, g: int) -> Array:
    """Values of the nearest nodes of grid g to the points P (k, 3) [m] (uint8 (k,))."""
    out = np.empty(P.shape[0], dtype=np.uint8)
    ox, oy, oz, inv, _, _, top_x, top_y, top_z, ny, nz, offset = _grid(grid_origin, grid_index, g)
    for r in range(P.shape[0]):
        i = _node((P[r, 0] - ox) * inv + 0.5, top_x)
        j = _node((P[r, 1] - oy) * inv + 0.5, top_y)
        k = _node((P[r, 2] - oz) * inv + 0.5, top_z)
        out[r] = grid_values[offset + (i * ny + j) * nz + k]
    return out


__all__ = [
    "BOX",
    "CAPSULE",
    "CLEAR",
    "COARSE",
    "COLLIDES",
    "CONTINUE",
    "CYLINDER",
    "DONE",
    "MAYBE",
    "OTHER",
    "PENDING_PAIRS",
    "SPHERE",
    "Model",
    "borrowed_model",
    "edge_pass",
    "fill_grid",
    "grid_lookup",
    "sphere_centers",
    "state_verdicts",
]
