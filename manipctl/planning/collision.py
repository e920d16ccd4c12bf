"""The collision world: robot self-collision, world objects, attached objects and an allowed-collision matrix.

`CollisionWorld` is the one stateful object of collision checking (it owns the pinocchio GeometryModel
and its data); everything that reads it works from a configuration `q` (pinocchio's full configuration
vector of the robot, `RobotModel.nq` values) and returns typed results.

Geometry: the robot's collision meshes are replaced by their convex hulls (coal `buildConvexHull`).
A hull contains its mesh, so a configuration that is free for the hulls is free for the meshes; GJK on
convex shapes treats them as solids (a mesh is a surface: a small object fully inside a link would not
touch it); and a hull check costs half as much (FIELD_NOTES: 27 us vs 56 us, same verdict on 499/500
configurations). Primitive shapes (boxes of the Panda fingers, scene boxes, cylinders, spheres) stay exact.

Frames: objects are given in the world frame; the robot base stands at `T_world_base` (the World's
`robot_base`, identity by default). Internally everything is stored in the robot base frame, which is
pinocchio's root frame.

Names in the allowed-collision matrix (ACM) are robot link names (`panda_hand`) and object names. The
SRDF's `disable_collisions` pairs start out allowed; `allow(a, b, False)` checks such a pair again.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TypeVar

import coal
import numpy as np
import pinocchio as pin

from manipctl.geometry import rot_z
from manipctl.robot.model import RobotModel
from manipctl.robot.se3 import se3_from_transform
from manipctl.spec.poses import Pose
from manipctl.spec.scene import BoxObject, CylinderObject, MeshObject, SceneObject, SphereObject
from manipctl.spec.suggest import closest

Array = np.ndarray
T = TypeVar("T")
_MAX_DERIVED = 4


@dataclass(frozen=True)
class ContactPair:
    """Two things in contact: link or object names, and how deep [m] (0 when only within the padding)."""

    a: str
    b: str
    penetration: float = 0.0

    def describe(self) -> str:
        depth = f" ({self.penetration * 1000:.1f} mm deep)" if self.penetration > 0 else ""
        return f"{self.a} - {self.b}{depth}"


@dataclass(frozen=True)
class CollisionReport:
    """The result of checking one configuration: every pair in contact (empty when free)."""

    pairs: tuple[ContactPair, ...]

    @property
    def in_collision(self) -> bool:
        return bool(self.pairs)

    def describe(self) -> str:
        if not self.pairs:
            return "collision-free"
        return "in collision: " + ", ".join(p.describe() for p in self.pairs)


@dataclass(frozen=True)
class DistanceReport:
    """The closest checked pair at one configuration. `distance` [m] is negative when they penetrate."""

    a: str
    b: str
    distance: float
    p_world_a: Array
    """Closest point on `a` in the world frame [m]."""
    p_world_b: Array
    """Closest point on `b` in the world frame [m]."""

    def describe(self) -> str:
        if self.distance < 0:
            return f"{self.a} penetrates {self.b} by {-self.distance * 1000:.1f} mm"
        return f"{self.a} is {self.distance * 1000:.1f} mm from {self.b}"


@dataclass(frozen=True)
class PathCheck:
    """The result of checking a path state by state. `first_invalid` indexes `states` (None when valid)."""

    states: Array
    """The checked configurations, shape (m, nq)."""
    first_invalid: int | None
    segment: int | None
    """Index of the path segment (waypoint i -> i+1) that holds the first invalid state."""
    report: CollisionReport | None = None

    @property
    def valid(self) -> bool:
        return self.first_invalid is None


@dataclass(frozen=True)
class Support:
    """What an object set down at a point rests on: a world object's name (or `ground`) and its top [m]."""

    name: str
    z: float


GROUND = "ground"
"""The support under a point where no object is: the plane z = 0."""


@dataclass(frozen=True)
class GeometryInfo:
    """One collision geometry of the world, as the fast checker needs it."""

    index: int
    """Index in the pinocchio GeometryModel."""
    owner: str
    """Robot link name or object name (the ACM name)."""
    is_robot: bool
    parent_joint: int
    """Pinocchio joint the geometry moves with (0: fixed in the base frame)."""
    placement: pin.SE3
    """Pose of the geometry in its parent joint frame."""
    geometry: coal.CollisionGeometry


