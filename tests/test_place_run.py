"""`place` in full runs: objects of every shape set down resting on the surface, upright, at points, in regions,
stacked, after a side grasp, on the Panda and the SO-101; and the dry run's place checks."""

from __future__ import annotations

import math
import struct
from pathlib import Path

import numpy as np
import pytest

from manipctl.interpreter import run_task
from manipctl.report import RunReport
from manipctl.robot.se3 import se3
from manipctl.runtime import RunContext

PANDA_HEADER = """name: {name}
robot: panda
world: tabletop
seed: 0
planning:
  plan_request_params: {{planning_attempts: 1, planning_time: 5.0, max_velocity_scaling_factor: 0.5}}
"""
FRICTION = "friction: [1.0, 0.005, 0.0001]"


def _pick(name: str, approach: float = 0.08, height: float = 0.0) -> str:
    h = f", height: {height}" if height else ""
    return (f"  - {{approach: {{object: {name}, distance: {approach}{h}}}}}\n"
            f"  - {{descend: {{object: {name}{h}}}}}\n"
            f"  - {{grasp: {{object: {name}, max_effort: 40.0}}}}\n"
            f"  - {{retreat: {{distance: 0.1}}}}\n")


def _box_stl(path: Path, size: tuple[float, float, float], offset: tuple[float, float, float]) -> None:
    """A binary STL of a box of `size` [m] whose center is at `offset` from the mesh origin."""
    v = np.array([[x, y, z] for x in (-1, 1) for y in (-1, 1) for z in (-1, 1)]) * 0.5 * np.asarray(size)
    v = v + np.asarray(offset)
    faces = [(0, 1, 3), (0, 3, 2), (4, 6, 7), (4, 7, 5), (0, 4, 5), (0, 5, 1), (2, 3, 7), (2, 7, 6), (0, 2, 6),
             (0, 6, 4), (1, 5, 7), (1, 7, 3)]
    out = bytearray(b"\0" * 80) + struct.pack("<I", len(faces))
    for a, b, c in faces:
        n = np.cross(v[b] - v[a], v[c] - v[a])
        out += struct.pack("<12fH", *(n / np.linalg.norm(n)), *v[a], *v[b], *v[c], 0)
    path.write_bytes(bytes(out))


def _run(tmp_path: Path, name: str, text: str) -> tuple[RunReport, RunContext]:
    path = tmp_path / f"{name}.yaml"
    path.write_text(text)
    report, ctx = run_task(path)
    assert report.status == "succeeded", "\n".join(report.summary_lines())
    return report, ctx


def _resting(ctx: RunContext, name: str, half_height: float, support_top: float = 0.0,
             upright: bool = True) -> np.ndarray:
    """The object's position, after asserting it rests on the support (z within 3 mm), upright within 5 deg
    (not asked of a sphere, which may roll a little)."""
    pose = ctx.sim.object_pose(name)
    xyz = np.asarray(pose.xyz, dtype=float)
    assert abs(xyz[2] - (support_top + half_height)) < 0.003, (name, xyz)
    tilt = math.degrees(math.acos(min(1.0, float(se3(pose).rotation[2, 2]))))
    assert tilt < 5.0 or not upright, (name, tilt)
    assert name not in ctx.sim.held_objects()
    return xyz


def _in_region(ctx: RunContext, xyz: np.ndarray, region: str) -> bool:
    r = ctx.resolved.regions[region]
    lo = np.asarray(r.center) - 0.5 * np.asarray(r.size)
    hi = np.asarray(r.center) + 0.5 * np.asarray(r.size)
    return bool(np.all(xyz >= lo) and np.all(xyz <= hi))


