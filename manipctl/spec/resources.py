"""Finding robot files: robot names under `robots/`, `package://` URIs, example-robot-data.

`package://NAME/rest` is looked up in package roots, in order: a robot's `package_paths`, then
`MANIPCTL_PACKAGE_PATH`, `ROS_PACKAGE_PATH`, `AMENT_PREFIX_PATH` (each `share/NAME` of a prefix), then
example-robot-data's share directories. In a root, NAME is the root itself (when its name or its
`package.xml` says NAME), `root/NAME`, `root/share/NAME`, or a directory just below the root whose
`package.xml` names NAME (a source checkout, where directory and package names differ).
"""

from __future__ import annotations

import os
import re
import site
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from functools import lru_cache
from pathlib import Path

PACKAGE_PREFIX = "package://"
PACKAGE_PATH_ENV = ("MANIPCTL_PACKAGE_PATH", "ROS_PACKAGE_PATH")
"""Environment variables that list package roots (os.pathsep-separated), in lookup order."""


@lru_cache(maxsize=1)
def share_dirs() -> tuple[Path, ...]:
    """Directories that `package://NAME/...` URIs resolve against (example-robot-data's cmeel prefix)."""
    roots: list[Path] = []
    candidates = [*site.getsitepackages(), site.getusersitepackages(), *sys.path]
    for base in candidates:
        share = Path(base) / "cmeel.prefix" / "share"
        if share.is_dir() and share not in roots:
            roots.append(share)
    return tuple(roots)


def package_roots(
    package_paths: Sequence[Path] = (), environ: Mapping[str, str] | None = None
) -> tuple[Path, ...]:
    """The package roots to search, in order (see the module docstring); duplicates dropped."""
    env = os.environ if environ is None else environ
    roots: list[Path] = [*package_paths]
    for var in PACKAGE_PATH_ENV:
        roots += [Path(p).expanduser() for p in env.get(var, "").split(os.pathsep) if p]
    roots += [Path(p).expanduser() / "share" for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    roots += share_dirs()
    out: list[Path] = []
    for r in roots:
        if r not in out:
            out.append(r)
    return tuple(out)


_NAME_TAG = re.compile(r"<name>\s*([^<\s]+)\s*</name>")


def _package_name(directory: Path) -> str | None:
    """The `<name>` of a directory's package.xml, if it has one that can be read."""
    try:
        with (directory / "package.xml").open("rb") as f:
            head = f.read(65536).decode("utf-8", "replace")
    except OSError:
        return None
    match = _NAME_TAG.search(head)
    return match.group(1) if match else None


def find_package(name: str, roots: Sequence[Path]) -> Path | None:
    """The directory of package `name` in the first root that has it; None when none does."""
    for root in roots:
        if not root.is_dir():
            continue
        if root.name == name or _package_name(root) == name:
            return root
        for candidate in (root / name, root / "share" / name):
            if candidate.is_dir():
                return candidate
        try:
            children = sorted(p for p in root.iterdir() if p.is_dir())
        except OSError:
            continue
        for child in children[:1000]:
            if _package_name(child) == name:
                return child
    return None


@dataclass(frozen=True, slots=True)
class UnresolvedUri:
    """A `package://` URI whose package no root holds (or whose file the package lacks)."""

    uri: str
    package: str
    roots: tuple[Path, ...]
    package_dir: Path | None
    """The package's directory when it was found (then the file is what is missing)."""

    def describe(self) -> str:
        if self.package_dir is not None:
            return f"{self.uri}: no such file in package '{self.package}' ({self.package_dir})"
        searched = ", ".join(str(r) for r in self.roots) or "(none)"
        return (
            f"{self.uri}: package '{self.package}' not found; searched: {searched}. Add its directory (or the "
            "directory holding it) to robot.yaml `package_paths` or to MANIPCTL_PACKAGE_PATH"
        )


def locate(uri: str, relative_to: Path, roots: Sequence[Path] | None = None) -> Path | UnresolvedUri:
    """A `package://` URI (through `roots`, default `package_roots()`) or a path (relative to
    `relative_to`) as an absolute path, or why a package URI does not resolve. A plain path may not exist."""
    if uri.startswith("file://"):
        uri = uri[len("file://") :]
    if not uri.startswith(PACKAGE_PREFIX):
        path = Path(uri).expanduser()
        return path if path.is_absolute() else (relative_to / path).resolve()
    rest = uri[len(PACKAGE_PREFIX) :]
    package, _, inner = rest.partition("/")
    searched = tuple(roots) if roots is not None else package_roots()
    found = find_package(package, searched)
    if found is not None and (found / inner).exists():
        return found / inner
    # example-robot-data's URIs name a directory of its share tree that is not a package of its own
    for share in share_dirs():
        if (share / rest).exists():
            return share / rest
    return UnresolvedUri(uri, package, searched, found)


def resolve_uri(uri: str, relative_to: Path, roots: Sequence[Path] | None = None) -> Path:
    """A `package://` URI or a path (relative to `relative_to`) as an absolute path; may not exist."""
    where = locate(uri, relative_to, roots)
    if isinstance(where, Path):
        return where
    rest = uri[len(PACKAGE_PREFIX) :]
    if where.package_dir is not None:
        return where.package_dir / rest.partition("/")[2]
    base = share_dirs()[0] if share_dirs() else Path("/nonexistent")
    return base / rest


def project_root() -> Path:
    """The directory holding `robots/`, `worlds/` and `tasks/`: the working directory or the repository."""
    cwd = Path.cwd()
    if (cwd / "robots").is_dir():
        return cwd
    repo = Path(__file__).resolve().parents[2]
    return repo if (repo / "robots").is_dir() else cwd


def robots_dir() -> Path:
    return project_root() / "robots"


def worlds_dir() -> Path:
    return project_root() / "worlds"


def available_robots() -> list[str]:
    root = robots_dir()
    if not root.is_dir():
        return []
    return sorted(p.parent.name for p in root.glob("*/robot.yaml"))


def available_worlds() -> list[str]:
    root = worlds_dir()
    if not root.is_dir():
        return []
    return sorted(p.stem for p in root.glob("*.yaml"))
