"""`manipctl sweep`: the sweep file, deterministic draws, the local engine (1 and 2 workers), resume after a
SIGKILL, infeasible draws, and the same trials on a loopback Ray cluster."""

from __future__ import annotations

import contextlib
import json
import os
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.loader import loads
from manipctl.spec.sweep import Sweep
from manipctl.spec.validation import validate_model
from manipctl.sweep.results import Journal, wilson
from manipctl.sweep.trials import PENETRATION_TOLERANCE, draw, infeasibility, load_sweep, matrix_cells, trial_task

ROOT = Path(__file__).resolve().parents[1]

# The cheapest task that still has a free object to randomize: one joint move of the Panda (~0.3 s warm), the
# cube beside it on the table; the success region holds the cube only for small x offsets, so some trials fail.
TASK = """\
name: sweep_probe
robot: panda
world: tabletop
seed: 0
objects:
  cube: {shape: box, size: [0.04, 0.04, 0.04], pose: {xyz: [0.5, 0.35, 0.02]}, mass: 0.05}
regions:
  near_start: {center: [0.5, 0.35, 0.02], size: [0.03, 0.2, 0.2]}
steps:
  - move: {joints: [0.0, -0.5, 0.0, -2.0, 0.0, 1.57, 0.785]}
success:
  - {object: cube, in_region: near_start}
"""

SWEEP = """\
name: probe
task: probe_task.yaml
trials: 4
seed: 8
randomize:
  objects:
    cube:
      x: [-0.03, 0.03]
      z: [-0.01, 0.03]
      yaw: [-0.5, 0.5]
      size_scale: [0.8, 1.2]
      mass: [0.02, 0.08]
  task:
    max_velocity_scaling_factor: [0.3, 0.9]
"""

TIMINGS = ("wall_s", "planning_s")


def write_sweep(directory: Path, text: str = SWEEP) -> Path:
    (directory / "probe_task.yaml").write_text(TASK, encoding="utf-8")
    path = directory / "probe.yaml"
    path.write_text(text, encoding="utf-8")
    return path


def records(out: Path) -> list[dict[str, Any]]:
    """The finished trials without their wall-clock timings, in trial order."""
    found = Journal(out).read()
    return [{k: v for k, v in found[i].items() if k not in TIMINGS} for i in sorted(found)]


def logs(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "logs").glob("*.mcap"))}


# --- the sweep file ---------------------------------------------------------------------------------------------


