"""The strict YAML loader: YAML 1.2 scalars, the traps it refuses, the positions it records, how errors print."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import pytest

from manipctl.spec.diagnostics import MAX_SHOWN, Diagnostic, DiagnosticError, render
from manipctl.spec.loader import MAX_BYTES, MAX_DEPTH, load_file, loads


def error(text: str) -> Diagnostic:
    """The one diagnostic `loads(text)` raises."""
    with pytest.raises(DiagnosticError) as info:
        loads(text, "t.yaml")
    [diag] = info.value.diagnostics
    return diag


def file_error(path: Path) -> Diagnostic:
    with pytest.raises(DiagnosticError) as info:
        load_file(path)
    [diag] = info.value.diagnostics
    return diag


def value(text: str) -> Any:
    return loads(f"v: {text}\n").data["v"]


# --- scalars: the YAML 1.2 core schema, not PyYAML's YAML 1.1 -----------------------------------------------


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        # YAML 1.1 booleans stay strings
        ("yes", "yes"),
        ("no", "no"),
        ("on", "on"),
        ("off", "off"),
        ("y", "y"),
        ("Yes", "Yes"),
        ("NO", "NO"),
        ("true", True),
        ("True", True),
        ("FALSE", False),
        # numbers: 1e-3 is a float (PyYAML reads a string), no sexagesimal, no underscores, no 0b, no octal 010
        ("1e-3", 0.001),
        ("1.5e3", 1500.0),
        ("-2.5E-2", -0.025),
        (".5", 0.5),
        ("+1", 1),
        ("-7", -7),
        ("010", 10),
        ("0o17", 15),
        ("0x1F", 31),
        ("1_000", "1_000"),
        ("12:30", "12:30"),
        ("0b101", "0b101"),
        ("2001-12-14", "2001-12-14"),
        # nulls
        ("~", None),
        ("null", None),
        ("", None),
        # quoted scalars are strings whatever they look like
        ("'1e-3'", "1e-3"),
        ('"true"', "true"),
        ("'~'", "~"),
    ],
)
def test_core_schema_scalars(text: str, expected: object) -> None:
    got = value(text)
    assert got == expected
    assert type(got) is type(expected)


def test_infinities_and_nan_load_and_are_left_to_the_models() -> None:
    assert value(".inf") == math.inf
    assert value("-.Inf") == -math.inf
    assert math.isnan(value(".nan"))


def test_keys_are_their_text() -> None:
    assert loads("1: a\ntrue: b\non: c\n").data == {"1": "a", "true": "b", "on": "c"}


# --- refused constructs --------------------------------------------------------------------------------------


def test_duplicate_key_names_both_places() -> None:
    diag = error("robot: panda\nname: a\nsteps: []\nname: b\n")
    assert (diag.line, diag.column, diag.path) == (4, 1, "name")
    assert diag.message == "duplicate key 'name' (first defined at line 2, column 1); remove one of them"


def test_duplicate_key_nested_and_in_flow_mappings() -> None:
    diag = error("a:\n  b:\n    c: 1\n    c: 2\n")
    assert (diag.line, diag.column, diag.path) == (4, 5, "a.b.c")
    assert "first defined at line 3, column 5" in diag.message
    diag = error("a: [{x: 1, x: 2}]\n")
    assert (diag.line, diag.column, diag.path) == (1, 12, "a[0].x")


def test_same_key_in_different_mappings_is_fine() -> None:
    assert loads("a: {x: 1}\nb: {x: 2}\n").data == {"a": {"x": 1}, "b": {"x": 2}}


@pytest.mark.parametrize(
    ("text", "line", "column", "words"),
    [
        ("a: &x 1\nb: 2\n", 1, 4, "YAML anchors are not supported (&x)"),
        ("a: 1\nb: *x\n", 2, 4, "YAML aliases are not supported (*x)"),
        ("a:\n  <<: {b: 1}\n", 2, 3, "YAML merge keys (<<) are not supported"),
        ("a: !thing 1\n", 1, 4, "YAML tags are not supported (!thing)"),
        ("a: !!str 1\n", 1, 4, "YAML tags are not supported (tag:yaml.org,2002:str)"),
        ("a: !!python/object:os.system {}\n", 1, 4, "YAML tags are not supported"),
        ("!!map {a: 1}\n", 1, 1, "YAML tags are not supported"),
        ("a: 1\n---\nb: 2\n", 2, 1, "several YAML documents in one file"),
        ("[a]: 1\n", 1, 1, "mapping keys must be plain strings"),
        ("? {a: 1}\n: 2\n", 1, 3, "mapping keys must be plain strings"),
    ],
)
def test_refused_constructs(text: str, line: int, column: int, words: str) -> None:
    diag = error(text)
    assert (diag.line, diag.column) == (line, column)
    assert words in diag.message


def test_a_quoted_merge_key_is_an_ordinary_key() -> None:
    assert loads("'<<': 1\n").data == {"<<": 1}


def test_nesting_depth_limit() -> None:
    ok = "a: " + "[" * MAX_DEPTH + "]" * MAX_DEPTH + "\n"
    node: Any = loads(ok).data["a"]
    for _ in range(MAX_DEPTH - 1):
        node = node[0]
    assert node == []
    diag = error("a: " + "[" * (MAX_DEPTH + 1) + "]" * (MAX_DEPTH + 1) + "\n")
    assert (diag.line, diag.column) == (1, 4 + MAX_DEPTH)
    assert diag.message == f"nesting is deeper than {MAX_DEPTH} levels"


def test_deep_nesting_far_beyond_the_limit_does_not_recurse() -> None:
    diag = error("a: " + "[" * 100_000)
    assert diag.message == f"nesting is deeper than {MAX_DEPTH} levels"


def test_size_limit(tmp_path: Path) -> None:
    text = "a: 1\n" + "#" * MAX_BYTES + "\n"
    diag = error(text)
    assert (diag.line, diag.column) == (1, 1) and diag.message == "file is larger than 1024 KiB"
    big = tmp_path / "big.yaml"
    big.write_text(text, encoding="utf-8")
    assert file_error(big).message == "file is larger than 1024 KiB"
    exact = tmp_path / "exact.yaml"
    exact.write_bytes(b"a: 1\n" + b"#" * (MAX_BYTES - 6) + b"\n")
    assert load_file(exact).data == {"a": 1}


@pytest.mark.parametrize("text", ["", "\n\n", "   \n", "# only\n# comments\n", "---\n", "--- # c\n...\n"])
def test_empty_files(text: str) -> None:
    diag = error(text)
    assert (diag.line, diag.column, diag.message) == (1, 1, "file is empty: expected a YAML mapping")


@pytest.mark.parametrize(
    ("text", "words"),
    [
        ("- a\n- b\n", "top level is a list"),
        ("hello\n", "top level is a single value"),
        ("~\n", "top level is a single value"),
        ("42\n", "top level is a single value"),
    ],
)
def test_top_level_must_be_a_mapping(text: str, words: str) -> None:
    diag = error(text)
    assert (diag.line, diag.column) == (1, 1)
    assert diag.message == f"{words}: expected a mapping of keys"


def test_tab_indentation_points_at_the_tab() -> None:
    diag = error("a:\n  b: 1\n  \tc: 2\n")
    assert (diag.line, diag.column) == (3, 3)
    assert diag.message == "tab character in indentation: YAML indents with spaces only"


def test_syntax_errors_point_at_the_problem() -> None:
    diag = error("a: 1\nb: c: d\n")
    assert (diag.line, diag.column) == (2, 5)
    assert diag.message == "YAML syntax error: mapping values are not allowed here"
    diag = error("a:\n  b: 1\n c: 2\n")
    assert (diag.line, diag.column) == (3, 2)
    assert diag.message.endswith("check the indentation of this line")


def test_unclosed_constructs_point_at_where_they_open() -> None:
    diag = error("a: 1\nb: [1, 2\n")
    assert (diag.line, diag.column) == (2, 4)
    assert "while parsing a flow sequence" in diag.message
    diag = error("a: 'open\n")
    assert (diag.line, diag.column) == (1, 4)
    assert diag.source_line == "a: 'open"


def test_control_characters_are_located() -> None:
    diag = error("a: 1\nb: x\x07y\n")
    assert (diag.line, diag.column) == (2, 5)
    assert diag.message.startswith("character U+0007 is not allowed in YAML")


# --- bytes: encodings, NUL, BOM, line endings -----------------------------------------------------------------


def test_nul_byte(tmp_path: Path) -> None:
    p = tmp_path / "nul.yaml"
    p.write_bytes(b"a: 1\nb: x\x00y\n")
    diag = file_error(p)
    assert (diag.line, diag.column) == (2, 5)
    assert diag.message == "file contains a NUL byte: it is not a text file"
    assert diag.source_line == "b: x\ufffdy"


def test_invalid_utf8_column_counts_characters(tmp_path: Path) -> None:
    p = tmp_path / "latin1.yaml"
    p.write_bytes("a: 1\nb: é ".encode() + b"caf\xe9\n")
    diag = file_error(p)
    # "b: é " is 5 characters but 6 bytes: the column counts characters
    assert (diag.line, diag.column) == (2, 9)
    assert diag.message == "invalid UTF-8 (byte 0xe9): save the file as UTF-8"


def test_utf16_is_named(tmp_path: Path) -> None:
    p = tmp_path / "utf16.yaml"
    p.write_bytes("a: 1\n".encode("utf-16"))
    assert file_error(p).message == "file is UTF-16 encoded: save it as UTF-8"


def test_utf8_bom_and_crlf_keep_positions(tmp_path: Path) -> None:
    p = tmp_path / "bom.yaml"
    p.write_bytes(b"\xef\xbb\xbfa: 1\r\nb: 2\r\nb: 3\r\n")
    diag = file_error(p)
    assert (diag.line, diag.column) == (3, 1)
    assert diag.source_line == "b: 3"


def test_file_problems(tmp_path: Path) -> None:
    assert file_error(tmp_path / "missing.yaml").message == "file not found"
    assert file_error(tmp_path).message == "is a directory, expected a YAML file"


# --- positions --------------------------------------------------------------------------------------------------


def test_positions_of_values_and_keys() -> None:
    loaded = loads("name: t\nsteps:\n  - move: {named: ready}\n  - wait: 1.5\n", "p.yaml")
    assert loaded.data == {"name": "t", "steps": [{"move": {"named": "ready"}}, {"wait": 1.5}]}
    m = loaded.mark(("steps", 0, "move", "named"))
    assert (m.line, m.column) == (3, 19)
    k = loaded.mark(("steps", 0, "move", "named"), prefer_key=True)
    assert (k.line, k.column) == (3, 12)
    m = loaded.mark(("steps", 1))
    assert (m.line, m.column) == (4, 5)
    # a path that is not in the data falls back to its closest ancestor
    m = loaded.mark(("steps", 1, "wait", "duration"))
    assert (m.line, m.column) == (4, 11)
    m = loaded.mark(("nothing", "here"))
    assert (m.line, m.column) == (1, 1)


def test_an_empty_value_is_located_at_its_key() -> None:
    loaded = loads("a: 1\nb:\nc: 2\n")
    assert loaded.data["b"] is None
    m = loaded.mark(("b",))
    assert (m.line, m.column) == (2, 1)


def test_diagnostic_for_a_path() -> None:
    loaded = loads("a:\n  b: [1, 2, 3]\n", "d.yaml")
    diag = loaded.diagnostic(("a", "b", 2), "too big")
    assert diag == Diagnostic("d.yaml", 2, 13, "a.b[2]", "too big", "  b: [1, 2, 3]")


# --- how diagnostics print ----------------------------------------------------------------------------------------


def test_text_format_quotes_the_line_with_a_caret() -> None:
    diag = error("name: t\nname: u\n")
    assert diag.format_text() == (
        "t.yaml:2:1: name: duplicate key 'name' (first defined at line 1, column 1); remove one of them\n"
        "    2 | name: u\n"
        "        ^"
    )


def test_caret_lines_up_after_tabs() -> None:
    diag = Diagnostic("x.yaml", 1, 6, "", "here", "a:\t\tbc")
    quoted, caret = diag.format_text().splitlines()[1:]
    assert quoted == "    1 | a:\t\tbc"
    # the padding repeats the tabs, so the caret sits under "c" however wide a terminal's tabs are
    assert caret == " " * len("    1 | ") + "  \t\t ^"


def test_long_lines_are_cut_around_the_column() -> None:
    line = "x" * 1000 + "!" + "y" * 1000
    diag = Diagnostic("x.yaml", 1, 1001, "", "here", line)
    quoted, caret = diag.format_text().splitlines()[1:]
    assert len(quoted) <= len("    1 | ") + MAX_SHOWN + 6
    assert quoted.startswith("    1 | ...") and quoted.endswith("...")
    assert quoted[caret.index("^")] == "!"


def test_render_formats() -> None:
    diags = [Diagnostic("a.yaml", 3, 7, "steps[0].move", "bad\nthing 100%", "  - move: x")]
    assert render(diags, "json") == (
        '[\n  {\n    "file": "a.yaml",\n    "line": 3,\n    "column": 7,\n    "path": "steps[0].move",\n'
        '    "message": "bad\\nthing 100%"\n  }\n]'
    )
    assert render(diags, "github") == "::error file=a.yaml,line=3,col=7::steps[0].move: bad%0Athing 100%25"
    assert render(diags, "text").startswith("a.yaml:3:7: steps[0].move: bad\nthing 100%")
    assert render([Diagnostic("b.yaml", 1, 1, "", "empty")], "text") == "b.yaml:1:1: empty"
