"""`manipctl bench fuzz`: hostile and careless inputs against validate, run and replay.

Three kinds of cases, all drawn from one seed:
- validate: the shipped task, world and robot files and MoveIt-style files (a PlanningScene, a planning block
  pasted from ompl_planning.yaml / kinematics.yaml), each mutated a few times (a value replaced by a hostile one,
  a line deleted, duplicated or re-indented, a key added, the file cut, a stray byte), in a directory that also
  holds file-system oddities the values can name (a symlink loop, a FIFO, a directory, files that are not
  meshes), plus those oddities as the validate argument. Expected exit codes: 0 or 2.
- runs: tasks with bad-but-valid values (slow scaling factors, tiny steps, odd seeds), mutated until plain
  validate accepts them, run in a subprocess. Expected exit codes: 0, 1 or 2.
- logs: a recorded log damaged (bits flipped, cut, a length field overwritten, a range zeroed or repeated),
  then replayed (summary, and --verify for some). Expected exit codes: 0, 1, 2 or 3.

A traceback (an exception other than a diagnostic) or a case that outlives its timeout is a finding; the JSON
counts them, with the first few cases of each to reproduce.
"""

from __future__ import annotations

import json
import os
import random
import re
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from collections import Counter
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from types import FrameType

from manipctl.spec.files import regular_file_problem
from manipctl.spec.resources import project_root

HOSTILE_VALUES: tuple[str, ...] = (
    "no", "off", "y", "0", "1", "-1", "0.0", "-0.0", "1e999", "-1e308", "1e308", ".nan", ".inf", "-.inf", '""',
    "abc", "[]", "{}", "[0, 0, 0]", "[1, 2]", "[5, -3, 2, 9]", "null", "~", '"x\\ud800"', "/dev/zero",
    "/dev/null", "/etc/passwd", ".", "loop.yaml", "fifo.yaml", "d.yaml", "notmesh.stl", "empty.stl", "a" * 300,
    '"a\\0b"', "1e-9", "99", "20000", "true", "false", "chomp", "Nope", "far", "panda_link3", "panda_joint1",
    "0x10", "0o17", "2147483648", "9" * 40, "[.nan, 1, 1]", "{xyz: [1e308, 0, 0]}", "geometric::Nope",
    "[[0, 0], [0, 0]]", "'  '", "-5", "1e-300", "[0, 0, 2]", "[0, 1, 0]",
)
"""Values a careless or hostile user writes where a number, a name, a path, a boolean or a list belongs."""

STRAY: tuple[str, ...] = ("\t", "&a ", "*a", "!tag ", "<<: {}", "---\n", "? ", "%YAML 1.1\n", "\u00a0", "\ufeff")

MOVEIT_SCENE = """\
name: fuzz_scene
world:
  collision_objects:
    - id: box
      header: {frame_id: world}
      primitives:
        - type: 1
          dimensions: [0.2, 0.2, 0.2]
      primitive_poses:
        - position: [0.6, 0.0, 0.3]
          orientation: [0.0, 0.0, 0.0, 1.0]
    - id: pole
      header: {frame_id: world}
      primitives:
        - type: cylinder
          dimensions: [0.5, 0.05]
      primitive_poses:
        - position: {x: 0.4, y: 0.4, z: 0.25}
          orientation: {x: 0.0, y: 0.0, z: 0.0, w: 1.0}
"""

MOVEIT_TASK = """\
name: fuzz_moveit
robot: panda
world: {moveit_scene: scene.yaml}
planning:
  planning_pipelines: {pipeline_names: [ompl]}
  planner_configs:
    RRTConnectkConfigDefault: {type: geometric::RRTConnect, range: 0.0}
    RRTkConfigDefault: {type: geometric::RRT, range: 0.0, goal_bias: 0.05}
    PRMkConfigDefault: {type: geometric::PRM, max_nearest_neighbors: 10}
  arm:
    planner_configs: [RRTConnectkConfigDefault, RRTkConfigDefault, PRMkConfigDefault]
    default_planner_config: RRTConnectkConfigDefault
    longest_valid_segment_fraction: 0.005
  kinematics:
    arm:
      kinematics_solver: kdl_kinematics_plugin/KDLKinematicsPlugin
      kinematics_solver_search_resolution: 0.005
      kinematics_solver_timeout: 0.05
      position_only_ik: false
  plan_request_params:
    planning_attempts: 1
    planning_pipeline: ompl
    max_velocity_scaling_factor: 0.5
    max_acceleration_scaling_factor: 0.5
steps:
  - move: ready
  - move: {joints: [0.0, -0.5, 0.0, -2.0, 0.0, 1.57, 0.785], planner: RRTkConfigDefault}
"""

