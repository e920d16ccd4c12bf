"""The simulated scene, composed with MjSpec in layers: robot (URDF + robot.yaml) -> world -> task objects.

No XML is templated: the robot comes from the same URDF pinocchio reads (`MjSpec.from_file`), and
everything else is added as spec elements. `build_scene` compiles the result and returns the model with
explicit name maps, so nothing downstream depends on MuJoCo's internal ordering:

- robot joints: `Scene.joint_names` is the pinocchio configuration order (`RobotModel.joint_names`, mimic
  joints folded); `Scene.qpos_indices[i]` / `dof_indices[i]` / `actuator_indices[i]` are MuJoCo's
  addresses of joint `joint_names[i]`. Mimic joints (a URDF `<mimic>` becomes a MuJoCo joint equality) are
  listed in `Scene.mimic` and follow their leader.
- objects: `Scene.objects[name]` gives the body, geoms and (for free objects) the freejoint's qpos address.
- links: `Scene.links[link]` is the body of a URDF link (`fusestatic` is off, so fixed links stay bodies).

Frames: MuJoCo's world frame is the scene's world frame; the robot base stands at `World.robot_base`.
Cameras are given as optical frames (z forward, x right, y down) and converted to MuJoCo cameras, which
look along their -z axis with y up.
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import mujoco
import numpy as np

from manipctl.errors import UserError
from manipctl.geometry import homogeneous, quat_matrix, rpy_matrix
from manipctl.geometry import transform_matrix as geometry_transform_matrix
from manipctl.robot.hulls import collision_hull_urdf
from manipctl.spec.description import RobotDescription
from manipctl.spec.frames import FrameError, frame_chain
from manipctl.spec.poses import Pose, Transform
from manipctl.spec.resources import PACKAGE_PREFIX, resolve_uri, worlds_dir
from manipctl.spec.robot import PrimitiveGeometry
from manipctl.spec.scene import (
    BoxObject,
    Camera,
    CylinderObject,
    FrameSpec,
    Light,
    MeshObject,
    SceneObject,
    SphereObject,
    World,
)

TCP_SITE = "manipctl_tcp"
"""Name of the site added at the robot's TCP (robot.yaml `tcp.link` + `tcp.offset`)."""
FLOOR_GEOM = "floor"
"""Name of the floor plane geom (in the world body)."""

# Collision classes (MuJoCo collides two geoms when contype1 & conaffinity2 or contype2 & conaffinity1):
# robot and static geoms 1/1, movable objects 2/3, robot meshes kept off movable objects 4/5. So movable
# objects touch everything but the "no_object_contact" meshes, which still touch the robot and the statics.
DEFAULT_CONTYPE, DEFAULT_CONAFFINITY = 1, 1
MOVABLE_CONTYPE, MOVABLE_CONAFFINITY = 2, 3
NO_OBJECT_CONTYPE, NO_OBJECT_CONAFFINITY = 4, 5

_DEFAULT_FRICTION = (1.0, 0.005, 0.0001)
"""MuJoCo's default [sliding, torsional, rolling] friction; a scalar friction replaces the first entry."""
_ROBOT_RGBA = (0.75, 0.75, 0.78, 1.0)
_OBJECT_RGBA = (0.2, 0.5, 0.85, 1.0)
_STATIC_RGBA = (0.6, 0.6, 0.6, 1.0)
_FLOOR_RGBA = (0.45, 0.47, 0.5, 1.0)
_OPTICAL_TO_MUJOCO_CAMERA = np.diag([1.0, -1.0, -1.0])
"""R_optical_mjcam: a MuJoCo camera has x right, y up, looks along -z; the optical frame has y down, z forward."""


class SceneError(UserError):
    """The scene cannot be built from the given robot, world and objects (exit code 2 at the CLI)."""


# --- rotations: manipctl.geometry (quaternions are [x, y, z, w] like the file format unless named wxyz) ------


def matrix_quat_wxyz(rotation: np.ndarray) -> np.ndarray:
    """Quaternion [w, x, y, z] of a rotation matrix in MuJoCo's order and arithmetic (`mju_mat2Quat`): the
    poses the simulation reports are MuJoCo's to the last bit."""
    quat = np.zeros(4)
    mujoco.mju_mat2Quat(quat, np.ascontiguousarray(rotation, dtype=float).reshape(9))
    return quat


def transform_matrix(t: Transform) -> np.ndarray:
    """4x4 matrix of a file-format Transform (xyz plus optional rpy or quaternion)."""
    return geometry_transform_matrix(t.xyz, t.quat_xyzw, t.rpy)


