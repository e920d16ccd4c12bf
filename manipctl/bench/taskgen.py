"""A seeded generator of feasible manipulation tasks, written as the task files users write.

Task i of seed S is drawn from `numpy.random.default_rng([S, i])` alone, so it does not depend on how many tasks
are generated or on how they are split between processes. Each task is a pick-and-place scenario on the
`tabletop` world (table top at z = 0) for the Panda or the SO-101, labelled with one category (the scenario) and
tags (robot, shapes, sizes, place kind, planner overrides, ...), so that results group by both.

Categories: `pick_place` (approach, descend, grasp, retreat, place, release), `pick_step` (the `pick` step with
planner candidates), `obstacles` (boxes by the object and by the place), `narrow_gap`, `side_grasp` (a tall object
grasped horizontally through `approach: {pose}` and `descend: {to}`, the vocabulary for an explicit side grasp;
`pick` samples side grasps too but ranks top-down ones first), `task_frame` (the object's pose in a task frame,
sometimes a frame of a frame), `planners` (Pilz PTP / LIN and OMPL planner overrides), `multi_object` (2-3 objects
in turn) and `platform` (placed onto a raised static box). The SO-101 (5 DoF, a small top-down workspace) gets no
narrow gaps, side grasps or `pick` steps.

Feasible by construction, with conservative geometry instead of a search (the numbers were measured once with
the project's IK, `manipctl.robot.kinematics`, against the table; `tests/test_taskgen.py` re-checks them):

- every object and every place target lies in the robot's workspace annulus for its grasp (top-down: radius and
  azimuth from the base, grasp height; horizontal side grasps of the Panda: their own annulus and heights);
- every object fits between the open jaws across at least one grasp direction;
- obstacles keep out of the hand's footprint (a box around the grasp, along the closing axis and across it, with
  a margin) for at least one grasp yaw of the object, and below the pre-grasp height; a `narrow_gap` task puts
  two walls beside the object so that only the yaws that close along the gap fit;
- objects, place targets and obstacles do not overlap.

Place targets follow the object-centric reading of `place`: a region's footprint on the table holds the object's
center, and a point `at` is the object's resting position (x, y, surface + half its height). Pure numpy: no
robot model is loaded here.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np
import yaml

RobotName = Literal["panda", "so101"]
ROBOTS: tuple[RobotName, ...] = ("panda", "so101")

CATEGORIES: tuple[str, ...] = (
    "pick_place",
    "pick_step",
    "obstacles",
    "narrow_gap",
    "side_grasp",
    "task_frame",
    "planners",
    "multi_object",
    "platform",
)
"""Scenario labels, one per task."""


@dataclass(frozen=True)
class Annulus:
    """Positions [m, rad] around the robot base (at the world origin) where a grasp of one kind is reachable."""

    r_min: float
    r_max: float
    azimuth: float
    """Largest |azimuth| from the base's +x axis [rad]."""

    def contains(self, xy: Sequence[float], margin: float = 0.0) -> bool:
        r = math.hypot(float(xy[0]), float(xy[1]))
        az = abs(math.atan2(float(xy[1]), float(xy[0])))
        return self.r_min + margin <= r <= self.r_max - margin and az <= self.azimuth + 1e-9


@dataclass(frozen=True)
class HandBox:
    """The hand's footprint around a top-down grasp: half extents along the closing axis and across it [m]."""

    along: float
    across: float


@dataclass(frozen=True)
class Profile:
    """What the generator knows about one robot (measured once; see the module docstring)."""

    robot: RobotName
    home: str
    open_state: str | None
    closed_state: str | None
    top: Annulus
    """Top-down grasps and places. Measured: the Panda's top-down IK (collision-free, 4 yaws, 9 azimuths in
    +-120 deg) succeeds from 0.20 to 0.78 m at grasp heights 0.01-0.30 m; the SO-101's for 26 of 28
    (yaw, azimuth) pairs within +-90 deg from 0.16 to 0.24 m at 0.01-0.07 m (wrist_roll limits the others, and
    a box or cylinder always has another yaw)."""
    side: Annulus | None
    """Horizontal grasps with the approach axis pointing away from the base (Panda: at 0.06-0.12 m TCP height,
    all 10 tried from 0.50 m on; with the pre-grasp 0.1 m back)."""
    side_z: tuple[float, float]
    """TCP heights of side grasps [m]."""
    max_grasp_z: float
    """Highest top-down grasp (TCP) height [m], so that the pre-grasp stays reachable (the SO-101's top-down reach
    ends at ~7 cm: grasp height + pre-grasp + a platform's height stay below it)."""
    pre_grasp: float
    """Pre-grasp distance and lift [m]."""
    grasp_depth: float
    """Deepest top-down grasp below an object's top [m]: the palm stays above a tall object (the Panda's palm is
    ~4.5 cm above the TCP). Deeper objects are grasped with `height` above their center."""
    jaw_gap: float
    """Open jaw gap [m]."""
    width: tuple[float, float]
    """Object widths across the jaws [m] (the gap minus room on both sides)."""
    height: tuple[float, float]
    """Object heights [m]."""
    mass: tuple[float, float]
    hand: HandBox
    margin: float
    """Free space kept between the hand's footprint and an obstacle [m]."""
    max_obstacle_height: float
    """Tallest obstacle near a grasp, above the grasp height [m] (the wrist is above the hand)."""
    grasp_effort: float | None
    friction: tuple[float, float, float]
    pilz: bool
    """The robot's planning pipelines include Pilz."""
    shapes: tuple[str, ...]
    """Object shapes it picks (the SO-101's jaws close off-center: a ball rolls away when they open)."""
    ompl_planners: tuple[str, ...]
    """OMPL overrides (KPIECE left out: on the Panda it found no path to a feasible place in 1 s)."""
    start_reach: float
    """Obstacles keep out of a band 0.08 m wide along the base's +x axis out to this distance [m]: where the arm
    lies in its start configuration (the SO-101's neutral pose reaches forward at table height)."""


