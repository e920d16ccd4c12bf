"""The generator of feasible tasks (manipctl.bench.taskgen) and `manipctl bench tasks`.

Every generated task must pass the real validator, and the invariants it was built to satisfy are re-derived
here from the written task file alone (workspace, jaw width, hand clearance, free space, resting heights).
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
import yaml

from manipctl.bench.taskgen import (
    CATEGORIES,
    PROFILES,
    GeneratedTask,
    Item,
    closing_yaw,
    footprint_corners,
    free_yaws,
    generate_task,
    generate_tasks,
    grasp_height,
    grasp_yaws,
    grasp_z,
    in_start_zone,
    rectangles_overlap,
    width_across,
    write_task,
)
from manipctl.bench.tasks import failure_cause, normalize, run_one
from manipctl.spec.validate import check_file

SEED = 7
COUNT = 40


@pytest.fixture(scope="module")
def generated() -> list[GeneratedTask]:
    return generate_tasks(COUNT, SEED)


@pytest.fixture(scope="module")
def written(generated: list[GeneratedTask], tmp_path_factory: pytest.TempPathFactory) -> list[Path]:
    directory = tmp_path_factory.mktemp("generated")
    return [write_task(t, directory) for t in generated]


def test_every_generated_task_validates(generated: list[GeneratedTask], written: list[Path]) -> None:
    assert len(written) == COUNT
    for task, path in zip(generated, written, strict=True):
        assert check_file(path) == [], task.name
        # the file is the user format: it reads back into the same mapping
        assert yaml.safe_load(path.read_text(encoding="utf-8")) == task.data


def test_the_tasks_cover_every_category_and_feature(generated: list[GeneratedTask]) -> None:
    assert {t.robot for t in generated} == {"panda", "so101"}
    assert {t.category for t in generated} == set(CATEGORIES)
    tags = {tag for t in generated for tag in t.tags}
    for tag in ("shape:box", "shape:cylinder", "shape:sphere", "size:tall", "size:flat", "place:region",
                "place:point", "place:platform", "obstacle:object", "obstacle:place", "grasp:side", "grasp:pick",
                "frame:object", "planner:pilz", "planner:ompl", "objects:many"):
        assert tag in tags, tag


def test_generation_is_deterministic_per_index() -> None:
    assert generate_task(SEED, 5).text() == generate_task(SEED, 5).text()
    assert generate_tasks(8, SEED)[5].text() == generate_task(SEED, 5).text()
    assert generate_task(SEED, 5).text() != generate_task(SEED + 1, 5).text()
    assert all(t.robot == "so101" for t in generate_tasks(6, SEED, "so101"))


# --- the invariants, re-derived from the task file ------------------------------------------------------------
def _frame_world(frames: dict[str, Any], name: str) -> tuple[np.ndarray, float]:
    """(xy, yaw) of a planar task frame in the world, composed through its parents."""
    if name == "world":
        return np.zeros(2), 0.0
    spec = frames[name]
    xy_parent, yaw_parent = _frame_world(frames, spec["parent"])
    assert spec["transform"]["xyz"][2] == 0.0 and spec["transform"]["rpy"][:2] == [0.0, 0.0]
    c, s = math.cos(yaw_parent), math.sin(yaw_parent)
    x, y = spec["transform"]["xyz"][:2]
    return xy_parent + np.array([c * x - s * y, s * x + c * y]), yaw_parent + spec["transform"]["rpy"][2]


def _world_item(name: str, entry: dict[str, Any], frames: dict[str, Any]) -> Item:
    pose = entry["pose"]
    origin, frame_yaw = _frame_world(frames, pose.get("frame", "world"))
    c, s = math.cos(frame_yaw), math.sin(frame_yaw)
    x, y = pose["xyz"][:2]
    xy = origin + np.array([c * x - s * y, s * x + c * y])
    yaw = frame_yaw + (pose.get("rpy") or [0.0, 0.0, 0.0])[2]
    if entry["shape"] == "box":
        half = (entry["size"][0] / 2, entry["size"][1] / 2)
        height = entry["size"][2]
    elif entry["shape"] == "cylinder":
        half, height = (entry["radius"], entry["radius"]), entry["length"]
    else:
        half, height = (entry["radius"], entry["radius"]), 2 * entry["radius"]
    base = pose["xyz"][2] - height / 2
    return Item(name, entry, (float(xy[0]), float(xy[1])), yaw, height, half, entry["shape"], base)


def _surface(obstacles: list[Item], xy: tuple[float, float]) -> float:
    point = footprint_corners(xy, (1e-4, 1e-4), 0.0)
    under = [o for o in obstacles if rectangles_overlap(point, footprint_corners(o.xy, o.half_xy, o.yaw))]
    tops = [o.base + o.height for o in under]
    return max(tops, default=0.0)


def _in_annulus(xy: tuple[float, float], r_min: float, r_max: float, azimuth: float) -> bool:
    r = math.hypot(*xy)
    return r_min - 1e-3 <= r <= r_max + 1e-3 and abs(math.atan2(xy[1], xy[0])) <= azimuth + 1e-3


def test_feasibility_invariants_hold_in_the_files(generated: list[GeneratedTask]) -> None:
    for task in generated:
        data = task.data
        p = PROFILES[task.robot]
        frames = data.get("frames", {})
        items = {n: _world_item(n, e, frames) for n, e in data["objects"].items()}
        movable = [i for i in items.values() if not i.entry.get("static")]
        obstacles = [i for i in items.values() if i.entry.get("static")]
        kinds = dict(task.grasps)
        assert set(kinds) == {o.name for o in movable}, task.name
        for obj in movable:
            assert abs(obj.base) < 1e-3, f"{task.name}: {obj.name} does not stand on the table"
            recorded = next(o for o in task.objects if o.name == obj.name)
            assert math.dist(obj.xy, recorded.xy) < 2e-3, f"{task.name}: {obj.name} is not where it was built"
            if kinds[obj.name] == "side":
                assert p.side is not None
                assert _in_annulus(obj.xy, p.side.r_min, p.side.r_max, p.side.azimuth), task.name
                assert width_across(obj, math.atan2(obj.xy[1], obj.xy[0]) + math.pi / 2) <= p.width[1] + 1e-3
                continue
            assert _in_annulus(obj.xy, p.top.r_min, p.top.r_max, p.top.azimuth), f"{task.name}: {obj.name}"
            assert p.height[0] - 1e-3 <= obj.height <= max(p.height[1], 2 * p.width[1]) + 1e-3
            z = grasp_z(p, obj)
            assert z <= p.max_grasp_z + 1e-3 and z >= obj.height - p.grasp_depth - 1e-3, task.name
            for step in task.data["steps"]:
                for kind in ("approach", "descend"):
                    if kind in step and step[kind].get("object") == obj.name:
                        assert step[kind].get("height", 0.0) == pytest.approx(grasp_height(p, obj)), task.name
            # a non-empty set of grasps: some yaw opens around the object and keeps the hand off every obstacle
            allowed = free_yaws(p, obj, obstacles)
            assert allowed, f"{task.name}: no free grasp yaw for {obj.name}"
            for o in obstacles:
                assert not in_start_zone(p, footprint_corners(o.xy, o.half_xy, o.yaw)), f"{task.name}: {o.name}"
                if o.name != "platform":
                    assert o.height <= z + p.max_obstacle_height + 1e-3, f"{task.name}: {o.name}"
            if task.category == "narrow_gap":
                opening = [y for y in grasp_yaws(obj) if width_across(obj, closing_yaw(p, y)) <= p.width[1]]
                assert len(allowed) < len(opening), f"{task.name}: the walls block no yaw"
        # nothing overlaps (objects, obstacles and the platforms under place targets stand apart)
        footprints = [(i.name, footprint_corners(i.xy, i.half_xy, i.yaw)) for i in items.values()]
        for a in range(len(footprints)):
            for b in range(a + 1, len(footprints)):
                assert not rectangles_overlap(footprints[a][1], footprints[b][1]), (task.name, footprints[a][0],
                                                                                    footprints[b][0])
        _check_places(task, items, obstacles)


def _check_places(task: GeneratedTask, items: dict[str, Item], obstacles: list[Item]) -> None:
    p = PROFILES[task.robot]
    places = [s["place"] for s in task.data["steps"] if "place" in s]
    assert len(places) == len(task.places) == len(task.grasps), task.name
    for body, (name, xy, rest) in zip(places, task.places, strict=True):
        obj = items[name]
        surface = _surface(obstacles, xy)
        assert rest == pytest.approx(surface + obj.height / 2, abs=2e-3), task.name
        annulus = p.side if dict(task.grasps)[name] == "side" else p.top
        assert annulus is not None and _in_annulus(xy, annulus.r_min, annulus.r_max, annulus.azimuth), task.name
        for other in items.values():
            if other.name != name and not other.entry.get("static"):
                assert math.dist(xy, other.xy) > max(other.half_xy) + max(obj.half_xy), task.name
        if "at" in body:
            assert body["at"] == pytest.approx([xy[0], xy[1], rest], abs=1e-3)
        else:
            region = task.data["regions"][body["region"]]
            center, size = np.array(region["center"]), np.array(region["size"])
            assert np.allclose(center[:2], xy, atol=1e-3)
            # the object, resting there, is inside the region (its z extent is a tolerance around that)
            assert center[2] - size[2] / 2 <= rest <= center[2] + size[2] / 2, task.name
            assert np.all(size[:2] >= 2 * max(obj.half_xy) + 0.04)


def test_generated_grasp_poses_are_reachable_by_the_robots_ik(generated: list[GeneratedTask]) -> None:
    """The annuli were measured with the project's IK: re-check the grasps and pre-grasps of some tasks."""
    pin = pytest.importorskip("pinocchio")
    from manipctl.planning.targets import top_down_rotation
    from manipctl.robot.kinematics import IkOptions, IkSolver, IkSuccess
    from manipctl.robot.model import RobotModel
    from manipctl.spec.description import load_description

    options = IkOptions(solver="trac", timeout=None, max_iterations=3000, attempts=3)
    rng = np.random.default_rng(0)
    for robot in ("panda", "so101"):
        desc = load_description(robot)
        model = RobotModel(desc)
        solver = IkSolver(model, desc.config.arm_group)
        q0 = model.named_configuration(desc.config.home, model.neutral())
        p = PROFILES[robot]
        tasks = [t for t in generated if t.robot == robot][:6]
        for task in tasks:
            for obj in task.objects:
                if dict(task.grasps)[obj.name] == "side":
                    continue
                yaw = task.allowed_yaws[obj.name][0]
                R = top_down_rotation(desc.config, np.eye(3), yaw)
                for dz in (0.0, p.pre_grasp):
                    T = pin.SE3(R, np.array([obj.xy[0], obj.xy[1], grasp_z(p, obj) + dz]))
                    assert isinstance(solver.solve(T, q0, rng, options=options), IkSuccess), (task.name, dz)


