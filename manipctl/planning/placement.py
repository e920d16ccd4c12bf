"""Where a held object is set down, and where the TCP must be for that (MoveIt Task Constructor's place).

The object rests on the support under the target: its lowest point `clearance` above the support's top, in the
world orientation it had when it was picked, turned by a yaw about world z. The TCP pose follows from the grasp
actually held (`T_tcp_object`). Pure functions of plain geometry, shared by the run (`manipctl.runtime`) and the
kinematic dry run (`manipctl.deep`), so that both aim at the same poses.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import pinocchio as pin

from manipctl.geometry import rot_z
from manipctl.spec.scene import BoxObject, CylinderObject, SceneObject, SphereObject

if TYPE_CHECKING:
    from manipctl.planning.collision import CollisionWorld, Support

DEFAULT_CLEARANCE = 0.002
"""Gap [m] between the object's lowest point and the support's top when the object is released."""
TOUCH_ZONE = 0.005
"""The last part of the descent [m] in which the held object may touch its support."""
SUPPORT_MARGIN = 0.005
"""A surface at most this far [m] above `place.at`'s z still counts as under it."""
SNAP_TOLERANCE = math.radians(1.0)
"""A TCP orientation this close [rad] to top-down is made exactly top-down (`snap_top_down`)."""
SAME_PLACE = 0.005
"""A place pose farther than this [m] from a planned one (the object sits differently in the hand) is planned
again."""
SAME_PLACE_ANGLE = math.radians(2.0)
"""... or turned farther than this [rad] from it."""
UPRIGHT_COS = math.cos(math.radians(5.0))
"""An axis within 5 degrees of world z counts as vertical (for the symmetry yaws of boxes and cylinders)."""


@dataclass(frozen=True)
class PlaceTarget:
    """One way to set the object down: the object's pose at release and the TCP pose that holds it there."""

    T_world_object: pin.SE3
    T_world_tcp: pin.SE3
    yaw: float
    """Rotation about world z [rad] added to the orientation the object had when it was picked."""


def support_extent(obj: SceneObject, R_world_object: np.ndarray, direction: np.ndarray,
                   points: np.ndarray | None = None) -> float:
    """How far [m] `obj` reaches from its origin along the unit world vector `direction` (its support function).

    Boxes, cylinders and spheres are exact; any other shape uses `points` (its vertices in the object frame,
    e.g. a mesh's convex hull), and has extent 0 without them.
    """
    d = np.asarray(R_world_object, dtype=float).T @ np.asarray(direction, dtype=float)
    if isinstance(obj, BoxObject):
        return float(0.5 * np.sum(np.abs(d) * np.asarray(obj.size, dtype=float)))
    if isinstance(obj, CylinderObject):
        return float(obj.radius * math.hypot(float(d[0]), float(d[1])) + 0.5 * obj.length * abs(float(d[2])))
    if isinstance(obj, SphereObject):
        return float(obj.radius)
    if points is None or len(points) == 0:
        return 0.0
    return float(np.max(np.asarray(points, dtype=float) @ d))


def extent_below(obj: SceneObject, R_world_object: np.ndarray, points: np.ndarray | None = None) -> float:
    """Height [m] of the object's origin above its lowest point in orientation `R_world_object`."""
    return support_extent(obj, R_world_object, np.array([0.0, 0.0, -1.0]), points)


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


def _by_closeness(yaws: list[float], prefer: float) -> list[float]:
    return sorted(yaws, key=lambda y: (round(abs(_wrap(y - prefer)), 9), y))


