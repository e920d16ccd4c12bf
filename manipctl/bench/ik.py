"""`manipctl bench ik`: the TRAC-IK benchmark protocol on a robot's arm group.

N configurations uniform within the joint limits -> their TCP poses by forward kinematics -> solve each from
the mid-limits seed with a 1e-5 tolerance and a per-query timeout. Reported: the success rate and the mean,
median and 95th percentile wall time per query in milliseconds, failures included (a failure costs its full
timeout). Every returned solution is re-checked by forward kinematics and against the limits. The solver's
one-off setup (reach estimate and the "trac" seed database) is timed separately as `setup_ms`.
"""

from __future__ import annotations

import os
import time
from collections import Counter
from typing import Literal

import numpy as np
import pinocchio as pin

from manipctl.robot.kinematics import IkOptions, IkSolver, solver_kind
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description


def run_ik_bench(
    robot: str = "panda",
    samples: int = 10_000,
    seed: int = 0,
    timeout_ms: float = 5.0,
    solver: str = "trac",
    group: str | None = None,
    tolerance: float = 1e-5,
    clock: Literal["wall", "cpu"] = "wall",
    mode: Literal["pose", "axis", "position"] = "pose",
) -> dict[str, object]:
    """Run the protocol; a JSON-able dict (`success_rate` in [0, 1], times in [ms]).

    `clock="cpu"` makes the timeout and the times the thread's CPU time, so that other processes on a shared
    machine do not turn into timeouts; TRAC-IK's published numbers are wall time on an idle machine.
    `mode="axis"` (5-DoF IK about the TCP's z axis) spins each target by a random angle about that axis;
    `mode="position"` gives each target a random orientation. Both stay reachable, and only what the mode
    constrains is checked.
    """
    if samples < 1:
        raise ValueError("samples must be >= 1")
    model = RobotModel(load_description(robot))
    options = IkOptions(solver=solver_kind(solver), timeout=timeout_ms / 1000.0, tolerance=tolerance, clock=clock,
                        position_only=mode == "position", free_axis=(0.0, 0.0, 1.0) if mode == "axis" else None)
    now = time.thread_time if clock == "cpu" else time.perf_counter
    ik = IkSolver(model, group, None, options)
    g = ik.group
    target_rng, solve_rng = (np.random.default_rng(s) for s in np.random.SeedSequence(seed).spawn(2))
    q_base = model.neutral()
    q_mid = q_base.copy()
    q_mid[g.q_indices] = g.mid

    t_setup = time.perf_counter()
    ik.prepare(q_mid)
    setup_ms = (time.perf_counter() - t_setup) * 1000.0

    q_samples = target_rng.uniform(g.lower, g.upper, size=(samples, g.dof))
    targets = []
    q = q_base.copy()
    for qg in q_samples:
        q[g.q_indices] = qg
        target = model.fk(q, ik.frame_id)
        if mode == "axis":
            target = target * pin.SE3(pin.exp3(np.array([0.0, 0.0, target_rng.uniform(-np.pi, np.pi)])), np.zeros(3))
        elif mode == "position":
            target = pin.SE3(pin.exp3(target_rng.normal(size=3)), target.translation)
        targets.append(target)

    times = np.empty(samples)
    iterations = np.empty(samples)
    ok = np.zeros(samples, dtype=bool)
    reasons: Counter[str] = Counter()
    invalid = 0
    check = model.model.createData()
    for i, target in enumerate(targets):
        t0 = now()
        result = ik.solve(target, q_mid, solve_rng)
        times[i] = (now() - t0) * 1000.0
        iterations[i] = result.iterations
        if result.success:
            pin.forwardKinematics(model.model, check, result.q)
            reached = pin.updateFramePlacement(model.model, check, ik.frame_id)
            err = reached.actInv(target)
            if mode == "pose":
                rotation_error = float(np.linalg.norm(pin.log3(err.rotation)))
            elif mode == "axis":
                z, z_target = reached.rotation[:, 2], target.rotation[:, 2]
                rotation_error = float(np.arctan2(np.linalg.norm(np.cross(z, z_target)), z @ z_target))
            else:
                rotation_error = 0.0
            good = (float(np.linalg.norm(err.translation)) <= 1.01 * tolerance
                    and rotation_error <= 1.01 * tolerance and g.within_limits(result.q_group))
            ok[i] = good
            invalid += 0 if good else 1
        else:
            reasons[result.reason.value] += 1
    return {
        "robot": robot,
        "group": g.name,
        "solver": options.solver,
        "samples": samples,
        "seed": seed,
        "timeout_ms": timeout_ms,
        "tolerance": tolerance,
        "clock": clock,
        "mode": mode,
        "success_rate": float(ok.mean()),
        "mean_ms": float(times.mean()),
        "median_ms": float(np.median(times)),
        "p95_ms": float(np.percentile(times, 95)),
        "max_ms": float(times.max()),
        "mean_iterations": float(iterations.mean()),
        "failures": dict(sorted(reasons.items())),
        "invalid_solutions": invalid,
        "setup_ms": setup_ms,
        "load_average_1min": os.getloadavg()[0],
    }


def format_ik_bench(result: dict[str, object]) -> str:
    """The text form of `run_ik_bench`'s result."""
    rate = result["success_rate"]
    assert isinstance(rate, float)
    return "\n".join([
        f"IK bench: {result['robot']} group {result['group']}, solver {result['solver']}, mode {result['mode']}, "
        f"{result['samples']} samples, "
        f"seed {result['seed']}, timeout {result['timeout_ms']} ms ({result['clock']} clock), "
        f"tolerance {result['tolerance']}",
        f"  success {rate * 100:.2f} %  (failures: {result['failures'] or 'none'})",
        f"  time per query: mean {result['mean_ms']:.3f} ms, median {result['median_ms']:.3f} ms, "
        f"p95 {result['p95_ms']:.3f} ms, max {result['max_ms']:.3f} ms",
        f"  mean iterations {result['mean_iterations']:.1f}, setup {result['setup_ms']:.0f} ms, "
        f"load average {result['load_average_1min']:.2f}",
    ])


__all__ = ["format_ik_bench", "run_ik_bench"]
