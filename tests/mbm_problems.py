"""The MotionBenchMaker problems in tests/fixtures/mbm as planning inputs, and sphere checkers for them (shared by
the planning tests)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from manipctl.planning import convex
from manipctl.planning.collision import CollisionWorld
from manipctl.planning.spheres import SphereChecker
from manipctl.robot.model import Group, RobotModel
from manipctl.spec.moveit_scene import load_planning_scene, read_motion_plan_request

FIXTURES = Path(__file__).parent / "fixtures" / "mbm"


def mbm_problem(robot: RobotModel, name: str) -> tuple[CollisionWorld, np.ndarray, np.ndarray, np.ndarray]:
    """Problem `<set>_<index>` (e.g. `box_0002`): its world, start and goal of the arm group, and the
    full configuration the other joints are held at (fingers open at 0.04 m, as `bench mbm`)."""
    set_name, index = name.rsplit("_", 1)
    world = CollisionWorld(robot)
    world.add_objects(load_planning_scene(FIXTURES / f"{set_name}_panda" / f"scene{index}.yaml"))
    request = read_motion_plan_request(FIXTURES / f"{set_name}_panda" / f"request{index}.yaml")
    group = robot.group()
    start = np.array([request.start[j] for j in group.joint_names])
    goal = np.array([request.goal[j].position for j in group.joint_names])
    q_base = robot.neutral()
    q_base[robot.joint_index("panda_finger_joint1")] = 0.04
    return world, start, goal, q_base


def sphere_checker(world: CollisionWorld, group: Group, q_base: np.ndarray, *, decline: bool = False) -> SphereChecker:
    """The sphere checker of the world; with `decline`, its convex test declines every pair, so the states the
    spheres leave undecided all go to coal (the exact check's round trip)."""
    checker = SphereChecker(world, group, q_base)
    if decline:
        body, *rest = checker._exact_model
        body = body.copy()
        body[:, 0] = convex.NONE
        checker._exact_model = (body, *rest)
    return checker
