"""Finding robot files: robot names under `robots/`, `package://` URIs, example-robot-data."""

from __future__ import annotations

import site
import sys
from functools import lru_cache
from pathlib import Path

PACKAGE_PREFIX = "package://"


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


def resolve_uri(uri: str, relative_to: Path) -> Path:
    """A `package://` URI or a path (relative to `relative_to`) as an absolute path; may not exist."""
    if uri.startswith(PACKAGE_PREFIX):
        rest = uri[len(PACKAGE_PREFIX) :]
        for share in share_dirs():
            candidate = share / rest
            if candidate.exists():
                return candidate
        base = share_dirs()[0] if share_dirs() else Path("/nonexistent")
        return base / rest
    path = Path(uri).expanduser()
    return path if path.is_absolute() else (relative_to / path).resolve()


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
