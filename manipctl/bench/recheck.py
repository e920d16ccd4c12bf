"""`manipctl bench recheck`: paths planned by any planner on the MotionBenchMaker problems, re-checked exactly.

A planner's own collision checker decides what it returns; comparing planners side by side needs one judge
for all of them. This module reads a planner's paths from a JSON file and checks each one against the exact
model that `bench mbm` plans in (`mbm.problem_world`: the convex hulls of the collision meshes and the finger
boxes, the SRDF's disabled pairs left out, self-collisions and obstacles checked, no padding; the fingers held
at `finger_opening` as by `bench mbm`), with `CollisionWorld.check_path` at states at most `resolution` apart
in every joint, the same check that `bench mbm` makes of its own paths (`invalid_paths`). Nothing is planned.

The paths file (`bench mbm --paths-out` writes it, any other planner can): a JSON list of entries

    {"set": "box", "index": 12, "path": [[q1, ..., q7], ...]}

`set` is an MBM set name, `index` the problem's number in the archive (`scene0012.yaml` is 12), `path` the
waypoints in the joint order of the robot's arm group (the Panda: `panda_joint1` ... `panda_joint7`), or null
for a problem the planner did not solve. Other fields of an entry are ignored (a planner may keep its
timings there). Entries are numbered from 0 in error messages, as in the list.

For a colliding path, every colliding state is examined (`CollisionWorld.check`): the path's depth is the
deepest penetration over its states and pairs, and the pairs are reported by link or object name. A problem
whose start or goal already collides in this model (70 `cage` goals put an open finger inside the target) is
reported as such (`ends_in_collision`), so that a planner is judged on the paths it could have made free too.
A path whose ends are more than `END_TOLERANCE` from the problem's start and goal is counted in `ends_off`:
it was most likely written for another problem.

`ignore_links` leaves links out of the check (their contacts with everything, obstacles and the robot's other
links): a planner whose robot model differs in those links (VAMP's Panda holds its fingers 0.065 m apart, a
width the real fingers cannot open to) is then judged on the links both models share.
"""

from __future__ import annotations

import json
import math
from collections import Counter
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from manipctl.bench.mbm import (
    DEFAULT_FINGER_OPENING,
    MBM_SETS,
    MbmProblem,
    base_configuration,
    load_problems,
    problem_world,
)
from manipctl.planning.collision import CollisionWorld
from manipctl.robot.model import RobotModel
from manipctl.spec.description import load_description
from manipctl.spec.suggest import closest

END_TOLERANCE = 0.05
"""[rad] How far a path's first and last waypoints may lie from the problem's start and goal: MoveIt's
start-state fix (and so `bench mbm`) moves a start up to 0.05 rad outside the joint limits back inside."""


@dataclass(frozen=True)
class PathEntry:
    """One entry of a paths file: the problem it answers, and its waypoints of the arm group's joints."""

    position: int
    """The entry's place in the file's list (from 0), for messages."""
    set_name: str
    index: int
    path: np.ndarray | None
    """Shape (n, d), d the arm group's joints; None when the planner found no path."""


def _entry_error(source: Path, position: int, raw: Any, message: str) -> ValueError:
    name = ""
    if isinstance(raw, dict) and isinstance(raw.get("set"), str) and isinstance(raw.get("index"), int):
        name = f" ({raw['set']} {raw['index']})"
    return ValueError(f"{source}: entry {position}{name}: {message}")


def _waypoints(source: Path, position: int, raw: dict[str, Any], joints: Sequence[str]) -> np.ndarray | None:
    path = raw["path"]
    if path is None:
        return None
    if not isinstance(path, list) or not path:
        raise _entry_error(source, position, raw, "'path' must be a non-empty list of waypoints (or null)")
    for k, point in enumerate(path):
        if not isinstance(point, list) or len(point) != len(joints):
            got = f"{len(point)} values" if isinstance(point, list) else type(point).__name__
            raise _entry_error(source, position, raw,
                               f"waypoint {k} has {got}, expected {len(joints)} ({', '.join(joints)})")
        if not all(isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v) for v in point):
            raise _entry_error(source, position, raw, f"waypoint {k} holds a value that is not a finite number")
    return np.asarray(path, dtype=float)