PROFILES: dict[RobotName, Profile] = {
    "panda": Profile(
        robot="panda",
        home="ready",
        open_state=None,
        closed_state=None,
        top=Annulus(0.36, 0.64, math.radians(60.0)),
        side=Annulus(0.52, 0.68, math.radians(40.0)),
        side_z=(0.07, 0.11),
        max_grasp_z=0.12,
        pre_grasp=0.1,
        grasp_depth=0.03,
        jaw_gap=0.08,
        width=(0.025, 0.06),
        height=(0.02, 0.15),
        mass=(0.03, 0.15),
        # panda_hand is ~0.20 m along the closing axis and ~0.06 m across it
        hand=HandBox(along=0.11, across=0.04),
        margin=0.015,
        max_obstacle_height=0.09,
        grasp_effort=40.0,
        friction=(1.0, 0.005, 0.0001),
        pilz=True,
        shapes=("box", "cylinder", "sphere"),
        start_reach=0.0,
        ompl_planners=("RRTstar", "PRM", "geometric::RRT", "geometric::RRTConnect"),
    ),
    "so101": Profile(
        robot="so101",
        home="home",
        open_state="gripper_open",
        closed_state="gripper_close",
        top=Annulus(0.16, 0.23, math.radians(70.0)),
        side=None,
        side_z=(0.0, 0.0),
        max_grasp_z=0.03,
        pre_grasp=0.04,
        grasp_depth=0.012,
        jaw_gap=0.076,
        width=(0.018, 0.032),
        height=(0.015, 0.04),
        mass=(0.01, 0.035),
        # the fixed jaw sits at the TCP, the open moving jaw ~8 cm from it: a generous box both ways
        hand=HandBox(along=0.09, across=0.035),
        margin=0.015,
        max_obstacle_height=0.02,
        grasp_effort=None,
        friction=(1.2, 0.01, 0.0001),
        pilz=False,
        shapes=("box", "cylinder"),
        start_reach=0.42,
        ompl_planners=("geometric::RRT", "geometric::RRTstar", "geometric::PRM"),
    ),
}

# the Panda's closing axis is the TCP's y axis; top_down is Rx(pi), so at grasp yaw psi it points along psi - pi/2
# in the world; the SO-101's is -x of the TCP, top_down Ry(pi): along psi + pi (the same line as psi)
_CLOSING_OFFSET: dict[RobotName, float] = {"panda": -math.pi / 2, "so101": 0.0}


@dataclass(frozen=True)
class Item:
    """A generated object or obstacle: its task-file entry plus the world geometry the checks use."""

    name: str
    entry: dict[str, Any]
    xy: tuple[float, float]
    """World position of the center [m]."""
    yaw: float
    """World yaw [rad]."""
    height: float
    """Full height [m] (the object stands on z = `base`)."""
    half_xy: tuple[float, float]
    """Footprint half extents in the item's own axes [m] (a cylinder or sphere: its radius twice)."""
    shape: str
    base: float = 0.0
    """Height of the surface it stands on [m]."""


@dataclass(frozen=True)
class GeneratedTask:
    """One generated task: the task file's mapping, its labels and what it was built to satisfy."""

    index: int
    seed: int
    robot: RobotName
    category: str
    tags: tuple[str, ...]
    data: dict[str, Any]
    objects: tuple[Item, ...] = ()
    obstacles: tuple[Item, ...] = ()
    places: tuple[tuple[str, tuple[float, float], float], ...] = ()
    """(object, world xy of its center after the place, resting center height) per place."""
    grasps: tuple[tuple[str, str], ...] = ()
    """(object, `top` or `side`) per pick."""
    allowed_yaws: dict[str, tuple[float, ...]] = field(default_factory=dict)
    """Top-down grasp yaws [rad] of an object that the obstacles leave free (non-empty for every object)."""

    @property
    def name(self) -> str:
        return str(self.data["name"])

    def text(self) -> str:
        """The task file: a comment with the labels, then the YAML."""
        head = (f"# generated: seed {self.seed}, task {self.index}, category {self.category}, "
                f"tags {' '.join(self.tags)}\n")
        return head + yaml.dump(self.data, Dumper=_PlainDumper, sort_keys=False, default_flow_style=None, width=120)


class _PlainDumper(yaml.SafeDumper):
    """Writes repeated values out in full: task files take no anchors or aliases."""

    def ignore_aliases(self, data: Any) -> bool:
        return True


class GeneratorBug(RuntimeError):
    """A generated task that the validator rejects: the generator, not the user, is wrong."""


# --- geometry -------------------------------------------------------------------------------------------------
def _r(v: float) -> float:
    return round(float(v), 4)


def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