@pytest.mark.slow
def test_panda_sets_a_tall_box_a_flat_box_a_cylinder_and_a_sphere_down_on_the_table(tmp_path: Path) -> None:
    text = PANDA_HEADER.format(name="shapes") + f"""objects:
  tall: {{shape: box, size: [0.04, 0.04, 0.12], pose: {{xyz: [0.45, -0.25, 0.06]}}, mass: 0.05, {FRICTION}}}
  flat: {{shape: box, size: [0.05, 0.05, 0.02], pose: {{xyz: [0.55, -0.25, 0.01]}}, mass: 0.03, {FRICTION}}}
  can: {{shape: cylinder, radius: 0.025, length: 0.09, pose: {{xyz: [0.45, -0.1, 0.045]}}, mass: 0.05, {FRICTION}}}
  ball: {{shape: sphere, radius: 0.025, pose: {{xyz: [0.55, -0.1, 0.025]}}, mass: 0.03, {FRICTION}}}
regions:
  # a region whose center is well above the table: only its footprint says where the object goes
  zone: {{center: [0.55, 0.25, 0.05], size: [0.08, 0.08, 0.1]}}
  bin: {{center: [0.35, 0.15, 0.03], size: [0.08, 0.08, 0.06]}}
steps:
  - move: ready
  - gripper: open
{_pick("tall", height=0.03)}  - {{place: {{at: [0.45, 0.25, 0.06], approach: 0.08}}}}
  - {{release: tall}}
  - {{retreat: {{distance: 0.08}}}}
{_pick("flat")}  - {{place: {{region: zone, approach: 0.08}}}}
  - {{release: flat}}
  - {{retreat: {{distance: 0.08}}}}
{_pick("can", height=0.02)}  - {{place: {{region: bin, approach: 0.08}}}}
  - {{release: can}}
  - {{retreat: {{distance: 0.08}}}}
{_pick("ball")}  - {{place: {{at: [0.55, 0.05, 0.0], approach: 0.08}}}}
  - {{release: ball}}
  - {{retreat: {{distance: 0.08}}}}
success:
  - {{object: flat, in_region: zone}}
  - {{object: can, in_region: bin}}
"""
    report, ctx = _run(tmp_path, "shapes", text)
    tall = _resting(ctx, "tall", 0.06)
    np.testing.assert_allclose(tall[:2], [0.45, 0.25], atol=0.004)
    assert _in_region(ctx, _resting(ctx, "flat", 0.01), "zone")
    assert _in_region(ctx, _resting(ctx, "can", 0.045), "bin")
    ball = _resting(ctx, "ball", 0.025, upright=False)
    np.testing.assert_allclose(ball[:2], [0.55, 0.05], atol=0.004)
    places = [s.message for s in report.steps if s.type == "place"]
    assert all("on 'table' (top z 0.000)" in m for m in places), places
    # setting down touched nothing but the support, with the object
    assert [c for c in report.robot_world_contacts if c[0].startswith(("place", "release"))] == []


