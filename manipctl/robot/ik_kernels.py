"""The compiled (numba) local search of the IK solver: the same damped least squares iteration, schedules,
stall checks, restarts and active-set joint limits as `IkSolver._search`, on the group's chain
(`manipctl.robot.chain`) instead of pinocchio calls.

Why: the Python loop costs ~11 us an iteration, nearly all of it call overhead around 6x7 matrices; compiled,
an iteration costs well under a microsecond. The few queries that need hundreds of restarts then finish
inside a 5 ms budget.

One call runs at most `budget` iterations and returns (the caller keeps the wall clock and checks
candidate solutions for validity). Its state lives in the caller's arrays, so a search resumes where it
stopped. Random restarts draw from the kernels' random stream (`manipctl.compiled.random_state`).
"""

from __future__ import annotations

import math

import numpy as np

from manipctl.compiled import borrowed, chain_poses, kernel, libm_sines, sine_scratch, uniform

Array = np.ndarray

FOUND, BUDGET = 0, 1
"""Statuses: q holds a configuration within the tolerance (not yet checked for validity); the iteration
budget of this call is spent (q is the last iterate, not stepped yet: the next call evaluates it again)."""
POSE, AXIS, POSITION = 0, 1, 2
"""Modes: the whole pose; the position and one axis of the frame (the rotation about it is free); the
position only."""
STATE_SIZE = 6
"""The int64 state: iterations, attempt, iterations in the attempt, restarts, whether an attempt is under way,
the number of seeds given."""


@kernel
def _tcp_pose(q: Array, joint_terms: Array, joint_links: Array, tcp_frame: int, tcp: Array, T: Array, A: Array,
              R: Array, p: Array) -> None:
    """R (3, 3), p (3,): the frame's pose in the base frame at group configuration q; tcp (12,): its pose
    (3x4, row-major) in kernel frame tcp_frame. T, A: the chain's scratch (`compiled.sine_scratch` for A); the
    sines are the C library's (`compiled.libm_sines`): the sphere checker's polynomial ones differ in the last
    bits, which moves a few queries' iteration counts (2000 TRAC-IK queries: 22815 -> 22823 iterations), and
    the IK keeps its results."""
    libm_sines(q, A)
    chain_poses(q, joint_terms, joint_links, T, A)
    f = tcp_frame
    for r in range(3):
        for c in range(3):
            R[r, c] = T[f, 4 * r] * tcp[c] + T[f, 4 * r + 1] * tcp[4 + c] + T[f, 4 * r + 2] * tcp[8 + c]
        p[r] = T[f, 4 * r] * tcp[3] + T[f, 4 * r + 1] * tcp[7] + T[f, 4 * r + 2] * tcp[11] + T[f, 4 * r + 3]


@kernel
def _jacobian(T: Array, p: Array, joint_links: Array, axes: Array, moves: Array, J: Array) -> None:
    """J (6, dof): the world-aligned Jacobian of the point p (linear rows, then angular), columns in the
    group's order."""
    J[:, :] = 0.0
    for k in range(joint_links.shape[0]):
        if not moves[k]:
            continue
        f = k + 1
        col = joint_links[k, 1]
        ux, uy, uz = axes[k, 0], axes[k, 1], axes[k, 2]
        ax = T[f, 0] * ux + T[f, 1] * uy + T[f, 2] * uz
        ay = T[f, 4] * ux + T[f, 5] * uy + T[f, 6] * uz
        az = T[f, 8] * ux + T[f, 9] * uy + T[f, 10] * uz
        if joint_links[k, 2]:
            J[0, col], J[1, col], J[2, col] = ax, ay, az
            continue
        vx, vy, vz = p[0] - T[f, 3], p[1] - T[f, 7], p[2] - T[f, 11]
        J[0, col] = ay * vz - az * vy
        J[1, col] = az * vx - ax * vz
        J[2, col] = ax * vy - ay * vx
        J[3, col], J[4, col], J[5, col] = ax, ay, az


