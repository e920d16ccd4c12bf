"""manipctl's on-disk cache of derived data (mesh hulls, fitted spheres): results of slow, deterministic
computations, keyed by a hash of everything they depend on, so a stale entry is never read.

The cache only saves time: every entry can be recomputed, and a cache that cannot be written is skipped.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path


def cache_dir() -> Path:
    """`$MANIPCTL_CACHE_DIR`, else `$XDG_CACHE_HOME/manipctl`, else `~/.cache/manipctl`."""
    explicit = os.environ.get("MANIPCTL_CACHE_DIR")
    if explicit:
        return Path(explicit).expanduser()
    xdg = os.environ.get("XDG_CACHE_HOME")
    return (Path(xdg).expanduser() if xdg else Path.home() / ".cache") / "manipctl"


def write_atomic(path: Path, data: bytes) -> None:
    """Write `data` to `path` so that readers (other processes too) see either nothing or the whole file."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


__all__ = ["cache_dir", "write_atomic"]