@pytest.mark.slow
def test_panda_stacks_a_cube_and_sets_a_side_grasped_post_down_upright(tmp_path: Path) -> None:
    text = PANDA_HEADER.format(name="stack_side") + f"""objects:
  base: {{shape: box, size: [0.05, 0.05, 0.05], pose: {{xyz: [0.5, 0.2, 0.025]}}, mass: 0.2, {FRICTION}}}
  top: {{shape: box, size: [0.04, 0.04, 0.04], pose: {{xyz: [0.5, -0.2, 0.02]}}, mass: 0.05, {FRICTION}}}
  post: {{shape: box, size: [0.04, 0.04, 0.12], pose: {{xyz: [0.45, 0.0, 0.06]}}, mass: 0.05, {FRICTION}}}
  # a mesh whose origin is 3 cm above its lowest point (its hull says how far)
  block: {{shape: mesh, file: block.stl, pose: {{xyz: [0.62, 0.0, 0.03]}}, mass: 0.05, {FRICTION}}}
steps:
  - move: ready
  - gripper: open
{_pick("top")}  - {{place: {{at: [0.5, 0.2, 0.07], approach: 0.08}}}}
  - {{release: top}}
  - {{retreat: {{distance: 0.08}}}}
  # from the side: the approach axis along world +x, the jaws closing along world y
  - {{approach: {{pose: {{xyz: [0.45, 0.0, 0.07], rpy: [-1.5708, 1.5708, 0.0]}}, distance: 0.08}}}}
  - {{descend: {{to: [0.45, 0.0, 0.07]}}}}
  - {{grasp: {{object: post, max_effort: 40.0}}}}
  - {{retreat: {{distance: 0.05}}}}
  - {{place: {{at: [0.4, -0.2, 0.06], approach: 0.05}}}}
  - {{release: post}}
  - {{retreat: {{distance: 0.08, direction: back}}}}
{_pick("block", height=0.01)}  - {{place: {{at: [0.3, 0.2, 0.0], approach: 0.08}}}}
  - {{release: block}}
  - {{retreat: {{distance: 0.08}}}}
"""
    _box_stl(tmp_path / "block.stl", (0.04, 0.04, 0.08), (0.0, 0.0, 0.01))
    report, ctx = _run(tmp_path, "stack_side", text)
    top = _resting(ctx, "top", 0.02, support_top=0.05)  # on the base cube, not pushed into it
    np.testing.assert_allclose(top[:2], [0.5, 0.2], atol=0.004)
    place = next(s.message for s in report.steps if s.type == "place")
    assert "on 'base' (top z 0.050)" in place
    post = _resting(ctx, "post", 0.06)
    np.testing.assert_allclose(post[:2], [0.4, -0.2], atol=0.004)
    # the grasp held, not top-down, set the TCP pose: upright post, TCP where the side grasp holds it
    post_place = [s for s in report.steps if s.type == "place"][1]
    assert "TCP (0.400, -0.200, 0.072)" in post_place.message, post_place.message  # 1 cm above, as grasped
    block = _resting(ctx, "block", 0.03)
    np.testing.assert_allclose(block[:2], [0.3, 0.2], atol=0.004)


@pytest.mark.slow
def test_so101_sets_a_cube_in_a_region_and_a_cylinder_at_a_point(tmp_path: Path) -> None:
    friction = "friction: [1.2, 0.01, 0.0001]"
    text = f"""name: so101_place
robot: so101
world: tabletop
seed: 0
planning:
  plan_request_params: {{planning_attempts: 10, planning_time: 5.0, max_velocity_scaling_factor: 0.5}}
objects:
  cube: {{shape: box, size: [0.025, 0.025, 0.025], pose: {{xyz: [0.21, 0.0, 0.0125]}}, mass: 0.03, {friction}}}
  can: {{shape: cylinder, radius: 0.012, length: 0.05, pose: {{xyz: [0.2, -0.1, 0.025]}}, mass: 0.02, {friction}}}
regions:
  zone: {{center: [0.0, 0.20, 0.03], size: [0.06, 0.06, 0.06]}}
steps:
  - move: home
  - gripper: gripper_open
  - {{approach: {{object: cube, distance: 0.05}}}}
  - {{descend: {{object: cube}}}}
  - {{grasp: {{object: cube, state: gripper_close}}}}
  - {{retreat: {{distance: 0.05}}}}
  - {{place: {{region: zone, approach: 0.05}}}}
  - {{release: {{object: cube, state: gripper_open}}}}
  - {{retreat: {{distance: 0.05}}}}
  - {{approach: {{object: can, distance: 0.05}}}}
  - {{descend: {{object: can}}}}
  - {{grasp: {{object: can, state: gripper_close}}}}
  - {{retreat: {{distance: 0.05}}}}
  - {{place: {{at: [0.15, 0.12, 0.025], approach: 0.05}}}}
  - {{release: {{object: can, state: gripper_open}}}}
  - {{retreat: {{distance: 0.05}}}}
success:
  - {{object: cube, in_region: zone}}
"""
    _, ctx = _run(tmp_path, "so101_place", text)
    assert _in_region(ctx, _resting(ctx, "cube", 0.0125), "zone")
    can = _resting(ctx, "can", 0.025)
    np.testing.assert_allclose(can[:2], [0.15, 0.12], atol=0.004)


