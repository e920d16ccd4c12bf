"""`package://NAME/...` through package roots: robot.yaml `package_paths`, MANIPCTL_PACKAGE_PATH,
ROS_PACKAGE_PATH, AMENT_PREFIX_PATH, a directory whose package.xml names the package, example-robot-data;
a missing package or mesh is an error at its line (exit 2), never a traceback."""

from __future__ import annotations

import shutil
from pathlib import Path

import pytest
from typer.testing import CliRunner

from manipctl.cli import app
from manipctl.spec.resources import UnresolvedUri, find_package, locate, package_roots

ROOT = Path(__file__).resolve().parents[1]
MOVEIT = ROOT / "tests" / "fixtures" / "moveit"
FANUC_URDF = "package://moveit_resources_fanuc_description/urdf/fanuc.urdf"

ROBOT = """\
name: fanuc
urdf: package://moveit_resources_fanuc_description/urdf/fanuc.urdf
srdf: package://moveit_resources_fanuc_moveit_config/config/fanuc.srdf
package_paths: [{paths}]
base_link: base_link
arm_group: manipulator
home: all-zeros
tcp: {{link: tool0}}
"""


def copy_packages(target: Path) -> Path:
    for name in ("fanuc_description", "fanuc_moveit_config"):
        shutil.copytree(MOVEIT / name, target / name)
    return target


def robot_file(tmp_path: Path, paths: str, directory: str = "robot") -> Path:
    path = tmp_path / directory / "robot.yaml"  # robots are cached by path: a new one per content
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(ROBOT.format(paths=paths), encoding="utf-8")
    return path


def test_a_directory_whose_package_xml_names_the_package() -> None:
    # the checkout's directory is fanuc_description, its package moveit_resources_fanuc_description
    assert find_package("moveit_resources_fanuc_description", [MOVEIT]) == MOVEIT / "fanuc_description"
    assert find_package("moveit_resources_fanuc_description", [MOVEIT / "fanuc_description"]) == (
        MOVEIT / "fanuc_description")
    assert locate(FANUC_URDF, ROOT, [MOVEIT]) == MOVEIT / "fanuc_description" / "urdf" / "fanuc.urdf"


def test_environment_roots_in_order(tmp_path: Path) -> None:
    env = {
        "MANIPCTL_PACKAGE_PATH": f"{tmp_path / 'a'}:{tmp_path / 'b'}",
        "ROS_PACKAGE_PATH": str(tmp_path / "ros"),
        "AMENT_PREFIX_PATH": str(tmp_path / "install"),
    }
    roots = package_roots([tmp_path / "own"], env)
    assert roots[:5] == (tmp_path / "own", tmp_path / "a", tmp_path / "b", tmp_path / "ros",
                         tmp_path / "install" / "share")
    # an ament install: share/NAME below a prefix
    share = tmp_path / "install" / "share" / "moveit_resources_fanuc_description"
    shutil.copytree(MOVEIT / "fanuc_description", share)
    assert locate(FANUC_URDF, tmp_path, package_roots((), env)) == share / "urdf" / "fanuc.urdf"
    # the first root that holds the package wins
    copy_packages(tmp_path / "b")
    assert locate(FANUC_URDF, tmp_path, package_roots((), env)) == (
        tmp_path / "b" / "fanuc_description" / "urdf" / "fanuc.urdf")


def test_example_robot_data_still_resolves() -> None:
    where = locate("package://example-robot-data/robots/panda_description/urdf/panda.urdf", ROOT, ())
    assert isinstance(where, Path) and where.is_file()


def test_package_paths_in_robot_yaml(tmp_path: Path) -> None:
    robot = robot_file(tmp_path, str(MOVEIT))
    result = CliRunner().invoke(app, ["validate", str(robot)])
    assert result.exit_code == 0, result.output
    # relative to robot.yaml
    copy_packages(tmp_path / "pkgs")
    robot = robot_file(tmp_path, "../pkgs", "relative")
    result = CliRunner().invoke(app, ["validate", str(robot)])
    assert result.exit_code == 0, result.output


def test_a_missing_package_is_an_error_at_its_line_naming_the_roots(tmp_path: Path,
                                                                     monkeypatch: pytest.MonkeyPatch) -> None:
    for var in ("MANIPCTL_PACKAGE_PATH", "ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH"):
        monkeypatch.delenv(var, raising=False)
    robot = robot_file(tmp_path, str(tmp_path / "nowhere"))
    result = CliRunner().invoke(app, ["validate", str(robot), "--format", "json"])
    assert result.exit_code == 2
    import json

    diags = json.loads(result.stdout)
    assert [(d["line"], d["column"], d["path"]) for d in diags] == [(2, 7, "urdf"), (3, 7, "srdf")]
    assert diags[0]["message"].startswith(
        f"{FANUC_URDF}: package 'moveit_resources_fanuc_description' not found; searched: {tmp_path / 'nowhere'}, ")
    assert "package_paths" in diags[0]["message"] and "MANIPCTL_PACKAGE_PATH" in diags[0]["message"]


def test_a_missing_mesh_is_an_error_at_its_urdf_line(tmp_path: Path) -> None:
    packages = copy_packages(tmp_path / "pkgs")
    (packages / "fanuc_description" / "meshes" / "collision" / "link_3.stl").unlink()
    robot = robot_file(tmp_path, str(packages))
    task = tmp_path / "task.yaml"
    task.write_text("name: t\nrobot: robot/robot.yaml\nworld: empty\nsteps:\n  - move: all-zeros\n")
    runner = CliRunner()
    result = runner.invoke(app, ["validate", str(robot), "--format", "json"])
    assert result.exit_code == 2
    import json

    [diag] = json.loads(result.stdout)
    urdf = packages / "fanuc_description" / "urdf" / "fanuc.urdf"
    line = next(i for i, text in enumerate(urdf.read_text().splitlines(), 1) if "collision/link_3.stl" in text)
    assert (diag["file"], diag["line"], diag["column"]) == (str(urdf), line, 25)
    assert diag["message"] == (
        "mesh package://moveit_resources_fanuc_description/meshes/collision/link_3.stl: no such file in package "
        f"'moveit_resources_fanuc_description' ({packages / 'fanuc_description'})")
    # run stops before any loader: exit 2, no traceback
    result = runner.invoke(app, ["run", str(task), "--no-log"])
    assert result.exit_code == 2, result.output
    assert "Traceback" not in result.output and "collision/link_3.stl" in result.output


def test_unresolved_uri_describes_itself() -> None:
    where = locate("package://nothing_here/a.stl", ROOT, ())
    assert isinstance(where, UnresolvedUri) and where.package == "nothing_here"