def footprint_corners(xy: Sequence[float], half: Sequence[float], yaw: float) -> np.ndarray:
    """The 4 corners (4x2) of a rectangle centered at xy with half extents `half`, turned by yaw [rad]."""
    local = np.array([[1, 1], [1, -1], [-1, -1], [-1, 1]], dtype=float) * np.asarray(half, dtype=float)
    return np.asarray(local @ _rot(yaw).T + np.asarray(xy, dtype=float), dtype=float)


def rectangles_overlap(a: np.ndarray, b: np.ndarray) -> bool:
    """Separating-axis test of two convex 4-gons (corners in order)."""
    for poly in (a, b):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            normal = np.array([-edge[1], edge[0]])
            pa, pb = a @ normal, b @ normal
            if pa.max() < pb.min() or pb.max() < pa.min():
                return False
    return True


def hand_footprint(profile: Profile, xy: Sequence[float], closing_yaw: float) -> np.ndarray:
    """The hand's footprint (corners) around a top-down grasp at xy whose jaws close along `closing_yaw`."""
    h = profile.hand
    return footprint_corners(xy, (h.along + profile.margin, h.across + profile.margin), closing_yaw)


def closing_yaw(profile: Profile, grasp_yaw: float) -> float:
    """World direction [rad] of the closing axis of a top-down grasp at `grasp_yaw`."""
    return grasp_yaw + _CLOSING_OFFSET[profile.robot]


def grasp_height(profile: Profile, item: Item) -> float:
    """The top-down grasp's TCP height above the object's center [m] (`height` of approach and descend)."""
    return _r(max(0.0, item.height / 2 - profile.grasp_depth))


def grasp_z(profile: Profile, item: Item) -> float:
    """World height of the top-down grasp's TCP [m]."""
    return item.base + item.height / 2 + grasp_height(profile, item)


def grasp_yaws(item: Item) -> list[float]:
    """Top-down grasp yaws the run tries for an object (its yaw plus the steps of its symmetry), in [0, 2 pi)."""
    step = math.pi / 2 if item.shape == "box" else math.pi / 4
    return sorted({round((item.yaw + k * step) % (2 * math.pi), 9) for k in range(8)})


def width_across(item: Item, direction: float) -> float:
    """The object's width [m] along the world direction `direction` [rad] (horizontal)."""
    if item.shape != "box":
        return 2 * item.half_xy[0]
    a = direction - item.yaw
    return 2 * (abs(math.cos(a)) * item.half_xy[0] + abs(math.sin(a)) * item.half_xy[1])


def free_yaws(profile: Profile, item: Item, obstacles: Sequence[Item]) -> tuple[float, ...]:
    """Top-down grasp yaws of `item` whose jaws open around it and whose hand footprint misses every obstacle."""
    out = []
    for yaw in grasp_yaws(item):
        c = closing_yaw(profile, yaw)
        if width_across(item, c) > profile.width[1] + 1e-9:
            continue
        hand = hand_footprint(profile, item.xy, c)
        if any(rectangles_overlap(hand, item_corners(o)) for o in obstacles):
            continue
        out.append(yaw)
    return tuple(out)


def in_start_zone(profile: Profile, corners: np.ndarray) -> bool:
    """Whether a footprint reaches into the band where the arm lies at the start (`Profile.start_reach`)."""
    if profile.start_reach <= 0:
        return False
    half = profile.start_reach / 2
    return rectangles_overlap(corners, footprint_corners((half, 0.0), (half, 0.04 + profile.margin), 0.0))


def item_corners(item: Item) -> np.ndarray:
    return footprint_corners(item.xy, item.half_xy, item.yaw)


