"""The README and the shipped schemas are derived from the code: keep them in sync."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from manipctl.spec.schema import SCHEMAS, schema_text
from manipctl.spec.steps.registry import STEPS, markdown_table

ROOT = Path(__file__).resolve().parents[1]


def test_readme_steps_table_matches_registry() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    begin, end = "<!-- steps-table:begin -->\n", "<!-- steps-table:end -->"
    table = readme[readme.index(begin) + len(begin) : readme.index(end)]
    assert table == markdown_table(), "regenerate with: manipctl steps --format markdown"
    for name in STEPS:
        assert f"| `{name}` |" in table


@pytest.mark.parametrize("kind", sorted(SCHEMAS))
def test_shipped_schema_is_current(kind: str) -> None:
    shipped = (ROOT / "schema" / f"{kind}.schema.json").read_text(encoding="utf-8")
    assert shipped == schema_text(kind), f"regenerate with: manipctl schema --kind {kind} -o schema/{kind}.schema.json"
    assert json.loads(shipped)["$schema"] == "http://json-schema.org/draft-07/schema#"


def test_readme_quickstart_is_what_ci_runs() -> None:
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    ci = (ROOT / ".ci" / "run").read_text(encoding="utf-8")
    assert "bash scripts/test.sh" in readme and "bash scripts/test.sh" in ci
    assert "manipctl run tasks/pick_cube.yaml" in readme


def test_shipped_files_carry_the_schema_modeline() -> None:
    for path in sorted((ROOT / "tasks").glob("*.yaml")):
        first = path.read_text(encoding="utf-8").splitlines()[0]
        assert first == "# yaml-language-server: $schema=../schema/task.schema.json", path
    for path in sorted((ROOT / "worlds").glob("*.yaml")):
        first = path.read_text(encoding="utf-8").splitlines()[0]
        assert first == "# yaml-language-server: $schema=../schema/world.schema.json", path


def test_readme_layer_picture_is_the_layers_contract() -> None:
    """The Development section draws the layers of `pyproject.toml`, top to bottom, and no contract has exceptions."""
    import tomllib

    config = tomllib.loads((ROOT / "pyproject.toml").read_text(encoding="utf-8"))["tool"]["importlinter"]
    contracts = config["contracts"]
    assert all("ignore_imports" not in c and "ignored_imports" not in c for c in contracts)
    layers = next(c for c in contracts if c["id"] == "layers")["layers"]
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    picture = readme[readme.index("```\ncli ") + 4:]
    picture = picture[: picture.index("```")]
    drawn = [line.split("  ")[0].strip() for line in picture.splitlines() if line and not line.startswith(" ")]
    assert drawn == [layer.replace("manipctl.", "") for layer in layers]