# --- name maps of the compiled scene ------------------------------------------------------------------------
@dataclass(frozen=True)
class ObjectInfo:
    """A world or task object in the compiled model."""

    name: str
    body_id: int
    geom_ids: tuple[int, ...]
    movable: bool
    """A free body (it has a mass and is not static)."""
    qpos_address: int | None
    """First of the freejoint's 7 qpos values (xyz, quaternion wxyz); None for static objects."""
    dof_address: int | None
    """First of the freejoint's 6 dofs; None for static objects."""
    mass: float
    """Body mass [kg] (0 for static objects)."""


@dataclass(frozen=True)
class MimicJoint:
    """A joint that follows another: q = offset + multiplier * q_leader (a MuJoCo joint equality)."""

    name: str
    leader: str
    qpos_address: int
    dof_address: int
    multiplier: float
    offset: float


@dataclass(frozen=True)
class GripperInfo:
    """The gripper in the compiled model."""

    joint: str
    """The joint that sets the width (robot.yaml gripper.width.joint)."""
    joint_index: int
    """Its index in the full configuration (Scene.joint_names)."""
    actuator_id: int
    jaw_body_ids: tuple[int, ...]
    """The two bodies that squeeze an object: the bodies the gripper joints (and their mimics) move, plus the
    gripper joint's parent body when only one jaw moves."""
    finger_geom_ids: frozenset[int]
    """Geoms of robot.yaml gripper.finger_links and of the jaws: contacts that count as finger contacts."""
    width_table: np.ndarray
    """(n, 2) rows of (joint value [rad or m], width [m]), joint values increasing."""
    max_effort: float
    """robot.yaml gripper.max_effort [N or N m]."""
    max_velocity: float
    """Speed limit of the width joint [rad/s or m/s] used to ramp its setpoint."""
    lower: float
    upper: float

    def joint_to_width(self, value: float) -> float:
        """Jaw gap [m] at gripper joint value `value` (piecewise linear, extrapolated at the ends)."""
        return float(_interp_extrapolate(value, self.width_table[:, 0], self.width_table[:, 1]))

    def width_to_joint(self, width: float) -> float:
        """Gripper joint value for a jaw gap `width` [m], clipped to the joint limits."""
        widths = self.width_table[:, 1]
        joints = self.width_table[:, 0]
        if widths[-1] < widths[0]:
            widths, joints = widths[::-1], joints[::-1]
        value = float(_interp_extrapolate(width, widths, joints))
        return min(max(value, self.lower), self.upper)


def _interp_extrapolate(x: float, xs: np.ndarray, ys: np.ndarray) -> float:
    if x <= xs[0]:
        k = 0
    elif x >= xs[-1]:
        k = len(xs) - 2
    else:
        k = int(np.searchsorted(xs, x, side="right")) - 1
    x0, x1, y0, y1 = xs[k], xs[k + 1], ys[k], ys[k + 1]
    return float(y0 + (y1 - y0) * (x - x0) / (x1 - x0))


@dataclass(frozen=True)
class CameraInfo:
    """A camera in the compiled model with the intrinsics MuJoCo does not keep per camera."""

    name: str
    camera_id: int
    width: int
    """[px]"""
    height: int
    """[px]"""
    fovy: float
    """Vertical field of view [deg]."""
    near: float
    """[m]"""
    far: float
    """[m]"""
    depth_noise: float
    """Depth noise std-dev [m]."""