_KEY_VALUE = re.compile(r"^(\s*(?:-\s+)?[\w./:-]+:\s+)(\S.*)$")
_FLOW_ITEM = re.compile(r"[-0-9.e]+")


def mutate(text: str, rng: random.Random) -> str:
    """One random mutation of a YAML text (line-level, so that most results are still YAML)."""
    lines = text.splitlines()
    if not lines:
        return rng.choice(HOSTILE_VALUES)
    kind = rng.choice(("value", "value", "value", "flow", "delete", "duplicate", "indent", "key", "cut", "stray"))
    i = rng.randrange(len(lines))
    line = lines[i]
    if kind == "value":
        candidates = [k for k, ln in enumerate(lines) if _KEY_VALUE.match(ln) and not ln.lstrip().startswith("#")]
        if candidates:
            i = rng.choice(candidates)
            m = _KEY_VALUE.match(lines[i])
            assert m is not None
            lines[i] = m.group(1) + rng.choice(HOSTILE_VALUES)
    elif kind == "flow":
        numbers = [(k, list(_FLOW_ITEM.finditer(ln))) for k, ln in enumerate(lines) if "[" in ln]
        numbers = [(k, found) for k, found in numbers if found]
        if numbers:
            k, found = rng.choice(numbers)
            hit = rng.choice(found)
            lines[k] = lines[k][: hit.start()] + rng.choice(HOSTILE_VALUES) + lines[k][hit.end():]
    elif kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(i, line)
    elif kind == "indent":
        lines[i] = ("  " + line) if rng.random() < 0.5 else line[2:]
    elif kind == "key":
        indent = len(line) - len(line.lstrip(" -"))
        lines.insert(i + 1, " " * indent + f"{rng.choice(('unknown_key', 'color', 'static', 'frame'))}: "
                     f"{rng.choice(HOSTILE_VALUES)}")
    elif kind == "cut":
        joined = "\n".join(lines)
        return joined[: rng.randrange(len(joined) + 1)]
    else:
        at = rng.randrange(len(line) + 1)
        lines[i] = line[:at] + rng.choice(STRAY) + line[at:]
    return "\n".join(lines) + "\n"


def prepare_directory(root: Path) -> None:
    """The file-system oddities that mutated values name, next to the mutated files."""
    shipped = project_root()
    # all of tasks/, worlds/ and robots/: a run started in `root` finds its robots and worlds there
    for sub in ("tasks", "worlds", "robots"):
        shutil.copytree(shipped / sub, root / sub, dirs_exist_ok=True)
    (root / "loop.yaml").symlink_to(root / "loop.yaml")
    os.mkfifo(root / "fifo.yaml")
    (root / "d.yaml").mkdir()
    (root / "notmesh.stl").write_text("this is not a mesh\n", encoding="utf-8")
    (root / "empty.stl").write_bytes(b"")
    (root / "scene.yaml").write_text(MOVEIT_SCENE, encoding="utf-8")
    (root / "tasks" / "scene.yaml").write_text(MOVEIT_SCENE, encoding="utf-8")


def base_files(root: Path) -> list[tuple[str, str, str]]:
    """(relative path to write, original text, kind) of every file the validate cases mutate."""
    out = []
    for p in sorted((root / "tasks").glob("*.yaml")):
        if p.name != "scene.yaml":
            out.append((f"tasks/fuzz_{p.name}", p.read_text(encoding="utf-8"), "task"))
    for p in sorted((root / "worlds").glob("*.yaml")):
        out.append((f"worlds/fuzz_{p.name}", p.read_text(encoding="utf-8"), "world"))
    out.append(("robots/so101/robot.yaml", (root / "robots" / "so101" / "robot.yaml").read_text(encoding="utf-8"),
                "robot"))
    out.append(("tasks/fuzz_moveit.yaml", MOVEIT_TASK, "moveit"))
    out.append(("tasks/scene.yaml", MOVEIT_SCENE, "moveit_scene"))
    return out