def symmetry_yaws(obj: SceneObject, R_world_object: np.ndarray, prefer: float = 0.0) -> list[float]:
    """Yaws [rad] about world z to try when none is given, in order of preference.

    The turns that map the object onto itself come first, the one closest to `prefer` first (a sphere and a
    cylinder standing on an end take `prefer` itself; a box with a vertical axis takes half turns, and quarter
    turns when its footprint is square; a lying cylinder half turns); then the remaining quarter turns (boxes,
    lying cylinders) or eighth turns (spheres, standing cylinders) by closeness to `prefer`; other shapes: 0.
    Last, `prefer` itself: the object ends turned, but an arm that can hold the grasp only in the same relation
    to its base (a 5-DoF arm after a side grasp) can still set it down.
    """
    R = np.asarray(R_world_object, dtype=float)
    quarter = [0.0, math.pi / 2, -math.pi / 2, math.pi]
    eighth = [k * math.pi / 4 for k in range(-3, 5)]
    if isinstance(obj, SphereObject) or (isinstance(obj, CylinderObject) and abs(float(R[2, 2])) >= UPRIGHT_COS):
        exact, rest = [_wrap(prefer)], eighth
    elif isinstance(obj, CylinderObject):
        exact, rest = [0.0, math.pi], quarter
    elif isinstance(obj, BoxObject):
        vertical = [i for i in range(3) if abs(float(R[2, i])) >= UPRIGHT_COS]
        if vertical:
            others = [float(obj.size[i]) for i in range(3) if i != vertical[0]]
            exact = quarter if abs(others[0] - others[1]) <= 1e-6 else [0.0, math.pi]
        else:
            exact = [0.0]
        rest = quarter
    else:
        exact, rest = [0.0], []
    out: list[float] = []
    for y in [*_by_closeness(exact, prefer), *_by_closeness(rest, prefer), _wrap(prefer)]:
        if all(abs(_wrap(y - o)) > 1e-6 for o in out):
            out.append(y)
    return out


def azimuth_turn(base_xy: Sequence[float] | np.ndarray, picked_xy: Sequence[float] | np.ndarray,
                 xy: Sequence[float] | np.ndarray) -> float:
    """How far [rad] the azimuth of `xy` about the robot base at `base_xy` is from that of `picked_xy`: the yaw
    that keeps a grasp the same relative to the robot (preferred for objects symmetric about z)."""
    a0 = math.atan2(float(picked_xy[1]) - float(base_xy[1]), float(picked_xy[0]) - float(base_xy[0]))
    a1 = math.atan2(float(xy[1]) - float(base_xy[1]), float(xy[0]) - float(base_xy[0]))
    return _wrap(a1 - a0)


def place_point(at: Sequence[float] | None, region_center: Sequence[float] | None = None,
                region_size: Sequence[float] | None = None) -> tuple[tuple[float, float], float]:
    """(x, y) [m] where the object is set down, and the highest support top [m] to accept there.

    `at` is the object's position: x, y exact, z selects the surface (the highest one at most
    `SUPPORT_MARGIN` above z). A region: its center's x, y, and surfaces up to the region's top (and as far
    above it).
    """
    if at is not None:
        return (float(at[0]), float(at[1])), float(at[2]) + SUPPORT_MARGIN
    if region_center is None or region_size is None:
        raise ValueError("give `at` or a region's center and size")
    top = float(region_center[2]) + 0.5 * float(region_size[2])
    return (float(region_center[0]), float(region_center[1])), top + SUPPORT_MARGIN


def _slab(o: float, d: float, h: float, lo: float, hi: float) -> tuple[float, float]:
    """Clip the interval [lo, hi] of t to where |o + t d| <= h."""
    if abs(d) < 1e-12:
        return (lo, hi) if abs(o) <= h else (1.0, 0.0)
    t1, t2 = (-h - o) / d, (h - o) / d
    return max(lo, min(t1, t2)), min(hi, max(t1, t2))