def test_a_bad_sweep_file_is_exit_2_at_its_line(tmp_path: Path) -> None:
    bad = SWEEP.replace("mass: [0.02, 0.08]", "mass: [0.08, 0.02]").replace("trials: 4", "trials: 4\nmatrix:\n"
                                                                            "  planner: [RRTConnect, RRTConect]")
    path = write_sweep(tmp_path, bad)
    result = CliRunner().invoke(app, ["sweep", str(path), "--out", str(tmp_path / "out")])
    assert result.exit_code == 2, result.output
    expected = "probe.yaml:14:13: randomize.objects.cube.mass: the low bound 0.08 is above the high bound 0.02"
    assert expected + ": give [low, high]" in result.stderr, result.stderr
    assert not (tmp_path / "out").exists()
    fixed = bad.replace("mass: [0.08, 0.02]", "mass: [0.02, 0.08]")
    path.write_text(fixed, encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert "probe.yaml:5:25: matrix.planner[1]: unknown planner 'RRTConect'" in (
        result.stdout + result.stderr
    )
    path.write_text(SWEEP.replace("    cube:", "    cub:"), encoding="utf-8")
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exit_code == 2
    assert "probe.yaml:7:5: randomize.objects.cub: unknown object of probe_task.yaml 'cub' (did you mean 'cube'?)" in (
        result.stdout + result.stderr
    )


def test_the_shipped_sweep_validates() -> None:
    result = CliRunner().invoke(app, ["validate", str(ROOT / "sweeps" / "pick_cube.yaml")])
    assert result.exit_code == 0, result.output


def test_a_draw_depends_on_seed_and_index_only() -> None:
    sweep = validate_model(Sweep, loads(SWEEP))
    forward = [draw(sweep, i) for i in range(4)]
    assert [d.objects["cube"]["z"] < -PENETRATION_TOLERANCE for d in forward] == [False, False, True, False]
    backward = [draw(sweep, i) for i in reversed(range(4))][::-1]
    assert forward == backward
    assert len({d.run_seed for d in forward}) == 4
    for d in forward:
        cube = d.objects["cube"]
        assert -0.03 <= cube["x"] <= 0.03 and 0.8 <= cube["size_scale"] <= 1.2 and 0.02 <= cube["mass"] <= 0.08
    other = validate_model(Sweep, loads(SWEEP.replace("seed: 8", "seed: 9")))
    assert draw(other, 0) != forward[0]


def test_the_matrix_is_a_cross_product_and_every_cell_gets_the_same_draw(tmp_path: Path) -> None:
    text = SWEEP.replace("  task:\n    max_velocity_scaling_factor: [0.3, 0.9]\n", "") + (
        "matrix:\n  planner: [RRTConnect, PTP]\n  max_velocity_scaling_factor: [0.3, 0.8]\n"
    )
    plan, tasks = load_sweep(write_sweep(tmp_path, text))
    assert [dict(c) for c in matrix_cells(plan.sweep)] == [
        {"planner": p, "max_velocity_scaling_factor": v} for p in ("RRTConnect", "PTP") for v in (0.3, 0.8)
    ]
    jobs = list(plan.jobs(tasks))
    assert len(jobs) == 4 * 4 and len({j.id for j in jobs}) == 16
    data, _, group = tasks[0]
    assert group == "arm"
    cell = matrix_cells(plan.sweep)[2]
    applied = trial_task(data, draw(plan.sweep, 0), cell, group)
    assert applied["planning"]["plan_request_params"] == {"planner_id": "PTP", "max_velocity_scaling_factor": 0.3}
    solver = trial_task(data, draw(plan.sweep, 0), (("ik_solver", "manipctl/TracIK"),), group)["planning"]
    assert solver["kinematics"] == {"arm": {"kinematics_solver": "manipctl/TracIK"}}
    trial_1 = [j for j in jobs if j.index == 1]
    assert len({j.run_seed for j in trial_1}) == 1
    assert len({json.dumps({k: v for k, v in j.params.items() if k.startswith("cube.")}) for j in trial_1}) == 1


def test_a_draw_is_applied_to_the_task_and_keeps_the_cube_on_the_table(tmp_path: Path) -> None:
    plan, tasks = load_sweep(write_sweep(tmp_path))
    data, base, group = tasks[0]
    d = draw(plan.sweep, 0)
    out = trial_task(data, d, (), group)
    cube = out["objects"]["cube"]
    s = d.objects["cube"]["size_scale"]
    assert cube["size"] == pytest.approx([0.04 * s] * 3)
    assert cube["pose"]["xyz"][0] == pytest.approx(0.5 + d.objects["cube"]["x"])
    # the bottom stays where it was (plus the drawn z offset)
    assert cube["pose"]["xyz"][2] - cube["size"][2] / 2 == pytest.approx(d.objects["cube"]["z"])
    assert cube["pose"]["rpy"][2] == pytest.approx(d.objects["cube"]["yaw"])
    assert out["planning"]["plan_request_params"]["max_velocity_scaling_factor"] == d.task[
        "max_velocity_scaling_factor"
    ]
    assert data["objects"]["cube"]["pose"]["xyz"] == [0.5, 0.35, 0.02]  # the task data itself is untouched
    sunk = trial_task(data, d, (), group)
    sunk["objects"]["cube"]["pose"]["xyz"][2] = sunk["objects"]["cube"]["size"][2] / 2 - 0.01
    assert infeasibility(sunk, ["cube"], base) == "object 'cube' sinks 10.0 mm into 'table'"
    sunk["objects"]["cube"]["pose"]["xyz"][2] += 0.0095  # within the tolerance
    assert infeasibility(sunk, ["cube"], base) is None


def test_wilson_interval() -> None:
    iv = wilson(8, 10)
    assert (round(iv.low, 4), round(iv.high, 4)) == (0.4902, 0.9433)
    assert wilson(0, 0).high == 1.0


# --- the engines ------------------------------------------------------------------------------------------------


@pytest.fixture(scope="module")
def one_worker(tmp_path_factory: pytest.TempPathFactory) -> tuple[Path, Path]:
    """The probe sweep on one local worker, every log kept: (sweep file, output directory)."""
    directory = tmp_path_factory.mktemp("sweep")
    path = write_sweep(directory)
    out = directory / "one"
    result = CliRunner().invoke(app, ["sweep", str(path), "--workers", "1", "--out", str(out), "--logs", "all",
                                      "--format", "json"])
    assert result.exit_code == 0, result.output
    return path, out


@pytest.mark.slow
def test_one_worker_runs_every_trial_and_records_infeasible_draws(one_worker: tuple[Path, Path]) -> None:
    _, out = one_worker
    found = records(out)
    assert [r["id"] for r in found] == [f"0-0-{i:06d}" for i in range(4)]
    statuses = {r["status"] for r in found}
    assert "infeasible" in statuses and statuses & {"succeeded", "failed"}, statuses
    for r in found:
        sinks = r["params"]["cube.z"] < -PENETRATION_TOLERANCE
        assert (r["status"] == "infeasible") == sinks, r
        if r["status"] == "infeasible":
            assert r["log"] == "" and "sinks" in r["message"]
        else:
            assert r["log"] == f"logs/{r['id']}.mcap" and (out / r["log"]).stat().st_size > 0
            x = abs(r["params"]["cube.x"])  # the region holds the cube's center for |x| < 15 mm
            assert r["status"] == ("succeeded" if x < 0.012 else "failed" if x > 0.018 else r["status"]), r
            if r["status"] == "failed":
                assert r["cause"] == "check failed: cube in near_start", r
            assert len(r["objects"]["cube"]) == 7
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["done"] == summary["trials"] == 4 and summary["complete"]
    assert sum(summary["statuses"].values()) == 4
    assert (out / "success.png").stat().st_size > 0
    import pyarrow.parquet as pq  # type: ignore[import-untyped]

    table = pq.read_table(out / "results.parquet").to_pylist()
    assert [row["id"] for row in table] == [r["id"] for r in found]
    assert {"param.cube.x", "param.max_velocity_scaling_factor", "status", "cause"} <= set(table[0])


@pytest.mark.slow
def test_two_workers_give_the_same_results_and_log_bytes(one_worker: tuple[Path, Path]) -> None:
    path, out = one_worker
    two = out.parent / "two"
    result = CliRunner().invoke(app, ["sweep", str(path), "--workers", "2", "--out", str(two), "--logs", "all"])
    assert result.exit_code == 0, result.output
    assert records(two) == records(out)
    assert logs(two) == logs(out) and logs(out)


@pytest.mark.slow
def test_resume_after_sigkill_runs_only_the_missing_trials(one_worker: tuple[Path, Path]) -> None:
    path, out = one_worker
    again = out.parent / "killed"
    text = path.read_text(encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(
        [sys.executable, "-m", "manipctl", "sweep", str(path), "--workers", "1", "--out", str(again), "--logs", "all"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env=env, start_new_session=True,
    )
    journal = again / "results.jsonl"
    try:
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and proc.poll() is None:
            if journal.exists() and journal.read_bytes().count(b"\n") >= 2:
                break
            time.sleep(0.02)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker: the session this test started
        proc.wait()
    done_before = journal.read_bytes().count(b"\n")
    assert 2 <= done_before < 4, done_before
    with journal.open("ab") as f:  # the write a kill interrupts: a torn last line
        f.write(b'{"id": "0-0-0000')
    refused = CliRunner().invoke(app, ["sweep", str(path), "--workers", "1", "--out", str(again)])
    assert refused.exit_code == 2 and "--resume" in refused.stderr
    result = CliRunner().invoke(app, ["sweep", str(path), "--workers", "1", "--out", str(again), "--logs", "all",
                                      "--resume", "--format", "json"])
    assert result.exit_code == 0, result.output
    summary = json.loads(result.stdout)
    assert summary["ran"] == 4 - done_before and summary["done"] == 4
    lines = [json.loads(line) for line in journal.read_bytes().splitlines()]
    assert sorted(r["id"] for r in lines) == [f"0-0-{i:06d}" for i in range(4)]  # each trial exactly once
    assert records(again) == records(out)
    assert logs(again) == logs(out)
    rate = summary["cells"][0]["success_rate"]  # nothing left to run: --min-success judges the cells
    for threshold, code in ((rate, 0), (min(1.0, rate + 0.01), 1)):
        judged = CliRunner().invoke(app, ["sweep", str(path), "--out", str(again), "--resume",
                                          "--min-success", str(threshold)])
        assert judged.exit_code == code, judged.output
    path.write_text(text.replace("trials: 4", "trials: 5"), encoding="utf-8")
    changed = CliRunner().invoke(app, ["sweep", str(path), "--out", str(again), "--resume"])
    path.write_text(text, encoding="utf-8")
    assert changed.exit_code == 2 and "another sweep" in changed.stderr


def _free_port() -> int:
    with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
        s.bind(("127.0.0.1", 0))
        return int(s.getsockname()[1])


LOOPBACK_RAY = {"RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER": "0", "RAY_AUTH_MODE": "disabled", "RAY_USAGE_STATS_ENABLED": "0"}


@pytest.mark.slow
def test_ray_on_a_loopback_cluster_gives_the_same_results(
    one_worker: tuple[Path, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    path, out = one_worker
    for key, value in LOOPBACK_RAY.items():
        monkeypatch.setenv(key, value)
    pytest.importorskip("ray")  # Ray reads RAY_ENABLE_WINDOWS_OR_OSX_CLUSTER once, at its import
    from ray._private import ray_constants

    assert not ray_constants.ENABLE_RAY_CLUSTER, "ray was imported before the loopback settings"
    port = _free_port()
    ray_bin = Path(sys.executable).with_name("ray")
    head = subprocess.Popen(
        [str(ray_bin), "start", "--head", "--block", "--node-ip-address", "127.0.0.1", "--port", str(port),
         "--num-cpus", "2", "--include-dashboard", "false", "--disable-usage-stats"],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, env={**os.environ, **LOOPBACK_RAY},
        start_new_session=True,
    )
    address = f"127.0.0.1:{port}"
    try:
        remote = out.parent / "ray"
        args = ["sweep", str(path), "--ray", address, "--out", str(remote), "--logs", "all", "--format", "json"]
        deadline = time.monotonic() + 60
        while head.poll() is None and time.monotonic() < deadline:  # until the head's GCS listens
            with socket.socket(socket.AF_INET, socket.SOCK_STREAM) as s:
                if s.connect_ex(("127.0.0.1", port)) == 0:
                    break
            time.sleep(0.3)
        result = CliRunner().invoke(app, args)
        assert result.exit_code == 0, result.output
        summary = json.loads(result.stdout)
        assert summary["engine"] == "ray" and summary["nodes"] == ["127.0.0.1"], summary
        assert records(remote) == records(out)
        assert logs(remote) == logs(out)
    finally:
        os.killpg(head.pid, signal.SIGTERM)  # `ray start --block` ends with its process group
        with contextlib.suppress(subprocess.TimeoutExpired):
            head.wait(timeout=2)
        with contextlib.suppress(ProcessLookupError):  # what is left of the group (the GCS and the raylet)
            os.killpg(head.pid, signal.SIGKILL)
        head.wait()


def test_bench_grasp_is_a_sweep_of_the_grasped_object(tmp_path: Path) -> None:
    from manipctl.sweep.grasp import grasp_sweep_text

    path = tmp_path / "grasp.yaml"
    path.write_text(grasp_sweep_text(ROOT / "tasks" / "grasp_planner.yaml", "can", 5, 2, 0.05, 0.7), encoding="utf-8")
    plan, tasks = load_sweep(path)
    jobs = list(plan.jobs(tasks))
    assert [j.index for j in jobs] == [0, 1, 2, 3, 4]
    for job in jobs:
        assert set(job.params) == {"can.x", "can.y", "can.yaw"}
        assert abs(job.params["can.x"]) <= 0.05 and abs(job.params["can.yaw"]) <= 0.7
        assert job.infeasible is None


def test_several_tasks_run_the_same_draws(tmp_path: Path) -> None:
    path = write_sweep(tmp_path, SWEEP.replace("task: probe_task.yaml", "tasks: [probe_task.yaml, other.yaml]"))
    (tmp_path / "other.yaml").write_text(TASK.replace("name: sweep_probe", "name: other"), encoding="utf-8")
    plan, tasks = load_sweep(path)
    assert plan.task_names == ("sweep_probe", "other")
    jobs = list(plan.jobs(tasks))
    assert [j.id for j in jobs][:5] == ["0-0-000000", "0-0-000001", "0-0-000002", "0-0-000003", "1-0-000000"]
    assert [j.params for j in jobs[:4]] == [j.params for j in jobs[4:]]
    assert [j.infeasible is None for j in jobs] == [True, True, False, True] * 2
