"""Crash-safe MCAP writing: `<log>.part` until the log is finished, small chunks, flushed per step.

What survives what (measured in tests/test_record.py):
- normal end, a failed step, an exception, SIGTERM, SIGINT: `finish()` runs (from `finally`), the footer and
  summary are written and `<log>.part` is renamed to `<log>`;
- SIGKILL: `<log>.part` stays, holding everything up to the last finished chunk; chunks close when they reach
  `CHUNK_SIZE` bytes and at every step start and end, and every chunk goes to the OS as it closes (the file is
  unbuffered on our side), so the loss is at most the open chunk.

A signal that arrives while a record is being written is held back until the record is complete (the
`SignalGuard`), so an interrupted run never leaves a half-written record before its footer.
"""

from __future__ import annotations

import errno
import os
import signal
import stat
import threading
from collections.abc import Callable, Iterator, Sequence
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import FrameType
from typing import IO, Any, cast

from mcap.writer import CompressionType, Writer

from manipctl.errors import UserError
from manipctl.record.schemas import CHANNELS, PERCEPTION_TOPICS, PROFILE, encode, schema_bytes
from manipctl.spec.diagnostics import printable
from manipctl.spec.files import path_problem

CHUNK_SIZE = 64 * 1024
"""Uncompressed bytes after which a chunk is closed [B] (about 0.5 s of simulated time of the Panda)."""

MCAP_MAGIC = b"\x89MCAP0\r\n"

_Handler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None


def package_version(name: str) -> str:
    """Installed version of a distribution, or `unknown`."""
    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"


class LogWriteError(UserError):
    """The log could not be written (a full disk, a file size limit): what was written stays in `<log>.part`."""


def is_mcap_file(path: Path) -> bool:
    """Whether `path` is a regular file that starts with the MCAP magic (a previous log, finished or not)."""
    try:
        if not stat.S_ISREG(os.stat(path).st_mode):
            return False
        fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    except (OSError, ValueError):
        return False
    try:
        return os.read(fd, len(MCAP_MAGIC)) == MCAP_MAGIC
    except OSError:
        return False
    finally:
        os.close(fd)


def _kind(mode: int) -> str:
    if stat.S_ISDIR(mode):
        return "a directory"
    if stat.S_ISCHR(mode) or stat.S_ISBLK(mode):
        return "a device"
    if stat.S_ISFIFO(mode):
        return "a FIFO"
    return "not a regular file"


def log_target_problem(path: Path, *, protect: Sequence[Path] = ()) -> str | None:
    """Why a log must not be written to `path` (through `<path>.part`), or None.

    A log goes to a new file or replaces a previous manipctl log (a file starting with the MCAP magic); a
    device, a directory, a FIFO, any other file (the task file itself, say) is never clobbered.
    """
    problem = path_problem(path)
    if problem is not None:
        return problem
    if path.name in ("", ".", ".."):
        return "names a directory, not a file: name a file such as run.mcap"
    part = path.with_name(path.name + ".part")
    for target in (path, part):
        try:
            st = os.lstat(target)
        except FileNotFoundError:
            continue
        except OSError as exc:
            return f"{printable(str(target))}: {exc.strerror}"
        if stat.S_ISLNK(st.st_mode):
            try:
                st = os.stat(target)
            except OSError:
                return f"{printable(str(target))} is a dangling or looping symbolic link: name a new file"
        if not stat.S_ISREG(st.st_mode):
            return f"{printable(str(target))} is {_kind(st.st_mode)}: name a new file or a previous log"
        for other in protect:
            try:
                if os.path.samefile(target, other):
                    return f"{printable(str(target))} is the task file: name another file"
            except OSError:
                pass
        if not is_mcap_file(target):
            return f"{printable(str(target))} exists and is not a manipctl log: refusing to overwrite it"
    parent = path.absolute().parent
    while not os.path.lexists(parent) and parent != parent.parent:  # the writer creates missing directories
        parent = parent.parent
    try:
        st = os.stat(parent)
    except OSError as exc:
        return f"{printable(str(parent))}: {exc.strerror}"
    if not stat.S_ISDIR(st.st_mode):
        return f"{printable(str(parent))} is not a directory"
    if not os.access(parent, os.W_OK | os.X_OK):
        return f"the directory {printable(str(parent))} is not writable"
    return None