def read_paths(source: Path, joints: Sequence[str]) -> list[PathEntry]:
    """The entries of a paths file (format: module docstring), `joints` the arm group's joint names.

    Raises FileNotFoundError for a missing file and ValueError naming the file and the entry for anything
    malformed: not JSON, an unknown set, an index that is not an integer, a waypoint of the wrong length."""
    if not source.is_file():
        raise FileNotFoundError(f"paths file not found: {source}")
    try:
        data = json.loads(source.read_text(encoding="utf-8"))
    except json.JSONDecodeError as exc:
        raise ValueError(f"{source}: not JSON ({exc.msg} at line {exc.lineno}, column {exc.colno})") from None
    except UnicodeDecodeError:
        raise ValueError(f"{source}: not JSON (not UTF-8 text)") from None
    if not isinstance(data, list):
        raise ValueError(f"{source}: expected a JSON list of {{set, index, path}} entries, got {type(data).__name__}")
    entries: list[PathEntry] = []
    seen: dict[tuple[str, int], int] = {}
    for position, raw in enumerate(data):
        if not isinstance(raw, dict):
            raise _entry_error(source, position, raw, f"expected an object with set, index and path, got "
                                                      f"{type(raw).__name__}")
        missing = [key for key in ("set", "index", "path") if key not in raw]
        if missing:
            raise _entry_error(source, position, raw, f"missing {', '.join(missing)}")
        set_name, index = raw["set"], raw["index"]
        if not isinstance(set_name, str) or set_name not in MBM_SETS:
            raise _entry_error(source, position, raw, f"unknown set {set_name!r}; sets: {', '.join(MBM_SETS)}")
        if not isinstance(index, int) or isinstance(index, bool) or index < 0:
            raise _entry_error(source, position, raw, f"'index' must be a problem number, got {index!r}")
        if (set_name, index) in seen:
            raise _entry_error(source, position, raw, f"the same problem as entry {seen[set_name, index]}")
        seen[set_name, index] = position
        entries.append(PathEntry(position, set_name, index, _waypoints(source, position, raw, joints)))
    return entries


def write_paths(target: Path, entries: Iterable[Mapping[str, Any]]) -> None:
    """Write entries (each with set, index, path and any other JSON-able fields) as a paths file."""
    target.write_text(json.dumps(list(entries)) + "\n", encoding="utf-8")


@dataclass(frozen=True)
class _Checked:
    """The re-check of one path."""

    entry: PathEntry
    states: int
    colliding_states: int
    first_colliding: int | None
    segment: int | None
    depth: float
    contacts: dict[tuple[str, str], float]
    """(a, b) -> the deepest penetration [m] of that pair along the path."""
    links: frozenset[str]
    """The robot's links among the contacts' names (the others are obstacles)."""
    ends_in_collision: bool
    end_error: float

    @property
    def colliding(self) -> bool:
        return self.first_colliding is not None

    def as_dict(self) -> dict[str, Any]:
        return {
            "set": self.entry.set_name,
            "index": self.entry.index,
            "waypoints": 0 if self.entry.path is None else len(self.entry.path),
            "states": self.states,
            "colliding": self.colliding,
            "colliding_states": self.colliding_states,
            "first_colliding_state": self.first_colliding,
            "segment": self.segment,
            "depth_mm": round(self.depth * 1e3, 3),
            "contacts": [{"a": a, "b": b, "depth_mm": round(d * 1e3, 3)} for (a, b), d in self.contacts.items()],
            "ends_in_collision": self.ends_in_collision,
            "end_error_rad": round(self.end_error, 6),
        }