# --- the generator --------------------------------------------------------------------------------------------
class _Builder:
    """Builds one task: draws from one Generator, keeps the occupied footprints."""

    def __init__(self, rng: np.random.Generator, profile: Profile, name: str) -> None:
        self.rng = rng
        self.p = profile
        self.name = name
        self.objects: list[Item] = []
        self.obstacles: list[Item] = []
        self.occupied: list[np.ndarray] = []
        self.frames: dict[str, Any] = {}
        self.regions: dict[str, Any] = {}
        self.steps: list[dict[str, Any]] = []
        self.success: list[dict[str, Any]] = []
        self.places: list[tuple[str, tuple[float, float], float]] = []
        self.grasps: list[tuple[str, str]] = []
        self.tags: set[str] = {f"robot:{profile.robot}"}

    def uniform(self, lo: float, hi: float) -> float:
        return float(self.rng.uniform(lo, hi))

    def chance(self, p: float) -> bool:
        return bool(self.rng.random() < p)

    def choice(self, options: Sequence[Any]) -> Any:
        return options[int(self.rng.integers(len(options)))]

    # -- positions
    def free(self, corners: np.ndarray, gap: float = 0.02) -> bool:
        grown = corners + gap * np.sign(corners - corners.mean(axis=0))
        return not any(rectangles_overlap(grown, o) for o in self.occupied)

    def sample_xy(self, annulus: Annulus, half: Sequence[float], yaw: float, margin: float = 0.0,
                  near: tuple[float, float] | None = None, tries: int = 200) -> tuple[float, float] | None:
        """A free position in the annulus (within 0.25 m of `near` if given) for a footprint, or None."""
        for _ in range(tries):
            r = self.uniform(annulus.r_min + margin, annulus.r_max - margin)
            az = self.uniform(-annulus.azimuth, annulus.azimuth)
            xy = (r * math.cos(az), r * math.sin(az))
            if near is not None and math.dist(xy, near) > 0.25:
                continue
            if self.free(footprint_corners(xy, half, yaw)):
                return xy
        return None

    # -- objects
    def shape(self, size: str | None = None, shapes: Sequence[str] | None = None) -> dict[str, Any]:
        """A shape entry with its dimensions: widths across the jaws inside the profile's range."""
        p = self.p
        kind = self.choice([s for s in (shapes or p.shapes) if s in p.shapes])
        lo, hi = p.width
        size = size or self.choice(("regular", "regular", "tall", "flat"))
        h_lo, h_hi = p.height
        if size == "tall":
            h = self.uniform(h_lo + 0.6 * (h_hi - h_lo), h_hi)
        elif size == "flat":
            h = self.uniform(h_lo, h_lo + 0.25 * (h_hi - h_lo))
        else:
            h = self.uniform(h_lo + 0.2 * (h_hi - h_lo), h_lo + 0.6 * (h_hi - h_lo))
        if kind == "sphere":
            radius = 0.5 * self.uniform(max(lo, 2 * 0.012), hi)
            return {"shape": "sphere", "radius": _r(radius), "_h": 2 * _r(radius), "_half": (_r(radius), _r(radius)),
                    "_size": "regular"}
        if kind == "cylinder":
            radius = 0.5 * self.uniform(lo, hi)
            return {"shape": "cylinder", "radius": _r(radius), "length": _r(h), "_h": _r(h),
                    "_half": (_r(radius), _r(radius)), "_size": size}
        a = self.uniform(lo, hi)
        # flat boxes are sometimes wider than the jaws one way: only the other grasp direction fits
        b = self.uniform(hi + 0.01, 2.0 * hi) if size == "flat" and self.chance(0.5) else self.uniform(lo, hi)
        if self.chance(0.5):
            a, b = b, a
        return {"shape": "box", "size": [_r(a), _r(b), _r(h)], "_h": _r(h), "_half": (_r(a / 2), _r(b / 2)),
                "_size": "wide" if max(a, b) > hi else size}

    def add_object(self, name: str, shape: dict[str, Any], annulus: Annulus, *, frame: bool = False) -> Item | None:
        """An object of `shape` at a free spot of the annulus (its pose in a task frame if `frame`), or None."""
        yaw = self.uniform(-math.pi, math.pi) if shape["shape"] == "box" else 0.0
        xy = self.sample_xy(annulus, shape["_half"], yaw, margin=0.01)
        if xy is None:
            return None
        return self.add_object_at(name, shape, xy, yaw, frame=frame)

    def add_object_at(self, name: str, shape: dict[str, Any], xy: tuple[float, float], yaw: float, *,
                      frame: bool = False) -> Item:
        xy = (_r(xy[0]), _r(xy[1]))
        yaw = _r(yaw) if shape["shape"] == "box" else 0.0
        h = float(shape["_h"])
        entry = {k: v for k, v in shape.items() if not k.startswith("_")}
        pose: dict[str, Any]
        if frame:
            pose = self.framed_pose((xy[0], xy[1], h / 2), yaw)
        else:
            pose = {"xyz": [xy[0], xy[1], _r(h / 2)]}
            if shape["shape"] == "box":
                pose["rpy"] = [0.0, 0.0, yaw]
        entry["pose"] = pose
        entry["mass"] = _r(self.uniform(*self.p.mass))
        friction = list(self.p.friction)
        if shape["shape"] == "sphere":
            friction[2] = 0.002  # a rubber ball: it must not roll away after the place
        entry["friction"] = friction
        entry["color"] = [_r(self.uniform(0.2, 0.95)), _r(self.uniform(0.2, 0.95)), _r(self.uniform(0.2, 0.95)), 1.0]
        item = Item(name, entry, xy, yaw, h, shape["_half"], shape["shape"])
        self.objects.append(item)
        self.occupied.append(item_corners(item))
        self.tags.add(f"shape:{shape['shape']}")
        self.tags.add(f"size:{shape['_size']}")
        if frame:
            self.tags.add("frame:object")
        return item

    def framed_pose(self, world_xyz: tuple[float, float, float], yaw: float) -> dict[str, Any]:
        """A pose given in a task frame (sometimes a frame of a frame) that puts the object at `world_xyz`."""
        if not self.frames:
            t_yaw = self.uniform(-math.pi, math.pi)
            tx, ty = self.uniform(0.2, 0.4), self.uniform(-0.2, 0.2)
            if self.chance(0.4):
                s_yaw = self.uniform(-math.pi / 2, math.pi / 2)
                self.frames["station"] = {"parent": "world",
                                          "transform": {"xyz": [_r(0.1), _r(0.0), 0.0], "rpy": [0.0, 0.0, _r(s_yaw)]}}
                # tray in station: world = Rz(s)(p_tray) + (0.1, 0)
                local = _rot(-_r(s_yaw)) @ (np.array([tx, ty]) - np.array([0.1, 0.0]))
                self.frames["tray"] = {"parent": "station",
                                       "transform": {"xyz": [_r(local[0]), _r(local[1]), 0.0],
                                                     "rpy": [0.0, 0.0, _r(t_yaw - _r(s_yaw))]}}
                self.tags.add("frame:nested")
            else:
                self.frames["tray"] = {"parent": "world",
                                       "transform": {"xyz": [_r(tx), _r(ty), 0.0], "rpy": [0.0, 0.0, _r(t_yaw)]}}
        T = self.frame_world("tray")
        local = _rot(-T[2]) @ (np.array(world_xyz[:2]) - np.array(T[:2]))
        return {"xyz": [_r(local[0]), _r(local[1]), _r(world_xyz[2])], "rpy": [0.0, 0.0, _r(yaw - T[2])],
                "frame": "tray"}

    def frame_world(self, name: str) -> tuple[float, float, float]:
        """(x, y, yaw) of a generated frame in the world (frames here are planar: z 0, yaw only)."""
        spec = self.frames[name]
        x, y = float(spec["transform"]["xyz"][0]), float(spec["transform"]["xyz"][1])
        yaw = float(spec["transform"]["rpy"][2])
        if spec["parent"] == "world":
            return x, y, yaw
        px, py, pyaw = self.frame_world(spec["parent"])
        w = _rot(pyaw) @ np.array([x, y]) + np.array([px, py])
        return float(w[0]), float(w[1]), pyaw + yaw

    def add_obstacle(self, name: str, xy: tuple[float, float], half: tuple[float, float], yaw: float,
                     height: float) -> Item:
        entry = {"shape": "box", "size": [_r(2 * half[0]), _r(2 * half[1]), _r(height)],
                 "pose": {"xyz": [_r(xy[0]), _r(xy[1]), _r(height / 2)], "rpy": [0.0, 0.0, _r(yaw)]},
                 "static": True, "color": [0.35, 0.35, 0.75, 1.0]}
        item = Item(name, entry, (_r(xy[0]), _r(xy[1])), _r(yaw), _r(height), (_r(half[0]), _r(half[1])), "box")
        self.obstacles.append(item)
        self.occupied.append(item_corners(item))
        return item

    def obstacle_near(self, name: str, target: Item, height_cap: float) -> Item | None:
        """A box beside `target` that leaves at least one grasp yaw free (and the jaws' room around it)."""
        p = self.p
        for _ in range(60):
            half = (self.uniform(0.015, 0.05), self.uniform(0.015, 0.05))
            yaw = self.uniform(-math.pi, math.pi)
            d = self.uniform(0.06, p.hand.along + p.margin + max(half) + 0.04)
            az = math.atan2(target.xy[1], target.xy[0])
            if p.robot == "so101":
                # beside or beyond the object, never between it and the base (the forearm comes from there)
                direction = az + self.uniform(-math.pi / 2, math.pi / 2)
            else:
                direction = self.uniform(-math.pi, math.pi)
            xy = (target.xy[0] + d * math.cos(direction), target.xy[1] + d * math.sin(direction))
            if math.hypot(*xy) < 0.12:
                continue
            corners = footprint_corners(xy, half, yaw)
            if in_start_zone(p, corners):
                continue
            if not self.free(corners, gap=0.01):
                continue
            height = self.uniform(0.02, height_cap)
            trial = Item(name, {}, xy, yaw, height, half, "box")
            # every object to pick keeps a free grasp yaw, not only the one this obstacle stands by
            keep = [target, *(o for o in self.objects if o.name != target.name)]
            if all(free_yaws(p, o, [*self.obstacles, trial]) for o in keep):
                return self.add_obstacle(name, xy, half, yaw, height)
        return None

    # -- places
    def place_target(self, item: Item, annulus: Annulus, *, region: bool, region_name: str,
                     surface: float = 0.0, xy: tuple[float, float] | None = None) -> dict[str, Any] | None:
        """A place step body for `item`: a region around a free spot, or its resting position as a point."""
        half = (max(item.half_xy), max(item.half_xy))
        if xy is None:
            for _ in range(200):
                cand = self.sample_xy(annulus, (half[0] + 0.03, half[1] + 0.03), 0.0, margin=0.015)
                if cand is not None and all(math.dist(cand, o.xy) > 0.12 for o in self.objects):
                    xy = cand
                    break
            if xy is None:
                return None
        rest = surface + item.height / 2
        self.occupied.append(footprint_corners(xy, (half[0] + 0.02, half[1] + 0.02), 0.0))
        self.places.append((item.name, (_r(xy[0]), _r(xy[1])), _r(rest)))
        if region:
            extent = self.uniform(2 * half[0] + 0.05, 2 * half[0] + 0.10)
            # the z extent is only a tolerance: from just below the surface to somewhere above the resting center
            z_lo = surface - 0.01
            z_hi = rest + self.uniform(0.01, item.height / 2 + 0.04)
            self.regions[region_name] = {"center": [_r(xy[0]), _r(xy[1]), _r((z_lo + z_hi) / 2)],
                                         "size": [_r(extent), _r(extent), _r(z_hi - z_lo)]}
            self.success.append({"object": item.name, "in_region": region_name})
            self.tags.add("place:region")
            body: dict[str, Any] = {"region": region_name}
        else:
            self.success.append({"object": item.name, "near": [_r(xy[0]), _r(xy[1]), _r(rest)], "tolerance": 0.03})
            self.tags.add("place:point")
            body = {"at": [_r(xy[0]), _r(xy[1]), _r(rest)]}
        if item.shape != "sphere":
            self.success.append({"object": item.name, "upright": True})
        body["approach"] = self.p.pre_grasp
        return body

    # -- steps
    def opening(self, planner: str | None = None) -> None:
        p = self.p
        move: dict[str, Any] = {"named": p.home}
        if planner is not None:
            move["planner"] = planner
        self.steps.append({"move": move} if planner is not None else {"move": p.home})
        self.steps.append({"gripper": p.open_state or "open"})

    def top_pick(self, item: Item, approach_extra: dict[str, Any] | None = None) -> None:
        p = self.p
        approach: dict[str, Any] = {"object": item.name, "distance": p.pre_grasp}
        descend: dict[str, Any] = {"object": item.name}
        height = grasp_height(p, item)
        if height > 0:
            approach["height"] = height
            descend["height"] = height
        approach.update(approach_extra or {})
        grasp: dict[str, Any] = {"object": item.name}
        if p.closed_state is not None:
            grasp["state"] = p.closed_state
        if p.grasp_effort is not None:
            grasp["max_effort"] = p.grasp_effort
        self.steps += [{"approach": approach}, {"descend": descend}, {"grasp": grasp},
                       {"retreat": {"distance": p.pre_grasp}}]
        self.grasps.append((item.name, "top"))

    def pick_step(self, item: Item) -> None:
        p = self.p
        self.steps.append({"pick": {"object": item.name, "pre_grasp": p.pre_grasp, "lift": p.pre_grasp}})
        self.grasps.append((item.name, "top"))

    def place(self, item: Item, body: dict[str, Any]) -> None:
        p = self.p
        self.steps.append({"place": body})
        release: dict[str, Any] = {"object": item.name}
        if p.open_state is not None:
            release["state"] = p.open_state
        self.steps += [{"release": release}, {"retreat": {"distance": p.pre_grasp}}]

    def closing(self, planner: str | None = None) -> None:
        move: dict[str, Any] = {"named": self.p.home}
        if planner is not None:
            move["planner"] = planner
        self.steps.append({"move": move})

    def data(self, description: str) -> dict[str, Any]:
        objects = {o.name: o.entry for o in self.objects}
        objects.update({o.name: o.entry for o in self.obstacles})
        out: dict[str, Any] = {
            "name": self.name,
            "description": description,
            "robot": self.p.robot,
            "world": "tabletop",
            "seed": 0,
            "planning": {"plan_request_params": {"planning_attempts": 3 if self.p.robot == "so101" else 1,
                                                 "planning_time": 5.0, "max_velocity_scaling_factor": 0.5}},
        }
        if self.frames:
            out["frames"] = self.frames
        out["objects"] = objects
        if self.regions:
            out["regions"] = self.regions
        out["steps"] = self.steps
        out["success"] = self.success
        return out


