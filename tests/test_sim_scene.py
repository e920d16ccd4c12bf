"""The MuJoCo scene: composition from robot.yaml + world + task objects, name maps, frames, FK agreement."""

from __future__ import annotations

import math
from functools import cache
from pathlib import Path

import mujoco
import numpy as np
import pytest

from manipctl.geometry import rpy_matrix
from manipctl.robot.model import RobotModel
from manipctl.sim.scene import SceneError, build_scene
from manipctl.sim.session import Session
from manipctl.spec.description import load_description
from manipctl.spec.loader import load_file
from manipctl.spec.resources import available_robots, available_worlds, worlds_dir
from manipctl.spec.scene import BoxObject, Camera, World
from manipctl.spec.validation import validate_model

ROBOTS = available_robots()
WORLDS = available_worlds()


@cache
def robot_model(name: str) -> RobotModel:
    """Built once per robot: pinocchio + coal load the collision meshes (seconds for the SO-101)."""
    return RobotModel(load_description(name))


def load_world(name: str) -> World:
    return validate_model(World, load_file(worlds_dir() / f"{name}.yaml"))


def cube(xyz: tuple[float, float, float], mass: float | None = 0.05, frame: str = "world") -> BoxObject:
    return BoxObject.model_validate({"shape": "box", "size": [0.04, 0.04, 0.04], "mass": mass,
                                     "pose": {"xyz": list(xyz), "frame": frame}})


@pytest.fixture(scope="module")
def panda() -> RobotModel:
    return robot_model("panda")


def test_robots_and_worlds_exist() -> None:
    assert "panda" in ROBOTS
    assert {"empty", "tabletop"} <= set(WORLDS)


@pytest.mark.parametrize("world", WORLDS)
@pytest.mark.parametrize("robot", ROBOTS)
def test_every_robot_world_steps_one_second_and_holds_its_pose(robot: str, world: str) -> None:
    model = robot_model(robot)
    scene = build_scene(model.description, load_world(world), joint_names=model.joint_names)
    session = Session(scene)
    q0 = session.q
    tcp0 = session.tcp_pose().xyz
    session.step(1.0)
    assert session.time == pytest.approx(1.0)
    assert session.warnings() == {}
    assert np.linalg.norm(session.tcp_pose().xyz - tcp0) < 1e-3
    assert np.max(np.abs(session.q - q0)) < 1e-3
    # the home pose touches nothing (SRDF pairs excluded, the base on the table is static-static)
    assert session.robot_contacts(include_self=True) == ()


@pytest.mark.parametrize("robot", ROBOTS)
def test_joint_order_is_pinocchio_order(robot: str) -> None:
    model = robot_model(robot)
    default = build_scene(model.description, load_world("empty"))
    assert default.joint_names == model.joint_names
    m = default.model
    for name, qadr, dadr, act in zip(default.joint_names, default.qpos_indices, default.dof_indices,
                                     default.actuator_indices, strict=True):
        assert m.jnt_qposadr[m.joint(name).id] == qadr
        assert m.jnt_dofadr[m.joint(name).id] == dadr
        assert m.actuator_trnid[act][0] == m.joint(name).id
    np.testing.assert_allclose(default.lower, model.lower)
    np.testing.assert_allclose(default.upper, model.upper)
    np.testing.assert_allclose(default.home_configuration(), model.neutral())
    for state in model.description.named_states:
        np.testing.assert_allclose(default.named_configuration(state), model.named_configuration(state))


@pytest.mark.parametrize("robot", ROBOTS)
def test_pinocchio_and_mujoco_tcp_agree(robot: str) -> None:
    model = robot_model(robot)
    world = World.model_validate({"robot_base": {"xyz": [0.1, -0.2, 0.05], "rpy": [0.0, 0.0, 0.7]}})
    scene = build_scene(model.description, world, joint_names=model.joint_names)
    session = Session(scene)
    rng = np.random.default_rng(7)
    for _ in range(20):
        q = rng.uniform(model.lower, model.upper)
        T_base_tcp = model.fk(q)
        T_world_tcp = scene.T_world_base @ T_base_tcp.homogeneous
        mj = session.tcp_pose_at(q).matrix()
        np.testing.assert_allclose(mj[:3, 3], T_world_tcp[:3, 3], atol=1e-9)
        np.testing.assert_allclose(mj[:3, :3], T_world_tcp[:3, :3], atol=1e-9)


