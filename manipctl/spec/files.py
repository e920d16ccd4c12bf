"""Reading the files a user names, safely: regular files only, never more than a limit, never blocking.

Every loader (task, world, robot.yaml, URDF, SRDF, meshes, MoveIt scenes, the log's attachments) reads through
`read_regular`. A path the file system cannot serve (a name too long, an embedded NUL, a symlink loop, a
directory, a FIFO or a device) raises `UnreadableFile` with a message saying what it is, which the loaders turn
into a diagnostic at the key that named the path.
"""

from __future__ import annotations

import errno
import os
import stat
from pathlib import Path

__all__ = ["MAX_NAME_BYTES", "MAX_PATH_BYTES", "UnreadableFile", "path_problem", "read_regular", "regular_file_problem"]

MAX_NAME_BYTES = 255
"""Longest file name component (NAME_MAX on Linux and macOS) [bytes]."""
MAX_PATH_BYTES = 4095
"""Longest path (PATH_MAX - 1 on Linux) [bytes]."""


class UnreadableFile(Exception):
    """A path that names no readable regular file; `reason` says why, for a diagnostic."""

    def __init__(self, path: Path | str, reason: str) -> None:
        self.path = str(path)
        self.reason = reason
        super().__init__(f"{self.path}: {reason}")


def path_problem(path: Path | str) -> str | None:
    """Why `path` cannot be a file name at all (NUL, over-long names), or None."""
    text = str(path)
    if text == "":
        return "the path is empty"
    if "\x00" in text:
        return "the path contains a NUL character"
    try:
        raw = os.fsencode(text)
    except UnicodeError:
        return "the path is not encodable on this file system"
    if len(raw) > MAX_PATH_BYTES:
        return f"the path is longer than {MAX_PATH_BYTES} bytes"
    longest = max((len(part) for part in raw.split(b"/")), default=0)
    if longest > MAX_NAME_BYTES:
        return f"a file name in the path is longer than {MAX_NAME_BYTES} bytes"
    return None


def _stat_problem(exc: OSError) -> str:
    if exc.errno == errno.ENOENT:
        return "file not found"
    if exc.errno == errno.ELOOP:
        return "symbolic link loop (too many levels of symbolic links)"
    if exc.errno == errno.ENAMETOOLONG:
        return f"a file name in the path is longer than {MAX_NAME_BYTES} bytes"
    if exc.errno == errno.ENOTDIR:
        return "file not found (a directory in the path is a file)"
    if exc.errno in (errno.EACCES, errno.EPERM):
        return "permission denied"
    return exc.strerror or f"cannot read (errno {exc.errno})"


def _mode_problem(mode: int) -> str | None:
    if stat.S_ISREG(mode):
        return None
    if stat.S_ISDIR(mode):
        return "is a directory, expected a file"
    if stat.S_ISFIFO(mode):
        return "is a FIFO (named pipe), expected a regular file"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "is a device, expected a regular file"
    if stat.S_ISSOCK(mode):
        return "is a socket, expected a regular file"
    return "is not a regular file"


def regular_file_problem(path: Path | str) -> str | None:
    """Why `path` is not an existing regular file (following symlinks), or None. Never opens the file."""
    problem = path_problem(path)
    if problem is not None:
        return problem
    try:
        st = os.stat(path)
    except OSError as exc:
        return _stat_problem(exc)
    except ValueError:
        return "the path contains a NUL character"
    return _mode_problem(st.st_mode)


def read_regular(path: Path | str, limit: int) -> bytes:
    """The bytes of the regular file `path`: at most `limit` bytes, else UnreadableFile.

    The file type is checked before opening (a FIFO would block `open`) and again on the open descriptor
    (opened non-blocking, in case the path changed in between); at most `limit + 1` bytes are read whatever the
    size the file system reports (a /proc file says 0).
    """
    problem = regular_file_problem(path)
    if problem is not None:
        raise UnreadableFile(path, problem)
    try:
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK | getattr(os, "O_CLOEXEC", 0))
    except OSError as exc:
        raise UnreadableFile(path, _stat_problem(exc)) from None
    try:
        problem = _mode_problem(os.fstat(fd).st_mode)
        if problem is not None:
            raise UnreadableFile(path, problem)
        chunks: list[bytes] = []
        left = limit + 1
        while left > 0:
            chunk = os.read(fd, min(left, 1 << 20))
            if not chunk:
                break
            chunks.append(chunk)
            left -= len(chunk)
    except OSError as exc:
        raise UnreadableFile(path, _stat_problem(exc)) from None
    finally:
        os.close(fd)
    data = b"".join(chunks)
    if len(data) > limit:
        raise UnreadableFile(path, f"file is larger than {_size(limit)}")
    return data


def _size(n: int) -> str:
    if n >= 1 << 10 and n % (1 << 10) == 0:
        return f"{n >> 10} KiB"
    return f"{n} bytes"