def test_deep_validation_finds_nothing_where_todays_rules_suffice(
    generated: list[GeneratedTask], written: list[Path]
) -> None:
    """`validate --deep` on categories whose every step today's rules already plan. Not asserted: narrow gaps and
    obstacles (today's first reachable grasp yaw may be a blocked one, issue 13 section 3), side grasps (IK
    solutions at a joint limit, sections 2-3) and task frames (section 4)."""
    pytest.importorskip("pinocchio")
    from manipctl.deep import DeepSession, check_file_deep

    session = DeepSession()
    plain = ("pick_place", "multi_object", "platform", "planners", "pick_step")
    checked = 0
    for task, path in zip(generated, written, strict=True):
        if task.category in plain and checked < 12:
            assert check_file_deep(path, session) == [], task.name
            checked += 1
    assert checked == 12


# --- the bench --------------------------------------------------------------------------------------------------
def test_failure_causes_group_alike_messages() -> None:
    a = ("Cartesian path only 90% feasible (min_fraction 100%): Cartesian path feasible for 90.0 % only "
         "(min_fraction 100.0 %): the state with the TCP at [0.4146, 0.394, 0.0663] m is in collision")
    b = ("Cartesian path only 85% feasible (min_fraction 100%): Cartesian path feasible for 85.0 % only "
         "(min_fraction 100.0 %): the state with the TCP at [0.3, -0.1, 0.02] m is in collision")
    collides = "Cartesian path only N% feasible ... the state with the TCP at V m is in collision"
    assert normalize(a) == normalize(b) == collides
    limits = "Cartesian path only 0% feasible (min_fraction 100%): the start state violates joint limits"
    assert normalize(limits) == "Cartesian path only N% feasible ... the start state violates joint limits"
    assert normalize("object 'cup': pose frame 'tray' is not supported here (use 'world')") == (
        "object X ... pose frame X is not supported here")
    step = SimpleNamespace(status="failed", type="place", name="place#6", message=a)
    report = SimpleNamespace(steps=[SimpleNamespace(status="succeeded"), step], checks=[])
    assert failure_cause(report)[0] == "place: " + normalize(a)
    checks = [SimpleNamespace(passed=True, description="cube upright", detail=""),
              SimpleNamespace(passed=False, description="cube in bin", detail="cube at (0.1, 0.2, 0.3)")]
    report = SimpleNamespace(steps=[SimpleNamespace(status="succeeded")], checks=checks)
    cause, message, _ = failure_cause(report, [{"object": "cube", "upright": True},
                                               {"object": "cube", "in_region": "bin"}])
    assert cause == "check: in_region" and "cube at (0.1, 0.2, 0.3)" in message