def surface_top(obj: SceneObject, T_world_object: pin.SE3, xy: tuple[float, float]) -> float | None:
    """World z [m] of the highest point of `obj` on the vertical line through `xy`, or None if the line misses it.

    Exact for boxes, cylinders and spheres in any pose; other shapes have no answer here (see `aabb_top`).
    """
    R = T_world_object.rotation
    c = T_world_object.translation
    # the line (x, y, t) in the object frame: o + t d
    o = R.T @ (np.array([float(xy[0]), float(xy[1]), 0.0]) - c)
    d = R.T @ np.array([0.0, 0.0, 1.0])
    lo, hi = -math.inf, math.inf
    if isinstance(obj, SphereObject):
        r2 = obj.radius**2 - float((xy[0] - c[0]) ** 2 + (xy[1] - c[1]) ** 2)
        return float(c[2] + math.sqrt(r2)) if r2 >= 0 else None
    if isinstance(obj, BoxObject):
        for i in range(3):
            lo, hi = _slab(float(o[i]), float(d[i]), 0.5 * float(obj.size[i]), lo, hi)
    elif isinstance(obj, CylinderObject):
        lo, hi = _slab(float(o[2]), float(d[2]), 0.5 * obj.length, lo, hi)
        a = float(d[0] ** 2 + d[1] ** 2)
        b = float(o[0] * d[0] + o[1] * d[1])
        cc = float(o[0] ** 2 + o[1] ** 2) - obj.radius**2
        if a < 1e-12:
            if cc > 0:
                return None
        else:
            disc = b * b - a * cc
            if disc < 0:
                return None
            root = math.sqrt(disc)
            lo, hi = max(lo, (-b - root) / a), min(hi, (-b + root) / a)
    else:
        return None
    return float(hi) if lo <= hi else None


def aabb_top(lower: np.ndarray, upper: np.ndarray, T_world_object: pin.SE3, xy: tuple[float, float]) -> float | None:
    """World z [m] of the top of a local bounding box [lower, upper] at `T_world_object`, if `xy` is over it."""
    corners = np.array([[x, y, z] for x in (lower[0], upper[0]) for y in (lower[1], upper[1])
                        for z in (lower[2], upper[2])], dtype=float)
    world = corners @ T_world_object.rotation.T + T_world_object.translation
    lo, hi = world.min(axis=0), world.max(axis=0)
    if lo[0] <= xy[0] <= hi[0] and lo[1] <= xy[1] <= hi[1]:
        return float(hi[2])
    return None


def snap_top_down(R_world_tcp: np.ndarray, R_top_down: np.ndarray, tolerance: float = SNAP_TOLERANCE) -> np.ndarray:
    """`R_world_tcp` made exactly top-down (`R_top_down` turned about world z) when its approach is within
    `tolerance` [rad] of it, else unchanged: a grasp measured a hair off top-down stays reachable for 5-DoF arms,
    which reach top-down orientations at every yaw but not their neighbours."""
    R_rel = np.asarray(R_world_tcp, dtype=float) @ np.asarray(R_top_down, dtype=float).T
    if math.acos(max(-1.0, min(1.0, float(R_rel[2, 2])))) > tolerance:
        return np.asarray(R_world_tcp, dtype=float)
    return np.asarray(rot_z(math.atan2(float(R_rel[1, 0]), float(R_rel[0, 0]))) @ R_top_down, dtype=float)