ODD_ARGUMENTS: tuple[str, ...] = ("loop.yaml", "fifo.yaml", "d.yaml", "/dev/zero", "/dev/urandom", "/dev/null",
                                  "a" * 300 + ".yaml", "missing.yaml", "notmesh.stl")


class _Hang(Exception):
    pass


@contextmanager
def time_limit(seconds: float) -> Iterator[None]:
    """Raise _Hang in the main thread after `seconds` of wall time (a hang is a finding, not a stuck bench)."""

    def fire(signum: int, frame: FrameType | None) -> None:
        raise _Hang

    previous = signal.signal(signal.SIGALRM, fire)
    signal.setitimer(signal.ITIMER_REAL, seconds)
    try:
        yield
    finally:
        signal.setitimer(signal.ITIMER_REAL, 0.0)
        signal.signal(signal.SIGALRM, previous)


@dataclass
class Tally:
    """Counts of one kind of case."""

    cases: int = 0
    exit_codes: Counter[int] = field(default_factory=Counter)
    tracebacks: int = 0
    hangs: int = 0
    unexpected: int = 0
    """Exit codes outside the expected set."""
    examples: list[str] = field(default_factory=list)

    def note(self, what: str) -> None:
        if len(self.examples) < 10:
            self.examples.append(what)

    def to_json(self) -> dict[str, object]:
        return {"cases": self.cases, "exit_codes": {str(k): v for k, v in sorted(self.exit_codes.items())},
                "tracebacks": self.tracebacks, "hangs": self.hangs, "unexpected_exit_codes": self.unexpected,
                "examples": self.examples}


def validate_exit_code(path: Path) -> int:
    """What `manipctl validate PATH` exits with, in-process; diagnostics are rendered as the CLI renders them.

    Raises what the CLI would show as a traceback (exit 70)."""
    from manipctl.spec.description import clear_description_cache
    from manipctl.spec.diagnostics import render
    from manipctl.spec.validate import validate_paths

    clear_description_cache()  # robot files are rewritten under the same path
    report = validate_paths([path])
    for fmt in ("text", "json", "github"):
        render(report.diagnostics, fmt).encode("utf-8")  # what stdout / stderr must be able to carry
    return 2 if report.diagnostics else 0


def validate_case(root: Path, rng: random.Random) -> tuple[Path, str]:
    """Write one mutated file (or pick an odd path) under `root`; returns it and a description."""
    if rng.random() < 0.04:
        arg = rng.choice(ODD_ARGUMENTS)
        return (Path(arg) if arg.startswith("/") else root / arg), f"argument {arg[:40]}"
    rel, text, kind = rng.choice(base_files(root))
    n = rng.choice((1, 1, 2, 3))
    for _ in range(n):
        text = mutate(text, rng)
    path = root / rel
    path.write_text(text, encoding="utf-8", errors="surrogateescape")
    return path, f"{kind} {rel} after {n} mutation(s)"


def run_validate_cases(count: int, seed: int, timeout: float) -> Tally:
    tally = Tally()
    rng = random.Random(seed)
    with tempfile.TemporaryDirectory(prefix="manipctl-fuzz-") as tmp:
        root = Path(tmp)
        prepare_directory(root)
        originals = {rel: text for rel, text, _ in base_files(root)}
        for _ in range(count):
            path, what = validate_case(root, rng)
            tally.cases += 1
            inside = root in path.parents and regular_file_problem(path) is None
            snapshot = path.read_text(encoding="utf-8", errors="replace") if inside else ""
            try:
                with time_limit(timeout):
                    code = validate_exit_code(path)
            except _Hang:
                tally.hangs += 1
                tally.note(f"hang: {what}: {snapshot[:2000]!r}")
                continue
            except Exception as exc:
                tally.tracebacks += 1
                tally.exit_codes[70] += 1
                tally.note(f"traceback {type(exc).__name__}: {exc}: {what}: {snapshot[:2000]!r}")
                continue
            finally:
                rel = str(path.relative_to(root)) if root in path.parents else ""
                if rel in originals:
                    path.write_text(originals[rel], encoding="utf-8")
            tally.exit_codes[code] += 1
            if code not in (0, 2):
                tally.unexpected += 1
    return tally