@dataclass(frozen=True)
class Scene:
    """A compiled MuJoCo scene with the maps from names to MuJoCo ids and addresses.

    `model` is MuJoCo's (mutable) MjModel: a Session owns it while it runs. `spec` is kept so that a
    caller can add elements and `spec.recompile(model, data)`; it must then rebuild the maps.
    """

    model: mujoco.MjModel
    spec: mujoco.MjSpec
    robot: RobotDescription
    joint_names: tuple[str, ...]
    """Robot joints in the pinocchio configuration order (mimic joints folded away)."""
    qpos_indices: np.ndarray
    """MuJoCo qpos address of each joint of `joint_names`."""
    dof_indices: np.ndarray
    """MuJoCo dof address of each joint of `joint_names`."""
    actuator_indices: np.ndarray
    """MuJoCo actuator id of each joint of `joint_names`."""
    lower: np.ndarray
    """Joint lower limits in `joint_names` order [rad or m]."""
    upper: np.ndarray
    """Joint upper limits [rad or m]."""
    mimic: tuple[MimicJoint, ...]
    links: dict[str, int]
    """URDF link name -> body id."""
    robot_body_ids: frozenset[int]
    robot_geom_ids: frozenset[int]
    objects: dict[str, ObjectInfo]
    cameras: dict[str, CameraInfo]
    tcp_site_id: int
    gripper: GripperInfo | None
    T_world_base: np.ndarray = field(repr=False)
    """Pose of the robot base link in the world frame (4x4)."""

    @property
    def timestep(self) -> float:
        """Physics time step [s]."""
        return float(self.model.opt.timestep)

    def joint_index(self, name: str) -> int:
        """Index of robot joint `name` in the full configuration."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise KeyError(f"unknown joint '{name}'; joints: {', '.join(self.joint_names)}") from None

    @property
    def joint_qpos(self) -> dict[str, int]:
        """Robot joint name -> qpos address (mimic joints included)."""
        out = {n: int(a) for n, a in zip(self.joint_names, self.qpos_indices, strict=True)}
        out.update({m.name: m.qpos_address for m in self.mimic})
        return out

    @property
    def joint_dof(self) -> dict[str, int]:
        """Robot joint name -> dof address (mimic joints included)."""
        out = {n: int(a) for n, a in zip(self.joint_names, self.dof_indices, strict=True)}
        out.update({m.name: m.dof_address for m in self.mimic})
        return out

    @property
    def joint_actuator(self) -> dict[str, int]:
        """Robot joint name -> actuator id."""
        return {n: int(a) for n, a in zip(self.joint_names, self.actuator_indices, strict=True)}

    def body_name(self, body_id: int) -> str:
        return str(mujoco.mj_id2name(self.model, mujoco.mjtObj.mjOBJ_BODY, body_id) or f"body{body_id}")

    def configuration(self, values: Mapping[str, float], base: np.ndarray | None = None) -> np.ndarray:
        """A full configuration: `base` (default: `home_configuration()`) with the named joints set."""
        q = self.home_configuration() if base is None else np.array(base, dtype=float)
        for name, value in values.items():
            q[self.joint_index(name)] = float(value)
        return q

    def home_configuration(self) -> np.ndarray:
        """Zero clipped to the joint limits, with the robot's home state applied (as RobotModel.neutral)."""
        q = np.clip(np.zeros(len(self.joint_names)), self.lower, self.upper)
        home = self.robot.config.home
        if home in self.robot.named_states:
            for name, value in self.robot.named_states[home].joints.items():
                q[self.joint_index(name)] = value
        return q

    def named_configuration(self, name: str, base: np.ndarray | None = None) -> np.ndarray:
        """The full configuration of named state `name` (its group set, the rest from `base` or home)."""
        states = self.robot.named_states
        if name not in states:
            raise KeyError(f"unknown named state '{name}'; named states: {', '.join(states)}")
        return self.configuration(states[name].joints, base)


# --- frames ---------------------------------------------------------------------------------------------------
class _Frames:
    """Frame names to (anchor, T_anchor_frame), anchor `world` or a robot body, through `spec.frames.frame_chain`.

    Object poses are taken where the objects start; a camera on a frame that hangs from a free object rides on
    that object's body (pass `follow`).
    """

    def __init__(self, frames: Mapping[str, FrameSpec], objects: Mapping[str, SceneObject],
                 robot_links: Sequence[str], top_down: np.ndarray, base_link: str, T_world_base: np.ndarray,
                 tcp_link: str, T_link_tcp: np.ndarray) -> None:
        self.frames = frames
        self.objects = objects
        self.links = {*robot_links, "tcp"}
        self.top_down = top_down
        self.base_link = base_link
        self.T_world_base = T_world_base
        self.tcp_link = tcp_link
        self.T_link_tcp = T_link_tcp

    def resolve(self, name: str, follow: Collection[str] = ()) -> tuple[str, np.ndarray]:
        """(anchor, T_anchor_frame): anchor `world`, a robot body or one of the objects in `follow`."""
        try:
            chain = frame_chain(name, self.frames, self.objects, self.links, anchors=follow)
        except FrameError as exc:
            raise SceneError(str(exc)) from None
        T = chain.matrix(self._matrix)
        if chain.kind == "world":
            return "world", T
        if chain.anchor == self.base_link:
            return "world", self.T_world_base @ T
        if chain.anchor == "tcp":
            return self.tcp_link, self.T_link_tcp @ T
        return chain.anchor, T

    def _matrix(self, link: Transform | Pose) -> np.ndarray:
        return self.local(link) if isinstance(link, Pose) else transform_matrix(link)

    def local(self, pose: Pose) -> np.ndarray:
        """T_frame_pose of a file-format Pose (a named orientation taken in the frame's axes)."""
        if pose.quat_xyzw is not None:
            rot = quat_matrix(pose.quat_xyzw)
        elif pose.rpy is not None:
            rot = rpy_matrix(*pose.rpy)
        elif pose.orientation == "top_down":
            rot = rpy_matrix(0.0, 0.0, pose.yaw or 0.0) @ self.top_down
        else:
            rot = np.eye(3)
        return homogeneous(rot, pose.xyz)

    def world_pose(self, pose: Pose, what: str) -> np.ndarray:
        """T_world_pose of an object's pose at the start; a named orientation is a world rotation."""
        anchor, T = self.resolve(pose.frame)
        if anchor != "world":
            raise SceneError(f"{what}: pose frame '{pose.frame}' moves with robot link '{anchor}'; "
                             "objects must be placed in a world-fixed frame")
        if pose.orientation == "top_down":
            return homogeneous(rpy_matrix(0.0, 0.0, pose.yaw or 0.0) @ self.top_down, (T @ self.local(pose))[:3, 3])
        return np.asarray(T @ self.local(pose))