@dataclass(frozen=True)
class WorldSnapshot:
    """An immutable view of the world for fast checkers: geometries, the checked pairs and the padding."""

    version: int
    geometries: tuple[GeometryInfo, ...]
    pairs: tuple[tuple[int, int], ...]
    """Checked pairs of geometry indices."""
    padding: float
    """[m]"""


@dataclass(frozen=True)
class WorldState:
    """What `CollisionWorld.save` keeps: per object (placement, attached link, touch links), and the ACM."""

    objects: dict[str, tuple[pin.SE3, str | None, frozenset[str]]]
    acm: dict[frozenset[str], bool]


@dataclass
class _Object:
    geometry: coal.CollisionGeometry
    placement: pin.SE3
    """In the base frame (world objects) or in the parent joint frame (attached objects)."""
    shape: SceneObject | None
    link: str | None = None
    touch_links: frozenset[str] = frozenset()


@dataclass
class _Built:
    version: int
    gmodel: pin.GeometryModel
    gdata: pin.GeometryData
    owners: list[str]
    pairs: list[tuple[int, int]]
    data: pin.Data
    pool: pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager | None = None


def coal_geometry(obj: SceneObject, base_dir: Path | None = None) -> coal.CollisionGeometry:
    """The coal shape of a scene object (meshes become their convex hull)."""
    if isinstance(obj, BoxObject):
        return coal.Box(*obj.size)
    if isinstance(obj, CylinderObject):
        return coal.Cylinder(obj.radius, obj.length)
    if isinstance(obj, SphereObject):
        return coal.Sphere(obj.radius)
    if isinstance(obj, MeshObject):
        path = Path(obj.file)
        if not path.is_absolute() and base_dir is not None:
            path = base_dir / path
        if not path.exists():
            raise ValueError(f"mesh file not found: {path}")
        mesh = coal.MeshLoader().load(str(path), np.asarray(obj.scale, dtype=float))
        return _hull(mesh)
    raise TypeError(f"unsupported scene object {type(obj).__name__}")


def _hull(geometry: coal.CollisionGeometry) -> coal.CollisionGeometry:
    if isinstance(geometry, coal.BVHModelBase):
        geometry.buildConvexHull(False, "Qt")
        return geometry.convex
    return geometry


OVERLAP_DEPTH = 1e-3
"""Deepest initial interpenetration of a free object accepted [m] (resting contact is 0)."""


def overlap_message(a: str, b: str, depth: float) -> str:
    return f"object '{a}' starts {depth * 1000:.1f} mm inside '{b}': move it so that the two at most touch"