RUN_VALUES: tuple[str, ...] = ("0.0001", "0.001", "0.01", "1.0", "0.00011", "0.999", "5", "0", "3")
"""Legal but extreme values for the numbers of a task (scaling factors, distances, seeds, timeouts)."""


def bad_but_valid_task(root: Path, rng: random.Random, attempts: int = 40) -> Path | None:
    """A shipped task with extreme but legal values: mutated until plain validate passes (None if never)."""
    shipped = sorted(p for p in (root / "tasks").glob("*.yaml") if not p.name.startswith(("fuzz", "scene")))
    base = rng.choice(shipped)
    text = base.read_text(encoding="utf-8")
    for _ in range(attempts):
        lines = text.splitlines()
        candidates = [k for k, ln in enumerate(lines) if _KEY_VALUE.match(ln) and re.search(r":\s+[-0-9.]+\s*$", ln)]
        if not candidates:
            return None
        k = rng.choice(candidates)
        m = _KEY_VALUE.match(lines[k])
        assert m is not None
        lines[k] = m.group(1) + rng.choice(RUN_VALUES)
        trial = root / "tasks" / f"fuzzrun_{base.name}"
        trial.write_text("\n".join(lines) + "\n", encoding="utf-8")
        try:
            if validate_exit_code(trial) == 0:
                return trial
        except Exception:
            return trial  # a traceback of validate itself: the run will show it too
    return None


def run_run_cases(count: int, seed: int, timeout: float, max_sim_time: float) -> Tally:
    tally = Tally()
    rng = random.Random(seed + 1)
    env = {k: v for k, v in os.environ.items() if k != "PYTEST_CURRENT_TEST"}
    with tempfile.TemporaryDirectory(prefix="manipctl-fuzz-run-") as tmp:
        root = Path(tmp)
        prepare_directory(root)
        for i in range(count):
            task = bad_but_valid_task(root, rng)
            if task is None:
                continue
            tally.cases += 1
            log = root / f"run{i}.mcap"
            cmd = [sys.executable, "-m", "manipctl", "run", str(task), "--no-progress", "--log", str(log),
                   "--max-sim-time", f"{max_sim_time:g}", "--seed", str(rng.randrange(0, 1000))]
            text = task.read_text(encoding="utf-8")
            try:
                proc = subprocess.run(cmd, cwd=root, env=env, capture_output=True, timeout=timeout, check=False)
            except subprocess.TimeoutExpired:
                tally.hangs += 1
                tally.note(f"hang (> {timeout:g} s): {text[:1500]!r}")
                continue
            err = proc.stderr.decode("utf-8", "replace")
            tally.exit_codes[proc.returncode] += 1
            if "Traceback" in err or proc.returncode == 70:
                tally.tracebacks += 1
                tally.note(f"traceback: {err[-1500:]} for {text[:1500]!r}")
            elif proc.returncode not in (0, 1, 2):
                tally.unexpected += 1
                tally.note(f"exit {proc.returncode}: {err[-500:]}")
            log.unlink(missing_ok=True)
    return tally


def damage(data: bytes, rng: random.Random) -> tuple[bytes, str]:
    """One random damage of an MCAP file, and what it was."""
    b = bytearray(data)
    kind = rng.choice(("flip", "cut", "length", "zero", "repeat", "garbage", "flip_many"))
    if kind in ("flip", "flip_many"):
        for _ in range(1 if kind == "flip" else rng.randrange(2, 50)):
            at = rng.randrange(len(b))
            b[at] ^= 1 << rng.randrange(8)
        return bytes(b), kind
    if kind == "cut":
        return bytes(b[: rng.randrange(len(b))]), kind
    if kind == "length":
        offsets, pos = [], 8
        while pos < len(b) - 9:
            offsets.append(pos)
            pos += 9 + int.from_bytes(b[pos + 1 : pos + 9], "little")
        at = rng.choice(offsets)
        value = rng.choice((2**63 - 1, 2**64 - 1, 0, 1, rng.randrange(2**32), rng.randrange(len(b))))
        b[at + 1 : at + 9] = value.to_bytes(8, "little")
        return bytes(b), f"length of record at {at} set to {value}"
    if kind == "zero":
        at = rng.randrange(len(b))
        n = rng.randrange(1, 5000)
        b[at : at + n] = bytes(len(b[at : at + n]))
        return bytes(b), kind
    if kind == "repeat":
        at = rng.randrange(len(b))
        n = rng.randrange(1, 5000)
        return bytes(b[:at] + b[at : at + n] + b[at:]), kind
    return bytes(b + bytes(rng.randrange(256) for _ in range(rng.randrange(1, 200)))), kind