def test_panda_maps_mimic_gripper_and_tcp(panda: RobotModel) -> None:
    scene = build_scene(panda.description, load_world("tabletop"), joint_names=panda.joint_names)
    assert [(m.name, m.leader, m.multiplier) for m in scene.mimic] == [
        ("panda_finger_joint2", "panda_finger_joint1", 1.0)
    ]
    assert scene.joint_qpos["panda_finger_joint2"] == scene.model.joint("panda_finger_joint2").qposadr[0]
    gripper = scene.gripper
    assert gripper is not None
    assert {scene.body_name(b) for b in gripper.jaw_body_ids} == {"panda_leftfinger", "panda_rightfinger"}
    assert gripper.joint_to_width(0.02) == pytest.approx(0.04)
    assert gripper.width_to_joint(0.05) == pytest.approx(0.025)
    assert gripper.width_to_joint(0.5) == pytest.approx(0.04)  # clipped to the joint range
    assert scene.model.body_gravcomp[scene.links["panda_link3"]] == 1.0
    assert scene.model.site_bodyid[scene.tcp_site_id] == scene.links["panda_hand_tcp"]
    kp = scene.model.actuator_gainprm[scene.joint_actuator["panda_joint1"], 0]
    assert kp == pytest.approx(panda.description.config.simulation.actuators["panda_joint1"].kp)
    assert scene.model.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC


def test_objects_free_and_static(panda: RobotModel) -> None:
    scene = build_scene(panda.description, load_world("tabletop"),
                        {"cube": cube((0.5, 0.1, 0.02)), "block": cube((0.5, -0.2, 0.02), mass=None)})
    m = scene.model
    free, table, block = scene.objects["cube"], scene.objects["table"], scene.objects["block"]
    assert free.movable and free.qpos_address is not None
    assert m.jnt_type[m.body_jntadr[free.body_id]] == mujoco.mjtJoint.mjJNT_FREE
    assert m.body_mass[free.body_id] == pytest.approx(0.05)
    # solid cube of side a: I = m a^2 / 6
    np.testing.assert_allclose(m.body_inertia[free.body_id], 0.05 * 0.04**2 / 6.0)
    np.testing.assert_allclose(m.qpos0[free.qpos_address:free.qpos_address + 3], [0.5, 0.1, 0.02])
    for static in (table, block):
        assert not static.movable and static.qpos_address is None
        assert m.body_jntnum[static.body_id] == 0
    assert m.geom_friction[table.geom_ids[0]][0] == pytest.approx(0.8)


def test_object_pose_in_another_objects_frame(panda: RobotModel) -> None:
    objects = {"base_box": cube((0.5, 0.0, 0.02), mass=None), "top": cube((0.0, 0.0, 0.04), frame="base_box")}
    scene = build_scene(panda.description, load_world("tabletop"), objects)
    session = Session(scene)
    np.testing.assert_allclose(session.object_pose("top").xyz, [0.5, 0.0, 0.06], atol=1e-12)


