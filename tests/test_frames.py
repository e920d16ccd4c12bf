"""Named frames: the frame walk, its math, plain-validate errors at the line, and runs with poses in frames."""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.planning.targets import frame_world, in_box, start_poses
from manipctl.spec.frames import AnchorKind, FrameError, frame_chain
from manipctl.spec.poses import Pose, Transform
from manipctl.spec.scene import BoxObject, FrameSpec, SceneObject

ROOT = Path(__file__).resolve().parents[1]
QUARTER = math.pi / 2


def _frame(xyz: tuple[float, float, float], yaw: float = 0.0, parent: str = "world") -> FrameSpec:
    return FrameSpec(parent=parent, transform=Transform(xyz=xyz, rpy=(0.0, 0.0, yaw)))


def _box(xyz: tuple[float, float, float], frame: str = "world", mass: float | None = None) -> BoxObject:
    return BoxObject(shape="box", size=(0.02, 0.04, 0.02), pose=Pose(xyz=xyz, frame=frame), mass=mass)


def _top_down(yaw: float = 0.0) -> np.ndarray:
    return np.diag([1.0, -1.0, -1.0])


def _world_only(name: str, kind: AnchorKind) -> pin.SE3:
    assert kind == "world", (name, kind)
    return pin.SE3.Identity()


def _world(
    name: str,
    frames: dict[str, FrameSpec],
    objects: dict[str, SceneObject] | None = None,
    anchor: Callable[[str, AnchorKind], pin.SE3] = _world_only,
    anchors: tuple[str, ...] = (),
) -> pin.SE3:
    T = frame_world(name, frames, objects or {}, {"base", "hand", "tcp"}, anchor, _top_down, anchors=anchors)
    assert T is not None
    return T


# --- the walk and its math ----------------------------------------------------------------------------------
def test_nested_rotated_frames_compose_parent_first() -> None:
    frames = {"tray": _frame((1.0, 0.0, 0.5), QUARTER), "slot": _frame((0.1, 0.0, 0.0), QUARTER, "tray")}
    T = _world("slot", frames)
    # slot is 0.1 m along the tray's x axis, which is world y after the tray's quarter turn
    np.testing.assert_allclose(T.translation, [1.0, 0.1, 0.5], atol=1e-12)
    np.testing.assert_allclose(T.rotation, pin.rpy.rpyToMatrix(0.0, 0.0, math.pi), atol=1e-12)
    chain = frame_chain("slot", frames, {}, ())
    assert (chain.anchor, chain.kind, len(chain.links)) == ("world", "world", 2)


def test_a_quaternion_and_rpy_give_the_same_frame() -> None:
    q = (0.0, 0.0, math.sin(QUARTER / 2), math.cos(QUARTER / 2))
    by_quat = {"f": FrameSpec(transform=Transform(xyz=(0.3, 0.2, 0.1), quat_xyzw=q))}
    by_rpy = {"f": _frame((0.3, 0.2, 0.1), QUARTER)}
    assert _world("f", by_quat).isApprox(_world("f", by_rpy), 1e-12)


def test_a_frame_on_a_link_follows_the_link() -> None:
    frames = {"cam": _frame((0.0, 0.0, 0.05), parent="hand")}
    chain = frame_chain("cam", frames, {}, {"hand"})
    assert (chain.anchor, chain.kind) == ("hand", "link")
    assert not chain.fixed("base") and frame_chain("x", {"x": _frame((0, 0, 0), parent="base")}, {}, {"base"}).fixed(
        "base"
    )
    for z in (0.2, 0.7):
        hand = pin.SE3(pin.rpy.rpyToMatrix(QUARTER, 0.0, 0.0), np.array([0.4, 0.0, z]))

        def anchor(name: str, kind: AnchorKind, hand: pin.SE3 = hand) -> pin.SE3:
            return hand if kind == "link" else pin.SE3.Identity()

        T = _world("cam", frames, anchor=anchor)
        # 5 cm along the hand's z axis, which the roll turned to world -y
        np.testing.assert_allclose(T.translation, [0.4, -0.05, z], atol=1e-12)