class _Retry(Exception):
    """The draw left no room (a crowded scene): draw the scenario again from the same stream."""


def _pick_place(b: _Builder, *, frame: bool = False, use_pick: bool = False,
                planners: bool = False, obstacles: int = 0, platform: bool = False) -> str:
    p = b.p
    shape = b.shape()
    item = b.add_object("target", shape, p.top, frame=frame)
    if item is None:
        raise _Retry
    grasp_cap = grasp_z(p, item) + p.max_obstacle_height
    for i in range(obstacles):
        if b.obstacle_near(f"block_{i}", item, grasp_cap) is None:
            raise _Retry
    surface = 0.0
    place_xy: tuple[float, float] | None = None
    if platform:
        lo, hi = (0.06, 0.09) if p.robot == "panda" else (0.035, 0.045)
        half = (b.uniform(lo, hi), b.uniform(lo, hi))
        spot = b.sample_xy(p.top, (half[0] + 0.02, half[1] + 0.02), 0.0, margin=0.01)
        if spot is None or any(math.dist(spot, o.xy) < 0.15 for o in b.objects):
            raise _Retry
        if in_start_zone(p, footprint_corners(spot, half, 0.0)):
            raise _Retry
        # the SO-101 reaches top-down up to ~7 cm: its platforms stay low
        surface = _r(b.uniform(0.02, 0.05) if p.robot == "panda" else b.uniform(0.005, 0.01))
        b.add_obstacle("platform", spot, half, 0.0, surface)
        place_xy = spot
        b.tags.add("place:platform")
    body = b.place_target(item, p.top, region=b.chance(0.7), region_name="bin", surface=surface, xy=place_xy)
    if body is None:
        raise _Retry
    if obstacles and not platform:
        # an obstacle beside the place target too (clear of the hand around the object's resting spot)
        placed = Item("placed", {}, b.places[-1][1], 0.0, item.height, item.half_xy, item.shape, base=surface)
        if b.obstacle_near("near_place", placed, grasp_cap) is None:
            raise _Retry
        b.tags.add("obstacle:place")
    if obstacles:
        b.tags.add("obstacle:object")
    opening_planner = "PTP" if planners and p.pilz and b.chance(0.7) else None
    b.opening(opening_planner)
    extra: dict[str, Any] = {}
    if planners:
        if opening_planner is not None:
            b.tags.add("planner:pilz")
        if p.pilz and b.chance(0.5):
            # a straight line above the object first, then a short joint-space move to the pre-grasp
            above = [item.xy[0], item.xy[1], _r(max(0.3, item.height + p.pre_grasp + 0.1))]
            b.steps.append({"move": {"pose": {"xyz": above, "orientation": "top_down"}, "planner": "LIN"}})
            extra = {"planner": "PTP"}
            b.tags.add("planner:pilz")
        else:
            extra = {"planner": b.choice(p.ompl_planners), "planning_time": 2.0}
            b.tags.add("planner:ompl")
    if use_pick:
        b.pick_step(item)
        b.tags.add("grasp:pick")
    else:
        b.top_pick(item, extra)
        b.tags.add("grasp:top")
    if planners and not extra.get("planner", "").startswith(("PTP", "LIN")):
        body["planner"] = b.choice(p.ompl_planners)
        body["planning_time"] = 2.0
    b.place(item, body)
    b.closing("PTP" if planners and p.pilz and b.chance(0.5) else None)
    return "pick and place"


