"""MoveIt PlanningScene / MotionPlanRequest import: shapes, poses, joint states, positioned errors."""

from __future__ import annotations

import math
from pathlib import Path

import pytest

from manipctl.spec.diagnostics import DiagnosticError
from manipctl.spec.loader import loads
from manipctl.spec.moveit_scene import (
    is_motion_plan_request,
    is_planning_scene,
    load_planning_scene,
    motion_plan_request_from,
    planning_scene_from,
    read_motion_plan_request,
    read_planning_scene,
)
from manipctl.spec.scene import BoxObject, CylinderObject, SphereObject

FIXTURES = Path(__file__).parent / "fixtures" / "mbm"


def _scene(text: str):  # type: ignore[no-untyped-def]
    return planning_scene_from(loads(text, "scene.yaml"))


def _error(text: str, request: bool = False) -> str:
    with pytest.raises(DiagnosticError) as info:
        if request:
            motion_plan_request_from(loads(text, "request.yaml"))
        else:
            _scene(text)
    (diag,) = info.value.diagnostics
    return f"{diag.line}:{diag.column}: {diag.message}"


def test_mbm_scene_objects_and_acm() -> None:
    scene = read_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml")
    boxes = [o for o in scene.objects.values() if isinstance(o, BoxObject)]
    cylinders = [o for o in scene.objects.values() if isinstance(o, CylinderObject)]
    assert (len(boxes), len(cylinders)) == (11, 10)
    assert all(o.static and o.pose.frame == "world" and o.pose.quat_xyzw is not None for o in scene.objects.values())
    assert ("panda_hand", "panda_leftfinger") in scene.allowed_collisions
    assert scene.robot_joint_state["panda_joint1"] == 0.0
    assert load_planning_scene(FIXTURES / "bookshelf_thin_panda" / "scene0004.yaml").keys() == scene.objects.keys()


def test_cylinder_dimensions_are_height_then_radius() -> None:
    scene = _scene(
        "world:\n  collision_objects:\n    - id: can\n      primitives: [{type: cylinder, dimensions: [0.14, 0.03]}]\n"
        "      primitive_poses: [{position: [1, 2, 3], orientation: [0, 0, 0, 1]}]\n"
    )
    can = scene.objects["can"]
    assert isinstance(can, CylinderObject)
    assert (can.length, can.radius) == (0.14, 0.03)
    assert can.pose.xyz == (1.0, 2.0, 3.0)


def test_mapping_forms_integer_types_object_pose_and_multi_primitive_ids() -> None:
    scene = _scene(
        "world:\n  collision_objects:\n    - id: shelf\n      header: {frame_id: world}\n"
        "      pose: {position: {x: 1.0, y: 0.0, z: 0.0}, orientation: {x: 0, y: 0, z: 0.7071068, w: 0.7071068}}\n"
        "      primitives:\n        - {type: 1, dimensions: [0.1, 0.2, 0.3]}\n        - {type: 2, dimensions: [0.05]}\n"
        "      primitive_poses:\n        - {position: {x: 0.5, y: 0, z: 0}}\n        - {position: [0, 0, 1]}\n"
    )
    box, ball = scene.objects["shelf/0"], scene.objects["shelf/1"]
    assert isinstance(box, BoxObject) and isinstance(ball, SphereObject)
    # the object pose (yaw 90 deg) rotates the primitive offset (0.5, 0, 0) onto +y
    assert box.pose.xyz == pytest.approx((1.0, 0.5, 0.0), abs=1e-6)
    assert box.pose.quat_xyzw == pytest.approx((0, 0, math.sqrt(0.5), math.sqrt(0.5)), abs=1e-6)
    assert ball.pose.xyz == pytest.approx((1.0, 0.0, 1.0), abs=1e-6)


def test_errors_point_at_the_value() -> None:
    head = "world:\n  collision_objects:\n    - id: a\n"
    assert _error(head + "      primitives: [{type: cone, dimensions: [1, 1]}]\n      primitive_poses: [{}]\n") == (
        "4:27: collision object 'a': cones are not supported"
    )
    assert _error(head + "      primitives: [{type: box, dimensions: [1, 1]}]\n      primitive_poses: [{}]\n") == (
        "4:44: a box needs 3 dimensions [x, y, z] full extents, got 2"
    )
    assert _error(head + "      primitives: [{type: blob, dimensions: [1]}]\n      primitive_poses: [{}]\n") == (
        "4:27: unknown primitive type the string 'blob'; expected box, sphere or cylinder"
    )
    assert _error(
        head + "      primitives: [{type: sphere, dimensions: [1]}]\n"
        "      primitive_poses: [{orientation: [0, 0, 0, 2]}]\n"
    ) == "5:39: quaternion [x, y, z, w] must have unit norm, got norm 2.0000"
    assert _error(head + "      primitives: [{type: sphere, dimensions: [1]}]\n      primitive_poses: []\n") == (
        "5:24: collision object 'a' has 1 primitive(s) but 0 primitive pose(s)"
    )
    assert _error(
        head + "      meshes: [{vertices: []}]\n      primitives: [{type: sphere, dimensions: [1]}]\n"
        "      primitive_poses: [{}]\n"
    ).startswith("4:15: collision object 'a': meshes in a PlanningScene file are not supported")
    assert _error(
        head + "      primitives: [{type: sphere, dimensions: [x]}]\n      primitive_poses: [{}]\n"
    ) == "4:48: expected a number, got the string 'x'"
    assert _error("foo: 1\n") == (
        "1:1: not a MoveIt PlanningScene: expected a `world` mapping with `collision_objects`"
    )
    assert _scene("robot_model_name: panda\nworld: {}\n").objects == {}


def test_duplicate_keys_are_rejected_by_the_strict_loader() -> None:
    with pytest.raises(DiagnosticError, match="duplicate key 'id'"):
        _scene("world:\n  collision_objects:\n    - id: a\n      id: b\n")


def test_motion_plan_request() -> None:
    request = read_motion_plan_request(FIXTURES / "table_pick_panda" / "request0001.yaml")
    assert request.group_name == "panda_arm"
    assert request.start["panda_joint4"] == -2.356
    assert request.start["panda_finger_joint1"] == 0.065
    assert list(request.goal_positions()) == [f"panda_joint{i}" for i in range(1, 8)]
    assert request.num_planning_attempts == 2
    assert is_motion_plan_request(loads((FIXTURES / "box_panda" / "request0002.yaml").read_text(), "r").data)
    assert not is_planning_scene(loads((FIXTURES / "box_panda" / "request0002.yaml").read_text(), "r").data)


def test_motion_plan_request_errors() -> None:
    base = "start_state: {joint_state: {name: [j1], position: [0]}}\n"
    assert _error(base + "goal_constraints: []\n", request=True) == "2:19: no goal constraints"
    assert _error(
        base + "goal_constraints:\n  - position_constraints: [{}]\n", request=True
    ) == "3:27: position_constraints are not supported: only joint goals can be imported"
    assert _error(
        "start_state: {joint_state: {name: [j1, j2], position: [0]}}\ngoal_constraints: [{}]\n", request=True
    ) == "1:55: 2 joint name(s) but 1 position(s)"
    assert _error(
        base + "goal_constraints:\n  - joint_constraints:\n      - {joint_name: j1, position: 1}\n"
        "      - {joint_name: j1, position: 2}\n", request=True
    ) == "5:22: joint 'j1' has two goal constraints"