def _frame_transform(link: Transform | Pose) -> np.ndarray:
    """The matrix of a link of a chain of frames only (no objects on it)."""
    if not isinstance(link, Transform):
        raise SceneError("robot_base: its frame may not hang from an object")
    return transform_matrix(link)


# --- layer 1: the robot ---------------------------------------------------------------------------------------
def _set_frame(element: mujoco.MjsBody | mujoco.MjsGeom | mujoco.MjsSite | mujoco.MjsCamera, T: np.ndarray) -> None:
    element.pos = np.array(T[:3, 3], dtype=float)
    element.quat = matrix_quat_wxyz(T[:3, :3])


def _primitive(body: mujoco.MjsBody, prim: PrimitiveGeometry, name: str) -> mujoco.MjsGeom:
    size = list(prim.size)
    if prim.shape == "box":
        gtype, msize = mujoco.mjtGeom.mjGEOM_BOX, [0.5 * s for s in size]
    elif prim.shape == "sphere":
        gtype, msize = mujoco.mjtGeom.mjGEOM_SPHERE, [size[0], 0.0, 0.0]
    elif prim.shape == "cylinder":
        gtype, msize = mujoco.mjtGeom.mjGEOM_CYLINDER, [size[0], 0.5 * size[1], 0.0]
    else:
        gtype, msize = mujoco.mjtGeom.mjGEOM_CAPSULE, [size[0], 0.5 * size[1], 0.0]
    geom = body.add_geom(name=name, type=gtype, size=msize + [0.0] * (3 - len(msize)))
    _set_frame(geom, transform_matrix(prim.pose))
    return geom


def _friction(value: float | tuple[float, float, float] | None) -> list[float] | None:
    if value is None:
        return None
    if isinstance(value, tuple | list):
        return [float(v) for v in value]
    return [float(value), _DEFAULT_FRICTION[1], _DEFAULT_FRICTION[2]]


def _is_collision_geom(geom: mujoco.MjsGeom) -> bool:
    return bool(geom.contype != 0 or geom.conaffinity != 0)


def _mesh_file(spec: mujoco.MjSpec, geom: mujoco.MjsGeom) -> str | None:
    """The file name (no directory) of a mesh geom's mesh, as robot.yaml collision_overrides names it."""
    if geom.type != mujoco.mjtGeom.mjGEOM_MESH or not geom.meshname:
        return None
    return Path(spec.mesh(geom.meshname).file).name