def _narrow_gap(b: _Builder) -> str:
    """Two walls beside the object, so close that only the grasp yaws closing along the gap fit the hand."""
    p = b.p
    shape = b.shape(shapes=("box", "cylinder"), size=b.choice(("regular", "tall")))
    item = b.add_object("target", shape, Annulus(p.top.r_min + 0.04, p.top.r_max - 0.04, p.top.azimuth))
    if item is None:
        raise _Retry
    yaws = grasp_yaws(item)
    open_yaws = [y for y in yaws if width_across(item, closing_yaw(p, y)) <= p.width[1]]
    if not open_yaws:
        raise _Retry
    gap_dir = closing_yaw(p, b.choice(open_yaws))
    across = gap_dir + math.pi / 2
    half_across = p.hand.across + p.margin + b.uniform(0.005, 0.015)
    wall_half = (b.uniform(0.08, 0.12), b.uniform(0.01, 0.02))
    # tall enough to block the hand's body at the grasp, below the pre-grasp
    z = grasp_z(p, item)
    height = _r(min(z + b.uniform(0.06, 0.085), z + p.pre_grasp - 0.01))
    # the object itself must fit between the walls
    if width_across(item, across) / 2 + 0.01 > half_across:
        raise _Retry
    b.occupied.pop()  # the walls stand close to the object on purpose
    for sign, name in ((1.0, "wall_left"), (-1.0, "wall_right")):
        off = sign * (half_across + wall_half[1])
        xy = (item.xy[0] + off * math.cos(across), item.xy[1] + off * math.sin(across))
        b.add_obstacle(name, xy, wall_half, gap_dir, height)
    b.occupied.append(item_corners(item))
    allowed = free_yaws(p, item, b.obstacles)
    if not allowed or len(allowed) == len(open_yaws):
        raise _Retry
    body = b.place_target(item, p.top, region=b.chance(0.7), region_name="bin")
    if body is None:
        raise _Retry
    b.opening()
    b.top_pick(item)
    b.place(item, body)
    b.closing()
    b.tags.update(("grasp:top", "obstacle:object"))
    return "pick from between two walls"