def test_a_frame_on_an_object_is_walked_through_or_anchored_on_it() -> None:
    objects: dict[str, SceneObject] = {"tray": _box((0.5, 0.0, 0.1), mass=0.2)}
    objects["tray"] = objects["tray"].model_copy(update={"pose": Pose(xyz=(0.5, 0.0, 0.1), rpy=(0.0, 0.0, QUARTER))})
    frames = {"corner": _frame((0.1, 0.0, 0.0), parent="tray")}
    # at the start: through the object's own pose
    np.testing.assert_allclose(_world("corner", frames, objects).translation, [0.5, 0.1, 0.1], atol=1e-12)
    # during a run: anchored on the object, where it is now
    moved = pin.SE3(np.eye(3), np.array([0.0, 0.3, 0.0]))

    def anchor(name: str, kind: AnchorKind) -> pin.SE3:
        assert (name, kind) == ("tray", "object")
        return moved

    T = _world("corner", frames, objects, anchor=anchor, anchors=("tray",))
    np.testing.assert_allclose(T.translation, [0.1, 0.3, 0.0], atol=1e-12)


def test_objects_start_in_frames_on_other_objects() -> None:
    frames = {"tray": _frame((0.3, 0.1, 0.0), QUARTER)}
    objects: dict[str, SceneObject] = {
        "plate": _box((0.0, 0.0, 0.01), frame="tray"),
        "cup": _box((0.05, 0.0, 0.02), frame="plate", mass=0.1),
    }
    poses = start_poses(objects, frames, {"base"}, lambda link: pin.SE3.Identity(), _top_down)
    np.testing.assert_allclose(poses["plate"].translation, [0.3, 0.1, 0.01], atol=1e-12)
    np.testing.assert_allclose(poses["cup"].translation, [0.3, 0.15, 0.03], atol=1e-12)
    np.testing.assert_allclose(poses["cup"].rotation, pin.rpy.rpyToMatrix(0.0, 0.0, QUARTER), atol=1e-12)


def test_cycles_and_unknown_frames_are_errors_not_recursion() -> None:
    frames = {"a": _frame((0, 0, 0), parent="b"), "b": _frame((0, 0, 0), parent="a")}
    with pytest.raises(FrameError) as exc:
        frame_chain("a", frames, {}, ())
    assert exc.value.kind == "cycle" and str(exc.value) == "frames form a cycle: a -> b -> a"
    objects: dict[str, SceneObject] = {"cube": _box((0, 0, 0), frame="cube")}
    with pytest.raises(FrameError, match="cube -> cube"):
        frame_chain("cube", {}, objects, (), inside=("cube",))
    with pytest.raises(FrameError) as unknown:
        frame_chain("tary", {"tray": _frame((0, 0, 0))}, {}, {"hand"})
    assert unknown.value.kind == "unknown" and unknown.value.names == ("tary",)
    assert "did you mean 'tray'?" in str(unknown.value)


def test_in_box_is_an_oriented_box() -> None:
    T = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, math.pi / 4), np.array([1.0, 0.0, 0.0]))
    size = (0.2, 0.02, 0.1)
    # along the box's long axis (45 deg in the world): inside; the same distance along world x: outside
    assert in_box(np.array([1.0 + 0.09 / math.sqrt(2), 0.09 / math.sqrt(2), 0.0]), T, size)
    assert not in_box(np.array([1.09, 0.0, 0.0]), T, size)


# --- plain validate ---------------------------------------------------------------------------------------------
_TASK = """name: frames
robot: so101
world: tabletop
frames:
  tray: {parent: TRAY_PARENT, transform: {xyz: [0.21, 0.0, 0.0], rpy: [0.0, 0.0, 1.5707963267948966]}}
  zone: {parent: tray, transform: {xyz: [0.2, 0.21, 0.0], rpy: [0.0, 0.0, -1.5707963267948966]}}
objects:
  cube: {shape: box, size: [0.025, 0.025, 0.025], pose: {xyz: [0.0, 0.0, 0.0125], frame: tray}, mass: 0.03}
regions:
  drop: {center: [0.0, 0.0, 0.01], size: [0.06, 0.06, 0.04], frame: zone}
steps:
  - move: home
  - place: {at: [0.0, 0.0, 0.02], frame: PLACE_FRAME}
"""