def test_robot_base_placement(panda: RobotModel) -> None:
    world = World.model_validate({"robot_base": {"xyz": [1.0, 2.0, 0.5], "rpy": [0.0, 0.0, math.pi / 2]}})
    scene = build_scene(panda.description, world)
    session = Session(scene)
    base = session.link_pose("panda_link0")
    np.testing.assert_allclose(base.xyz, [1.0, 2.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(base.rotation, rpy_matrix(0.0, 0.0, math.pi / 2), atol=1e-12)


def test_object_pose_in_the_robot_base_frame(panda: RobotModel) -> None:
    world = World.model_validate({"floor": True, "robot_base": {"xyz": [1.0, 0.0, 0.2], "rpy": [0.0, 0.0, math.pi]}})
    scene = build_scene(panda.description, world, {"c": cube((0.5, 0.0, -0.18), frame="panda_link0")})
    np.testing.assert_allclose(Session(scene).object_pose("c").xyz, [0.5, 0.0, 0.02], atol=1e-12)


def test_camera_optical_frame_converted(panda: RobotModel) -> None:
    scene = build_scene(panda.description, load_world("tabletop"))
    session = Session(scene)
    session.step(0.002)
    info = scene.cameras["overhead"]
    assert (info.width, info.height, info.fovy) == (640, 480, 58.0)
    m, d = scene.model, session.data
    R_world_mjcam = np.array(d.cam_xmat[info.camera_id]).reshape(3, 3)
    # optical frame of the world file: rpy (pi, 0, -pi/2), so optical z (view direction) is world -z
    R_world_optical = rpy_matrix(math.pi, 0.0, -math.pi / 2)
    np.testing.assert_allclose(R_world_mjcam @ [0, 0, -1], R_world_optical[:, 2], atol=1e-12)
    np.testing.assert_allclose(R_world_mjcam[:, 0], R_world_optical[:, 0], atol=1e-12)  # x right in both
    np.testing.assert_allclose(R_world_mjcam[:, 1], -R_world_optical[:, 1], atol=1e-12)  # y up vs y down
    np.testing.assert_allclose(d.cam_xpos[info.camera_id], [0.35, 0.0, 0.75], atol=1e-12)
    assert m.cam_fovy[info.camera_id] == pytest.approx(58.0)


def test_camera_on_a_robot_link(panda: RobotModel) -> None:
    cam = Camera.model_validate({"frame": "panda_hand", "pose": {"xyz": [0.05, 0.0, 0.05]}})
    scene = build_scene(panda.description, load_world("empty"), cameras={"wrist": cam})
    assert scene.model.cam_bodyid[scene.cameras["wrist"].camera_id] == scene.links["panda_hand"]


def test_default_light_and_floor(panda: RobotModel) -> None:
    scene = build_scene(panda.description, load_world("empty"))
    assert scene.model.nlight >= 1
    assert scene.model.geom("floor").type == mujoco.mjtGeom.mjGEOM_PLANE
    no_floor = build_scene(panda.description, load_world("tabletop"))
    assert mujoco.mj_name2id(no_floor.model, mujoco.mjtObj.mjOBJ_GEOM, "floor") < 0


@pytest.mark.parametrize(
    ("objects", "message"),
    [
        ({"table": cube((0.5, 0.0, 0.02))}, "already used"),
        ({"panda_hand": cube((0.5, 0.0, 0.02))}, "already used"),
        ({"c": cube((0.5, 0.0, 0.02), frame="nowhere")}, "unknown frame 'nowhere'"),
        ({"c": cube((0.5, 0.0, 0.02), frame="panda_hand")}, "moves with robot link"),
    ],
)
def test_scene_errors(panda: RobotModel, objects: dict[str, BoxObject], message: str) -> None:
    with pytest.raises(SceneError, match=message):
        build_scene(panda.description, load_world("tabletop"), objects)


def test_mesh_object(panda: RobotModel, tmp_path: Path) -> None:
    # a unit tetrahedron (Wavefront OBJ; MuJoCo reads only binary STL), scaled to 5 cm
    (tmp_path / "tet.obj").write_text(
        "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 0 0 1\nf 1 3 2\nf 1 2 4\nf 1 4 3\nf 2 3 4\n"
    )
    from manipctl.spec.scene import MeshObject

    obj = MeshObject.model_validate({"shape": "mesh", "file": "tet.obj", "scale": [0.05, 0.05, 0.05], "mass": 0.1,
                                     "pose": {"xyz": [0.5, 0.0, 0.1]}})
    scene = build_scene(panda.description, load_world("empty"), {"tet": obj}, task_dir=tmp_path)
    assert scene.model.body_mass[scene.objects["tet"].body_id] == pytest.approx(0.1)
    with pytest.raises(SceneError, match="mesh file not found"):
        build_scene(panda.description, load_world("empty"), {"tet": obj}, task_dir=tmp_path / "missing")


@pytest.mark.parametrize("robot", [r for r in ROBOTS if load_description(r).config.collision_overrides])
def test_collision_overrides(robot: str) -> None:
    from manipctl.sim.scene import DEFAULT_CONAFFINITY, DEFAULT_CONTYPE, MOVABLE_CONAFFINITY, MOVABLE_CONTYPE

    description = load_description(robot)
    scene = build_scene(description, load_world("tabletop"))
    m = scene.model
    for link, override in description.config.collision_overrides.items():
        body = scene.links[link]
        geoms = [g for g in range(m.ngeom) if m.geom_bodyid[g] == body]
        files = {Path(scene.spec.mesh(m.mesh(int(m.geom_dataid[g])).name).file).name: g
                 for g in geoms if m.geom_type[g] == mujoco.mjtGeom.mjGEOM_MESH}
        for i in range(len(override.primitives)):
            assert m.geom(f"{link}/override{i}").bodyid == body
        if override.drop == "all":
            assert not files
        else:
            assert not set(override.drop) & set(files)
        for name in override.no_object_contact:
            g = files[name]
            # no contact with movable objects either way round; still with the robot and static obstacles
            assert m.geom_contype[g] & MOVABLE_CONAFFINITY == 0 and MOVABLE_CONTYPE & m.geom_conaffinity[g] == 0
            assert (m.geom_contype[g] & DEFAULT_CONAFFINITY) or (DEFAULT_CONTYPE & m.geom_conaffinity[g])