def _check(world: Any, group: Any, q_base: np.ndarray, problem: MbmProblem, entry: PathEntry, path: np.ndarray,
           resolution: float) -> _Checked:
    """Entry's `path` (the arm group's joints) in the problem's world, the other joints at q_base."""
    full = np.repeat(q_base[None, :], len(path), axis=0)
    full[:, group.q_indices] = path
    start = np.array([problem.start[j] for j in group.joint_names])
    goal = np.array([problem.goal[j] for j in group.joint_names])
    end_error = float(max(np.max(np.abs(path[0] - start)), np.max(np.abs(path[-1] - goal))))
    ends = np.repeat(q_base[None, :], 2, axis=0)
    ends[:, group.q_indices] = np.vstack([start, goal])
    ends_in_collision = bool(world.in_collision_batch(ends).any())
    check = world.check_path(full, resolution)
    if check.valid:
        return _Checked(entry, len(check.states), 0, None, None, 0.0, {}, frozenset(), ends_in_collision, end_error)
    # every colliding state, not only the first: the deepest penetration and all the pairs involved
    bad = np.flatnonzero(world.in_collision_batch(check.states))
    contacts: dict[tuple[str, str], float] = {}
    for k in bad:
        for pair in world.check(check.states[k]).pairs:
            key = (pair.a, pair.b)
            contacts[key] = max(contacts.get(key, 0.0), pair.penetration)
    depth = max(contacts.values(), default=0.0)
    links = frozenset(n for pair in contacts for n in pair) & frozenset(world.link_names)
    return _Checked(entry, len(check.states), len(bad), check.first_invalid, check.segment, depth,
                    dict(sorted(contacts.items())), links, ends_in_collision, end_error)


def _summary(checked: Sequence[_Checked], entries: int) -> dict[str, Any]:
    colliding = [c for c in checked if c.colliding]
    free_ends = [c for c in checked if not c.ends_in_collision]
    colliding_free_ends = [c for c in free_ends if c.colliding]
    depths = np.array([c.depth for c in colliding]) * 1e3
    links: Counter[str] = Counter()
    kinds: Counter[str] = Counter()
    for c in colliding:
        links.update(c.links)
        kinds.update({"self" if a in c.links and b in c.links else "object" for a, b in c.contacts})

    def share(part: int, whole: int) -> float | None:
        return round(part / whole, 4) if whole else None

    return {
        "entries": entries,
        "no_path": entries - len(checked),
        "checked": len(checked),
        "colliding": len(colliding),
        "colliding_share": share(len(colliding), len(checked)),
        "ends_in_collision": len(checked) - len(free_ends),
        "checked_free_ends": len(free_ends),
        "colliding_free_ends": len(colliding_free_ends),
        "colliding_free_ends_share": share(len(colliding_free_ends), len(free_ends)),
        "ends_off": sum(c.end_error > END_TOLERANCE for c in checked),
        "depth_median_mm": round(float(np.median(depths)), 3) if len(depths) else None,
        "depth_max_mm": round(float(np.max(depths)), 3) if len(depths) else None,
        "colliding_by_kind": dict(sorted(kinds.items())),
        "colliding_by_link": dict(sorted(links.items(), key=lambda kv: (-kv[1], kv[0]))),
    }


def _ignoring(world: Any, links: Sequence[str]) -> Any:
    """The world with every contact of `links` allowed."""
    for link in links:
        for other in (*world.link_names, *world.object_names):
            if other != link:
                world.allow(link, other)
    return world