def _validate(tmp_path: Path, parent: str = "world", place_frame: str = "zone") -> tuple[int, str]:
    path = tmp_path / "task.yaml"
    path.write_text(_TASK.replace("TRAY_PARENT", parent).replace("PLACE_FRAME", place_frame), encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exception is None or isinstance(result.exception, SystemExit), result.output
    return result.exit_code, result.output


def test_the_frames_task_is_valid(tmp_path: Path) -> None:
    assert _validate(tmp_path) == (0, "1 file(s) valid\n")


def test_a_cycle_of_frames_is_an_error_at_each_definition(tmp_path: Path) -> None:
    code, out = _validate(tmp_path, parent="zone")
    assert code == 2
    assert "task.yaml:5:18: frames.tray.parent: frames form a cycle: tray -> zone -> tray" in out
    assert "task.yaml:6:18: frames.zone.parent: frames form a cycle: zone -> tray -> zone" in out
    assert "2 error(s)" in out  # the uses of the frames (object, region, place) say nothing more


def test_an_unknown_parent_is_an_error_at_its_line(tmp_path: Path) -> None:
    code, out = _validate(tmp_path, parent="wrold")
    assert code == 2
    assert "task.yaml:5:18: frames.tray.parent: unknown frame 'wrold' (did you mean 'world'?)" in out
    assert "1 error(s)" in out


def test_an_unknown_point_frame_is_an_error_at_its_line(tmp_path: Path) -> None:
    code, out = _validate(tmp_path, place_frame="zome")
    assert code == 2
    assert "task.yaml:13:42: steps[1].place.frame: unknown frame 'zome' (did you mean 'zone'?)" in out


def test_an_object_may_not_start_in_a_moving_frame(tmp_path: Path) -> None:
    code, out = _validate(tmp_path, parent="gripper_link")
    assert code == 2
    assert (
        "task.yaml:8:90: objects.cube.pose.frame: object 'cube' starts in frame 'tray', which moves with robot link "
        "'gripper_link'"
    ) in out


# --- the run -------------------------------------------------------------------------------------------------
def test_objects_in_frames_stand_where_the_frames_put_them(tmp_path: Path) -> None:
    """The collision world, the simulation and the dry run agree on a pose given in a rotated frame."""
    from manipctl.deep import dry_run
    from manipctl.resolve import resolve_task
    from manipctl.robot.se3 import se3
    from manipctl.runtime import RunContext

    path = tmp_path / "task.yaml"
    path.write_text(_TASK.replace("TRAY_PARENT", "world").replace("PLACE_FRAME", "zone"), encoding="utf-8")
    resolved = resolve_task(path)
    ctx = RunContext(resolved, np.random.default_rng(0))
    expected = pin.SE3(pin.rpy.rpyToMatrix(0.0, 0.0, QUARTER), np.array([0.21, 0.0, 0.0125]))
    assert se3(ctx.sim.object_pose("cube")).isApprox(expected, 1e-9)
    assert ctx.world.object_pose("cube").isApprox(expected, 1e-9)
    # the region's center and axes come from its frame: zone is 0.2 m along the tray's x (world y)
    np.testing.assert_allclose(ctx.region_pose("drop").translation, [0.0, 0.2, 0.01], atol=1e-12)
    np.testing.assert_allclose(ctx.point_world((0.0, 0.0, 0.02), "zone"), [0.0, 0.2, 0.02], atol=1e-12)
    report = dry_run(resolved)
    assert not report.findings, report.findings


@pytest.mark.slow
def test_a_box_on_a_quarter_turned_tray_is_picked_and_placed_in_a_framed_region(tmp_path: Path) -> None:
    """Shipped pick_cube with a 2 x 4 cm box given on a tray frame turned 90 deg, placed at a point of a zone
    frame (on the tray) into a region of that frame."""
    from manipctl.interpreter import run_task

    task = (ROOT / "tasks" / "pick_cube.yaml").read_text(encoding="utf-8")
    task = task.replace("size: [0.025, 0.025, 0.025]", "size: [0.02, 0.04, 0.025]")
    task = task.replace("pose: {xyz: [0.21, 0.0, 0.0125]}", "pose: {xyz: [0.0, 0.0, 0.0125], frame: tray}")
    task = task.replace(
        "objects:\n",
        "frames:\n"
        "  tray: {transform: {xyz: [0.21, 0.0, 0.0], rpy: [0.0, 0.0, 1.5707963267948966]}}\n"
        "  zone: {parent: tray, transform: {xyz: [0.2, 0.21, 0.0], rpy: [0.0, 0.0, -1.5707963267948966]}}\n"
        "objects:\n",
    )
    task = task.replace(
        "drop_zone: {center: [0.0, 0.20, 0.01], size: [0.06, 0.06, 0.04]}",
        "drop_zone: {center: [0.0, 0.0, 0.01], size: [0.06, 0.06, 0.04], frame: zone}",
    )
    task = task.replace(
        "place: {at: [0.0, 0.20, 0.02], approach: 0.05}", "place: {at: [0.0, 0.0, 0.02], frame: zone, approach: 0.05}"
    )
    assert task.count("frame: ") == 3
    path = tmp_path / "pick_frames.yaml"
    path.write_text(task, encoding="utf-8")
    report, ctx = run_task(path)
    assert report.status == "succeeded", report.summary_lines()
    # the box was lifted off the tray and now lies in the drop zone, which is at (0, 0.2) in the world
    xyz = np.asarray(ctx.sim.object_pose("cube").xyz)
    assert np.linalg.norm(xyz[:2] - [0.0, 0.2]) < 0.02
    assert ctx.evaluate(ctx.resolved.task.success[0])[0]


def test_a_camera_on_a_free_object_rides_on_it_and_one_on_the_tcp_on_the_tcp_link() -> None:
    import mujoco

    from manipctl.sim.scene import build_scene
    from manipctl.sim.session import Session
    from manipctl.spec.description import load_description
    from manipctl.spec.scene import Camera, World

    desc = load_description("so101")
    objects: dict[str, SceneObject] = {"tray": _box((0.2, 0.0, 0.01), mass=0.1)}
    frames = {"above_tray": _frame((0.0, 0.0, 0.3), parent="tray")}
    cameras = {
        "tray_cam": Camera(frame="above_tray", pose=Transform(xyz=(0.0, 0.0, 0.0), rpy=(math.pi, 0.0, 0.0))),
        "wrist": Camera(frame="tcp", pose=Transform(xyz=(0.0, 0.0, 0.0))),
    }
    scene = build_scene(desc, World(), objects, cameras, frames=frames)
    model = scene.model
    tray_body = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "tray")
    assert int(model.cam_bodyid[model.camera("tray_cam").id]) == tray_body
    assert scene.body_name(int(model.cam_bodyid[model.camera("wrist").id])) == desc.config.tcp.link
    session = Session(scene)
    session.reset(np.zeros(len(scene.joint_names)))
    mujoco.mj_forward(model, session.data)
    np.testing.assert_allclose(session.data.cam_xpos[model.camera("tray_cam").id], [0.2, 0.0, 0.31], atol=1e-9)