def record_base_log(root: Path) -> Path:
    from manipctl.interpreter import RunOptions
    from manipctl.record.recorder import record_run

    path = root / "base.mcap"
    record_run(project_root() / "tasks" / "joint_goal.yaml", path, RunOptions())
    return path


def run_log_cases(count: int, seed: int, timeout: float, *, base: Path | None = None,
                  verify_every: int = 8) -> Tally:
    from manipctl.record.commands import ReplayRequest, replay_log

    tally = Tally()
    rng = random.Random(seed + 2)
    with tempfile.TemporaryDirectory(prefix="manipctl-fuzz-log-") as tmp:
        root = Path(tmp)
        source = base if base is not None else record_base_log(root)
        data = source.read_bytes()
        for i in range(count):
            bad, what = damage(data, rng)
            path = root / f"damaged{i}.mcap"
            path.write_bytes(bad)
            tally.cases += 1
            verify = verify_every > 0 and i % verify_every == 0
            try:
                with time_limit(timeout):
                    outcome = replay_log(path, ReplayRequest(verify=verify, strict=rng.random() < 0.3))
                    json.dumps(outcome.json).encode("utf-8")
                    "\n".join([*outcome.lines, *outcome.warnings, outcome.error or ""]).encode("utf-8")
            except _Hang:
                tally.hangs += 1
                tally.note(f"hang: {what}")
                continue
            except Exception as exc:
                tally.tracebacks += 1
                tally.exit_codes[70] += 1
                tally.note(f"traceback {type(exc).__name__}: {exc}: {what}{' (verify)' if verify else ''}")
                continue
            finally:
                path.unlink(missing_ok=True)
            tally.exit_codes[outcome.code] += 1
            if outcome.code not in (0, 1, 2, 3):
                tally.unexpected += 1
    return tally


def run_fuzz_bench(validate_cases: int, runs: int, logs: int, seed: int, timeout: float,
                   run_timeout: float, max_sim_time: float,
                   progress: Callable[[str], None] | None = None) -> dict[str, object]:
    """All three kinds of cases; JSON counts and the wall time of each."""
    out: dict[str, object] = {"seed": seed, "timeout_s": timeout, "run_timeout_s": run_timeout}
    kinds: list[tuple[str, int, Callable[[], Tally]]] = [
        ("validate", validate_cases, lambda: run_validate_cases(validate_cases, seed, timeout)),
        ("runs", runs, lambda: run_run_cases(runs, seed, run_timeout, max_sim_time)),
        ("logs", logs, lambda: run_log_cases(logs, seed, timeout)),
    ]
    for name, count, fn in kinds:
        if count == 0:
            continue
        t0 = time.perf_counter()
        tally = fn()
        result = tally.to_json()
        result["wall_s"] = round(time.perf_counter() - t0, 1)
        out[name] = result
        if progress is not None:
            progress(f"{name}: {tally.cases} cases, exit codes {dict(tally.exit_codes)}, "
                     f"{tally.tracebacks} tracebacks, {tally.hangs} hangs")
    return out


def format_fuzz(result: dict[str, object]) -> str:
    lines = [f"fuzz seed {result['seed']}"]
    for name in ("validate", "runs", "logs"):
        part = result.get(name)
        if isinstance(part, dict):
            lines.append(f"{name}: {part['cases']} cases, exit codes {part['exit_codes']}, {part['tracebacks']} "
                         f"tracebacks, {part['hangs']} hangs, {part['unexpected_exit_codes']} unexpected "
                         f"({part['wall_s']} s)")
            lines += [f"  {e[:300]}" for e in part["examples"]]
    return "\n".join(lines)


__all__ = ["HOSTILE_VALUES", "Tally", "damage", "format_fuzz", "mutate", "prepare_directory", "run_fuzz_bench",
           "run_log_cases", "run_run_cases", "run_validate_cases", "validate_exit_code"]