# Generated tasks that today's runtime carries out (from `manipctl bench tasks --generate 200 --seed 0`), one per
# kind of scene and both robots; each runs in 1-3 s.
SIMULATED = [
    (0, 1),  # so101 platform: placed onto a raised box
    (0, 7),  # panda obstacles: boxes by the object and by the place
    (0, 12),  # panda pick_step: `pick` with planner candidates
    (0, 80),  # so101 multi_object: two objects in turn
    (0, 88),  # panda planners: Pilz PTP / LIN and an OMPL override
    (0, 106),  # panda pick_place
]


@pytest.mark.slow
@pytest.mark.parametrize(("seed", "index"), SIMULATED)
def test_generated_tasks_run_in_simulation(seed: int, index: int, tmp_path: Path) -> None:
    task = generate_task(seed, index)
    result = run_one(task, tmp_path)
    assert result.succeeded, f"{task.name}: {result.cause}: {result.message}"
    assert result.category == task.category and result.cause == ""
    # every pick and place really moved the object: a simulated run of several seconds
    assert result.exec_s > 2.0 * len(task.places)


@pytest.mark.slow
def test_bench_tasks_command_reports_per_category(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from manipctl.cli import app

    out = CliRunner().invoke(app, ["bench", "tasks", "--generate", "1", "--seed", "0", "--robot", "panda",
                                   "--format", "json", "--keep", str(tmp_path)])
    assert out.exit_code == 0, out.output
    result = json.loads(out.output)
    task = generate_task(0, 0, "panda")
    assert result["generated"] == 1 and result["robot"] == "panda"
    assert set(result["by_category"]) == {task.category}
    assert result["by_category"][task.category]["n"] == 1
    assert (tmp_path / f"{task.name}.yaml").read_text(encoding="utf-8") == task.text()
    assert sum(result["failures"].values()) == 1 - result["succeeded"]