@pytest.mark.slow
def test_add_object_and_near_take_frames(tmp_path: Path) -> None:
    from manipctl.interpreter import run_task

    path = tmp_path / "add_in_frame.yaml"
    path.write_text(
        """name: add_in_frame
robot: panda
world: tabletop
frames:
  shelf: {transform: {xyz: [0.4, 0.3, 0.0], rpy: [0.0, 0.0, 1.5707963267948966]}}
steps:
  - add_object:
      name: block
      object: {shape: box, size: [0.03, 0.06, 0.04], pose: {xyz: [0.1, 0.0, 0.02], frame: shelf}, mass: 0.1}
  - wait: 0.2
  - check: {object: block, near: [0.1, 0.0, 0.02], frame: shelf, tolerance: 0.003}
success:
  - {object: block, near: [0.4, 0.4, 0.02], tolerance: 0.003}
""",
        encoding="utf-8",
    )
    report, ctx = run_task(path)
    assert report.status == "succeeded", report.summary_lines()
    # turned with the shelf: the block's long side is along world x
    R = pin.Quaternion(*np.roll(ctx.sim.object_pose("block").quat_xyzw, 1)).toRotationMatrix()
    assert abs(abs(float(R[0, 1])) - 1.0) < 1e-3
    assert ctx.world.object_pose("block").translation[1] == pytest.approx(0.4, abs=1e-9)