class _RawFile:
    """The file as the MCAP writer's stream, without a user-space buffer: each write reaches the OS at once."""

    def __init__(self, path: Path) -> None:
        self._fd = os.open(path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o644)
        self._pos = 0

    def write(self, data: bytes | bytearray | memoryview) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self._fd, view)
            view = view[n:]
            self._pos += n
        return len(data)

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        """Nothing is buffered here."""

    def close(self, *, sync: bool) -> None:
        if self._fd >= 0:
            if sync:
                os.fsync(self._fd)
            os.close(self._fd)
            self._fd = -1


class SignalGuard:
    """Holds SIGTERM / SIGINT back while a log record is being written, then delivers them as before.

    The previous handlers stay in charge (the CLI's SIGTERM handler raises `Terminated`, SIGINT raises
    KeyboardInterrupt); a default SIGTERM disposition becomes `SystemExit(143)` so `finally` blocks still
    finish the log. Only the main thread can install handlers; elsewhere the guard does nothing.
    """

    SIGNALS = (signal.SIGTERM, signal.SIGINT)

    def __init__(self) -> None:
        self._depth = 0
        self._pending: int | None = None
        self._previous: dict[int, _Handler] = {}
        self._installed = False

    def install(self) -> None:
        if self._installed or threading.current_thread() is not threading.main_thread():
            return
        for sig in self.SIGNALS:
            self._previous[sig] = signal.getsignal(sig)
            signal.signal(sig, self._handle)
        self._installed = True

    def uninstall(self) -> None:
        if not self._installed:
            return
        for sig, handler in self._previous.items():
            signal.signal(sig, handler if handler is not None else signal.SIG_DFL)
        self._installed = False

    def _handle(self, signum: int, frame: FrameType | None) -> None:
        if self._depth > 0:
            if self._pending is None:
                self._pending = signum
            return
        self._deliver(signum, frame)

    def _deliver(self, signum: int, frame: FrameType | None) -> None:
        previous = self._previous.get(signum)
        if callable(previous):
            previous(signum, frame)
        elif previous == signal.SIG_IGN:
            return
        elif signum == signal.SIGINT:
            raise KeyboardInterrupt
        else:
            raise SystemExit(128 + signum)

    @contextmanager
    def hold(self) -> Iterator[None]:
        """A critical section: signals wait until it ends."""
        self._depth += 1
        try:
            yield
        finally:
            self._depth -= 1
            if self._depth == 0 and self._pending is not None:
                signum, self._pending = self._pending, None
                self._deliver(signum, None)