def _side_grasp(b: _Builder) -> str:
    """A tall object grasped with a horizontal approach pointing away from the base (Panda)."""
    p = b.p
    assert p.side is not None
    kind = b.choice(("cylinder", "box"))
    h = _r(b.uniform(0.14, 0.2))
    w = b.uniform(p.width[0] + 0.01, p.width[1])
    shape: dict[str, Any]
    if kind == "cylinder":
        shape = {"shape": "cylinder", "radius": _r(w / 2), "length": h, "_h": h, "_half": (_r(w / 2), _r(w / 2)),
                 "_size": "tall"}
    else:
        d = b.uniform(p.width[0] + 0.01, p.width[1])
        shape = {"shape": "box", "size": [_r(d), _r(w), h], "_h": h, "_half": (_r(d / 2), _r(w / 2)), "_size": "tall"}
    xy = b.sample_xy(p.side, shape["_half"], 0.0, margin=0.01)
    if xy is None:
        raise _Retry
    az = math.atan2(xy[1], xy[0])
    # a box faces the base (its x axis radial), so that the hand closes across its width w
    item = b.add_object_at("target", shape, xy, az)
    z = _r(min(max(h / 2 + 0.01, p.side_z[0]), p.side_z[1]))
    approach_axis = np.array([math.cos(az), math.sin(az), 0.0])
    closing = np.array([-math.sin(az), math.cos(az), 0.0])
    R = np.column_stack([np.cross(closing, approach_axis), closing, approach_axis])
    quat = _quat_xyzw(R)
    grasp_xyz = [item.xy[0], item.xy[1], z]
    body = b.place_target(item, Annulus(p.side.r_min, p.side.r_max, p.side.azimuth), region=b.chance(0.7),
                          region_name="bin")
    if body is None:
        raise _Retry
    b.opening()
    b.steps += [
        {"approach": {"pose": {"xyz": grasp_xyz, "quat_xyzw": quat}, "distance": p.pre_grasp}},
        {"descend": {"to": grasp_xyz}},
        {"grasp": {"object": item.name, "max_effort": p.grasp_effort}},
        {"retreat": {"distance": 0.08}},
    ]
    b.grasps.append((item.name, "side"))
    b.place(item, body)
    b.closing()
    b.tags.add("grasp:side")
    return "side grasp of a tall object"