def test_a_world_files_frames_are_checked_alone_and_with_the_tasks_robot(tmp_path: Path) -> None:
    worlds = tmp_path / "worlds"
    worlds.mkdir()
    (worlds / "w.yaml").write_text(
        """name: w
frames:
  a: {parent: b, transform: {xyz: [0, 0, 0]}}
  b: {parent: a, transform: {xyz: [0, 0, 0]}}
  c: {parent: panda_hand, transform: {xyz: [0, 0, 0]}}
objects:
  box: {shape: box, size: [0.1, 0.1, 0.1], pose: {xyz: [0.5, 0, 0.05], frame: c}, static: true}
""",
        encoding="utf-8",
    )
    alone = CliRunner().invoke(app, ["validate", str(worlds / "w.yaml")])
    assert alone.exit_code == 2
    # alone, `panda_hand` may be a link of the robot that will use the world: only the cycle is an error
    assert "w.yaml:3:15: frames.a.parent: frames form a cycle: a -> b -> a" in alone.output
    assert "2 error(s)" in alone.output
    (tmp_path / "task.yaml").write_text(
        "name: t\nrobot: panda\nworld: worlds/w.yaml\nsteps:\n  - move: ready\n", encoding="utf-8"
    )
    task = CliRunner().invoke(app, ["validate", str(tmp_path / "task.yaml")])
    assert task.exit_code == 2
    assert (
        "task.yaml:3:8: world: world 'worlds/w.yaml': objects.box.pose.frame: object 'box' starts in frame 'c', "
        "which moves with robot link 'panda_hand'"
    ) in task.output