def recheck_paths(archive: Path, source: Path, *, resolution: float = 0.01,
                  finger_opening: float = DEFAULT_FINGER_OPENING, ignore_links: Sequence[str] = (),
                  robot: str = "panda") -> dict[str, Any]:
    """Re-check every path of the paths file `source` on its MBM problem of `archive`; a JSON-able dict.

    Raises FileNotFoundError / ValueError (naming the file and the entry) for bad input, an entry whose
    problem the archive lacks included, and ValueError for a link of `ignore_links` the robot lacks."""
    if not resolution > 0:
        raise ValueError("resolution must be positive")
    model = RobotModel(load_description(robot))
    group = model.group()
    ignored = list(dict.fromkeys(ignore_links))
    links = CollisionWorld(model).link_names
    for link in ignored:
        if link not in links:
            hint = closest(link, list(links))
            did = f" (did you mean '{hint}'?)" if hint else ""
            raise ValueError(f"unknown link '{link}'{did}; links with collision geometry: {', '.join(links)}")
    entries = read_paths(source, group.joint_names)
    problems = load_problems(archive, sorted({e.set_name for e in entries}, key=MBM_SETS.index),
                             indices={e.index for e in entries}) if entries else {}
    by_key = {(p.set_name, p.index): p for items in problems.values() for p in items}
    for e in entries:
        if (e.set_name, e.index) not in by_key:
            raise ValueError(f"{source}: entry {e.position} ({e.set_name} {e.index}): {archive} has no "
                             f"{e.set_name} problem {e.index}")
    q_base = base_configuration(model, finger_opening)
    checked: list[_Checked] = []
    for e in entries:
        if e.path is None:
            continue
        problem = by_key[e.set_name, e.index]
        world = _ignoring(problem_world(model, problem), ignored)
        checked.append(_check(world, group, q_base, problem, e, e.path, resolution))
    sets: dict[str, dict[str, Any]] = {}
    for set_name in MBM_SETS:
        in_set = [e for e in entries if e.set_name == set_name]
        if in_set:
            sets[set_name] = _summary([c for c in checked if c.entry.set_name == set_name], len(in_set))
    return {
        "paths_file": str(source),
        "robot": robot,
        "joints": list(group.joint_names),
        "resolution": resolution,
        "finger_opening": finger_opening,
        "ignored_links": ignored,
        "sets": sets,
        "total": _summary(checked, len(entries)),
        "paths": [c.as_dict() for c in checked],
    }


def format_recheck(result: Mapping[str, Any]) -> str:
    """A text table of a recheck_paths result: per set, paths checked and colliding, and the depths."""
    def fmt(v: float | None, spec: str) -> str:
        return "-" if v is None else format(v, spec)

    ignored = ", ".join(result["ignored_links"])
    lines = [f"{result['paths_file']}: re-checked at {result['resolution']} rad, fingers at "
             f"{result['finger_opening']} m" + (f", without {ignored}" if ignored else ""),
             f"{'set':<18} {'checked':>7} {'colliding':>9} {'share':>6} {'free-ends':>9} {'colliding':>9} "
             f"{'share':>6} {'depth med':>9} {'max':>6}  (mm)"]
    rows = [*result["sets"].items(), ("total", result["total"])]
    for name, r in rows:
        lines.append(
            f"{name:<18} {r['checked']:>7} {r['colliding']:>9} {fmt(r['colliding_share'], '.1%'):>6} "
            f"{r['checked_free_ends']:>9} {r['colliding_free_ends']:>9} "
            f"{fmt(r['colliding_free_ends_share'], '.1%'):>6} {fmt(r['depth_median_mm'], '.1f'):>9} "
            f"{fmt(r['depth_max_mm'], '.1f'):>6}"
        )
    total = result["total"]
    if total["no_path"]:
        lines.append(f"entries without a path (not solved): {total['no_path']}")
    if total["ends_in_collision"]:
        lines.append(f"paths whose problem's start or goal collides in this model: {total['ends_in_collision']}")
    if total["ends_off"]:
        lines.append(f"paths whose ends are more than {END_TOLERANCE} rad from the problem's start or goal: "
                     f"{total['ends_off']}")
    if total["colliding_by_link"]:
        lines.append("colliding paths by link: " + ", ".join(f"{k} {v}" for k, v in total["colliding_by_link"].items()))
        lines.append("colliding paths by pair kind: " + ", ".join(f"{k} {v}"
                                                                 for k, v in total["colliding_by_kind"].items()))
    return "\n".join(lines)


__all__ = ["END_TOLERANCE", "PathEntry", "format_recheck", "read_paths", "recheck_paths", "write_paths"]
