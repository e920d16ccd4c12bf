"""`manipctl bench tracking`: how well (and how fast) the simulator executes planned joint trajectories.

Random collision-free straight joint moves of the arm group (goal configurations drawn uniformly inside the
joint limits, the straight segment checked for collisions in MuJoCo with a clearance margin) are timed with
`planning.timing.time_parameterize` and executed by `sim.Session.execute`. Reported: the executed-vs-planned
TCP position error (max and mean over every control update of every move) and the real-time factor
(simulated time / wall time spent in `execute`, settling included).
"""

from __future__ import annotations

import copy
import time
from dataclasses import dataclass
from pathlib import Path

import mujoco
import numpy as np

from manipctl.sim.scene import Scene
from manipctl.sim.session import ExecutionResult, Session
from manipctl.spec.scene import World
from manipctl.trajectory import JointPath, Trajectory

DEFAULT_CLEARANCE = 0.01
"""Smallest distance between robot links and between the robot and the world along a random move [m]."""
DEFAULT_CHECK_STEP = 0.02
"""Largest joint change between two collision-checked configurations of a move [rad]."""


class CollisionChecker:
    """Robot self and robot-world collision checks with a clearance margin, on a private copy of the model."""

    def __init__(self, scene: Scene, clearance: float = DEFAULT_CLEARANCE) -> None:
        # margins change contact generation; a copy keeps the simulated model untouched
        self.model: mujoco.MjModel = copy.deepcopy(scene.model)
        for g in scene.robot_geom_ids:
            self.model.geom_margin[g] = clearance
        self.data = mujoco.MjData(self.model)
        self.scene = scene
        self.clearance = clearance
        self._robot = set(scene.robot_geom_ids)

    def colliding(self, q: np.ndarray) -> bool:
        """Whether configuration `q` (full) brings a robot geom closer than `clearance` to another geom."""
        d = self.data
        d.qpos[:] = self.model.qpos0
        d.qpos[self.scene.qpos_indices] = q
        for mm in self.scene.mimic:
            d.qpos[mm.qpos_address] = mm.offset + mm.multiplier * q[self.scene.joint_index(mm.leader)]
        mujoco.mj_kinematics(self.model, d)
        mujoco.mj_collision(self.model, d)
        return any(g1 in self._robot or g2 in self._robot for g1, g2 in d.contact.geom[: d.ncon].tolist())

    def segment_free(self, q0: np.ndarray, q1: np.ndarray, step: float = DEFAULT_CHECK_STEP) -> bool:
        """Whether the straight joint segment q0 -> q1 is collision-free at resolution `step` [rad]."""
        n = max(1, int(np.ceil(float(np.max(np.abs(q1 - q0))) / step)))
        return not any(self.colliding(q0 + (q1 - q0) * (i / n)) for i in range(n + 1))


def random_moves(scene: Scene, joint_indices: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
                 count: int, rng: np.random.Generator, checker: CollisionChecker,
                 max_tries: int = 2000) -> list[tuple[np.ndarray, np.ndarray]]:
    """`count` chained collision-free straight moves (full configurations) of the joints `joint_indices`.

    Goals are drawn uniformly in [lower, upper] (shrunk by 5 % on each side) until the goal and the segment
    from the previous goal are free; raises RuntimeError after `max_tries` draws for one move.
    """
    span = upper - lower
    lo, hi = lower + 0.05 * span, upper - 0.05 * span
    moves: list[tuple[np.ndarray, np.ndarray]] = []
    current = np.array(start, dtype=float)
    for _ in range(count):
        for _ in range(max_tries):
            goal = current.copy()
            goal[joint_indices] = rng.uniform(lo, hi)
            if not checker.colliding(goal) and checker.segment_free(current, goal):
                break
        else:
            raise RuntimeError(f"no collision-free random move found in {max_tries} draws")
        moves.append((current, goal))
        current = goal
    return moves


@dataclass(frozen=True)
class TrackedMove:
    """One executed move."""

    trajectory: Trajectory
    result: ExecutionResult
    wall_time: float
    """Wall time of Session.execute [s]."""


def _load_world(name: str) -> World:
    from manipctl.errors import UserError
    from manipctl.spec.loader import load_file
    from manipctl.spec.resources import available_worlds
    from manipctl.spec.validate import world_path
    from manipctl.spec.validation import validate_model

    path = world_path(name, Path.cwd())
    if path is None:
        raise UserError(f"unknown world '{name}'; worlds: {', '.join(available_worlds())}")
    return validate_model(World, load_file(path))


