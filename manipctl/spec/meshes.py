"""A cheap check that a mesh file is a mesh the simulator and the collision checker can load.

MuJoCo and coal read STL and OBJ files; what they cannot read (a text file, an empty STL, a flat mesh, a
directory) must be an error of `validate` at the key that names the file, not a crash of `run`.
This reads the file once and parses no more than the vertices (no numpy, no mesh library).
"""

from __future__ import annotations

import math
import struct
from pathlib import Path

from manipctl.spec.files import UnreadableFile, read_regular

__all__ = ["MAX_MESH_BYTES", "MESH_SUFFIXES", "mesh_problem"]

MAX_MESH_BYTES = 64 << 20
"""Largest mesh file read [bytes]."""
MESH_SUFFIXES = (".stl", ".obj")

_STL_HEADER = 80
_STL_RECORD = 50


def mesh_problem(path: Path) -> str | None:
    """What makes `path` unusable as a mesh object, or None when it is a readable STL or OBJ mesh with volume."""
    suffix = path.suffix.lower()
    if suffix not in MESH_SUFFIXES:
        return f"unsupported mesh format '{suffix or path.name}': use an STL or OBJ file"
    try:
        raw = read_regular(path, MAX_MESH_BYTES)
    except UnreadableFile as exc:
        return exc.reason
    if not raw.strip():
        return "the mesh file is empty"
    try:
        vertices = _stl_vertices(raw) if suffix == ".stl" else _obj_vertices(raw)
    except ValueError as exc:
        return f"not a valid {suffix[1:].upper()} mesh: {exc}"
    return _extent_problem(vertices)


def _stl_vertices(raw: bytes) -> list[tuple[float, float, float]]:
    if len(raw) >= _STL_HEADER + 4:
        count = int.from_bytes(raw[_STL_HEADER : _STL_HEADER + 4], "little")
        if count > 0 and len(raw) == _STL_HEADER + 4 + count * _STL_RECORD:
            out: list[tuple[float, float, float]] = []
            for record in struct.iter_unpack("<12fH", raw[_STL_HEADER + 4 :]):
                out += [(record[i], record[i + 1], record[i + 2]) for i in (3, 6, 9)]
            return out
    if not raw.lstrip().startswith(b"solid"):
        raise ValueError("neither a binary STL (80-byte header, triangle count, 50 bytes a triangle) nor ASCII STL")
    out = []
    for line in raw.decode("ascii", errors="replace").splitlines():
        words = line.split()
        if words[:1] == ["vertex"]:
            out.append(_xyz(words[1:], "vertex"))
    if not out:
        raise ValueError("an ASCII STL without vertices")
    return out


def _obj_vertices(raw: bytes) -> list[tuple[float, float, float]]:
    out: list[tuple[float, float, float]] = []
    faces = 0
    for number, line in enumerate(raw.decode("utf-8", errors="replace").splitlines(), start=1):
        words = line.split()
        if words[:1] == ["v"]:
            try:
                out.append(_xyz(words[1:4], "vertex"))
            except ValueError as exc:
                raise ValueError(f"line {number}: {exc}") from None
        elif words[:1] == ["f"]:
            faces += 1
    if not out or faces == 0:
        raise ValueError(f"{len(out)} vertices (`v x y z` lines) and {faces} faces (`f` lines)")
    return out


def _xyz(words: list[str], what: str) -> tuple[float, float, float]:
    if len(words) < 3:
        raise ValueError(f"a {what} needs 3 coordinates")
    try:
        x, y, z = (float(w) for w in words[:3])
    except ValueError:
        raise ValueError(f"a {what} with a coordinate that is not a number: {' '.join(words[:3])}") from None
    return x, y, z


def _extent_problem(vertices: list[tuple[float, float, float]]) -> str | None:
    if not all(math.isfinite(c) for v in vertices for c in v):
        return "the mesh has vertices that are not finite numbers"
    if len(vertices) < 4:
        return f"the mesh has {len(vertices)} vertices; a solid needs at least 4"
    spans = [max(v[i] for v in vertices) - min(v[i] for v in vertices) for i in range(3)]
    if min(spans) <= 0.0:
        return "the mesh is flat (no extent along one axis): a mesh object needs a volume"
    return None