@kernel
def _log3(M: Array, out: Array) -> None:
    """out (3,): the rotation vector of the rotation matrix M (3, 3), as pinocchio's log3."""
    trace = M[0, 0] + M[1, 1] + M[2, 2]
    c = min(max(0.5 * (trace - 1.0), -1.0), 1.0)
    wx, wy, wz = M[2, 1] - M[1, 2], M[0, 2] - M[2, 0], M[1, 0] - M[0, 1]
    # the angle from both its sine and cosine: acos alone loses half the digits near 0 and pi
    theta = math.atan2(0.5 * math.sqrt(wx * wx + wy * wy + wz * wz), c)
    if theta < 1e-4:
        k = 0.5 * (1.0 + theta * theta / 6.0)
        out[0], out[1], out[2] = k * wx, k * wy, k * wz
        return
    if theta < math.pi - 1e-3:
        k = 0.5 * theta / math.sin(theta)
        out[0], out[1], out[2] = k * wx, k * wy, k * wz
        return
    # near pi: the axis from the symmetric part, M + M^T = 2 cos I + 2 (1 - cos) u u^T, by the column of
    # the largest diagonal entry (no square root of a small number)
    d = 1.0 - c
    i = 0
    if M[1, 1] > M[i, i]:
        i = 1
    if M[2, 2] > M[i, i]:
        i = 2
    ui = math.sqrt(max(0.0, (M[i, i] - c) / d))
    for j in range(3):
        out[j] = ui if j == i else (M[i, j] + M[j, i]) / (2.0 * d * ui)
    # the sign from the skew part (sin theta > 0)
    if out[0] * wx + out[1] * wy + out[2] * wz < 0.0:
        out[0], out[1], out[2] = -out[0], -out[1], -out[2]
    n = math.sqrt(out[0] * out[0] + out[1] * out[1] + out[2] * out[2])
    for j in range(3):
        out[j] *= theta / n


@kernel
def _axis_error(u: Array, v: Array, out: Array) -> None:
    """out (3,): the rotation vector of the shortest rotation taking unit vector u onto v."""
    cx, cy, cz = u[1] * v[2] - u[2] * v[1], u[2] * v[0] - u[0] * v[2], u[0] * v[1] - u[1] * v[0]
    s = math.sqrt(cx * cx + cy * cy + cz * cz)
    d = u[0] * v[0] + u[1] * v[1] + u[2] * v[2]
    if s > 1e-12:
        k = math.atan2(s, d) / s
        out[0], out[1], out[2] = k * cx, k * cy, k * cz
        return
    if d > 0:
        out[:] = 0.0
        return
    # opposite: any perpendicular axis, by pi
    wx, wy, wz = (1.0, 0.0, 0.0) if abs(u[0]) < 0.9 else (0.0, 1.0, 0.0)
    px, py, pz = u[1] * wz - u[2] * wy, u[2] * wx - u[0] * wz, u[0] * wy - u[1] * wx
    n = math.sqrt(px * px + py * py + pz * pz)
    out[0], out[1], out[2] = math.pi * px / n, math.pi * py / n, math.pi * pz / n


@kernel
def _solve_spd(A: Array, b: Array, rows: int, L: Array, x: Array) -> None:
    """x = A^-1 b for the symmetric positive definite leading rows x rows block of A (Cholesky; L scratch)."""
    for i in range(rows):
        for j in range(i + 1):
            s = A[i, j]
            for k in range(j):
                s -= L[i, k] * L[j, k]
            if i == j:
                L[i, i] = math.sqrt(max(s, 1e-300))
            else:
                L[i, j] = s / L[j, j]
    for i in range(rows):
        s = b[i]
        for k in range(i):
            s -= L[i, k] * x[k]
        x[i] = s / L[i, i]
    for i in range(rows - 1, -1, -1):
        s = x[i]
        for k in range(i + 1, rows):
            s -= L[k, i] * x[k]
        x[i] = s / L[i, i]


