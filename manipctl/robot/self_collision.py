"""Which link pairs never need a self-collision check: MoveIt Setup Assistant's sampling, on our model.

Every pair of links with collision geometry is classified, in this order, as the Setup Assistant does:
`Adjacent` (joined by a joint, counting links without geometry as transparent), `Default` (in contact at the
default configuration), `Always` (in contact in more than 95 % of random configurations), `Never` (in
contact in none of them). The rest stay checked. The configurations are drawn within the joint limits from a
seeded Generator, so the same robot and seed give the same pairs.
"""

from __future__ import annotations

import itertools
from dataclasses import dataclass
from typing import Literal

import numpy as np
import pinocchio as pin

from manipctl.robot.model import RobotModel

Reason = Literal["Adjacent", "Default", "Always", "Never"]

ALWAYS_FRACTION = 0.95
"""In contact in more than this fraction of the samples: `Always` (the Setup Assistant's threshold)."""


@dataclass(frozen=True, slots=True)
class DisabledPair:
    """An SRDF `disable_collisions` entry."""

    link1: str
    link2: str
    reason: Reason


def _geometry_links(robot: RobotModel) -> dict[int, str]:
    """Geometry object index -> the link (body frame) it is fixed to."""
    model = robot.model
    return {i: model.frames[g.parentFrame].name for i, g in enumerate(robot.collision_model.geometryObjects)}


def _adjacent(robot: RobotModel, with_geometry: set[str]) -> set[frozenset[str]]:
    """Pairs of links with geometry joined by a joint, through links without geometry."""
    parent: dict[str, str] = {}
    for joint in robot.description.joints.values():
        parent[joint.child] = joint.parent
    pairs: set[frozenset[str]] = set()
    for link in with_geometry:
        up = parent.get(link)
        while up is not None and up not in with_geometry:
            up = parent.get(up)
        if up is not None:
            pairs.add(frozenset((link, up)))
    return pairs


def disabled_collisions(
    robot: RobotModel, default_q: np.ndarray, rng: np.random.Generator, samples: int = 2000
) -> list[DisabledPair]:
    """The link pairs to disable, sorted by reason then names (see the module docstring)."""
    geom_model = pin.GeometryModel(robot.collision_model)
    links = _geometry_links(robot)
    with_geometry = set(links.values())
    by_pair: dict[frozenset[str], list[int]] = {}
    geom_model.removeAllCollisionPairs()
    for a, b in itertools.combinations(range(len(links)), 2):
        if links[a] != links[b]:
            by_pair.setdefault(frozenset((links[a], links[b])), []).append(len(geom_model.collisionPairs))
            geom_model.addCollisionPair(pin.CollisionPair(a, b))
    data = robot.model.createData()
    geom_data = pin.GeometryData(geom_model)

    def contacts(q: np.ndarray) -> set[frozenset[str]]:
        pin.computeCollisions(robot.model, data, geom_model, geom_data, q, False)
        results = geom_data.collisionResults
        return {pair for pair, ks in by_pair.items() if any(results[k].isCollision() for k in ks)}

    reasons: dict[frozenset[str], Reason] = {p: "Adjacent" for p in _adjacent(robot, with_geometry) if p in by_pair}
    for pair in contacts(default_q):
        reasons.setdefault(pair, "Default")
    counts = dict.fromkeys(by_pair, 0)
    # continuous joints are (cos, sin) pairs in pinocchio: bounded here, then normalized onto the circle
    lower = np.clip(robot.lower, -np.pi, np.pi)
    upper = np.clip(robot.upper, -np.pi, np.pi)
    for _ in range(samples):
        q = np.asarray(pin.normalize(robot.model, rng.uniform(lower, upper)), dtype=float)
        for pair in contacts(q):
            counts[pair] += 1
    for pair, n in counts.items():
        if pair in reasons:
            continue
        if n > ALWAYS_FRACTION * samples:
            reasons[pair] = "Always"
        elif n == 0:
            reasons[pair] = "Never"
    order = {"Adjacent": 0, "Default": 1, "Always": 2, "Never": 3}
    out = []
    for pair, reason in reasons.items():
        first, second = sorted(pair)
        out.append(DisabledPair(first, second, reason))
    return sorted(out, key=lambda p: (order[p.reason], p.link1, p.link2))


__all__ = ["ALWAYS_FRACTION", "DisabledPair", "Reason", "disabled_collisions"]