class LogWriter:
    """One MCAP log being written. Messages go to the topics of `schemas.CHANNELS` as JSON.

    path: the final log path; the file is written as `<path>.part` and renamed by `finish()`.
    """

    def __init__(self, path: Path, *, chunk_size: int = CHUNK_SIZE, guard: SignalGuard | None = None) -> None:
        self.path = Path(path)
        self.part = self.path.with_name(self.path.name + ".part")
        self.guard = guard or SignalGuard()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = _RawFile(self.part)
        self._writer = Writer(cast(IO[Any], self._file), chunk_size=chunk_size, compression=CompressionType.ZSTD,
                              enable_data_crcs=True)
        self._channels: dict[str, int] = {}
        self._schema_ids: dict[str, int] = {}
        self._seq = 0
        self.finished = False
        self.bytes_written = 0
        self.broken: str | None = None
        """Why the log stopped being written (the first OSError), or None."""
        with self.guard.hold():
            self._writer.start(profile=PROFILE,
                               library=f"manipctl/{package_version('manipctl')} mcap-python/{package_version('mcap')}")
            self._register([(t, schema) for t, schema in CHANNELS if t not in PERCEPTION_TOPICS])
            self._writer.flush()  # type: ignore[no-untyped-call]

    def _register(self, channels: list[tuple[str, dict[str, Any]]]) -> None:
        for topic, schema in channels:
            title = str(schema["title"])
            if title not in self._schema_ids:  # channels of one schema (the images, the scene updates) share it
                self._schema_ids[title] = self._writer.register_schema(title, "jsonschema", schema_bytes(schema))
            self._channels[topic] = self._writer.register_channel(topic, "json", self._schema_ids[title])

    def _write(self, fn: Callable[[], object]) -> None:
        """Run one write of the MCAP writer; the first OSError (a full disk, `ulimit -f`) breaks the log for good.

        A broken log writes nothing more: what reached the file stays in `<path>.part`, readable by replay.
        """
        if self.broken is not None:
            return
        try:
            with self.guard.hold():
                fn()
        except OSError as exc:
            self.broken = exc.strerror or errno.errorcode.get(exc.errno or 0, str(exc))
            self.bytes_written = self._file.tell()
            self._file.close(sync=False)
            raise LogWriteError(
                f"cannot write the log ({self.broken}): the run was stopped; the {self.bytes_written} bytes written "
                f"so far are in {printable(str(self.part))} (manipctl replay {printable(str(self.part))})"
            ) from None

    def message(self, topic: str, log_time_ns: int, payload: object) -> None:
        """Add a message (a JSON-able object) to `topic` at simulated time `log_time_ns` [ns].

        The perception channels are registered together, in `CHANNELS` order, before their first message, so a
        run without a detection or a pick carries none of their schemas and the channel ids stay in that order."""
        data = encode(payload)
        seq = self._seq
        if topic not in self._channels and topic in PERCEPTION_TOPICS:
            self._write(lambda: self._register([(t, schema) for t, schema in CHANNELS if t in PERCEPTION_TOPICS]))
        self._write(lambda: self._writer.add_message(self._channels[topic], log_time_ns, data, log_time_ns,
                                                     sequence=seq))
        self._seq += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        # file names may hold bytes that are not UTF-8 (surrogate escapes): MCAP strings must be UTF-8
        clean = {printable(k): printable(v) for k, v in data.items()}
        self._write(lambda: self._writer.add_metadata(printable(name), clean))

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        """Attachments carry no wall-clock time (create and log time 0) so that logs compare byte for byte."""
        self._write(lambda: self._writer.add_attachment(0, 0, printable(name), media_type, data))

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (a SIGKILL after this loses nothing written so far)."""
        self._write(lambda: self._writer.flush())  # type: ignore[no-untyped-call]

    def finish(self) -> Path:
        """Write the summary and footer, close, rename `<path>.part` to `<path>`; idempotent.

        A broken log stays `<path>.part` (returned). The rename replaces nothing but a previous log: if something
        else appeared at `<path>` during the run, the log stays `<path>.part` and LogWriteError says so.
        """
        if self.finished:
            return self.path
        if self.broken is not None:
            return self.part
        self._write(lambda: self._writer.finish())  # type: ignore[no-untyped-call]
        with self.guard.hold():
            self.bytes_written = self._file.tell()
            self._file.close(sync=True)
            if os.path.lexists(self.path) and not is_mcap_file(self.path):
                self.broken = "target replaced"
                raise LogWriteError(
                    f"{printable(str(self.path))} appeared during the run and is not a manipctl log: the log was "
                    f"left at {printable(str(self.part))}"
                )
            os.replace(self.part, self.path)
            self.finished = True
        return self.path


__all__ = [
    "CHUNK_SIZE",
    "MCAP_MAGIC",
    "LogWriteError",
    "LogWriter",
    "SignalGuard",
    "is_mcap_file",
    "log_target_problem",
    "package_version",
]
