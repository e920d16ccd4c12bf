"""A bounded fuzzer in the suite: mutated shipped and MoveIt-style files, file-system oddities and damaged logs.

Derandomized with a fixed number of examples, so it is deterministic and takes a few seconds; `manipctl bench
fuzz` runs the same mutations at scale. Every validate case must exit 0 or 2 (never 70, never a traceback);
every replay of a damaged log 0, 1, 2 or 3.
"""

from __future__ import annotations

import random
from collections.abc import Iterator
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from typer.testing import CliRunner

from manipctl.bench import fuzz as F
from manipctl.cli import app
from manipctl.spec.description import clear_description_cache

FUZZ = settings(derandomize=True, max_examples=30, deadline=None, database=None,
                suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow])


@pytest.fixture(scope="module")
def fuzz_dir(tmp_path_factory: pytest.TempPathFactory) -> Iterator[Path]:
    root = tmp_path_factory.mktemp("fuzz")
    F.prepare_directory(root)
    yield root


def cli_validate(path: Path) -> tuple[int, str]:
    result = CliRunner().invoke(app, ["validate", str(path)])
    assert result.exception is None or isinstance(result.exception, SystemExit), repr(result.exception)
    return result.exit_code, result.output


@FUZZ
@given(seed=st.integers(min_value=0, max_value=2**32 - 1), mutations=st.integers(min_value=1, max_value=3),
       which=st.integers(min_value=0, max_value=1000))
def test_mutated_files_validate_to_0_or_2(fuzz_dir: Path, seed: int, mutations: int, which: int) -> None:
    rng = random.Random(seed)
    files = F.base_files(fuzz_dir)
    rel, text, _ = files[which % len(files)]
    for _ in range(mutations):
        text = F.mutate(text, rng)
    path = fuzz_dir / rel
    original = path.read_text(encoding="utf-8") if path.exists() else None
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    try:
        if rel.startswith("robots/"):
            clear_description_cache()  # rewritten under the same path
        code, out = cli_validate(path)
    finally:
        if original is not None:
            path.write_text(original, encoding="utf-8")
    assert code in (0, 2), out
    assert "Traceback" not in out


@FUZZ
@given(value=st.sampled_from(F.HOSTILE_VALUES), key=st.sampled_from(("robot", "world", "file", "moveit_scene",
                                                                         "urdf", "srdf")))
def test_hostile_values_at_path_keys(fuzz_dir: Path, value: str, key: str) -> None:
    if key in ("urdf", "srdf"):
        robot = fuzz_dir / "robots" / "so101" / "robot.yaml"
        original = robot.read_text(encoding="utf-8")
        lines = [f"{key}: {value}" if ln.startswith(f"{key}:") else ln for ln in original.splitlines()]
        robot.write_text("\n".join(lines) + "\n", encoding="utf-8")
        try:
            clear_description_cache()
            code, out = cli_validate(robot)
        finally:
            robot.write_text(original, encoding="utf-8")
    else:
        task = fuzz_dir / "tasks" / "hostile.yaml"
        body = {
            "robot": f"robot: {value}\nworld: tabletop\n",
            "world": f"robot: so101\nworld: {value}\n",
            "moveit_scene": f"robot: so101\nworld: {{moveit_scene: {value}}}\n",
            "file": "robot: so101\nworld: tabletop\nobjects:\n  m: {shape: mesh, file: " + value
            + ", pose: {xyz: [0.2, 0, 0.05]}, mass: 0.1}\n",
        }[key]
        task.write_text(f"name: hostile\n{body}steps:\n  - move: home\n", encoding="utf-8")
        code, out = cli_validate(task)
    assert code in (0, 2), out
    assert "Traceback" not in out


@pytest.mark.parametrize("arg", F.ODD_ARGUMENTS)
def test_odd_arguments(fuzz_dir: Path, arg: str) -> None:
    path = Path(arg) if arg.startswith("/") else fuzz_dir / arg
    code, out = cli_validate(path)
    assert code == 2, out


@pytest.fixture(scope="module")
def base_log(tmp_path_factory: pytest.TempPathFactory) -> Path:
    return F.record_base_log(tmp_path_factory.mktemp("fuzzlog"))


@pytest.mark.slow
def test_damaged_logs_replay_to_a_known_exit_code(base_log: Path) -> None:
    tally = F.run_log_cases(40, seed=5, timeout=60.0, base=base_log, verify_every=10)
    assert tally.cases == 40
    assert tally.tracebacks == 0 and tally.hangs == 0 and tally.unexpected == 0, tally.examples
    assert set(tally.exit_codes) <= {0, 1, 2, 3}