def place_targets(
    obj: SceneObject,
    T_tcp_object: pin.SE3,
    R_world_object_picked: np.ndarray,
    xy: tuple[float, float],
    support_z: float,
    *,
    yaw: float | None = None,
    clearance: float = DEFAULT_CLEARANCE,
    points: np.ndarray | None = None,
    prefer: float = 0.0,
    R_top_down: np.ndarray | None = None,
) -> list[PlaceTarget]:
    """The ways to set `obj` down at `xy` [m] on a support whose top is at `support_z` [m], preferred first.

    The object keeps the world orientation it had when it was picked (`R_world_object_picked`), turned about
    world z by `yaw` [rad], or, without one, by each of its symmetry yaws (`symmetry_yaws`, `prefer` [rad]
    first among equals). The TCP orientation is the one the held grasp `T_tcp_object` gives, made exactly
    top-down when it is within `SNAP_TOLERANCE` of `R_top_down` (the robot's top-down TCP orientation, if
    given). The object's center is at `xy` and its lowest point `clearance` [m] above the support.
    """
    R0 = np.asarray(R_world_object_picked, dtype=float)
    R_tcp_object = T_tcp_object.rotation
    p_tcp_object = T_tcp_object.translation
    out = []
    for y in [float(yaw)] if yaw is not None else symmetry_yaws(obj, R0, prefer):
        R_tcp = rot_z(y) @ R0 @ R_tcp_object.T
        if R_top_down is not None:
            R_tcp = snap_top_down(R_tcp, R_top_down)
        R_obj = R_tcp @ R_tcp_object
        z = float(support_z) + extent_below(obj, R_obj, points) + float(clearance)
        p_obj = np.array([float(xy[0]), float(xy[1]), z])
        T_tcp = pin.SE3(R_tcp, p_obj - R_tcp @ p_tcp_object)
        out.append(PlaceTarget(T_tcp * T_tcp_object, T_tcp, y))
    return out


def tcp_place_targets(
    obj: SceneObject,
    T_tcp_object: pin.SE3,
    R_world_object_picked: np.ndarray,
    tcp_xyz: tuple[float, float, float],
    *,
    yaw: float | None = None,
    R_top_down: np.ndarray | None = None,
) -> list[PlaceTarget]:
    """As `place_targets`, for a TCP position given directly: the orientation still sets the object down as it
    was picked (turned by `yaw`), and the object goes wherever the held grasp puts it."""
    R0 = np.asarray(R_world_object_picked, dtype=float)
    p = np.asarray(tcp_xyz, dtype=float)
    out = []
    for y in [float(yaw)] if yaw is not None else symmetry_yaws(obj, R0):
        R_tcp = rot_z(y) @ R0 @ T_tcp_object.rotation.T
        if R_top_down is not None:
            R_tcp = snap_top_down(R_tcp, R_top_down)
        T_tcp = pin.SE3(R_tcp, p)
        out.append(PlaceTarget(T_tcp * T_tcp_object, T_tcp, y))
    return out


def above(T_world: pin.SE3, height: float) -> pin.SE3:
    """`T_world` moved up by `height` [m] along world z."""
    return pin.SE3(T_world.rotation, T_world.translation + np.array([0.0, 0.0, float(height)]))


def vec3(v: Sequence[float] | np.ndarray | None) -> tuple[float, float, float] | None:
    """A point [m] as the plain 3-tuple a PlaceRequest holds (None stays None)."""
    return None if v is None else (float(v[0]), float(v[1]), float(v[2]))


@dataclass(frozen=True)
class PlaceRequest:
    """Where a `place` step sets its object down, as plain parameters: exactly one of `at` (the object's
    position), a region (`region_center`, `region_size`) or `tcp` (the TCP position at release)."""

    at: tuple[float, float, float] | None = None
    region: str | None = None
    """The region's name (for messages)."""
    region_center: tuple[float, float, float] | None = None
    region_size: tuple[float, float, float] | None = None
    tcp: tuple[float, float, float] | None = None
    yaw: float | None = None
    clearance: float = DEFAULT_CLEARANCE


@dataclass(frozen=True)
class PlaceSetup:
    """The ways to set an object down (preferred first) and what it is set down on."""

    targets: tuple[PlaceTarget, ...]
    support: Support | None
    """None for a TCP position given directly (no surface looked for)."""
    xy: tuple[float, float] | None
    """Where the object is set down (None for a TCP position)."""
    hint: str = ""
    """Why the support may not be the one meant: a higher surface there, above the target's z (or empty)."""