def robot_spec(robot: RobotDescription, T_world_base: np.ndarray | None = None) -> mujoco.MjSpec:
    """The robot layer: URDF import plus robot.yaml's simulation settings, the base at `T_world_base`.

    Adds per-joint position actuators (kp, kv, force limit; armature and damping on the joint), gravity
    compensation on every robot body, SRDF disabled pairs as excludes, `collision_overrides`, finger friction,
    contact settings (cone, impratio) and a site `manipctl_tcp` at the TCP.
    """
    cfg = robot.config
    sim = cfg.simulation
    try:
        # the same URDF with collision meshes as their hulls: MuJoCo collides with hulls anyway (robot/hulls.py)
        spec = mujoco.MjSpec.from_string(collision_hull_urdf(robot.urdf_path, package_roots=robot.package_roots))
    except Exception as exc:
        raise SceneError(f"MuJoCo cannot read {robot.urdf_path}: {exc}") from exc
    # fixed links (hand, TCP frames) must stay bodies: they carry sites, cameras and contact names
    spec.compiler.fusestatic = False
    for mesh in spec.meshes:
        if mesh.file.startswith(PACKAGE_PREFIX):
            mesh.file = str(resolve_uri(mesh.file, robot.urdf_path.parent, robot.package_roots))
    spec.option.timestep = sim.timestep
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC if sim.cone == "elliptic" else mujoco.mjtCone.mjCONE_PYRAMIDAL
    spec.option.impratio = sim.impratio
    # high-gain position servos on light joints: implicit damping keeps the explicit step stable
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST

    robot_bodies = [b for b in spec.bodies if b.name != "world"]
    body_names = {b.name for b in robot_bodies}
    for body in robot_bodies:
        if sim.gravity_compensation:
            body.gravcomp = 1.0
        for geom in body.geoms:
            geom.rgba = list(_ROBOT_RGBA)

    joint_names = {j.name for j in spec.joints}
    for name, act in sim.actuators.items():
        if name not in joint_names:
            raise SceneError(f"robot.yaml simulation.actuators: '{name}' is not a joint of {robot.urdf_path.name}")
        joint = spec.joint(name)
        joint.armature = act.armature
        if "damping" in act.model_fields_set:
            joint.damping = [act.damping, 0.0, 0.0]
        actuator = spec.add_actuator(name=name, target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.set_to_position(kp=act.kp, kv=act.kv)
        actuator.forcelimited = mujoco.mjtLimited.mjLIMITED_TRUE
        actuator.forcerange = [-act.force_limit, act.force_limit]

    # URDF mimic joints arrive as joint equalities with MuJoCo's default (soft) impedance. Constraint
    # stiffness scales with the joint's effective mass, so on light fingers (15 g) the default lets the
    # follower lag by centimetres under grip force: make the coupling stiff (time constant 2 steps) and
    # give the follower the leader's armature.
    for eq in spec.equalities:
        if eq.type == mujoco.mjtEq.mjEQ_JOINT:
            eq.solref = [2.0 * sim.timestep, 1.0]
            eq.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]
            leader = sim.actuators.get(eq.name2)
            if leader is not None and eq.name1 in joint_names:
                spec.joint(eq.name1).armature = leader.armature

    for link1, link2 in robot.disabled_collisions:
        if link1 in body_names and link2 in body_names:
            spec.add_exclude(bodyname1=link1, bodyname2=link2)

    for link, override in cfg.collision_overrides.items():
        if link not in body_names:
            raise SceneError(f"robot.yaml collision_overrides: unknown link '{link}'")
        body = spec.body(link)
        known = {f for g in body.geoms if (f := _mesh_file(spec, g)) is not None}
        named = [*([] if override.drop == "all" else override.drop), *override.no_object_contact]
        for name in named:
            if name not in known:
                raise SceneError(f"robot.yaml collision_overrides.{link}: link '{link}' has no mesh '{name}' "
                                 f"(meshes: {', '.join(sorted(known)) or 'none'})")
        for geom in [g for g in body.geoms if _is_collision_geom(g)]:
            file = _mesh_file(spec, geom)
            if override.drop == "all" or (file is not None and file in override.drop):
                spec.delete(geom)
            elif file is not None and file in override.no_object_contact:
                geom.contype, geom.conaffinity = NO_OBJECT_CONTYPE, NO_OBJECT_CONAFFINITY
        for i, prim in enumerate(override.primitives):
            _primitive(body, prim, f"{link}/override{i}").rgba = list(_ROBOT_RGBA)

    if cfg.gripper is not None:
        # Finger contacts: MuJoCo's default contact impedance (time constant 0.02 s) scales with the effective
        # mass, so a 15 g finger sinks ~4 mm into an object at 16 N. A stiffer time constant (2 steps) on
        # the finger geoms, made to win over the object's parameters by `priority`, keeps it ~0.1 mm.
        friction = _friction(sim.finger_friction)
        for link in cfg.gripper.finger_links:
            if link in body_names:
                for geom in spec.body(link).geoms:
                    geom.priority = 1
                    geom.solref = [2.0 * sim.timestep, 1.0]
                    geom.solimp = [0.95, 0.99, 0.001, 0.5, 2.0]
                    if friction is not None:
                        geom.friction = friction

    if cfg.tcp.link not in body_names:
        raise SceneError(f"robot.yaml tcp.link: unknown link '{cfg.tcp.link}'")
    site = spec.body(cfg.tcp.link).add_site(name=TCP_SITE, size=[0.005, 0.0, 0.0], rgba=[1.0, 0.2, 0.2, 0.5])
    _set_frame(site, transform_matrix(cfg.tcp.offset))

    if T_world_base is not None:
        # the base link is a root of the URDF tree: every top-level robot body moves with the base
        for body in spec.worldbody.bodies:
            T_body = homogeneous(quat_matrix([*body.quat[1:], body.quat[0]]), body.pos)
            _set_frame(body, T_world_base @ T_body)
    return spec