def _multi(b: _Builder) -> str:
    p = b.p
    count = 3 if p.robot == "panda" and b.chance(0.3) else 2
    items = []
    for i in range(count):
        item = b.add_object(f"item_{i}", b.shape(), p.top)
        if item is None:
            raise _Retry
        items.append(item)
    bodies = []
    for i, item in enumerate(items):
        body = b.place_target(item, p.top, region=b.chance(0.7), region_name=f"bin_{i}")
        if body is None:
            raise _Retry
        bodies.append(body)
    b.opening()
    for item, body in zip(items, bodies, strict=True):
        b.top_pick(item)
        b.place(item, body)
    b.closing()
    b.tags.update(("grasp:top", "objects:many"))
    return f"{count} objects picked and placed in turn"


def _quat_xyzw(R: np.ndarray) -> list[float]:
    """Unit quaternion [x, y, z, w] of a rotation matrix (Shepperd's method)."""
    m = np.asarray(R, dtype=float)
    tr = float(np.trace(m))
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = [(m[2, 1] - m[1, 2]) / s, (m[0, 2] - m[2, 0]) / s, (m[1, 0] - m[0, 1]) / s, 0.25 * s]
    else:
        i = int(np.argmax(np.diag(m)))
        j, k = (i + 1) % 3, (i + 2) % 3
        s = 2.0 * math.sqrt(1.0 + m[i, i] - m[j, j] - m[k, k])
        v = [0.0, 0.0, 0.0]
        v[i] = 0.25 * s
        v[j] = (m[j, i] + m[i, j]) / s
        v[k] = (m[k, i] + m[i, k]) / s
        q = [*v, (m[k, j] - m[j, k]) / s]
    n = math.sqrt(sum(x * x for x in q))
    if q[3] < 0:
        n = -n
    return [round(float(x) / n, 6) for x in q]


def _categories(robot: RobotName) -> list[str]:
    if robot == "so101":
        return ["pick_place", "pick_place", "obstacles", "task_frame", "planners", "multi_object", "platform"]
    return list(CATEGORIES)


def _build(category: str, b: _Builder) -> str:
    if category == "pick_place":
        return _pick_place(b)
    if category == "pick_step":
        return _pick_place(b, use_pick=True, obstacles=int(b.chance(0.5)))
    if category == "obstacles":
        return _pick_place(b, obstacles=1 + int(b.chance(0.4)))
    if category == "narrow_gap":
        return _narrow_gap(b)
    if category == "side_grasp":
        return _side_grasp(b)
    if category == "task_frame":
        return _pick_place(b, frame=True)
    if category == "planners":
        return _pick_place(b, planners=True)
    if category == "multi_object":
        return _multi(b)
    if category == "platform":
        return _pick_place(b, platform=True)
    raise ValueError(f"unknown category '{category}'")


def generate_task(seed: int, index: int, robot: RobotName | None = None, category: str | None = None) -> GeneratedTask:
    """Task `index` of `seed` (robot and category drawn unless given)."""
    rng = np.random.default_rng([seed, index])
    chosen: RobotName = robot if robot is not None else ("panda" if rng.random() < 0.6 else "so101")
    options = _categories(chosen)
    cat = category if category is not None else options[int(rng.integers(len(options)))]
    if cat not in options:
        listing = ", ".join(sorted(set(options)))
        raise ValueError(f"category '{cat}' is not generated for {chosen}; choose from {listing}")
    name = f"gen_{seed}_{index:04d}_{chosen}_{cat}"
    for _ in range(50):
        b = _Builder(rng, PROFILES[chosen], name)
        try:
            what = _build(cat, b)
        except _Retry:
            continue
        data = b.data(f"Generated (seed {seed}, task {index}): {what} ({chosen})")
        allowed = {o.name: free_yaws(b.p, o, b.obstacles) for o in b.objects}
        if not all(allowed.values()) and cat != "side_grasp":
            continue
        return GeneratedTask(index, seed, chosen, cat, tuple(sorted(b.tags)), data, tuple(b.objects),
                             tuple(b.obstacles), tuple(b.places), tuple(b.grasps), allowed)
    raise GeneratorBug(f"no {cat} scene for {chosen} fits after 50 draws (seed {seed}, task {index})")


def generate_tasks(n: int, seed: int, robot: RobotName | None = None) -> list[GeneratedTask]:
    """Tasks 0..n-1 of `seed`."""
    return [generate_task(seed, i, robot) for i in range(n)]


def write_task(task: GeneratedTask, directory: Path) -> Path:
    """Write the task file into `directory` and check it with the validator (GeneratorBug if it is rejected)."""
    from manipctl.spec.validate import check_file

    path = directory / f"{task.name}.yaml"
    path.write_text(task.text(), encoding="utf-8")
    diagnostics = check_file(path)
    if diagnostics:
        listing = "; ".join(f"{d.line}:{d.column}: {d.path}: {d.message}" for d in diagnostics)
        raise GeneratorBug(f"generated task {task.name} does not validate: {listing}")
    return path


__all__ = [
    "CATEGORIES",
    "PROFILES",
    "ROBOTS",
    "Annulus",
    "GeneratedTask",
    "GeneratorBug",
    "HandBox",
    "Item",
    "Profile",
    "closing_yaw",
    "footprint_corners",
    "free_yaws",
    "generate_task",
    "generate_tasks",
    "grasp_height",
    "grasp_yaws",
    "grasp_z",
    "hand_footprint",
    "in_start_zone",
    "rectangles_overlap",
    "width_across",
    "write_task",
]
