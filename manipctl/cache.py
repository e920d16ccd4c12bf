"""manipctl's on-disk cache of derived data (mesh hulls, fitted spheres): results of slow, deterministic
computations, keyed by a hash of everything they depend on, so a stale entry is never read.

The cache only saves time: every entry can be recomputed, and a cache that cannot be written is skipped.
"""

from __future__ import annotations

import hashlib
import os
import tempfile
from functools import lru_cache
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


def cache_key(data: bytes, source: str) -> str:
    """A key for what `data` derives to by the code in the file `source` (a module's `__file__`): a change
    of the input or of that code gives a new key, so an entry is never read by code that would make it
    differently."""
    return hashlib.sha256(data + _source_digest(source)).hexdigest()[:32]


@lru_cache(maxsize=16)
def _source_digest(source: str) -> bytes:
    return hashlib.sha256(Path(source).read_bytes()).digest()


__all__ = ["cache_dir", "cache_key", "write_atomic"]
