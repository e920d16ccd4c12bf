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

import os
import signal
import threading
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from importlib.metadata import PackageNotFoundError, version
from pathlib import Path
from types import FrameType
from typing import IO, Any, cast

from mcap.writer import CompressionType, Writer

from manipctl.record.schemas import CHANNELS, PROFILE, encode, schema_bytes
from manipctl.spec.diagnostics import printable

CHUNK_SIZE = 64 * 1024
"""Uncompressed bytes after which a chunk is closed [B] (about 0.5 s of simulated time of the Panda)."""

_Handler = Callable[[int, FrameType | None], Any] | int | signal.Handlers | None


def package_version(name: str) -> str:
    """Installed version of a distribution, or `unknown`."""
    try:
        return version(name)
    except PackageNotFoundError:
        return "unknown"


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
        self._seq = 0
        self.finished = False
        self.bytes_written = 0
        with self.guard.hold():
            self._writer.start(profile=PROFILE,
                               library=f"manipctl/{package_version('manipctl')} mcap-python/{package_version('mcap')}")
            for topic, schema in CHANNELS:
                sid = self._writer.register_schema(str(schema["title"]), "jsonschema", schema_bytes(schema))
                self._channels[topic] = self._writer.register_channel(topic, "json", sid)
            self._writer.flush()  # type: ignore[no-untyped-call]

    def message(self, topic: str, log_time_ns: int, payload: object) -> None:
        """Add a message (a JSON-able object) to `topic` at simulated time `log_time_ns` [ns]."""
        data = encode(payload)
        with self.guard.hold():
            self._writer.add_message(self._channels[topic], log_time_ns, data, log_time_ns, sequence=self._seq)
        self._seq += 1

    def metadata(self, name: str, data: dict[str, str]) -> None:
        with self.guard.hold():
            # file names may hold bytes that are not UTF-8 (surrogate escapes): MCAP strings must be UTF-8
            self._writer.add_metadata(printable(name), {printable(k): printable(v) for k, v in data.items()})

    def attachment(self, name: str, media_type: str, data: bytes) -> None:
        """Attachments carry no wall-clock time (create and log time 0) so that logs compare byte for byte."""
        with self.guard.hold():
            self._writer.add_attachment(0, 0, printable(name), media_type, data)

    def flush(self) -> None:
        """Close the open chunk and hand it to the OS (a SIGKILL after this loses nothing written so far)."""
        with self.guard.hold():
            self._writer.flush()  # type: ignore[no-untyped-call]

    def finish(self) -> Path:
        """Write the summary and footer, close, rename `<path>.part` to `<path>`; idempotent."""
        if self.finished:
            return self.path
        with self.guard.hold():
            self._writer.finish()  # type: ignore[no-untyped-call]
            self.bytes_written = self._file.tell()
            self._file.close(sync=True)
            os.replace(self.part, self.path)
            self.finished = True
        return self.path


__all__ = ["CHUNK_SIZE", "LogWriter", "SignalGuard", "package_version"]