@kernel
def _damped_step(J: Array, e: Array, rows: int, damping: float, skip: Array, A: Array, L: Array, x: Array,
                 out: Array) -> None:
    """out (dof,) = J^T (J J^T + damping I)^-1 e over the first `rows` rows, the columns in `skip` left out."""
    dof = J.shape[1]
    for i in range(rows):
        for j in range(i + 1):
            s = 0.0
            for c in range(dof):
                if not skip[c]:
                    s += J[i, c] * J[j, c]
            A[i, j] = s
            A[j, i] = s
        A[i, i] += damping
    _solve_spd(A, e, rows, L, x)
    for c in range(dof):
        s = 0.0
        if not skip[c]:
            for i in range(rows):
                s += J[i, c] * x[i]
        out[c] = s


@kernel
def search(p_target: Array, R_target: Array, axis: Array, axis_target: Array, mode: int, seeds: Array,
           random: Array, lower: Array, upper: Array, sample_lower: Array, sample_upper: Array,
           schedules: Array, trac: bool, limits: bool, tol2: float, stall_ratio: float, patient_below: float,
           budget: int, q: Array, state: Array, best: Array, best_q: Array, joint_terms: Array,
           joint_links: Array, tcp_frame: int, tcp: Array, axes: Array, moves: Array) -> int:
    """Run the local method from successive seeds (the rows of `seeds`, then uniform samples within the
    sampling bounds) for at most `budget` more iterations: FOUND (q (dof,) within the tolerance) or BUDGET.

    `state` (STATE_SIZE,) int64 carries the search between calls (zeros to start, state[5]: the number of
    seeds; state[1] += 1 and state[4] = 0 start the next attempt, as after a solution the caller rejects).
    `best` (6,): the smallest squared error at the end of an attempt, its position and rotation errors (inf
    to start), the error the attempt's stall check compares with, and the squared error and squared position
    error of q; best_q (dof,): the configuration of the smallest error. schedules (n, 4): (c, b, check_every,
    max_iterations) per attempt in turn, damping = c |e|^2 + b. `trac`: joints pushed past a limit are
    clamped and the step is re-solved with the others (else: clipped)."""
    p_target, R_target = borrowed(p_target), borrowed(R_target)
    axis, axis_target = borrowed(axis), borrowed(axis_target)
    seeds, lower, upper = borrowed(seeds), borrowed(lower), borrowed(upper)
    sample_lower, sample_upper, schedules = borrowed(sample_lower), borrowed(sample_upper), borrowed(schedules)
    q, state, best, best_q = borrowed(q), borrowed(state), borrowed(best), borrowed(best_q)
    joint_terms, joint_links, tcp, axes, moves = (borrowed(joint_terms), borrowed(joint_links), borrowed(tcp),
                                                  borrowed(axes), borrowed(moves))
    dof = q.shape[0]
    rows = 3 if mode == POSITION else 6
    T = np.empty((joint_terms.shape[0] + 1, 12))
    A4 = sine_scratch(dof)
    R = np.empty((3, 3))
    p = np.empty(3)
    E = np.empty((3, 3))
    u = np.empty(3)
    J = np.empty((6, dof))
    e = np.empty(6)
    A = np.empty((6, 6))
    L = np.empty((6, 6))
    x = np.empty(6)
    step = np.empty(dof)
    qn = np.empty(dof)
    qc = np.empty(dof)
    none = np.zeros(dof, dtype=np.bool_)
    clamped = np.zeros(dof, dtype=np.bool_)
    e2 = np.empty(6)
    end = state[0] + budget
    while True:
        if state[4] == 0:
            # a new attempt
            attempt = state[1]
            if attempt > 0:
                state[3] += 1
            if attempt < state[5]:
                q[:] = seeds[attempt]
            else:
                for c in range(dof):
                    q[c] = sample_lower[c] + (sample_upper[c] - sample_lower[c]) * uniform(random)
            state[2] = 0
            state[4] = 1
            best[3] = math.inf
        k = state[1] % schedules.shape[0]
        c_e, bias, check_every, max_local = schedules[k, 0], schedules[k, 1], int(schedules[k, 2]), int(schedules[k, 3])
        state[0] += 1
        state[2] += 1
        local = state[2]
        _tcp_pose(q, joint_terms, joint_links, tcp_frame, tcp, T, A4, R, p)
        for r in range(3):
            e[r] = p_target[r] - p[r]
        _jacobian(T, p, joint_links, axes, moves, J)
        if mode == POSE:
            # log3(R_target R^T)
            for r in range(3):
                for c in range(3):
                    E[r, c] = R_target[r, 0] * R[c, 0] + R_target[r, 1] * R[c, 1] + R_target[r, 2] * R[c, 2]
            _log3(E, e[3:])
        elif mode == AXIS:
            for r in range(3):
                u[r] = R[r, 0] * axis[0] + R[r, 1] * axis[1] + R[r, 2] * axis[2]
            _axis_error(u, axis_target, e[3:])
            # rotating about u leaves u alone: project it out of the angular rows
            for c in range(dof):
                w = u[0] * J[3, c] + u[1] * J[4, c] + u[2] * J[5, c]
                for r in range(3):
                    J[3 + r, c] -= u[r] * w
        err2 = 0.0
        for r in range(rows):
            err2 += e[r] * e[r]
        ep2 = e[0] * e[0] + e[1] * e[1] + e[2] * e[2]
        best[4], best[5] = err2, ep2
        if err2 <= 2.0 * tol2:
            er2 = err2 - ep2
            if ep2 <= tol2 and er2 <= tol2:
                return FOUND
        if state[0] >= end:
            return BUDGET  # q not stepped: the caller may stop here (its error is in best[4:6])
        if local % check_every == 0 or local >= max_local:
            # too little progress: a local minimum (often at a limit) or a slow crawl; restart
            if (err2 > stall_ratio * best[3] and err2 > patient_below) or local >= max_local:
                _note(q, ep2, err2, best, best_q)
                state[1] += 1
                state[4] = 0
                continue
            best[3] = err2
        damping = c_e * err2 + bias
        _damped_step(J, e, rows, damping, none, A, L, x, step)
        outside = False
        for c in range(dof):
            qn[c] = q[c] + step[c]
            outside = outside or qn[c] < lower[c] or qn[c] > upper[c]
        if limits and outside:
            for c in range(dof):
                qc[c] = min(max(qn[c], lower[c]), upper[c])
            if trac:
                # the active set: the clamped joints' motion leaves the error e - J d, which the others take
                for c in range(dof):
                    clamped[c] = qc[c] != qn[c]
                for r in range(rows):
                    s = e[r]
                    for c in range(dof):
                        if clamped[c]:
                            s -= J[r, c] * (qc[c] - q[c])
                    e2[r] = s
                _damped_step(J, e2, rows, damping, clamped, A, L, x, step)
                for c in range(dof):
                    v = qc[c] if clamped[c] else q[c] + step[c]
                    qc[c] = min(max(v, lower[c]), upper[c])
            q[:] = qc
        else:
            q[:] = qn


@kernel
def _note(q: Array, ep2: float, err2: float, best: Array, best_q: Array) -> None:
    """Remember the last iterate of an attempt if it is the best so far (for the failure report)."""
    if err2 < best[0]:
        best[0] = err2
        best[1] = math.sqrt(ep2)
        best[2] = math.sqrt(max(err2 - ep2, 0.0))
        best_q[:] = q


__all__ = ["AXIS", "BUDGET", "FOUND", "POSE", "POSITION", "STATE_SIZE", "search"]