@dataclass(frozen=True)
class TrackingBenchResult:
    """What `manipctl bench tracking` measured."""

    robot: str
    world: str
    seed: int
    velocity_scaling: float
    acceleration_scaling: float
    control_period: float
    """[s]"""
    timestep: float
    """[s]"""
    moves: tuple[TrackedMove, ...]
    warnings: dict[str, int]

    @property
    def sim_time(self) -> float:
        """Simulated time of all moves, settling included [s]."""
        return sum(m.result.duration + m.result.settle_time for m in self.moves)

    @property
    def wall_time(self) -> float:
        """Wall time spent in Session.execute [s]."""
        return sum(m.wall_time for m in self.moves)

    @property
    def realtime_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")

    @property
    def max_tcp_error(self) -> float:
        """[m]"""
        return max(m.result.max_tcp_error for m in self.moves)

    @property
    def mean_tcp_error(self) -> float:
        """Mean over every control update of every move [m]."""
        samples = sum(m.result.samples for m in self.moves)
        return sum(m.result.mean_tcp_error * m.result.samples for m in self.moves) / max(samples, 1)

    @property
    def contacts(self) -> list[str]:
        """Body pairs that touched during the moves (`body1-body2`)."""
        return sorted({f"{c.body1}-{c.body2}" for m in self.moves for c in m.result.contacts})

    def to_json(self) -> dict[str, object]:
        return {
            "robot": self.robot,
            "moves": len(self.moves),
            "max_tcp_error_mm": 1e3 * self.max_tcp_error,
            "mean_tcp_error_mm": 1e3 * self.mean_tcp_error,
            "realtime_factor": self.realtime_factor,
            "max_final_tcp_error_mm": 1e3 * max(m.result.final_tcp_error for m in self.moves),
            "max_tcp_angle_error_deg": float(np.degrees(max(m.result.max_tcp_angle_error for m in self.moves))),
            "max_joint_error_rad": max(m.result.max_joint_error for m in self.moves),
            "contacts": self.contacts,
            "world": self.world,
            "seed": self.seed,
            "velocity_scaling": self.velocity_scaling,
            "acceleration_scaling": self.acceleration_scaling,
            "control_period": self.control_period,
            "timestep": self.timestep,
            "sim_time": self.sim_time,
            "wall_time": self.wall_time,
            "warnings": self.warnings,
        }

    def format(self) -> str:
        """A few lines of text."""
        return "\n".join([
            f"robot {self.robot} in world {self.world}: {len(self.moves)} random joint moves "
            f"(velocity x{self.velocity_scaling}, acceleration x{self.acceleration_scaling}, "
            f"control every {1e3 * self.control_period:.0f} ms, seed {self.seed})",
            f"TCP error: max {1e3 * self.max_tcp_error:.3f} mm, mean {1e3 * self.mean_tcp_error:.3f} mm",
            f"real-time factor {self.realtime_factor:.1f}x ({self.sim_time:.2f} s simulated in "
            f"{self.wall_time:.2f} s)",
            f"contacts during moves: {', '.join(self.contacts) or 'none'}",
        ])


def run_tracking_bench(
    robot: str = "panda",
    moves: int = 10,
    seed: int = 0,
    *,
    world: str = "tabletop",
    velocity_scaling: float = 0.5,
    acceleration_scaling: float = 0.5,
    control_period: float = 0.004,
    clearance: float = DEFAULT_CLEARANCE,
) -> TrackingBenchResult:
    """Execute `moves` random collision-free joint moves of the arm group in `world`.

    velocity_scaling / acceleration_scaling: fractions of the joint limits for the time parameterization.
    control_period: setpoint update period [s]; clearance: margin of the move's collision check [m].
    """
    from manipctl.errors import UserError
    from manipctl.planning.timing import time_parameterize
    from manipctl.robot.model import RobotModel
    from manipctl.sim.scene import build_scene
    from manipctl.spec.description import RobotNotFound, load_description

    if moves < 1:
        raise UserError("moves must be >= 1")
    try:
        description = load_description(robot)
    except RobotNotFound as exc:
        raise UserError(str(exc)) from None
    model = RobotModel(description)
    group = model.group()
    scene = build_scene(description, _load_world(world), joint_names=model.joint_names)
    session = Session(scene, control_period=control_period)
    rng = np.random.default_rng(seed)
    checker = CollisionChecker(scene, clearance)
    idx = np.array([scene.joint_index(n) for n in group.joint_names], dtype=int)
    plan = random_moves(scene, idx, group.lower, group.upper, session.q, moves, rng, checker)

    tracked: list[TrackedMove] = []
    for start, goal in plan:
        traj = time_parameterize(JointPath(group.joint_names, np.array([start[idx], goal[idx]])), group,
                                 velocity_scaling, acceleration_scaling)
        if not isinstance(traj, Trajectory):
            raise RuntimeError(f"time parameterization failed: {traj.message}")
        # start each move exactly at its planned start (the previous move settled within tolerance)
        session.set_configuration(start)
        begin = time.perf_counter()
        result = session.execute(traj)
        wall = time.perf_counter() - begin
        if not isinstance(result, ExecutionResult):
            raise RuntimeError(f"execution refused: {result.message}")
        tracked.append(TrackedMove(traj, result, wall))
    return TrackingBenchResult(robot, world, seed, velocity_scaling, acceleration_scaling, session.control_period,
                               scene.timestep, tuple(tracked), session.warnings())


__all__ = [
    "CollisionChecker",
    "TrackedMove",
    "TrackingBenchResult",
    "random_moves",
    "run_tracking_bench",
]