def test_the_robot_base_stands_in_a_frame_and_objects_on_its_base_link_follow(tmp_path: Path) -> None:
    from manipctl.resolve import resolve_task
    from manipctl.robot.se3 import se3
    from manipctl.runtime import RunContext

    task = """name: base
robot: panda
world:
  robot_base: {xyz: [0.1, 0.0, 0.0], frame: mount}
  frames:
    mount: {transform: {xyz: [0.0, 0.2, 0.0], rpy: [0.0, 0.0, 0.5]}}
objects:
  cube: {shape: box, size: [0.04, 0.04, 0.04], pose: {xyz: [0.5, 0.0, 0.02], frame: panda_link0}, mass: 0.05}
steps:
  - move: ready
"""
    path = tmp_path / "base.yaml"
    path.write_text(task, encoding="utf-8")
    ctx = RunContext(resolve_task(path), np.random.default_rng(0))
    R = pin.rpy.rpyToMatrix(0.0, 0.0, 0.5)
    expected_base = pin.SE3(R, np.array([0.0, 0.2, 0.0]) + R @ np.array([0.1, 0.0, 0.0]))
    assert ctx.T_world_base.isApprox(expected_base, 1e-12)
    np.testing.assert_allclose(ctx.scene.T_world_base, expected_base.homogeneous, atol=1e-9)
    expected_cube = expected_base * pin.SE3(np.eye(3), np.array([0.5, 0.0, 0.02]))
    assert se3(ctx.sim.object_pose("cube")).isApprox(expected_cube, 1e-6)
    assert ctx.world.object_pose("cube").isApprox(expected_cube, 1e-9)
    # on a robot link instead: refused at its line
    path.write_text(task.replace("frame: mount}", "frame: panda_hand}"), encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert "base.yaml:4:45: world.robot_base.frame: the robot base is given in frames on the world only" in (
        result.output
    )


def test_a_frame_on_a_removed_object_fails_the_step_not_the_program(tmp_path: Path) -> None:
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext, StepError

    path = tmp_path / "task.yaml"
    path.write_text(_TASK.replace("TRAY_PARENT", "world").replace("PLACE_FRAME", "zone"), encoding="utf-8")
    text = path.read_text(encoding="utf-8").replace(
        "frames:\n", "frames:\n  on_cube: {parent: cube, transform: {xyz: [0.0, 0.0, 0.1]}}\n"
    )
    path.write_text(text, encoding="utf-8")
    ctx = RunContext(resolve_task(path), np.random.default_rng(0))
    # a frame on a free object follows it
    np.testing.assert_allclose(ctx.frame_pose("on_cube").translation, [0.21, 0.0, 0.1125], atol=1e-6)
    ctx.remove_object("cube")
    with pytest.raises(StepError, match="frame 'on_cube': unknown frame 'cube'"):
        ctx.frame_pose("on_cube")


def test_the_look_ahead_plans_framed_points_in_the_world_in_the_run_and_the_dry_run(tmp_path: Path) -> None:
    """descend.to, place.at and a region given in frames reach the look-ahead's stages as world points, the
    same in the run and in validate --deep (both resolve them through the one frame walk)."""
    from manipctl.deep import DeepSession, _DryRun
    from manipctl.lookahead import sequence_stages
    from manipctl.planning.sequence import Line, PlaceDown, PlaceOption, PlaceQuery
    from manipctl.resolve import resolve_task
    from manipctl.robot.se3 import se3
    from manipctl.runtime import RunContext

    task = _TASK.replace("TRAY_PARENT", "world").replace("PLACE_FRAME", "zone")
    task = task.replace(
        "  - place: {at: [0.0, 0.0, 0.02], frame: zone}\n",
        "  - approach: {object: cube, distance: 0.05}\n"
        "  - descend: {to: [0.0, 0.0, 0.03], frame: tray}\n"
        "  - grasp: {object: cube}\n"
        "  - place: {at: [0.0, 0.0, 0.02], frame: zone}\n"
        "  - place: {region: drop}\n",
    )
    path = tmp_path / "task.yaml"
    path.write_text(task, encoding="utf-8")
    resolved = resolve_task(path)
    ctx = RunContext(resolved, np.random.default_rng(0))
    dry = _DryRun(resolved, DeepSession())
    T_tcp = pin.SE3(ctx.top_down(), np.array([0.1, 0.1, 0.2]))
    T_tcp_obj = pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.03]))  # the cube 3 cm beyond the TCP
    T_picked = se3(ctx.object_pose("cube"))
    query = PlaceQuery(T_tcp, "cube", T_tcp_obj, T_picked, ctx.world)
    steps = resolved.task.steps
    run_stages = sequence_stages(resolved, steps, 1, ctx.place_function, lambda s: None, ctx.point_world).stages
    dry_stages = sequence_stages(resolved, steps, 1, dry.place_function, lambda s: None, dry.point_world).stages
    assert [type(s).__name__ for s in run_stages] == ["PreGrasp", "Line", "Hold", "PlaceDown", "PlaceDown"]
    placed: list[list[PlaceOption]] = []
    for stages in (run_stages, dry_stages):
        line = stages[1]
        assert isinstance(line, Line) and line.to is not None
        # the tray is 0.21 m along world x, so its origin plus 3 cm up
        np.testing.assert_allclose(line.to, [0.21, 0.0, 0.03], atol=1e-12)
        # the cube is set down at the zone's origin (world (0, 0.2)) and at the drop region's center in the zone
        for stage in (stages[3], stages[4]):
            assert isinstance(stage, PlaceDown)
            options = stage.target(query)
            assert isinstance(options, tuple) and options
            for option in options:
                np.testing.assert_allclose((option.T_place * T_tcp_obj).translation[:2], [0.0, 0.2], atol=1e-9)
            placed.append(list(options))
    for a, b in zip(placed[:2], placed[2:], strict=True):
        assert [o.key for o in a] == [o.key for o in b]
        for x, y in zip(a, b, strict=True):
            assert x.T_place.isApprox(y.T_place, 1e-12)