# --- layers 2 and 3: world and task objects ---------------------------------------------------------------
def _object_geom(spec: mujoco.MjSpec, body: mujoco.MjsBody, name: str, obj: SceneObject,
                 directory: Path) -> mujoco.MjsGeom:
    if isinstance(obj, BoxObject):
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_BOX, size=[0.5 * s for s in obj.size])
    elif isinstance(obj, CylinderObject):
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_CYLINDER, size=[obj.radius, 0.5 * obj.length, 0])
    elif isinstance(obj, SphereObject):
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_SPHERE, size=[obj.radius, 0, 0])
    else:
        assert isinstance(obj, MeshObject)
        path = Path(obj.file)
        path = path if path.is_absolute() else (directory / path)
        if not path.exists():
            raise SceneError(f"object '{name}': mesh file not found: {path}")
        mesh_name = f"{name}/mesh"
        spec.add_mesh(name=mesh_name, file=str(path.resolve()), scale=list(obj.scale))
        geom = body.add_geom(name=name, type=mujoco.mjtGeom.mjGEOM_MESH, meshname=mesh_name)
    friction = _friction(obj.friction)
    if friction is not None:
        geom.friction = friction
    if obj.color is not None:
        geom.rgba = list(obj.color)
    else:
        geom.rgba = list(_OBJECT_RGBA if obj.movable else _STATIC_RGBA)
    return geom


def add_objects(spec: mujoco.MjSpec, objects: Mapping[str, SceneObject], frames: _Frames, directory: Path,
                taken: set[str]) -> None:
    """Add objects: static ones as fixed bodies, movable ones (mass, not static) as free bodies.

    A free body gets a freejoint and its inertia from the shape with the given mass (uniform density).
    """
    for name, obj in objects.items():
        if name in taken:
            raise SceneError(f"object '{name}': the name is already used in the scene")
        taken.add(name)
        T = frames.world_pose(obj.pose, f"object '{name}'")
        body = spec.worldbody.add_body(name=name)
        _set_frame(body, T)
        geom = _object_geom(spec, body, name, obj, directory)
        if obj.movable:
            body.add_freejoint(name=f"{name}/free")
            assert obj.mass is not None
            geom.mass = obj.mass
            geom.contype, geom.conaffinity = MOVABLE_CONTYPE, MOVABLE_CONAFFINITY


def add_cameras(spec: mujoco.MjSpec, cameras: Mapping[str, Camera], frames: _Frames,
                movable: Collection[str] = ()) -> None:
    """Add pinhole cameras; `pose` is the optical frame (z forward, x right, y down) in `frame`.

    A camera on a frame that hangs from a free object of `movable` is mounted on that object's body."""
    for name, cam in cameras.items():
        anchor, T_anchor_frame = frames.resolve(cam.frame, follow=movable)
        T_anchor_optical = T_anchor_frame @ transform_matrix(cam.pose)
        T_anchor_mjcam = T_anchor_optical @ homogeneous(_OPTICAL_TO_MUJOCO_CAMERA, [0.0, 0.0, 0.0])
        parent = spec.worldbody if anchor == "world" else spec.body(anchor)
        mjcam = parent.add_camera(name=name, fovy=cam.fovy, resolution=[cam.width, cam.height])
        _set_frame(mjcam, T_anchor_mjcam)


def add_lights(spec: mujoco.MjSpec, lights: Sequence[Light]) -> None:
    """Add lights; with none, one directional light from above."""
    if not lights:
        lights = [Light(pos=(0.0, 0.0, 3.0), dir=(0.0, 0.0, -1.0), directional=True)]
    for light in lights:
        spec.worldbody.add_light(
            pos=list(light.pos),
            dir=list(light.dir),
            diffuse=list(light.diffuse),
            type=mujoco.mjtLightType.mjLIGHT_DIRECTIONAL if light.directional else mujoco.mjtLightType.mjLIGHT_SPOT,
        )


def add_world(spec: mujoco.MjSpec, world: World, frames: _Frames, directory: Path, taken: set[str]) -> None:
    """The world layer: floor, static and free objects, lights (cameras are added with the task's)."""
    if world.floor:
        spec.worldbody.add_geom(name=FLOOR_GEOM, type=mujoco.mjtGeom.mjGEOM_PLANE, size=[0.0, 0.0, 0.05],
                                rgba=list(_FLOOR_RGBA))
        taken.add(FLOOR_GEOM)
    add_objects(spec, world.objects, frames, directory, taken)
    add_lights(spec, world.lights)