def _coal_transform(T: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(np.asarray(T.rotation, dtype=float), np.asarray(T.translation, dtype=float))


def pose_se3(pose: Pose) -> pin.SE3:
    """A Pose as an SE3 (xyz with rpy or quat_xyzw; named orientations: only `identity`)."""
    if pose.orientation is not None and pose.orientation != "identity":
        raise ValueError(f"orientation '{pose.orientation}' is not supported for scene objects: use rpy or quat_xyzw")
    T_pose = se3_from_transform(pose.xyz, pose.quat_xyzw, pose.rpy)
    if pose.yaw is not None:
        T_pose = pin.SE3(rot_z(pose.yaw), np.zeros(3)) * T_pose
    return T_pose


class CollisionWorld:
    """Collision checking for one robot among objects.

    `padding` [m] is a security margin: pairs closer than it count as colliding (MoveIt's link padding,
    applied to every checked pair). `T_world_base` is the robot base pose in the world.
    """

    def __init__(self, robot: RobotModel, padding: float = 0.0, *, T_world_base: pin.SE3 | None = None) -> None:
        if padding < 0:
            raise ValueError(f"padding must be >= 0, got {padding}")
        self.robot = robot
        self._padding = float(padding)
        self.T_world_base: pin.SE3 = T_world_base.copy() if T_world_base is not None else pin.SE3.Identity()
        self._robot_geoms: list[pin.GeometryObject] = []
        self._robot_owner: list[str] = []
        for go in robot.collision_model.geometryObjects:
            copy = pin.GeometryObject(go)
            copy.geometry = _hull(go.geometry.clone())
            self._robot_geoms.append(copy)
            self._robot_owner.append(robot.model.frames[go.parentFrame].name)
        self._links = frozenset(self._robot_owner)
        self._objects: dict[str, _Object] = {}
        self._acm: dict[frozenset[str], bool] = {}
        for a, b in robot.description.disabled_collisions:
            self._acm[frozenset((a, b))] = True
        self._version = 0
        self._built: _Built | None = None
        self._derived: dict[object, object] = {}

    # --- state -----------------------------------------------------------------------------------------
    @property
    def padding(self) -> float:
        return self._padding

    @padding.setter
    def padding(self, value: float) -> None:
        if value < 0:
            raise ValueError(f"padding must be >= 0, got {value}")
        self._padding = float(value)
        self._changed()

    @property
    def version(self) -> int:
        """Increases with every change (objects, poses, attachments, ACM, padding)."""
        return self._version

    @property
    def object_names(self) -> tuple[str, ...]:
        return tuple(self._objects)

    @property
    def link_names(self) -> tuple[str, ...]:
        """Robot links that have collision geometry."""
        return tuple(dict.fromkeys(self._robot_owner))

    def attached_objects(self) -> dict[str, str]:
        """Attached object name -> link name."""
        return {n: o.link for n, o in self._objects.items() if o.link is not None}

    def _changed(self) -> None:
        self._version += 1
        self._derived.clear()

    def derived(self, key: object, build: Callable[[], T]) -> T:
        """A value computed from the current world (e.g. a fast checker), kept until the world changes."""
        if key not in self._derived:
            if len(self._derived) >= _MAX_DERIVED:
                self._derived.pop(next(iter(self._derived)))
            self._derived[key] = build()
        return self._derived[key]  # type: ignore[return-value]

    def _known(self, name: str) -> None:
        if name in self._objects or name in self._links:
            return
        names = [*self._objects, *self._links]
        hint = closest(name, names)
        did = f" (did you mean '{hint}'?)" if hint else ""
        raise KeyError(f"unknown object or link '{name}'{did}; known: {', '.join(names)}")

    def _object(self, name: str) -> _Object:
        if name not in self._objects:
            hint = closest(name, list(self._objects))
            did = f" (did you mean '{hint}'?)" if hint else ""
            raise KeyError(f"unknown object '{name}'{did}; objects: {', '.join(self._objects) or '(none)'}")
        return self._objects[name]

    def add_object(self, name: str, obj: SceneObject, *, base_dir: Path | None = None) -> None:
        """Add (or replace) a world object; its pose is in the world frame."""
        if name in self._links:
            raise ValueError(f"object name '{name}' is a robot link name")
        if obj.pose.frame not in ("world", self.robot.description.config.base_link):
            raise ValueError(
                f"object '{name}': pose frame '{obj.pose.frame}' is not supported here (use 'world')"
            )
        T_world_obj = pose_se3(obj.pose)
        if obj.pose.frame != "world":
            T_world_obj = self.T_world_base * T_world_obj
        self._objects[name] = _Object(coal_geometry(obj, base_dir), self.T_world_base.actInv(T_world_obj), obj)
        self._changed()

    def add_geometry(self, name: str, geometry: coal.CollisionGeometry, T_world_object: pin.SE3) -> None:
        """Add (or replace) a world object given as a coal geometry (meshes are replaced by their hull)."""
        if name in self._links:
            raise ValueError(f"object name '{name}' is a robot link name")
        self._objects[name] = _Object(_hull(geometry), self.T_world_base.actInv(T_world_object), None)
        self._changed()

    def add_objects(self, objects: dict[str, SceneObject], *, base_dir: Path | None = None) -> None:
        for name, obj in objects.items():
            self.add_object(name, obj, base_dir=base_dir)

    def object_overlaps(self, min_depth: float = 1e-3) -> list[tuple[str, str, float]]:
        """(free object, other object, depth [m]) for every free (movable) world object that penetrates another
        world object by more than `min_depth` [m]; objects that merely touch (resting on a table) do not count."""
        request = coal.DistanceRequest()
        request.enable_signed_distance = True
        placed = [(n, o) for n, o in self._objects.items() if o.link is None]
        out: list[tuple[str, str, float]] = []
        for i, (a, oa) in enumerate(placed):
            for j, (b, ob) in enumerate(placed):
                free_a = oa.shape is not None and oa.shape.movable
                free_b = ob.shape is not None and ob.shape.movable
                if i == j or not free_a or (free_b and j < i):
                    continue
                result = coal.DistanceResult()
                d = coal.distance(oa.geometry, _coal_transform(oa.placement), ob.geometry,
                                  _coal_transform(ob.placement), request, result)
                if d < -min_depth:
                    out.append((a, b, -float(d)))
        return out

    def remove_object(self, name: str) -> None:
        self._object(name)
        del self._objects[name]
        self._acm = {k: v for k, v in self._acm.items() if name not in k}
        self._changed()

    def set_object_pose(self, name: str, T_world_object: pin.SE3) -> None:
        """Move a world object (not an attached one) to `T_world_object`."""
        obj = self._object(name)
        if obj.link is not None:
            raise ValueError(f"object '{name}' is attached to '{obj.link}': detach it before moving it")
        obj.placement = self.T_world_base.actInv(T_world_object)
        self._changed()

    def object_pose(self, name: str, q: Array | None = None) -> pin.SE3:
        """`T_world_object` (for an attached object, at configuration q)."""
        obj = self._object(name)
        if obj.link is None:
            return self.T_world_base * obj.placement
        if q is None:
            raise ValueError(f"object '{name}' is attached: its pose depends on q")
        frame = self.robot.model.frames[self.robot.frame_id(obj.link)]
        data = self.robot.model.createData()
        pin.forwardKinematics(self.robot.model, data, np.asarray(q, dtype=float))
        return self.T_world_base * data.oMi[frame.parentJoint] * obj.placement

    def object_points(self, name: str) -> Array | None:
        """Vertices [m] of an object's collision geometry in its own frame, for shapes other than primitives
        (a mesh's convex hull); None for boxes, cylinders and spheres, whose extents are exact."""
        geometry = self._object(name).geometry
        if isinstance(geometry, coal.ConvexBase):
            return np.asarray(geometry.points(), dtype=float).reshape(-1, 3)
        return None

    def object_shape(self, name: str) -> SceneObject | None:
        """The scene object an object was added as (None for a bare coal geometry)."""
        return self._object(name).shape

    def support_under(self, xy: tuple[float, float], z_max: float = np.inf,
                      exclude: Iterable[str] = ()) -> Support:
        """The highest surface at or below `z_max` [m] on the vertical line through `xy` (world) [m].

        Looks at the world objects (attached ones and `exclude` left out): boxes, cylinders and spheres
        exactly, other shapes by their bounding box; the plane z = 0 when nothing is there.
        """
        from manipctl.planning.placement import aabb_top, surface_top

        skip = set(exclude)
        best = Support(GROUND, 0.0)
        found = False
        for name, obj in self._objects.items():
            if obj.link is not None or name in skip:
                continue
            T_world_obj = self.T_world_base * obj.placement
            shape = obj.shape
            top: float | None
            if isinstance(shape, BoxObject | CylinderObject | SphereObject):
                top = surface_top(shape, T_world_obj, xy)
            else:
                obj.geometry.computeLocalAABB()
                box = obj.geometry.aabb_local
                top = aabb_top(np.asarray(box.min_), np.asarray(box.max_), T_world_obj, xy)
            if top is None or top > z_max + 1e-9:
                continue
            if not found or top > best.z:
                best, found = Support(name, top), True
        return best

    def attach(self, name: str, link: str, q: Array, touch_links: Iterable[str] = ()) -> None:
        """Attach world object `name` to robot `link`, keeping its current pose relative to the link at q.

        The object then moves with the link and may touch `link` and `touch_links` (MoveIt's touch_links).
        """
        obj = self._object(name)
        if obj.link is not None:
            raise ValueError(f"object '{name}' is already attached to '{obj.link}'")
        touch = frozenset(touch_links) | {link}
        for t in touch:
            if t not in self._links and t not in self.robot.link_names:
                self._known(t)
        frame = self.robot.model.frames[self.robot.frame_id(link)]
        data = self.robot.model.createData()
        pin.forwardKinematics(self.robot.model, data, np.asarray(q, dtype=float))
        T_base_joint = data.oMi[frame.parentJoint]
        obj.placement = T_base_joint.actInv(obj.placement)
        obj.link = link
        obj.touch_links = touch
        self._changed()

    def detach(self, name: str, q: Array) -> None:
        """Detach object `name`, leaving it where it is at configuration q (a world object again)."""
        obj = self._object(name)
        if obj.link is None:
            raise ValueError(f"object '{name}' is not attached")
        frame = self.robot.model.frames[self.robot.frame_id(obj.link)]
        data = self.robot.model.createData()
        pin.forwardKinematics(self.robot.model, data, np.asarray(q, dtype=float))
        obj.placement = data.oMi[frame.parentJoint] * obj.placement
        obj.link = None
        obj.touch_links = frozenset()
        self._changed()

    def allow(self, a: str, b: str, allowed: bool = True) -> None:
        """Allow (or, with allowed=False, check again) contact between `a` and `b` (links or objects)."""
        self._known(a)
        self._known(b)
        self._acm[frozenset((a, b))] = allowed
        self._changed()

    def allowed(self, a: str, b: str) -> bool:
        """Whether contact between `a` and `b` is allowed (never checked)."""
        if a == b:
            return True
        explicit = self._acm.get(frozenset((a, b)))
        if explicit is not None:
            return explicit
        for x, y in ((a, b), (b, a)):
            obj = self._objects.get(x)
            if obj is not None and obj.link is not None and y in obj.touch_links:
                return True
        return False

    def save(self) -> WorldState:
        """The objects' poses and attachments and the allowed contacts, to `restore` after trying changes."""
        objects = {n: (o.placement.copy(), o.link, o.touch_links) for n, o in self._objects.items()}
        return WorldState(objects, dict(self._acm))

    def restore(self, saved: WorldState) -> None:
        """Back to a saved state (objects added or removed since are left as they are)."""
        for name, (placement, link, touch) in saved.objects.items():
            obj = self._objects.get(name)
            if obj is not None:
                obj.placement, obj.link, obj.touch_links = placement.copy(), link, touch
        self._acm = dict(saved.acm)
        self._changed()

    # --- the pinocchio model -----------------------------------------------------------------------------
    def _build(self) -> _Built:
        if self._built is not None and self._built.version == self._version:
            return self._built
        model = self.robot.model
        gmodel = pin.GeometryModel()
        owners: list[str] = []
        for go, owner in zip(self._robot_geoms, self._robot_owner, strict=True):
            gmodel.addGeometryObject(pin.GeometryObject(go))
            owners.append(owner)
        for name, obj in self._objects.items():
            if obj.link is None:
                go = pin.GeometryObject(name, 0, 0, obj.placement, obj.geometry)
            else:
                fid = self.robot.frame_id(obj.link)
                frame = model.frames[fid]
                go = pin.GeometryObject(name, frame.parentJoint, fid, obj.placement, obj.geometry)
            gmodel.addGeometryObject(go)
            owners.append(name)
        n_robot = len(self._robot_geoms)
        pairs: list[tuple[int, int]] = []
        for i, j in itertools.combinations(range(len(owners)), 2):
            if i >= n_robot and j >= n_robot:
                oi, oj = self._objects[owners[i]], self._objects[owners[j]]
                # world objects never move relative to each other, nor two objects riding on one link
                if oi.link == oj.link:
                    continue
            elif i < n_robot and j < n_robot and (
                self._robot_geoms[i].parentJoint == self._robot_geoms[j].parentJoint
            ):
                continue
            elif (i < n_robot <= j and self._robot_geoms[i].parentJoint == 0
                  and self._objects[owners[j]].link is None):
                # the robot's fixed base and a world object never move relative to each other (the base
                # standing on a table is not a collision)
                continue
            if self.allowed(owners[i], owners[j]):
                continue
            pairs.append((i, j))
        for i, j in pairs:
            gmodel.addCollisionPair(pin.CollisionPair(i, j))
        gdata = pin.GeometryData(gmodel)
        self._configure(gdata)
        self._built = _Built(self._version, gmodel, gdata, owners, pairs, data=model.createData())
        return self._built

    def _configure(self, gdata: pin.GeometryData) -> None:
        for req in gdata.collisionRequests:
            req.security_margin = self._padding
            req.enable_contact = True
            req.num_max_contacts = 1

    def _pool(self) -> pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager:
        built = self._build()
        if built.pool is None:
            # placements must be valid before the pool copies the data (its AABB tree is built from them)
            pin.updateGeometryPlacements(self.robot.model, built.data, built.gmodel, built.gdata, self.robot.neutral())
            pool = pin.BroadPhaseManagerPool_DynamicAABBTreeCollisionManager(self.robot.model, built.gmodel, 1)
            pool.update(built.gdata)
            built.pool = pool
        return built.pool

    def snapshot(self) -> WorldSnapshot:
        """The current geometries and checked pairs, for building a fast checker."""
        built = self._build()
        infos = tuple(
            GeometryInfo(
                index=k,
                owner=built.owners[k],
                is_robot=k < len(self._robot_geoms),
                parent_joint=int(go.parentJoint),
                placement=go.placement.copy(),
                geometry=go.geometry,
            )
            for k, go in enumerate(built.gmodel.geometryObjects)
        )
        return WorldSnapshot(self._version, infos, tuple(built.pairs), self._padding)

    @property
    def n_pairs(self) -> int:
        return len(self._build().pairs)

    # --- queries ---------------------------------------------------------------------------------------
    def _q(self, q: Array) -> Array:
        qa = np.asarray(q, dtype=float)
        if qa.shape != (self.robot.nq,):
            names = ", ".join(self.robot.joint_names)
            raise ValueError(f"q must have {self.robot.nq} values ({names}), got shape {qa.shape}")
        return qa

    def in_collision(self, q: Array) -> bool:
        """Whether configuration q (full, `robot.nq` values) touches anything it may not."""
        # the broadphase of in_collision_batch skips pairs whose boxes are apart: ~2x faster than testing
        # every pair (measured near contact on MotionBenchMaker scenes, same verdicts)
        return bool(self.in_collision_batch(self._q(q)[None, :], stop_at_first=True)[0])

    def in_collision_batch(self, Q: Array, *, stop_at_first: bool = False) -> Array:
        """`in_collision` for each row of Q (shape (m, nq)), in one C++ call (broadphase + narrowphase).

        With `stop_at_first`, the entries after the first colliding row are unspecified (only `any()` counts).
        """
        Qa = np.asarray(Q, dtype=float)
        if Qa.ndim != 2 or Qa.shape[1] != self.robot.nq:
            raise ValueError(f"Q must have shape (m, {self.robot.nq}), got {Qa.shape}")
        if len(Qa) == 0 or not self._build().pairs:
            return np.zeros(len(Qa), dtype=bool)
        out = pin.computeCollisionsInParallel(1, self._pool(), np.asfortranarray(Qa.T), True, stop_at_first)
        return np.asarray(out, dtype=bool)

    def pairs_in_collision(self, Q: Array, pairs: Sequence[Array], *, stop_at_first: bool = False) -> Array:
        """For each row of Q (shape (m, nq)): whether one of its checked pairs `pairs[row]` (indices into
        `snapshot().pairs`) is in contact, by the same narrowphase test as `in_collision`. For a caller
        that knows the other pairs are apart; with `stop_at_first`, as in `in_collision_batch`."""
        Qa = np.asarray(Q, dtype=float)
        if Qa.ndim != 2 or Qa.shape[1] != self.robot.nq or len(pairs) != len(Qa):
            raise ValueError(f"Q must have shape (m, {self.robot.nq}) with one list of pairs per row")
        built = self._build()
        out = np.zeros(len(Qa), dtype=bool)
        for r, ks in enumerate(pairs):
            if len(ks) == 0:
                continue
            pin.updateGeometryPlacements(self.robot.model, built.data, built.gmodel, built.gdata, Qa[r])
            for k in ks:
                if pin.computeCollision(built.gmodel, built.gdata, int(k)):
                    out[r] = True
                    break
            if out[r] and stop_at_first:
                break
        return out

    def check(self, q: Array) -> CollisionReport:
        """Every pair in contact at q (names of links or objects)."""
        built = self._build()
        if not built.pairs:
            return CollisionReport(())
        pin.computeCollisions(self.robot.model, built.data, built.gmodel, built.gdata, self._q(q), False)
        found: dict[tuple[str, str], float] = {}
        for k, (i, j) in enumerate(built.pairs):
            res = built.gdata.collisionResults[k]
            if res.isCollision():
                # coal reports a signed penetration (negative inside); keep the depth as a positive number
                depth = abs(min(0.0, float(res.getContact(0).penetration_depth))) if res.numContacts() else 0.0
                key = (built.owners[i], built.owners[j])
                found[key] = max(found.get(key, 0.0), depth)
        return CollisionReport(tuple(ContactPair(a, b, d) for (a, b), d in found.items()))

    def tool_collisions(self, q: Array, T_world_tcp: pin.SE3) -> CollisionReport:
        """The pairs in contact when the tool alone (everything rigidly carried by the TCP's parent joint and
        the joints below it, at q's values of those joints, with what is attached there) is moved to
        `T_world_tcp`, against the world objects. Any configuration with the TCP there has these contacts,
        so a pose found in collision here needs no IK."""
        built = self._build()
        model = self.robot.model
        qa = self._q(q)
        tcp_joint = int(model.frames[self.robot.tcp_frame_id].parentJoint)
        below = {tcp_joint}
        for j in range(tcp_joint + 1, model.njoints):
            if int(model.parents[j]) in below:
                below.add(j)
        pin.forwardKinematics(model, built.data, qa)
        pin.updateGeometryPlacements(model, built.data, built.gmodel, built.gdata)
        T_base_tcp = self.robot.fk(qa)
        move = self.T_world_base.actInv(T_world_tcp) * T_base_tcp.inverse()
        tool = [k for k, go in enumerate(built.gmodel.geometryObjects) if int(go.parentJoint) in below]
        world = [k for k, go in enumerate(built.gmodel.geometryObjects)
                 if int(go.parentJoint) == 0 and k >= len(self._robot_geoms)]
        req = coal.CollisionRequest()
        req.security_margin = self._padding
        found: list[ContactPair] = []
        for i in tool:
            Ti = move * built.gdata.oMg[i]
            ti = coal.Transform3s(np.asarray(Ti.rotation), np.asarray(Ti.translation))
            gi = built.gmodel.geometryObjects[i].geometry
            for j in world:
                if self.allowed(built.owners[i], built.owners[j]):
                    continue
                Tj = built.gdata.oMg[j]
                tj = coal.Transform3s(np.asarray(Tj.rotation), np.asarray(Tj.translation))
                res = coal.CollisionResult()
                if coal.collide(gi, ti, built.gmodel.geometryObjects[j].geometry, tj, req, res):
                    found.append(ContactPair(built.owners[i], built.owners[j]))
        return CollisionReport(tuple(dict.fromkeys(found)))

    def distance_report(self, q: Array, *, names: Sequence[str] | None = None) -> DistanceReport | None:
        """The closest checked pair at q (optionally only pairs that involve one of `names`); None if no pairs."""
        built = self._build()
        if not built.pairs:
            return None
        qa = self._q(q)
        pin.computeDistances(self.robot.model, built.data, built.gmodel, built.gdata, qa)
        best: tuple[float, int] | None = None
        for k, (i, j) in enumerate(built.pairs):
            if names is not None and built.owners[i] not in names and built.owners[j] not in names:
                continue
            d = float(built.gdata.distanceResults[k].min_distance)
            if best is None or d < best[0]:
                best = (d, k)
        if best is None:
            return None
        d, k = best
        i, j = built.pairs[k]
        res = built.gdata.distanceResults[k]
        return DistanceReport(
            a=built.owners[i],
            b=built.owners[j],
            distance=d,
            p_world_a=self.T_world_base.act(np.array(res.getNearestPoint1(), dtype=float)),
            p_world_b=self.T_world_base.act(np.array(res.getNearestPoint2(), dtype=float)),
        )

    def explain(self, q: Array) -> str:
        """A one-line diagnosis of q: the colliding pairs, or the closest pair and its distance."""
        report = self.check(q)
        if report.in_collision:
            return report.describe()
        closest_pair = self.distance_report(q)
        return "collision-free" if closest_pair is None else f"collision-free; closest: {closest_pair.describe()}"

    def check_path(self, waypoints: Array, max_step: float = 0.01) -> PathCheck:
        """Check a path of full configurations (shape (n, nq)) at states no more than `max_step` apart in
        any joint [rad or m], exactly (hulls and primitives, broadphase), in one batched call."""
        states, segment_of = interpolate_path(np.asarray(waypoints, dtype=float), max_step)
        bad = self.in_collision_batch(states)
        if not bad.any():
            return PathCheck(states, None, None)
        first = int(np.argmax(bad))
        return PathCheck(states, first, int(segment_of[first]), self.check(states[first]))


def interpolate_path(waypoints: Array, max_step: float) -> tuple[Array, Array]:
    """States along a polyline, consecutive ones at most `max_step` apart in every coordinate.

    Returns the states (including every waypoint, shape (m, d)) and, for each state, the index of the
    segment it lies on. Each segment i -> i+1 is cut into ceil(max |dq| / max_step) equal steps.
    """
    if max_step <= 0:
        raise ValueError("max_step must be positive")
    W = np.atleast_2d(np.asarray(waypoints, dtype=float))
    if len(W) == 1:
        return W.copy(), np.zeros(1, dtype=int)
    parts: list[Array] = [W[:1]]
    seg: list[Array] = [np.zeros(1, dtype=int)]
    for i in range(len(W) - 1):
        a, b = W[i], W[i + 1]
        n = max(1, int(np.ceil(np.max(np.abs(b - a)) / max_step - 1e-12)))
        t = np.arange(1, n + 1, dtype=float) / n
        parts.append(a + (b - a) * t[:, None])
        seg.append(np.full(n, i, dtype=int))
    return np.vstack(parts), np.concatenate(seg)




FLOOR_NAME = "floor"


def world_from_reference(robot: RobotModel, ref: str, padding: float | None = None,
                         base_dir: Path | None = None) -> CollisionWorld:
    """A CollisionWorld from a world name (worlds/<name>.yaml), a world YAML path or a MoveIt
    PlanningScene YAML path. Raises UserError (unknown name, missing file) or DiagnosticError (bad file)."""
    from manipctl.errors import UserError
    from manipctl.spec.loader import load_file
    from manipctl.spec.moveit_scene import is_planning_scene, planning_scene_from, read_planning_scene
    from manipctl.spec.resources import available_worlds, worlds_dir
    from manipctl.spec.scene import World
    from manipctl.spec.validation import validate_model

    here = base_dir or Path.cwd()
    pad = robot.description.config.collision_padding if padding is None else padding
    looks_like_path = ref.endswith((".yaml", ".yml")) or "/" in ref
    if looks_like_path:
        path = Path(ref) if Path(ref).is_absolute() else here / ref
        if not path.exists():
            raise UserError(f"world file not found: {ref}")
    else:
        found = worlds_dir() / f"{ref}.yaml"
        if not found.exists():
            if ref == "empty":
                return CollisionWorld(robot, pad)
            names = available_worlds()
            hint = closest(ref, names)
            did = f" (did you mean '{hint}'?)" if hint else ""
            raise UserError(f"unknown world '{ref}'{did}; worlds: {', '.join(names) or '(none)'}")
        path = found
    loaded = load_file(path)
    if is_planning_scene(loaded.data):
        world = CollisionWorld(robot, pad)
        world.add_objects(planning_scene_from(loaded).objects)
        return world
    from manipctl.planning.targets import base_pose, in_world_frame, start_poses, top_down_rotation
    from manipctl.spec.frames import FrameError

    spec = validate_model(World, loaded)
    try:
        T_world_base = base_pose(spec.robot_base, spec.frames)
    except FrameError as exc:
        raise UserError(f"{path}: robot_base: {exc}") from None
    world = CollisionWorld(robot, pad, T_world_base=T_world_base)
    if spec.floor:
        floor = BoxObject(shape="box", size=(10.0, 10.0, 0.1), pose=Pose(xyz=(0.0, 0.0, -0.05)), static=True)
        world.add_object(FLOOR_NAME, floor)
    if spec.moveit_scene is not None:
        world.add_objects(read_planning_scene(path.parent / spec.moveit_scene).objects)
    # objects in frames stand where their frames put them with the robot at its neutral configuration
    q0 = robot.neutral()
    try:
        starts = start_poses(
            spec.objects,
            spec.frames,
            {*robot.description.links, "tcp"},
            lambda link: T_world_base * robot.fk(q0, None if link == "tcp" else link),
            lambda yaw: top_down_rotation(robot.description.config, T_world_base.rotation, yaw),
        )
    except FrameError as exc:
        raise UserError(f"{path}: {exc} (manipctl validate {path} says where)") from None
    world.add_objects({n: in_world_frame(o, starts[n]) for n, o in spec.objects.items()}, base_dir=path.parent)
    return world


__all__ = [
    "GROUND",
    "CollisionReport",
    "CollisionWorld",
    "ContactPair",
    "DistanceReport",
    "GeometryInfo",
    "PathCheck",
    "Support",
    "WorldSnapshot",
    "WorldState",
    "coal_geometry",
    "interpolate_path",
    "pose_se3",
    "world_from_reference",
]
