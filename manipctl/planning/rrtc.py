"""A compiled RRTConnect: the whole search (sampling, nearest neighbours, extend and connect, edge checks)
and the path shortcutting run inside numba kernels on the sphere checker's model.

Why: with OMPL's RRTConnect every edge check is a callback from C++ into Python and then a call into
the compiled kernels, ~20-30 us of overhead per edge against ~1-2 us per checked state; most
MotionBenchMaker problems need 50-500 edges, so the overhead was a quarter to a third of the planning time.
Here one kernel call runs up to CHUNK_EDGES edges.

The algorithm is OMPL's RRTConnect (Kuffner & LaValle 2000): two trees, rooted at the start and the goal,
grow toward a uniform sample, each extension at most `range` long (Euclidean, in joint space); after a
successful extension the other tree is grown toward the new state until it is reached or the motion is
blocked. Before the search the direct start-goal motion is tried. Unlike OMPL's, by default (`Growth`) the
trees are balanced (the smaller one is extended again while the other is twice as large) and each node has a
dynamic domain (after a failed extension it accepts only samples nearby), as in VAMP's RRTConnect. Nearest
neighbours are found by a linear scan (fast for the trees these problems grow; the trees are capped).

Edges are checked by the sphere model first: an edge is free when every state is CLEAR (no sphere can
touch anything) or covered by a clear state's clearance (each clear state covers its neighbours on both
sides; the uncovered runs are bisected, coarse to fine), and blocked at a state that certainly collides.
The states the spheres cannot decide (MAYBE, near contact) are collected, and the convex test
(`manipctl.planning.convex`: GJK on the hulls and primitives, coal's verdict wherever the distance is
not within 10 um of the padding) decides their undecided pairs in compiled code. Only what it leaves (ties,
a state with too many undecided pairs) sends the search back to Python: the exact check (coal) decides
those, and the search resumes with the answer. So every verdict is the exact checker's (see
`manipctl.planning.spheres` for why CLEAR and COLLIDES are sound), and the states are the ones
`manipctl.planning.edges.edge_states` gives (the same cut as the exact planner's). Shortcutting counts
a state the spheres cannot decide as blocked: it only gives up a shortcut (and keeps the paths what they
were before the convex test).

Randomness comes from the plan's seed: the kernels' random streams (one for the samples, one for the
shortcuts) are seeded from the seed and the attempt (`manipctl.compiled.seed_stream`), so the same seed
gives the same path. The search also returns to Python every `chunk` edge checks, so the caller can keep
its wall-clock limit; the trees, the search's state array and the samples' random stream carry over. The
path found is shortened in the same kernel call that finds it.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np

from manipctl.compiled import borrowed, kernel, leaf, seed_stream, uniform
from manipctl.planning import convex, kernels
from manipctl.planning.convex import Exact, borrowed_exact
from manipctl.planning.kernels import CLEAR, COLLIDES, Model, borrowed_model
from manipctl.spec.planner_params import (
    DOMAIN_MIN_RADIUS_RANGES,
    DOMAIN_RADIUS_RANGES,
    GROWTH_PARAMETERS,
    PARAMETER_KINDS,
    domain_problem,
    parameter_problem,
)

Array = np.ndarray

SOLVED, BUDGET, FULL, NEED_EXACT, END_COLLIDES = 0, 1, 2, 3, 4
"""Search statuses: a path connects the trees; the chunk's edge budget is used up; a tree is full; an
edge or an end needs the exact check; the start (state[15] = 0) or the goal (1) collides (see `search`)."""
TRAPPED, ADVANCED, REACHED, NO_ROOM, PENDING = 0, 1, 2, 3, 4
"""Outcomes of growing a tree toward a state (OMPL's GrowState), and: the tree is full; the edge needs
the exact check."""
BLOCKED, FREE, UNSURE = 0, 1, 2
"""Edge verdicts of the spheres."""
_EXTEND, _CONNECT, _DIRECT, _ENDS = 0, 1, 2, 3
"""Search phases: extending the tree of this iteration toward a sample; connecting the other tree to
the new node; the direct start-goal motion (before the first iteration); the start and goal states
(before the direct motion)."""


@kernel
def _edge_count(a: Array, b: Array, max_step: float, segment: float) -> int:
    # the arithmetic of manipctl.planning.edges.edge_count
    largest = 0.0
    length = 0.0
    for c in range(a.shape[0]):
        d = b[c] - a[c]
        largest = max(largest, abs(d))
        length += d * d
    return max(1, math.ceil(largest / max_step - 1e-12), math.ceil(math.sqrt(length) / segment - 1e-12))


Work = tuple[Array, ...]
"""The scratch of the edge walk (`edge_work`), allocated once a search call or a shortcutting, not once an
edge."""


@kernel
def edge_work(dof: int, n_max: int, joint_reach: Array, model: Model) -> Work:
    """The scratch of `_edge_free` for edges of up to `n_max` states (a longer edge gets its own queue of
    runs): the verdict's T, A, X, done, clearance, deferred (`kernels._scratch`), the undecided pairs of
    a state, the edge's ends (2, dof), a state (dof,), the motion bounds (G + 1, S), the queue of runs
    (n_max + 1, 2) and the lever arms transposed (G, S) (see `_edge_motion_into`). Why: an edge of a few
    states spent about a third of a microsecond allocating them."""
    joint_terms, sphere_frame, geom_index = model[0], model[2], model[6]
    T, A, X, done, clearance, deferred = kernels._scratch(joint_terms, sphere_frame, geom_index, model[10],
                                                          model[12])
    return (T, A, X, done, clearance, deferred, np.empty(kernels.PENDING_PAIRS + 1, dtype=np.int64),
            np.empty((2, dof)), np.empty(dof), np.empty((joint_terms.shape[0] + 1, joint_reach.shape[0])),
            np.empty((n_max + 1, 2), dtype=np.int64), np.ascontiguousarray(joint_reach.T))


@kernel
def borrowed_work(work: Work) -> Work:
    """The scratch arrays of `edge_work`, each `borrowed` (see `kernels.borrowed_model`)."""
    return (borrowed(work[0]), borrowed(work[1]), borrowed(work[2]), borrowed(work[3]), borrowed(work[4]),
            borrowed(work[5]), borrowed(work[6]), borrowed(work[7]), borrowed(work[8]), borrowed(work[9]),
            borrowed(work[10]), borrowed(work[11]))


@leaf
def _edge_motion_into(ab: Array, n: int, joint_links: Array, reach_t: Array, motion: Array) -> None:
    """`kernels._edge_motion` of the edge ab cut in n into `motion` (G + 1, S), from the lever arms
    transposed (reach_t (G, S)): the same sums in the same order, bit for bit. Why: with a joint's lever
    arms in a row, each row of the table is one contiguous loop the compiler vectorizes; read down a
    column of joint_reach (S, G) it was the largest part of the walk's own work (measured on an MBM
    problem's edges: ~230 -> ~120 ns an edge; ~100 edges and ~600 states a median query)."""
    G = joint_links.shape[0]
    last = motion[G]
    for i in range(last.shape[0]):
        last[i] = 0.0
    for k in range(G - 1, -1, -1):
        dq = abs(ab[1, joint_links[k, 1]] - ab[0, joint_links[k, 1]]) / n
        row, below, arms = motion[k], motion[k + 1], reach_t[k]
        for i in range(row.shape[0]):
            row[i] = below[i] + dq * arms[i]


@kernel
def edge_free(a: Array, b: Array, max_step: float, segment: float, stats: Array, undecided: Array,
              pending: Array, joint_reach: Array, model: Model, exact: Exact) -> int:
    """The motion a -> b (a excluded) by the spheres: FREE when every state of `edge_states((a, b), n, 1)`
    is CLEAR or covered by a clear state's clearance (see `kernels.edge_pass` for the motion bound),
    BLOCKED at the first state that certainly collides, UNSURE when the exact check must decide.

    The states the spheres cannot decide (MAYBE) go to `undecided` (rows: group configurations), the
    pairs they leave undecided to the same rows of `pending` (see `kernels._verdict`), and the walk goes
    on, since a later state may prove a collision; UNSURE then means: free unless one of the stats[2]
    states in `undecided` collides (in one of its pending pairs). With no room left in `undecided` (or none
    given), UNSURE comes at the first such state with stats[2] = -1: the whole edge needs the exact check.
    Before UNSURE, the convex test (`manipctl.planning.convex`, the bodies `exact`) decides the collected
    states' pairs: BLOCKED when one certainly collides, FREE when all are certainly apart, else UNSURE with
    only the states and pairs left (those within the test's band of the padding, or all of a state's pairs).
    stats[0] += 1 (edges), stats[1] += evaluated states."""
    work = edge_work(a.shape[0], _edge_count(a, b, max_step, segment), joint_reach, model)
    return _edge_free(a, b, max_step, segment, stats, undecided, pending, joint_reach, model, exact, work)


@kernel
def _edge_free(a: Array, b: Array, max_step: float, segment: float, stats: Array, undecided: Array,
               pending: Array, joint_reach: Array, model: Model, exact: Exact, work: Work) -> int:
    """`edge_free` with its scratch `work` (`edge_work`)."""
    a, b, stats, undecided = borrowed(a), borrowed(b), borrowed(stats), borrowed(undecided)
    pending, joint_reach = borrowed(pending), borrowed(joint_reach)
    (joint_terms, joint_links, sphere_frame, sphere_center, sphere_reach, sphere_prove, geom_index, grid_values,
     grid_origin, grid_index, grid_geoms, grid_geom_clear, grid_members, member_clear, member_prove, objects,
     grid_objects, class_objects, pair_index) = borrowed_model(model)
    T, A, X, done, clearance, deferred, pairs, ab, q, motion, runs, reach_t = borrowed_work(work)
    n = _edge_count(a, b, max_step, segment)
    stats[0] += 1
    stats[2] = 0
    ab[0, :] = a
    ab[1, :] = b
    _edge_motion_into(ab, n, joint_links, reach_t, motion)
    if runs.shape[0] <= n:
        runs = np.empty((n + 1, 2), dtype=np.int64)
    # coverage by bisection: a clear state's clearance covers the states up to ceil(steps) - 1 away on both
    # sides (every sphere moves less than its margin), so only the uncovered runs are split further. The
    # runs are taken first in first out: coarse to fine, so a blocked edge is caught early.
    head = 0
    tail = 1
    runs[0, 0] = 1
    runs[0, 1] = n
    first_pick = True
    while head < tail:
        lo = runs[head % (n + 1), 0]
        hi = runs[head % (n + 1), 1]
        head += 1
        if lo > hi:
            continue
        # the new state first (the end of the motion: where a blocked extension usually collides)
        mid = hi if first_pick else (lo + hi) // 2
        first_pick = False
        kernels._edge_state(borrowed(ab), n, mid, borrowed(q))
        stats[1] += 1
        # the cap (see `kernels._verdict`): with c = max(mid - lo, hi - mid), a clearance of c steps or more
        # covers the whole run, which is all a clear state can add (the states beyond it are covered or
        # visited already), so c + 1 (ceil(steps) - 1 reaches c) leaves the walk as it is and spares the
        # exact distances and square roots that only a longer clearance would need
        clearance[0] = max(mid - lo, hi - mid) + 1.0
        v = kernels._verdict(borrowed(q), borrowed(T), borrowed(A), borrowed(X), borrowed(done), borrowed(clearance),
                             borrowed(motion), joint_terms, joint_links, sphere_frame,
                             sphere_center, sphere_reach, sphere_prove, geom_index, grid_values, grid_origin,
                             grid_index, grid_geoms, grid_geom_clear, grid_members, member_clear,
                             member_prove, objects, grid_objects, class_objects, pair_index, True, borrowed(pairs),
                             borrowed(deferred))
        if v == COLLIDES:
            return BLOCKED
        cover = 0
        if v == CLEAR:
            steps = clearance[0]
            cover = n if steps >= n else max(0, math.ceil(steps) - 1)
        elif stats[2] >= undecided.shape[0]:
            stats[2] = -1
            return UNSURE
        else:
            for c in range(q.shape[0]):
                undecided[stats[2], c] = q[c]
            for c in range(pairs.shape[0]):
                pending[stats[2], c] = pairs[c]
            stats[2] += 1
        if mid - cover - 1 >= lo:
            runs[tail % (n + 1), 0] = lo
            runs[tail % (n + 1), 1] = mid - cover - 1
            tail += 1
        if mid + cover + 1 <= hi:
            runs[tail % (n + 1), 0] = mid + cover + 1
            runs[tail % (n + 1), 1] = hi
            tail += 1
    if stats[2] > 0:
        return _decide_undecided(undecided, pending, stats, joint_terms, joint_links, T, A, geom_index.shape[0],
                                 objects.shape[0], exact)
    return FREE


@kernel
def _decide_undecided(undecided: Array, pending: Array, stats: Array, joint_terms: Array, joint_links: Array,
                      T: Array, A: Array, n_geoms: int, n_objects: int, exact: Exact) -> int:
    """The verdict of an edge free unless one of its stats[2] undecided states (rows of `undecided`, their
    pairs in `pending`) collides, by the convex test: BLOCKED when a pair certainly collides, FREE when
    every pair is certainly apart, else UNSURE with the states left moved to the first stats[2] rows, each
    with only its pairs left (see `convex.decide_state`). T, A: scratch."""
    undecided, pending, stats = borrowed(undecided), borrowed(pending), borrowed(stats)
    body, body_param, body_pose, vertices, self_pairs, limits = borrowed_exact(exact)
    P, W, v, u = convex.exact_scratch()
    left = 0
    for r in range(stats[2]):
        verdict = convex.decide_state(undecided[r], pending[r], joint_terms, joint_links, T, A, body, body_param,
                                      body_pose, vertices, self_pairs, limits, n_geoms, n_objects, P, W, v, u)
        if verdict == convex.COLLIDES:
            return BLOCKED
        if verdict == convex.UNDECIDED:
            if left != r:
                undecided[left, :] = undecided[r]
                pending[left, :] = pending[r]
            left += 1
    stats[2] = left
    return UNSURE if left > 0 else FREE


@kernel
def _nearest(trees: Array, size: int, t: int, x: Array) -> int:
    best = 0
    best_d = math.inf
    for k in range(size):
        d = 0.0
        for c in range(x.shape[0]):
            e = trees[t, k, c] - x[c]
            d += e * e
        if d < best_d:
            best_d = d
            best = k
    return best


@kernel
def search(start: Array, goal: Array, lower: Array, upper: Array, random: Array, seed: np.uint64, attempt: int,
           step: float, max_step: float, segment: float, chunk: int, answer: int, budget: int, trees: Array,
           parents: Array, sizes: Array, radii: Array, growth: Array, state: Array, buf: Array, undecided: Array,
           pending: Array, joint_reach: Array, model: Model, exact: Exact) -> tuple[int, Array]:
    """Grow the trees for at most about `chunk` more edge checks: (SOLVED, BUDGET, FULL or NEED_EXACT, the
    path: on SOLVED the joined path (`joined_path`), shortened by `shortcut` with at most `budget` tries
    (none: -1), else (0, dof)).

    trees (2, cap, dof) and parents (2, cap) int64 hold the start tree (0) and the goal tree (1); sizes
    (2,) their node counts (0 before the first call: the roots and the direct motion come first); radii
    (2, cap) their nodes' dynamic domains [rad] (inf: none yet); `growth` (6,): `Growth.array`. `state`
    (STATE_SIZE,) int64: edges checked, states evaluated, the undecided states of the pending edge,
    iterations, the tree this iteration extends, the join nodes (below), the phase, the node the other
    tree connects to, the pending edge's tree node, the verdict of the direct motion by the spheres and
    the convex test (FREE, BLOCKED or UNSURE), the joined path's waypoints, the shortcutting's edges
    checked and states evaluated (and their scratch count), and how many of the ends (the start, then the
    goal) were found free; buf (3, dof): the sample, the pending edge's end, the state the other tree
    connects to;
    `undecided` (m, dof) and `pending` (m, PENDING_PAIRS + 1): room for the states the spheres cannot
    decide and their undecided pairs; `random` (4,) uint64: the stream of the samples (advanced), seeded
    from (`seed`, `attempt`) by `compiled.seed_stream` while it is all zero (a seeded xoshiro state never
    is; a restart keeps the stream going); the shortcuts draw from a stream of their own (stream 1 of the
    same seed and attempt). The edge walk's scratch
    (`edge_work`, for edges of up to undecided.shape[0] states) is allocated here, each call: ~1 us, where
    handing it to Python and back cost ~8 us a query (11 arrays boxed, then unboxed at every call).

    Why a query is one call (the ends, the search, the shortcutting): the first query after a world's
    checker is built finds the code and data of Python, numpy and the kernels cold, and each step of its
    own paid for that. `shortcut` called from Python ran a second copy of the edge walk (a kernel's machine
    code is its own copy of every function it calls), after the joined path's call and a second random
    state; the checker's `valid_states` ran the state kernel and the convex test's, two more copies. With
    the numpy Generator's construction they were ~0.2 ms of such a query (instrumented, MotionBenchMaker
    problems); done here, the median of `bench mbm` fell by 0.07-0.27 ms (8-29 %) in four rounds back to
    back.

    The first call checks the start and the goal states (END_COLLIDES: the one state[15] names collides),
    unless state[15] says they are known free.

    NEED_EXACT: the spheres and the convex test cannot decide the motion from node state[9] of the
    pending tree (the iteration's tree while extending, the other one while connecting, the start tree for
    the direct motion) to buf[1]: it is free unless one of its first state[2] undecided states collides
    in one of its pairs left in `pending` (state[2] = -1: the whole motion needs the exact check, see
    `edge_free`); in the phase _ENDS, the end state[15] is free unless its undecided state (the first row
    of `undecided`) collides. Call again with `answer` 1 (free) or 0 (collides), else -1. On SOLVED the
    path runs from the start tree's root to its node state[5], then from the goal tree's node state[6] to
    its root (the same configuration, or the two roots joined by the direct motion). `step` is the range
    [rad]; `max_step` [rad] and `segment` [rad] cut the edges (see `edges.edge_count`)."""
    if _unseeded(random):
        seed_stream(random, seed, attempt, 0)
    work = edge_work(start.shape[0], undecided.shape[0], joint_reach, model)
    status = _search(start, goal, lower, upper, random, step, max_step, segment, chunk, answer, trees, parents,
                     sizes, radii, growth, state, buf, undecided, pending, work, joint_reach, model, exact)
    if status != SOLVED:
        return status, np.empty((0, start.shape[0]))
    raw = joined_path(trees, parents, state[5], state[6])
    state[11] = raw.shape[0]
    if budget < 0 or raw.shape[0] <= 2:  # no vertex to drop and no two segments to join: nothing to try
        return status, raw
    shortcuts = np.empty(4, dtype=np.uint64)  # its own stream: a query shortens once
    seed_stream(shortcuts, seed, attempt, 1)
    return status, shortcut(raw, shortcuts, budget, max_step, segment, state[12:15], state[10] != FREE,
                            joint_reach, model, exact)


@leaf
def _unseeded(random: Array) -> bool:
    """Whether the xoshiro state `random` (4,) is all zero: not seeded yet."""
    return bool(random[0] == 0 and random[1] == 0 and random[2] == 0 and random[3] == 0)


@kernel
def _search(start: Array, goal: Array, lower: Array, upper: Array, random: Array, step: float,
            max_step: float, segment: float, chunk: int, answer: int, trees: Array, parents: Array, sizes: Array,
            radii: Array, growth: Array, state: Array, buf: Array, undecided: Array, pending: Array, work: Work,
            joint_reach: Array, model: Model, exact: Exact) -> int:
    """`search` with its scratch `work` (`edge_work`). Growing a tree (`_advance`, `_grow`, `_settle`) is
    inlined here: as calls, each level passed the model, the exact bodies and the scratch on (~40 arrays)
    for every edge (measured on 6 MBM problems of 1.2-3 ms searches: ~3 % of the search, -1 to -6 %)."""
    start, goal, lower, upper = borrowed(start), borrowed(goal), borrowed(lower), borrowed(upper)
    random = borrowed(random)
    trees, parents, sizes, state = borrowed(trees), borrowed(parents), borrowed(sizes), borrowed(state)
    radii, growth = borrowed(radii), borrowed(growth)
    balance, ratio, domain = growth[0] > 0.0, growth[1], growth[2] > 0.0
    radius, alpha, min_radius = growth[3], growth[4], growth[5]
    buf, undecided, pending, joint_reach = borrowed(buf), borrowed(undecided), borrowed(pending), borrowed(joint_reach)
    model = borrowed_model(model)
    exact = borrowed_exact(exact)
    work = borrowed_work(work)
    dof = start.shape[0]
    first = state[0]
    scanned = 0  # tree nodes scanned for samples the domains rejected: the budget counts them too
    stats = state[0:3]
    if sizes[0] == 0:
        # the ends first (`state[15]`: how many are known free), each as the one state of a motion to itself,
        # by the walk the edges take (its code is the code that runs next)
        while state[15] < 2:
            end = start if state[15] == 0 else goal
            if answer >= 0:  # the exact check's answer for this end
                free = answer == 1
                answer = -1
            else:
                ends = np.zeros(3, dtype=np.int64)  # the ends are not edges: not counted as such
                verdict = _edge_free(end, end, max_step, segment, ends, undecided, pending, joint_reach, model, exact,
                                     work)
                if verdict == UNSURE:  # one state: always room for it in `undecided`
                    state[2] = ends[2]
                    state[7] = _ENDS
                    return NEED_EXACT
                free = verdict == FREE
            if not free:
                return END_COLLIDES
            state[15] += 1
        trees[0, 0, :] = start
        trees[1, 0, :] = goal
        parents[0, 0] = -1
        parents[1, 0] = -1
        radii[0, 0] = math.inf
        radii[1, 0] = math.inf
        sizes[0] = 1
        sizes[1] = 1
        state[4] = 0
        verdict = _edge_free(start, goal, max_step, segment, stats, undecided, pending, joint_reach, model, exact,
                             work)
        state[10] = verdict
        if verdict == UNSURE:
            state[7] = _DIRECT
            state[9] = 0
            buf[1, :] = goal
            return NEED_EXACT
        answer = -1
        if verdict == FREE:
            state[5] = 0
            state[6] = 0
            return SOLVED
        state[7] = _EXTEND
    resume = answer >= 0
    if resume and state[7] == _DIRECT:
        if answer == 1:
            state[5] = 0
            state[6] = 0
            return SOLVED
        state[7] = _EXTEND
        resume = False
    while True:
        t = state[4]
        if state[7] == _EXTEND:
            near = -1
            if resume:
                near = state[9]
            else:
                if state[0] - first + scanned // SCAN_PER_EDGE >= chunk:
                    return BUDGET
                state[3] += 1
                for c in range(dof):
                    buf[0, c] = lower[c] + (upper[c] - lower[c]) * uniform(random)
                if domain:
                    near = _nearest(trees, sizes[t], t, buf[0])
                    if _distance(trees[t, near], buf[0]) > radii[t, near]:
                        scanned += sizes[t]
                        state[4] = _next_tree(t, sizes, balance, ratio)
                        continue
            grown, k = _advance(trees, parents, sizes, radii, t, near, buf[0], resume, answer, state, buf, step,
                                max_step, segment, stats, undecided, pending, work, joint_reach, model, exact)
            resume = False
            if grown == PENDING:
                return NEED_EXACT
            if grown == NO_ROOM:
                return FULL
            if domain:
                _adapt(radii, t, near, grown == TRAPPED, radius, alpha, min_radius)
            if grown == TRAPPED:
                state[4] = _next_tree(t, sizes, balance, ratio)
                continue
            state[8] = k
            buf[2, :] = trees[t, k]
            state[7] = _CONNECT
        o = 1 - t
        reached, j = _advance(trees, parents, sizes, radii, o, -1, buf[2], resume, answer, state, buf, step,
                              max_step, segment, stats, undecided, pending, work, joint_reach, model, exact)
        resume = False
        if reached == PENDING:
            return NEED_EXACT
        if reached == NO_ROOM:
            return FULL
        if reached == ADVANCED:
            continue
        if reached == REACHED:
            # node state[8] of tree t and node j of tree o hold the same configuration
            k = state[8]
            state[5] = k if t == 0 else j
            state[6] = j if t == 0 else k
            return SOLVED
        state[7] = _EXTEND
        state[4] = _next_tree(t, sizes, balance, ratio)


@leaf
def _distance(a: Array, b: Array) -> float:
    d = 0.0
    for c in range(a.shape[0]):
        e = b[c] - a[c]
        d += e * e
    return math.sqrt(d)


@leaf
def _next_tree(t: int, sizes: Array, balance: bool, ratio: float) -> int:
    """The tree the next iteration extends, after one that extended tree t: the other one, or with
    `balance` t again while the other has grown `ratio` times t's size larger than t (with ratio 1, while
    it is at least twice as large). For ratio >= 1 this is VAMP's rule, |a - b| / a >= ratio; below 1,
    VAMP's would also extend the larger tree again."""
    a = sizes[t]
    if balance and sizes[1 - t] - a >= ratio * a:
        return t
    return 1 - t


@leaf
def _adapt(radii: Array, t: int, near: int, trapped: bool, radius: float, alpha: float, min_radius: float) -> None:
    """The dynamic domain of node `near` of tree t after an extension from it (Yershova et al. 2005, with
    VAMP's rule): the first failure gives it `radius`, each further one shrinks it by (1 - alpha) down to
    `min_radius`; a success widens a finite one by (1 + alpha)."""
    r = radii[t, near]
    if trapped:
        radii[t, near] = radius if r == math.inf else max(r * (1.0 - alpha), min_radius)
    elif r != math.inf:
        radii[t, near] = r * (1.0 + alpha)


@leaf
def _advance(trees: Array, parents: Array, sizes: Array, radii: Array, t: int, near: int, target: Array,
             resume: bool, answer: int, state: Array, buf: Array, step: float, max_step: float, segment: float,
             stats: Array, undecided: Array, pending: Array, work: Work, joint_reach: Array, model: Model,
             exact: Exact) -> tuple[int, int]:
    """Grow tree t toward `target` from its node `near` (-1: the nearest, `_grow`), or with `resume` settle
    the pending extension with the exact check's `answer`. A new pending extension keeps its near node in
    state[9] (its end is in buf[1])."""
    if resume:
        return _settle(trees, parents, sizes, radii, t, state[9], buf[1], target, answer == 1)
    outcome, node = _grow(trees, parents, sizes, radii, t, near, target, step, max_step, segment, buf[1], stats,
                          undecided, pending, work, joint_reach, model, exact)
    if outcome == PENDING:
        state[9] = node
    return outcome, node


@leaf
def _settle(trees: Array, parents: Array, sizes: Array, radii: Array, t: int, near: int, new: Array,
            target: Array, free: bool) -> tuple[int, int]:
    """The outcome of a pending extension of tree t from node `near` to `new` toward `target`, once the
    exact check has answered (`free`): (TRAPPED, near) or (ADVANCED | REACHED, the new node)."""
    if not free:
        return TRAPPED, near
    size = sizes[t]
    trees[t, size, :] = new
    parents[t, size] = near
    radii[t, size] = math.inf
    sizes[t] = size + 1
    reach = True
    for c in range(new.shape[0]):
        reach = reach and new[c] == target[c]
    return (REACHED if reach else ADVANCED), size


@leaf
def _grow(trees: Array, parents: Array, sizes: Array, radii: Array, t: int, near: int, target: Array, step: float,
          max_step: float, segment: float, new: Array, stats: Array, undecided: Array, pending: Array, work: Work,
          joint_reach: Array, model: Model, exact: Exact) -> tuple[int, int]:
    """Grow tree t toward `target` by at most `step` from its node `near` (-1: the nearest; the new state in
    `new`): (TRAPPED, the near node), (ADVANCED | REACHED, the new node, or the near node when it is the
    target), (NO_ROOM, -1), or (PENDING, the near node) when the exact check must decide."""
    size = sizes[t]
    if size >= trees.shape[1]:
        return NO_ROOM, -1
    if near < 0:
        near = _nearest(trees, size, t, target)
    d = _distance(trees[t, near], target)
    if d <= 1e-12:
        return REACHED, near
    reach = d <= step
    f = 1.0 if reach else step / d
    for c in range(target.shape[0]):
        new[c] = target[c] if reach else trees[t, near, c] + (target[c] - trees[t, near, c]) * f
    verdict = _edge_free(trees[t, near], new, max_step, segment, stats, undecided, pending, joint_reach, model,
                         exact, work)
    if verdict == UNSURE:
        return PENDING, near
    return _settle(trees, parents, sizes, radii, t, near, new, target, verdict == FREE)


@kernel
def joined_path(trees: Array, parents: Array, k0: int, k1: int) -> Array:
    """The path of a solved search (`search`): from the start tree's root to its node k0, then from the
    goal tree's node k1 to its root, without repeated waypoints (the join node is in both trees)."""
    dof = trees.shape[2]
    n0 = 0
    k = k0
    while k >= 0:
        n0 += 1
        k = parents[0, k]
    n1 = 0
    k = k1
    while k >= 0:
        n1 += 1
        k = parents[1, k]
    raw = np.empty((n0 + n1, dof))
    r = n0 - 1
    k = k0
    while k >= 0:
        raw[r, :] = trees[0, k]
        r -= 1
        k = parents[0, k]
    r = n0
    k = k1
    while k >= 0:
        raw[r, :] = trees[1, k]
        r += 1
        k = parents[1, k]
    m = 1
    for r in range(1, n0 + n1):
        same = True
        for c in range(dof):
            same = same and raw[r, c] == raw[r - 1, c]
        if not same:
            raw[m, :] = raw[r]
            m += 1
    return raw[:m].copy()


@kernel
def shortcut(path: Array, random: Array, budget: int, max_step: float, segment: float, stats: Array,
             direct_blocked: bool, joint_reach: Array, model: Model, exact: Exact) -> Array:
    """Shorten a free path with at most `budget` tries, checked by the spheres as in the search: greedy
    vertex reduction (from each kept vertex, the farthest vertex it connects to, trying the direct
    start-goal edge first; a try checks one edge), then random shortcuts between two points on different
    segments (a try checks the three edges the shortcut puts in, so that every edge of the result was
    found free). stats[0] counts the edges checked, stats[1] the states evaluated; `random`: the stream the
    shortcuts are drawn from (a xoshiro256** state, advanced; `search` runs this on the path it finds).

    What is already known is not checked again, which changes no decision (every verdict is a function of
    the edge alone): with `direct_blocked` the direct edge path[0] -> path[-1] counts as a try that failed
    (the search's direct motion, which the spheres and the convex test did not find free, so neither
    would the shortcut's check, where an undecided state ends an edge; a path of more than two waypoints
    from `search` says so), and of a random shortcut's three edges the new one (a -> b, the one that
    usually is blocked) is checked first, then the piece to the next vertex (where an undecided vertex, a
    goal near contact, ends it at its first state), then the piece from the previous vertex."""
    stats, joint_reach = borrowed(stats), borrowed(joint_reach)
    model = borrowed_model(model)
    exact = borrowed_exact(exact)
    m = path.shape[0]
    dof = path.shape[1]
    # no edge of the result is longer than the path: room for the states of any of them
    length = 0.0
    for r in range(1, m):
        d = 0.0
        for c in range(dof):
            e = path[r, c] - path[r - 1, c]
            d += e * e
        length += math.sqrt(d)
    own = edge_work(dof, math.ceil(length / min(max_step, segment)) + 2, joint_reach, model)
    none = np.empty((0, dof))  # an undecided state ends a shortcut's check: it is not free
    no_pairs = np.empty((0, kernels.PENDING_PAIRS + 1), dtype=np.int64)
    used = 0
    keep = np.empty(m, dtype=np.int64)
    keep[0] = 0
    kept = 1
    i = 0
    while i < m - 1:
        j = m - 1
        while j > i + 1:
            if used >= budget:
                j = i + 1
                break
            used += 1
            if i == 0 and j == m - 1 and direct_blocked:
                j -= 1
                continue
            if _edge_free(path[i], path[j], max_step, segment, stats, none, no_pairs, joint_reach, model, exact,
                          own) == FREE:
                break
            j -= 1
        keep[kept] = j
        kept += 1
        i = j
    P = np.empty((kept, dof))
    for r in range(kept):
        P[r, :] = path[keep[r]]
    while used < budget and P.shape[0] > 2:
        n = P.shape[0]
        s = np.zeros(n)
        for r in range(1, n):
            d = 0.0
            for c in range(dof):
                e = P[r, c] - P[r - 1, c]
                d += e * e
            s[r] = s[r - 1] + math.sqrt(d)
        total = s[n - 1]
        if total <= 0.0:
            break
        u = uniform(random) * total
        v = uniform(random) * total
        if v < u:
            u, v = v, u
        ia = min(int(np.searchsorted(s, u, side="right")) - 1, n - 2)
        ib = min(int(np.searchsorted(s, v, side="right")) - 1, n - 2)
        used += 1
        if ib <= ia:
            continue
        a = P[ia] + (P[ia + 1] - P[ia]) * ((u - s[ia]) / max(s[ia + 1] - s[ia], 1e-12))
        b = P[ib] + (P[ib + 1] - P[ib]) * ((v - s[ib]) / max(s[ib + 1] - s[ib], 1e-12))
        if not (_edge_free(a, b, max_step, segment, stats, none, no_pairs, joint_reach, model, exact, own) == FREE
                and _edge_free(b, P[ib + 1], max_step, segment, stats, none, no_pairs, joint_reach, model, exact,
                               own) == FREE
                and _edge_free(P[ia], a, max_step, segment, stats, none, no_pairs, joint_reach, model, exact,
                               own) == FREE):
            continue
        Q = np.empty((ia + 3 + (n - ib - 1), dof))
        Q[: ia + 1] = P[: ia + 1]
        Q[ia + 1] = a
        Q[ia + 2] = b
        Q[ia + 3:] = P[ib + 1:]
        P = Q
    return P




# --- drivers --------------------------------------------------------------------------------------------
NODE_CAPACITY = 20_000
"""Nodes per tree (the nearest-neighbour scan is linear); a search that fills a tree starts over."""
CHUNK_EDGES = 1_000
"""Edge checks per kernel call between wall-clock checks (~2-20 ms)."""
SCAN_PER_EDGE = 1_024
"""Tree nodes scanned for samples the dynamic domains reject that count as one edge check of the chunk's
budget (a scan of ~1000 nodes costs about what a short edge does), so a chunk stays short when most
samples are rejected."""


@dataclass(frozen=True)
class Growth:
    """How the compiled RRTConnect chooses the tree to extend and the samples it extends toward, beyond OMPL's
    RRTConnect (which alternates the trees and extends toward every sample). Both are VAMP's defaults.

    - `balance`: extend the same tree again while the other one has grown `tree_ratio` times its size
      larger (with 1: at least twice as large). A goal deep in a shelf, whose tree cannot grow, then gets
      the iterations that the start tree would otherwise spend growing ever larger.
    - `dynamic_domain` (Yershova, Sim and LaValle, 2005): a node whose extension failed accepts only
      samples within `domain_radius` [rad] of it; a sample whose nearest node rejects it is dropped without
      an edge check. Each further failure shrinks the radius by (1 - `domain_alpha`), down to
      `domain_min_radius` [rad], and each success widens it by (1 + `domain_alpha`). Nodes at an obstacle
      then stop drawing extensions into it from the far side of the space. Keep the radius a few times
      the range: in 7 dimensions a ball of the range holds a tiny share of the samples, and with radii of
      1 rad at range 1 a narrow-shelf query drew millions of samples for a few dozen edges.

    Measured on the 626 valid MotionBenchMaker Panda problems (`manipctl bench mbm --per-set 100 --planner
    CompiledRRTConnect`, range 1, back to back with OMPL's growth, two rounds each): median 0.74 and 0.72 ->
    0.66 and 0.59 ms, 95th percentile 11.7 -> 2.4 ms, mean 10.4 -> 0.9 ms; the slowest problem (a second run
    of each query) 3.1 s -> 9.3 ms. Dynamic domains without balancing made it worse (states evaluated at the
    median 640 -> 773, 95th percentile 13,842 -> 15,110); balancing alone gave 492 and 3,676, both 419 and
    1,816."""

    balance: bool = True
    tree_ratio: float = 1.0
    dynamic_domain: bool = True
    domain_radius: float = 3.0
    domain_alpha: float = 1e-4
    domain_min_radius: float = 1.0

    @classmethod
    def of(cls, params: Mapping[str, float | int | bool | str], step: float) -> Growth:
        """The growth the planner parameters ask for, at range `step` [rad]: unset radii are 3 x and 1 x the
        range. VAMP's defaults are 4 and 1 rad, for its default range of 2. On the MotionBenchMaker Panda
        problems at range 1, a radius of 3 rad evaluated 419 states at the median (planning and
        shortcutting), 4 and 6 rad 446 and 472; 2 rad evaluated 409, but drew 12 x the samples at the 95th
        percentile (92,087 against 7,697) and took longer. ValueError names a bad value."""
        values: dict[str, float | bool] = {"domain_radius": DOMAIN_RADIUS_RANGES * step,
                                           "domain_min_radius": DOMAIN_MIN_RADIUS_RANGES * step}
        for name in GROWTH_PARAMETERS:
            if name not in params:
                continue
            value = params[name]
            problem = parameter_problem(name, value)
            if problem is not None:
                raise ValueError(problem)
            values[name] = bool(value) if PARAMETER_KINDS[name] == "bool" else float(value)
        if "domain_radius" in params or "domain_min_radius" in params:  # the defaults agree
            contradiction = domain_problem({**params, "range": step})
            if contradiction is not None:
                raise ValueError(contradiction[1])
        return cls(**values)  # type: ignore[arg-type]

    def array(self) -> Array:
        """The kernel's form (`search`'s `growth`)."""
        return np.array([float(self.balance), self.tree_ratio, float(self.dynamic_domain), self.domain_radius,
                         self.domain_alpha, self.domain_min_radius])


@dataclass(frozen=True)
class SearchResult:
    """A compiled search: the path (waypoints (k, dof), start to goal, shortened when asked) when `solved`,
    and its counts."""

    solved: bool
    path: Array
    edges: int
    visited: int
    iterations: int
    restarts: int
    exact_edges: int
    """Round trips to the exact checker: edges (or an end) the spheres and the convex test could not decide."""
    full: bool
    """Whether a tree reached NODE_CAPACITY (and the search restarted)."""
    direct_free: bool
    """Whether the spheres and the convex test found the direct start-goal motion free."""
    raw_waypoints: int = 0
    """The joined path's waypoints, before the shortcutting."""
    shortcut_edges: int = 0
    shortcut_states: int = 0
    """Edges checked and states evaluated by the shortcutting."""
    blocked_end: int = -1
    """The end that collides (0: the start, 1: the goal; the search did not start), else -1."""


STATE_SIZE = 16
"""The length of `search`'s state array."""


def solve(model: tuple[Array, Model, Exact], start: Array, goal: Array, lower: Array, upper: Array, step: float,
          max_step: float, segment: float, time_limit: float, seed: int, attempt: int,
          exact_edge: Callable[[Array], bool], exact_states: Callable[[Array, Array], bool],
          restart_edges: int | None = None, capacity: int = NODE_CAPACITY,
          growth: Growth | None = None, shortcut_tries: int | None = None, check_ends: bool = True) -> SearchResult:
    """Run the compiled RRTConnect from `start` to `goal` (group configurations) within `time_limit` [s];
    `model`: the sphere checker's lever arms, kernel model arrays and exact bodies
    (`SphereChecker.kernel_model`); `exact_states(Qg, pending)`: whether the group configurations Qg
    (k, dof), states neither the spheres nor the convex test decide, are all collision-free by the exact
    check in the pairs the test left undecided (`pending`, see `kernels._verdict`);
    `exact_edge(ab)`: the exact verdict of the motion ab[0] -> ab[1] ((2, dof), ab[0] excluded, the same
    cut), for an edge with more such states than there is room for. The trees are dropped and grown
    again (the random stream carries on, so this stays reproducible) after `restart_edges` edge checks
    without a path, and when a tree is full. `growth`: balancing and dynamic domains (default:
    `Growth.of({}, step)`). `shortcut_tries`: shorten the path found (`shortcut`, at most that many tries;
    None: the joined path as it is). The random streams are seeded from (`seed`, `attempt`): the same
    pair, the same path. The start and the goal are checked first (`blocked_end`), unless `check_ends` is
    False (the caller knows they are free)."""
    dof = start.shape[0]
    t0 = time.perf_counter()
    s0 = np.ascontiguousarray(start, dtype=np.float64)
    g0 = np.ascontiguousarray(goal, dtype=np.float64)
    lo = np.ascontiguousarray(lower, dtype=np.float64)
    hi = np.ascontiguousarray(upper, dtype=np.float64)
    key = np.uint64(seed & 0xFFFFFFFFFFFFFFFF)
    budget = -1 if shortcut_tries is None else shortcut_tries
    edges = visited = iterations = restarts = exact = 0
    full = False
    # room for every state of the longest edge the search checks: the direct motion, or one of `step`
    n_max = max(_edge_count(s0, g0, max_step, segment), math.ceil(step / max_step) + 1, math.ceil(step / segment) + 1)
    undecided = np.empty((n_max, dof))
    pending = np.empty((n_max, kernels.PENDING_PAIRS + 1), dtype=np.int64)
    random = np.zeros(4, dtype=np.uint64)  # seeded by the first call
    tuning = (growth if growth is not None else Growth.of({}, step)).array()
    while True:
        trees = np.empty((2, capacity, dof))
        parents = np.empty((2, capacity), dtype=np.int64)
        radii = np.empty((2, capacity))
        sizes = np.zeros(2, dtype=np.int64)
        state = np.zeros(STATE_SIZE, dtype=np.int64)
        state[15] = 2 if restarts or not check_ends else 0  # a restart knows the ends are free
        buf = np.zeros((3, dof))
        answer = -1
        status = BUDGET
        while True:
            chunk = CHUNK_EDGES if restart_edges is None else min(CHUNK_EDGES, restart_edges - int(state[0]))
            status, path = search(s0, g0, lo, hi, random, key, attempt, step, max_step, segment, chunk, answer,
                                  budget, trees, parents, sizes, radii, tuning, state, buf, undecided, pending, *model)
            answer = -1
            if status == NEED_EXACT:
                exact += 1
                if state[2] >= 0:
                    answer = int(exact_states(undecided[: int(state[2])], pending[: int(state[2])]))
                else:
                    # the pending tree: the direct motion and extensions start from the iteration's tree
                    t = int(state[4]) if state[7] != _CONNECT else 1 - int(state[4])
                    answer = int(exact_edge(np.array((trees[t, int(state[9])], buf[1]))))
                continue
            if status != BUDGET or time.perf_counter() - t0 >= time_limit:
                break
            if restart_edges is not None and state[0] >= restart_edges:
                break
        counts = state.tolist()  # Python ints: one call instead of a numpy scalar per count
        edges += counts[0]
        visited += counts[1]
        iterations += counts[3]
        direct_free = counts[10] == FREE
        if status == SOLVED:
            return SearchResult(True, path, edges, visited, iterations, restarts, exact, full, direct_free,
                                counts[11], counts[12], counts[13])
        if status == END_COLLIDES:
            return SearchResult(False, np.empty((0, dof)), edges, visited, iterations, restarts, exact, full, False,
                                blocked_end=counts[15])
        full = full or status == FULL
        if time.perf_counter() - t0 >= time_limit or (restart_edges is None and status != FULL):
            return SearchResult(False, np.empty((0, dof)), edges, visited, iterations, restarts, exact, full,
                                direct_free)
        restarts += 1


__all__ = [
    "ADVANCED",
    "BUDGET",
    "CHUNK_EDGES",
    "END_COLLIDES",
    "FULL",
    "NEED_EXACT",
    "NODE_CAPACITY",
    "NO_ROOM",
    "REACHED",
    "SOLVED",
    "STATE_SIZE",
    "TRAPPED",
    "Growth",
    "SearchResult",
    "edge_free",
    "edge_work",
    "joined_path",
    "search",
    "shortcut",
    "solve",
]