def test_a_place_in_turned_frames_is_requested_in_the_world_by_the_run_and_the_dry_run(tmp_path: Path) -> None:
    """place.at / place.tcp in a frame and a region in a tilted frame reach planning.placement as world values:
    the point through the frame, the region's center in the world and its box's world-axis bounds (so the top
    the support search accepts is the tilted box's highest point). The run and validate --deep agree."""
    from manipctl.deep import DeepSession, _DryRun
    from manipctl.planning.placement import place_point, world_box
    from manipctl.resolve import resolve_task
    from manipctl.runtime import RunContext
    from manipctl.spec.steps.place import Place

    # a box 0.2 x 0.1 x 0.02 turned 90 deg about z: 0.1 x 0.2 x 0.02 in the world; tilted 90 deg about x as well
    R = pin.rpy.rpyToMatrix(math.pi / 2, 0.0, math.pi / 2)
    center, size = world_box(pin.SE3(R, np.array([0.3, 0.1, 0.05])), (0.2, 0.1, 0.02))
    np.testing.assert_allclose(center, [0.3, 0.1, 0.05], atol=1e-12)
    np.testing.assert_allclose(size, np.abs(R) @ np.array([0.2, 0.1, 0.02]), atol=1e-12)
    np.testing.assert_allclose(sorted(size), [0.02, 0.1, 0.2], atol=1e-12)

    task = _TASK.replace("TRAY_PARENT", "world").replace("PLACE_FRAME", "tray")
    task = task.replace(
        "  drop: {center: [0.0, 0.0, 0.01], size: [0.06, 0.06, 0.04], frame: zone}\n",
        "  drop: {center: [0.0, 0.0, 0.01], size: [0.06, 0.06, 0.04], frame: zone}\n"
        "  slot: {center: [0.05, 0.0, 0.02], size: [0.1, 0.04, 0.02], frame: tilted}\n",
    ).replace(
        "frames:\n",
        "frames:\n  tilted: {parent: tray, transform: {xyz: [0.0, 0.0, 0.1], rpy: [1.5707963267948966, 0.0, 0.0]}}\n",
    )
    task = task.replace(
        "  - place: {at: [0.0, 0.0, 0.02], frame: tray}\n",
        "  - place: {at: [0.1, 0.0, 0.02], frame: tray}\n"
        "  - place: {tcp: [0.1, 0.0, 0.05], frame: tray}\n"
        "  - place: {region: slot}\n",
    )
    path = tmp_path / "task.yaml"
    path.write_text(task, encoding="utf-8")
    resolved = resolve_task(path)
    ctx = RunContext(resolved, np.random.default_rng(0))
    dry = _DryRun(resolved, DeepSession())
    at, tcp, slot = (entry.body for entry in resolved.task.steps[1:4])
    assert isinstance(at, Place) and isinstance(tcp, Place) and isinstance(slot, Place)
    # the tray is at world (0.21, 0, 0), turned 90 deg about z: its x is the world's y
    run_at, run_tcp, run_slot = ctx.place_request(at), ctx.place_request(tcp), ctx.place_request(slot)
    assert run_at.at == pytest.approx((0.21, 0.1, 0.02), abs=1e-12) and run_at.tcp is None
    assert run_tcp.tcp == pytest.approx((0.21, 0.1, 0.05), abs=1e-12) and run_tcp.at is None
    # the slot: tray-turned, then tilted about the tray's x (the world's y): its z (0.02 m) along the world's x,
    # its 0.04 m side vertical
    assert run_slot.region == "slot"
    assert run_slot.region_center == pytest.approx((0.21 + 0.02, 0.05, 0.1), abs=1e-12)
    assert run_slot.region_size == pytest.approx((0.02, 0.1, 0.04), abs=1e-12)
    assert place_point(None, run_slot.region_center, run_slot.region_size) == (
        pytest.approx((0.23, 0.05), abs=1e-12), pytest.approx(0.1 + 0.02 + 0.005, abs=1e-12))
    for step, run in ((at, run_at), (tcp, run_tcp), (slot, run_slot)):
        assert dry.place_request(step) == run