# --- compile and map ------------------------------------------------------------------------------------------
def _default_joint_order(robot: RobotDescription, model: mujoco.MjModel) -> tuple[str, ...]:
    movable = set(robot.movable_joints())
    return tuple(
        name for j in range(model.njnt)
        if (name := mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j)) in movable
    )


def _mimic_joints(model: mujoco.MjModel, robot_joints: set[str]) -> tuple[MimicJoint, ...]:
    out: list[MimicJoint] = []
    for i in range(model.neq):
        if model.eq_type[i] != mujoco.mjtEq.mjEQ_JOINT:
            continue
        j1, j2 = int(model.eq_obj1id[i]), int(model.eq_obj2id[i])
        name1 = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j1)
        name2 = mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j2)
        if name1 not in robot_joints or name2 not in robot_joints:
            continue
        coef = model.eq_data[i]
        # MuJoCo's joint equality: q1 = c0 + c1 q2 + c2 q2^2 + ...; a URDF mimic is linear
        out.append(MimicJoint(name1, name2, int(model.jnt_qposadr[j1]), int(model.jnt_dofadr[j1]),
                              float(coef[1]), float(coef[0])))
    return tuple(out)


def _gripper_info(robot: RobotDescription, model: mujoco.MjModel, joint_names: tuple[str, ...],
                  actuators: np.ndarray, mimic: tuple[MimicJoint, ...]) -> GripperInfo | None:
    gcfg = robot.config.gripper
    if gcfg is None:
        return None
    joint = gcfg.width.joint
    if joint not in joint_names:
        raise SceneError(f"robot.yaml gripper.width.joint: '{joint}' is not an actuated joint")
    index = joint_names.index(joint)
    driven = set(gcfg.joints) | {joint}
    driven |= {m.name for m in mimic if m.leader in driven}
    jaws: list[int] = []
    for name in sorted(driven):
        body = int(model.jnt_bodyid[model.joint(name).id])
        if body not in jaws:
            jaws.append(body)
    if len(jaws) == 1:
        # one moving jaw closes against a jaw fixed to the gripper joint's parent link (SO-101)
        jaws.append(int(model.body_parentid[jaws[0]]))
    finger_bodies = set(jaws) | {model.body(link).id for link in gcfg.finger_links
                                 if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, link) >= 0}
    finger_geoms = frozenset(g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in finger_bodies)
    limit = robot.config.joint_limits.get(joint)
    info = robot.joints[joint]
    velocity = limit.max_velocity if limit is not None and limit.max_velocity is not None else info.velocity
    jid = model.joint(joint).id
    lo, hi = (float(v) for v in model.jnt_range[jid])
    return GripperInfo(
        joint=joint,
        joint_index=index,
        actuator_id=int(actuators[index]),
        jaw_body_ids=tuple(jaws),
        finger_geom_ids=finger_geoms,
        width_table=np.array(gcfg.width.table, dtype=float),
        max_effort=float(gcfg.max_effort),
        max_velocity=float(velocity) if velocity > 0 else 0.1,
        lower=lo,
        upper=hi,
    )


