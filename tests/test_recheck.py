"""`bench recheck`: paths of any planner re-checked against the exact model on the MBM problems, and the paths
file that `bench mbm --paths-out` writes for it."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from mbm_problems import FIXTURES
from typer.testing import CliRunner

from manipctl.bench.mbm import load_problems
from manipctl.cli import app

JOINTS = [f"panda_joint{k}" for k in range(1, 8)]


def _straight_line(set_name: str, index: int) -> dict[str, Any]:
    """The problem's start and goal joined by one straight segment (through the obstacles between them)."""
    problem = next(p for p in load_problems(FIXTURES, [set_name])[set_name] if p.index == index)
    return {"set": set_name, "index": index,
            "path": [[problem.start[j] for j in JOINTS], [problem.goal[j] for j in JOINTS]]}


def _recheck(paths: Path, *extra: str) -> Any:
    return CliRunner().invoke(app, ["bench", "recheck", "--archive", str(FIXTURES), "--paths", str(paths), *extra])


def test_planned_paths_are_free_and_a_straight_line_collides(tmp_path: Path) -> None:
    ours = tmp_path / "ours.json"
    bench = CliRunner().invoke(app, ["bench", "mbm", "--archive", str(FIXTURES), "--sets", "box,table_pick",
                                     "--param", "range=1.0", "--paths-out", str(ours), "--format", "json"])
    assert bench.exit_code == 0, bench.output
    entries = json.loads(ours.read_text())
    assert [(e["set"], e["index"]) for e in entries] == [("box", 2), ("table_pick", 1)]
    assert all(len(p) == 7 for e in entries for p in e["path"]) and all(e["planning_ms"] > 0 for e in entries)

    result = _recheck(ours, "--format", "json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    assert data["joints"] == JOINTS
    assert (data["total"]["checked"], data["total"]["colliding"], data["total"]["ends_off"]) == (2, 0, 0)
    assert all(p["states"] > p["waypoints"] for p in data["paths"])  # interpolated at 0.01 rad

    # box 2's straight line sweeps link 6 through the side cap of the box
    mixed = tmp_path / "mixed.json"
    mixed.write_text(json.dumps([entries[1], _straight_line("box", 2),
                                 {"set": "bookshelf_thin", "index": 4, "path": None, "solved": False}]))
    result = _recheck(mixed, "--format", "json")
    assert result.exit_code == 0, result.output
    data = json.loads(result.stdout)
    line = next(p for p in data["paths"] if p["set"] == "box")
    assert line["colliding"] and line["segment"] == 0 and 0 < line["first_colliding_state"] < line["states"]
    assert line["depth_mm"] > 10 and not line["ends_in_collision"]
    assert {(c["a"], c["b"]) for c in line["contacts"]} >= {("panda_link6", "side_cap")}
    assert max(c["depth_mm"] for c in line["contacts"]) == line["depth_mm"]
    box = data["sets"]["box"]
    assert (box["checked"], box["colliding"], box["colliding_share"]) == (1, 1, 1.0)
    assert box["colliding_by_link"]["panda_link6"] == 1 and box["colliding_by_kind"] == {"object": 1}
    assert data["sets"]["table_pick"]["colliding"] == 0
    shelf = data["sets"]["bookshelf_thin"]
    assert (shelf["entries"], shelf["no_path"], shelf["checked"], shelf["colliding_share"]) == (1, 1, 0, None)
    assert (data["total"]["checked"], data["total"]["colliding"], data["total"]["colliding_share"]) == (2, 1, 0.5)
    text = _recheck(mixed)
    assert text.exit_code == 0, text.output
    assert "entries without a path (not solved): 1" in text.stdout and "panda_link6 1" in text.stdout


def test_ends_in_collision_and_the_resolution(tmp_path: Path) -> None:
    paths = tmp_path / "lines.json"
    paths.write_text(json.dumps([_straight_line("cage", 1), _straight_line("table_pick", 1)]))
    data = json.loads(_recheck(paths, "--format", "json").stdout)
    # cage 1's goal puts an open finger inside the target cube: colliding, but not among the free-ends paths
    cage = data["sets"]["cage"]
    assert (cage["colliding"], cage["ends_in_collision"], cage["checked_free_ends"]) == (1, 1, 0)
    assert data["total"]["colliding"] == 2 and data["total"]["colliding_free_ends"] == 1
    # table_pick 1's line grazes a can with a finger for a few states: missed at 0.5 rad between states
    coarse = json.loads(_recheck(paths, "--format", "json", "--resolution", "0.5").stdout)
    table = next(p for p in coarse["paths"] if p["set"] == "table_pick")
    assert not table["colliding"] and table["states"] < 10
    # without the fingers, table_pick 1's line is free, and cage 1's goal too (its finger was in the cube)
    bare = json.loads(_recheck(paths, "--format", "json", "--ignore-links", "panda_leftfinger",
                               "--ignore-links", "panda_rightfinger").stdout)
    assert bare["ignored_links"] == ["panda_leftfinger", "panda_rightfinger"]
    assert [(p["set"], p["colliding"], p["ends_in_collision"]) for p in bare["paths"]] == [
        ("cage", True, False), ("table_pick", False, False)]
    assert not any("finger" in name for name in bare["total"]["colliding_by_link"])
    bad_link = _recheck(paths, "--ignore-links", "panda_lefftfinger")
    assert bad_link.exit_code == 2 and "did you mean 'panda_leftfinger'" in bad_link.output
    shifted = _straight_line("box", 2)
    shifted["path"][0] = [v + 0.1 for v in shifted["path"][0]]
    paths.write_text(json.dumps([shifted]))
    assert json.loads(_recheck(paths, "--format", "json").stdout)["total"]["ends_off"] == 1


@pytest.mark.parametrize(("content", "message"), [
    (None, "paths file not found"),
    ("[{", "not JSON"),
    ('{"set": "box"}', "expected a JSON list"),
    ("[3]", "entry 0: expected an object"),
    ('[{"set": "box", "index": 2}]', "entry 0 (box 2): missing path"),
    ('[{"set": "boxes", "index": 2, "path": null}]', "entry 0 (boxes 2): unknown set 'boxes'"),
    ('[{"set": "box", "index": "2", "path": null}]', "entry 0: 'index' must be a problem number"),
    ('[{"set": "box", "index": 2, "path": []}]', "entry 0 (box 2): 'path' must be a non-empty list"),
    ('[{"set": "table_pick", "index": 1, "path": null}, {"set": "box", "index": 2, "path": [[0, 0, 0, 0, 0, 0, 0], '
     '[0, 0, 0, 0, 0, 0]]}]', "entry 1 (box 2): waypoint 1 has 6 values, expected 7 (panda_joint1"),
    ('[{"set": "box", "index": 2, "path": [[0, 0, 0, 0, 0, 0, "x"]]}]', "waypoint 0 holds a value that is not"),
    ('[{"set": "box", "index": 2, "path": null}, {"set": "box", "index": 2, "path": null}]',
     "entry 1 (box 2): the same problem as entry 0"),
    ('[{"set": "box", "index": 99, "path": null}]', "entry 0 (box 99): "),
])
def test_bad_paths_files_exit_2_naming_the_entry(tmp_path: Path, content: str | None, message: str) -> None:
    paths = tmp_path / "paths.json"
    if content is not None:
        paths.write_text(content)
    result = _recheck(paths)
    assert result.exit_code == 2, result.output
    assert message in result.output and "Traceback" not in result.output
    assert str(paths) in result.output
    as_json = _recheck(paths, "--format", "json")
    assert as_json.exit_code == 2 and message in json.loads(as_json.stdout)["error"]["message"]


def test_unknown_problem_names_the_archive(tmp_path: Path) -> None:
    paths = tmp_path / "paths.json"
    paths.write_text('[{"set": "box", "index": 99, "path": null}]')
    result = _recheck(paths)
    assert result.exit_code == 2 and f"{FIXTURES} has no box problem 99" in result.output


def test_paths_out_that_cannot_be_written_exits_2(tmp_path: Path) -> None:
    target = tmp_path / "missing" / "paths.json"
    result = CliRunner().invoke(app, ["bench", "mbm", "--archive", str(FIXTURES), "--sets", "table_pick",
                                      "--param", "range=1.0", "--paths-out", str(target)])
    assert result.exit_code == 2 and f"cannot write {target}" in result.output and "Traceback" not in result.output