def place_setup(
    world: CollisionWorld,
    name: str,
    obj: SceneObject,
    T_tcp_object: pin.SE3,
    T_world_object_picked: pin.SE3,
    request: PlaceRequest,
    base_xy: Sequence[float] | np.ndarray,
    R_top_down: np.ndarray,
    points: np.ndarray | None = None,
) -> PlaceSetup:
    """The place targets of held object `name` in `world`'s current state: the support under the target (the
    object itself left out), its yaws (the turn that keeps the grasp the same relative to the robot base
    first among equals) and the TCP poses the held grasp gives. The run, its look-ahead and the dry run all
    call this, so that they aim at the same poses. `points`: the object's hull vertices, when it is no longer in
    `world` (default: its geometry there)."""
    if points is None and name in world.object_names:
        points = world.object_points(name)
    R_picked = T_world_object_picked.rotation
    if request.tcp is not None:
        targets = tcp_place_targets(obj, T_tcp_object, R_picked, request.tcp, yaw=request.yaw, R_top_down=R_top_down)
        return PlaceSetup(tuple(targets), None, None)
    xy, z_max = place_point(request.at, request.region_center, request.region_size)
    support = world.support_under(xy, z_max, exclude=(name,))
    prefer = azimuth_turn(base_xy, T_world_object_picked.translation, xy)
    targets = place_targets(obj, T_tcp_object, R_picked, xy, support.z, yaw=request.yaw,
                            clearance=request.clearance, points=points, prefer=prefer, R_top_down=R_top_down)
    hint = ""
    over = world.support_under(xy, exclude=(name,))
    if over.z > support.z + 1e-6:
        key = "`at`'s z" if request.at is not None else f"region '{request.region}''s top"
        hint = f" ('{over.name}', top z {over.z:.3f}, is above {key}: raise it to set the object down on top)"
    return PlaceSetup(tuple(targets), support, xy, hint)


def world_box(
    T_world_box: pin.SE3, size: Sequence[float]
) -> tuple[tuple[float, float, float], tuple[float, float, float]]:
    """The world center and world-axis extents [m] of a box of `size` posed at `T_world_box` (a region in a
    turned frame: the axis-aligned bounds of the oriented box, so its top is the oriented box's highest point)."""
    c = np.asarray(T_world_box.translation, dtype=float)
    e = np.abs(np.asarray(T_world_box.rotation, dtype=float)) @ np.asarray(size, dtype=float)
    return (float(c[0]), float(c[1]), float(c[2])), (float(e[0]), float(e[1]), float(e[2]))


def yaw_key(yaw: float) -> str:
    """How a place alternative is named in messages: `yaw +90 deg`."""
    return f"yaw {math.degrees(yaw):+.0f} deg"


def same_place(T_a: pin.SE3, T_b: pin.SE3, tolerance: float = SAME_PLACE, angle: float = SAME_PLACE_ANGLE) -> bool:
    """Whether two TCP place poses are one: within `tolerance` [m] and `angle` [rad]."""
    if float(np.linalg.norm(T_a.translation - T_b.translation)) > tolerance:
        return False
    return float(np.linalg.norm(pin.log3(T_a.rotation.T @ T_b.rotation))) <= angle


def touch_zone(padding: float, approach: float) -> float:
    """How long [m] the last line of a place descent is, in which the object may touch its support: the
    `TOUCH_ZONE` plus the collision padding, at most the whole descent."""
    return min(TOUCH_ZONE + padding, approach)


__all__ = [
    "DEFAULT_CLEARANCE",
    "SAME_PLACE",
    "SAME_PLACE_ANGLE",
    "SNAP_TOLERANCE",
    "SUPPORT_MARGIN",
    "TOUCH_ZONE",
    "PlaceRequest",
    "PlaceSetup",
    "PlaceTarget",
    "aabb_top",
    "above",
    "azimuth_turn",
    "extent_below",
    "place_point",
    "place_setup",
    "place_targets",
    "same_place",
    "snap_top_down",
    "support_extent",
    "surface_top",
    "symmetry_yaws",
    "tcp_place_targets",
    "touch_zone",
    "world_box",
    "yaw_key",
]