def build_scene(
    robot: RobotDescription,
    world: World,
    objects: Mapping[str, SceneObject] | None = None,
    cameras: Mapping[str, Camera] | None = None,
    *,
    frames: Mapping[str, FrameSpec] | None = None,
    joint_names: Sequence[str] | None = None,
    world_dir: Path | None = None,
    task_dir: Path | None = None,
) -> Scene:
    """Compose and compile robot -> world -> task objects and cameras; return the model with name maps.

    objects / cameras / frames: the task's (added on top of the world's; frames are the world's plus these).
    joint_names: the configuration order to map (default: MuJoCo's order of the non-mimic movable URDF joints,
    which equals pinocchio's depth-first order for serial arms; pass `RobotModel.joint_names` to be explicit).
    world_dir / task_dir: where relative mesh paths of world / task objects start (default: worlds/ and the
    working directory). Raises SceneError for names, frames or files that do not fit together.
    """
    objects = dict(objects or {})
    all_frames = {**world.frames, **(frames or {})}
    if world.moveit_scene is not None:
        raise SceneError("world.moveit_scene must be imported before building the scene (resolve the task first)")
    base = world.robot_base
    try:
        # a chain of frames on the world (validate refuses links and objects: they depend on the base)
        T_world_frame = frame_chain(base.frame, all_frames, {}, ()).matrix(_frame_transform)
    except FrameError as exc:
        raise SceneError(f"robot_base: {exc}") from None
    T_world_base = T_world_frame @ homogeneous(rpy_matrix(*base.rpy), base.xyz)
    spec = robot_spec(robot, T_world_base)
    robot_body_names = tuple(b.name for b in spec.bodies if b.name != "world")
    top_down = T_world_base[:3, :3] @ (transform_matrix(robot.config.tcp.top_down)[:3, :3]
                                       if robot.config.tcp.top_down is not None else rpy_matrix(math.pi, 0.0, 0.0))
    all_objects = {**world.objects, **objects}
    resolver = _Frames(all_frames, all_objects, robot_body_names, top_down, robot.config.base_link, T_world_base,
                       robot.config.tcp.link, transform_matrix(robot.config.tcp.offset))
    taken = {*robot_body_names, "world"}
    add_world(spec, world, resolver, world_dir if world_dir is not None else worlds_dir(), taken)
    add_objects(spec, objects, resolver, task_dir if task_dir is not None else Path.cwd(), taken)
    all_cameras = {**world.cameras, **(cameras or {})}
    add_cameras(spec, all_cameras, resolver, [n for n, o in all_objects.items() if o.movable])
    if all_cameras:
        spec.visual.global_.offwidth = max(640, *(c.width for c in all_cameras.values()))
        spec.visual.global_.offheight = max(480, *(c.height for c in all_cameras.values()))
    try:
        model = spec.compile()
    except Exception as exc:
        raise SceneError(f"MuJoCo cannot compile the scene: {exc}") from exc

    names = tuple(joint_names) if joint_names is not None else _default_joint_order(robot, model)
    missing = [n for n in names if n not in robot.config.simulation.actuators]
    if missing:
        raise SceneError(f"robot.yaml simulation.actuators has no entry for joint(s) {', '.join(missing)}")
    unknown = [n for n in names if mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, n) < 0]
    if unknown:
        raise SceneError(f"joint(s) {', '.join(unknown)} not in the MuJoCo model")
    jids = [model.joint(n).id for n in names]
    qpos = np.array([model.jnt_qposadr[j] for j in jids], dtype=int)
    dof = np.array([model.jnt_dofadr[j] for j in jids], dtype=int)
    act = np.array([model.actuator(n).id for n in names], dtype=int)
    lower = np.array([model.jnt_range[j][0] for j in jids], dtype=float)
    upper = np.array([model.jnt_range[j][1] for j in jids], dtype=float)
    robot_joint_set = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_JOINT, j) for j in range(model.njnt)
                       if model.body(int(model.jnt_bodyid[j])).name in set(robot_body_names)}
    mimic = _mimic_joints(model, {n for n in robot_joint_set if n is not None})

    links = {n: int(model.body(n).id) for n in robot_body_names}
    robot_bodies = frozenset(links.values())
    robot_geoms = frozenset(g for g in range(model.ngeom) if int(model.geom_bodyid[g]) in robot_bodies)
    infos: dict[str, ObjectInfo] = {}
    for name, obj in {**world.objects, **objects}.items():
        bid = int(model.body(name).id)
        geoms = tuple(g for g in range(model.ngeom) if int(model.geom_bodyid[g]) == bid)
        qadr: int | None = None
        dadr: int | None = None
        if obj.movable:
            jid = model.joint(f"{name}/free").id
            qadr, dadr = int(model.jnt_qposadr[jid]), int(model.jnt_dofadr[jid])
        infos[name] = ObjectInfo(name, bid, geoms, obj.movable, qadr, dadr,
                                 float(model.body_mass[bid]) if obj.movable else 0.0)
    cams = {
        name: CameraInfo(name, int(model.camera(name).id), c.width, c.height, c.fovy, c.near, c.far, c.depth_noise)
        for name, c in all_cameras.items()
    }
    return Scene(
        model=model,
        spec=spec,
        robot=robot,
        joint_names=names,
        qpos_indices=qpos,
        dof_indices=dof,
        actuator_indices=act,
        lower=lower,
        upper=upper,
        mimic=mimic,
        links=links,
        robot_body_ids=robot_bodies,
        robot_geom_ids=robot_geoms,
        objects=infos,
        cameras=cams,
        tcp_site_id=int(model.site(TCP_SITE).id),
        gripper=_gripper_info(robot, model, names, act, mimic),
        T_world_base=T_world_base,
    )


__all__ = [
    "FLOOR_GEOM",
    "TCP_SITE",
    "CameraInfo",
    "GripperInfo",
    "MimicJoint",
    "ObjectInfo",
    "Scene",
    "SceneError",
    "add_cameras",
    "add_lights",
    "add_objects",
    "add_world",
    "build_scene",
    "matrix_quat_wxyz",
    "transform_matrix",
]