def test_the_dry_run_checks_the_place_the_run_will_make(tmp_path: Path) -> None:
    from manipctl.deep import DeepSession, dry_run
    from manipctl.resolve import resolve_task

    def report_of(target: str) -> tuple[dict[tuple[str, str], str], list[tuple[str, str]]]:
        path = tmp_path / "dry.yaml"
        path.write_text(PANDA_HEADER.format(name="dry") + f"""objects:
  tall: {{shape: box, size: [0.04, 0.04, 0.12], pose: {{xyz: [0.45, -0.25, 0.06]}}, mass: 0.05}}
steps:
  - move: ready
  - gripper: open
{_pick("tall", height=0.03)}  - {{place: {{{target}, approach: 0.08}}}}
  - {{release: tall}}
  - {{retreat: {{distance: 0.08}}}}
""")
        report = dry_run(resolve_task(path), DeepSession())
        from manipctl.spec.diagnostics import format_path

        return ({(c.at, c.check): c.status for c in report.checks},
                [(format_path(f.path), f.message) for f in report.findings])

    for target in ("at: [0.45, 0.25, 0.06]", "tcp: [0.45, 0.25, 0.095]"):
        checks, findings = report_of(target)
        assert findings == []
        # the approach's look-ahead planned the place with the run's targets (planning.placement) and the
        # retreat after it from the planned configuration
        assert checks[("steps[2].approach", "sequence")] == "passed"
        assert checks[("steps[6].place", "sequence")] == "passed"
        assert checks[("steps[8].retreat", "sequence")] == "passed"
    checks, findings = report_of("at: [1.4, 0.0, 0.06]")
    # the look-ahead fails at the place (every yaw): reported at the approach, the step that would have chosen
    assert [where for where, _ in findings] == ["steps[2].approach.object"], findings
    # the stage is said once, before the yaws that failed there
    assert "place#6: yaw +0 deg, yaw -90 deg" in findings[0][1], findings
    assert ": above the place pose" in findings[0][1], findings


def test_the_support_may_touch_the_held_object_only_inside_the_allowance(tmp_path: Path) -> None:
    from manipctl.planning.collision import GROUND, Support
    from manipctl.resolve import resolve_task

    path = tmp_path / "allow.yaml"
    path.write_text(PANDA_HEADER.format(name="allow") + f"""objects:
  cube: {{shape: box, size: [0.04, 0.04, 0.04], pose: {{xyz: [0.5, 0.0, 0.02]}}, mass: 0.05, {FRICTION}}}
steps:
  - move: ready
""")
    ctx = RunContext(resolve_task(path), np.random.default_rng(0))
    assert not ctx.world.allowed("cube", "table")
    with ctx.allow_support("cube", Support("table", 0.0)):
        assert ctx.world.allowed("cube", "table")
    assert not ctx.world.allowed("cube", "table")
    with ctx.allow_support("cube", Support(GROUND, 0.0)):  # nothing to allow: the ground is no object
        assert not ctx.world.allowed("cube", "table")
    ctx.world.allow("cube", "table")  # already allowed (the lift after a grasp): left as it was
    with ctx.allow_support("cube", Support("table", 0.0)):
        pass
    assert ctx.world.allowed("cube", "table")


@pytest.mark.slow
def test_a_place_below_the_surface_under_it_says_which_surface_is_in_the_way(tmp_path: Path) -> None:
    path = tmp_path / "below.yaml"
    path.write_text(PANDA_HEADER.format(name="below") + f"""objects:
  base: {{shape: box, size: [0.05, 0.05, 0.05], pose: {{xyz: [0.5, 0.2, 0.025]}}, mass: 0.2, {FRICTION}}}
  top: {{shape: box, size: [0.04, 0.04, 0.04], pose: {{xyz: [0.5, -0.2, 0.02]}}, mass: 0.05, {FRICTION}}}
steps:
  - move: ready
  - gripper: open
{_pick("top")}  - {{place: {{at: [0.5, 0.2, 0.02], approach: 0.08}}}}
""")
    report, _ = run_task(path)
    # the look-ahead finds no feasible place before the approach moves, and says why
    assert report.aborted_at == "approach#2", report.abort_message
    assert report.abort_message.startswith("no feasible plan from here: "), report.abort_message
    assert ("place#6 ('base', top z 0.050, is above `at`'s z: raise it to set the object down on top): "
            in report.abort_message), report.abort_message
