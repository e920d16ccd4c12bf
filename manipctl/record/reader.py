"""Reading a run log, including damaged ones: whatever is intact, and a list of what is not.

The reader walks the file record by record (MCAP framing: opcode, length, body) instead of trusting the
summary at the end, so a log cut off by SIGKILL, a truncated copy or a file with flipped bits still yields
every intact record. Every CRC the file carries is checked: chunk CRCs (a damaged chunk is skipped and
reading goes on after it), attachment CRCs, the data-section CRC and the summary CRC. A length field that
points past the end of the file ends the reading there (a cut), unless the file's footer and summary are intact:
then reading goes on at the next record their chunk, attachment and metadata indexes list (a damaged length).

Raises `LogError` for a file that is not MCAP, or MCAP but not a manipctl log; anything else is reported as
`RunLog.damage`, never as an exception.
"""

from __future__ import annotations

import json
import mmap
import os
import struct
import zlib
from collections.abc import Collection, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from manipctl.record.schemas import CHANNELS, METADATA_RUN, PROFILE
from manipctl.spec.diagnostics import printable
from manipctl.spec.files import regular_file_problem

Buffer = bytes | mmap.mmap

MAGIC = b"\x89MCAP0\r\n"
_MAX_UNCOMPRESSED = 1 << 30
"""Refuse to decompress chunks claiming more than this [B] (a flipped size field)."""

OP_HEADER, OP_FOOTER, OP_SCHEMA, OP_CHANNEL, OP_MESSAGE, OP_CHUNK = 0x01, 0x02, 0x03, 0x04, 0x05, 0x06
OP_CHUNK_INDEX, OP_ATTACHMENT, OP_ATTACHMENT_INDEX, OP_METADATA, OP_METADATA_INDEX, OP_DATA_END = (
    0x08, 0x09, 0x0A, 0x0C, 0x0D, 0x0F)


class LogError(Exception):
    """The file cannot be read as a manipctl log at all (exit code 2)."""


@dataclass(frozen=True)
class LogMessage:
    topic: str
    log_time: int
    """Simulated time [ns]."""
    data: dict[str, Any]


@dataclass(frozen=True)
class Damage:
    """One problem found in the file."""

    offset: int
    """Byte offset of the record concerned."""
    message: str


@dataclass
class RunLog:
    """What a log holds (the intact part of it)."""

    path: Path
    size: int
    profile: str = ""
    library: str = ""
    metadata: dict[str, dict[str, str]] = field(default_factory=dict)
    attachments: dict[str, bytes] = field(default_factory=dict)
    messages: dict[str, list[LogMessage]] = field(default_factory=dict)
    damage: list[Damage] = field(default_factory=list)
    complete: bool = False
    """The footer and closing magic were read (the writer finished the file)."""

    @property
    def intact(self) -> bool:
        """Complete and nothing damaged."""
        return self.complete and not self.damage

    @property
    def info(self) -> dict[str, str]:
        """The run metadata (versions, command line, seed, task); empty if it was lost."""
        return self.metadata.get(METADATA_RUN, {})

    def topic(self, name: str) -> list[LogMessage]:
        return self.messages.get(name, [])

    def warnings(self) -> list[str]:
        out = [f"offset {d.offset}: {d.message}" for d in self.damage]
        if not self.complete and not any("footer" in d.message for d in self.damage):
            out.append("the log has no footer: the run was killed or the file was cut; showing what is intact")
        return out


class _Cut(Exception):
    """The data ends inside a record."""


def _u32(b: Buffer, o: int) -> int:
    return int(struct.unpack_from("<I", b, o)[0])


def _u64(b: Buffer, o: int) -> int:
    return int(struct.unpack_from("<Q", b, o)[0])


class _Body:
    """A cursor over a record body; reading past its end raises _Cut."""

    def __init__(self, data: bytes) -> None:
        self.data = data
        self.pos = 0

    def take(self, n: int) -> bytes:
        if n < 0 or self.pos + n > len(self.data):
            raise _Cut
        out = self.data[self.pos:self.pos + n]
        self.pos += n
        return out

    def u16(self) -> int:
        return int(struct.unpack("<H", self.take(2))[0])

    def u32(self) -> int:
        return int(struct.unpack("<I", self.take(4))[0])

    def u64(self) -> int:
        return int(struct.unpack("<Q", self.take(8))[0])

    def string(self) -> str:
        return self.take(self.u32()).decode("utf-8")

    def string_map(self) -> dict[str, str]:
        size = self.u32()
        end = self.pos + size
        out: dict[str, str] = {}
        while self.pos < end:
            key = self.string()
            out[key] = self.string()
        if self.pos != end:
            raise _Cut
        return out


def _records(data: Buffer, start: int, end: int) -> Iterator[tuple[int, int, bytes]]:
    """(offset, opcode, body) of each record in data[start:end]; raises _Cut at a record that does not fit."""
    pos = start
    while pos < end:
        if end - pos < 9:
            raise _Cut(pos)
        opcode = data[pos]
        length = _u64(data, pos + 1)
        if length > end - pos - 9:
            raise _Cut(pos)
        yield pos, opcode, data[pos + 9:pos + 9 + length]
        pos += 9 + length


class _Parser:
    def __init__(self, log: RunLog, keep: Collection[str] | None = None) -> None:
        self.log = log
        self.channels: dict[int, str] = {}
        self.known = {i + 1: topic for i, (topic, _) in enumerate(CHANNELS)}
        self.keep = None if keep is None else frozenset(keep)
        self.latest: dict[str, tuple[int, int, bytes]] = {}
        """Topics outside `keep`: (offset, log time, undecoded JSON) of their last message only."""

    def finish(self) -> None:
        """Decode the last message of each topic that was not kept whole."""
        for topic, (offset, log_time, raw) in self.latest.items():
            self.decode(offset, topic, log_time, raw)
        self.latest.clear()

    def decode(self, offset: int, topic: str, log_time: int, raw: bytes) -> None:
        try:
            data = json.loads(raw)
        except (UnicodeDecodeError, ValueError):
            self.damage(offset, f"message on {topic} is not valid JSON: skipped")
            return
        if not isinstance(data, dict):
            self.damage(offset, f"message on {topic} is not a JSON object: skipped")
            return
        self.log.messages.setdefault(topic, []).append(LogMessage(topic, log_time, data))

    def damage(self, offset: int, message: str) -> None:
        self.log.damage.append(Damage(offset, message))

    def channel(self, body: bytes) -> None:
        b = _Body(body)
        cid = b.u16()
        b.u16()  # schema id
        topic = b.string()
        self.channels[cid] = topic

    def message(self, offset: int, body: bytes) -> None:
        if len(body) < 22:
            raise _Cut
        cid = struct.unpack_from("<H", body, 0)[0]
        log_time = _u64(body, 6)
        topic = self.channels.get(cid)
        if topic is None and self.log.profile == PROFILE:
            # a manipctl log registers its channels in a fixed order: a lost channel record is not fatal
            topic = self.known.get(cid)
        if topic is None:
            self.damage(offset, f"message on unknown channel {cid} skipped")
            return
        if self.keep is not None and topic not in self.keep:
            self.latest[topic] = (offset, log_time, bytes(body[22:]))
            return
        self.decode(offset, topic, log_time, bytes(body[22:]))

    def chunk(self, offset: int, body: bytes) -> None:
        b = _Body(body)
        b.u64()
        b.u64()  # message start / end time
        size = b.u64()
        crc = b.u32()
        compression = b.string()
        payload = b.take(b.u64())
        if size > _MAX_UNCOMPRESSED:
            self.damage(offset, f"chunk claims {size} bytes uncompressed: skipped")
            return
        try:
            if compression == "zstd":
                import zstandard

                raw = zstandard.ZstdDecompressor().decompress(payload, max_output_size=size)
            elif compression == "lz4":
                import lz4.frame  # type: ignore[import-untyped]

                raw = lz4.frame.decompress(payload)
            elif compression == "":
                raw = payload
            else:
                self.damage(offset, f"chunk with unknown compression '{compression[:20]}': skipped")
                return
        except Exception as exc:  # zstd / lz4 errors have no common base class
            self.damage(offset, f"chunk does not decompress ({type(exc).__name__}): its messages are lost")
            return
        if len(raw) != size:
            self.damage(offset, "chunk size does not match: its messages are lost")
            return
        if crc != 0 and zlib.crc32(raw) != crc:
            self.damage(offset, "chunk CRC mismatch: its messages are lost")
            return
        try:
            for _, opcode, inner in _records(raw, 0, len(raw)):
                self.record(offset, opcode, inner, inside_chunk=True)
        except (_Cut, struct.error, UnicodeDecodeError):
            self.damage(offset, "chunk content is malformed after its CRC matched: rest of the chunk skipped")

    def attachment(self, offset: int, body: bytes) -> None:
        if len(body) < 4:
            raise _Cut
        crc = _u32(body, len(body) - 4)
        if crc != 0 and zlib.crc32(memoryview(body)[:-4]) != crc:
            self.damage(offset, "attachment CRC mismatch: attachment skipped")
            return
        b = _Body(body)
        b.u64()
        b.u64()
        name = b.string()
        b.string()  # media type
        data = b.take(b.u64())
        self.log.attachments[name] = data

    def metadata(self, body: bytes) -> None:
        b = _Body(body)
        name = b.string()
        self.log.metadata[name] = b.string_map()

    def record(self, offset: int, opcode: int, body: bytes, *, inside_chunk: bool = False) -> None:
        if opcode == OP_SCHEMA:
            return
        if opcode == OP_CHANNEL:
            self.channel(body)
        elif opcode == OP_MESSAGE:
            self.message(offset, body)
        elif opcode == OP_CHUNK and not inside_chunk:
            self.chunk(offset, body)
        elif opcode == OP_ATTACHMENT and not inside_chunk:
            self.attachment(offset, body)
        elif opcode == OP_METADATA and not inside_chunk:
            self.metadata(body)


def _summary_offsets(data: Buffer) -> list[int]:
    """Record offsets that the summary's indexes list (chunks, attachments, metadata, the data end), sorted.

    Empty when the file has no intact footer or summary. They let reading go on after a record whose length
    field is damaged: the records after it are where the index says.
    """
    size = len(data)
    at = size - len(MAGIC) - 29
    if at < len(MAGIC) or data[size - len(MAGIC):] != MAGIC or data[at] != OP_FOOTER or _u64(data, at + 1) != 20:
        return []
    summary_start = _u64(data, at + 9)
    if not len(MAGIC) < summary_start <= at:
        return []
    offsets = {summary_start - 13}  # the DataEnd record (opcode, length, CRC) closes the data section
    try:
        for _, opcode, body in _records(data, summary_start, at):
            if opcode == OP_CHUNK_INDEX and len(body) >= 24:
                offset = _u64(body, 16)
            elif opcode in (OP_ATTACHMENT_INDEX, OP_METADATA_INDEX) and len(body) >= 8:
                offset = _u64(body, 0)
            else:
                continue
            if len(MAGIC) <= offset < summary_start:
                offsets.add(offset)
    except (_Cut, struct.error):
        pass
    return sorted(offsets)


def parse_log(data: Buffer, path: Path, *, keep: Collection[str] | None = None) -> RunLog:
    """Parse the bytes of a log (see the module docstring). Raises LogError.

    `keep`: topics whose every message is decoded; of the others only the last message is (what a summary
    needs: final poses and the time of the last record), so a summary of a long log stays small. None: all.
    """
    name = path.name
    if len(data) == 0:
        raise LogError(f"{name}: empty file, not an MCAP log")
    if len(data) < len(MAGIC) or data[:len(MAGIC)] != MAGIC:
        raise LogError(f"{name}: not an MCAP file (no MCAP magic at the start)")
    log = RunLog(path=path, size=len(data))
    parser = _Parser(log, keep)
    pos = len(MAGIC)
    header_seen = False
    data_end_seen = False
    summary_start = 0
    resume: list[int] | None = None
    done = False
    while not done:
        try:
            for offset, opcode, body in _records(data, pos, len(data)):
                pos = offset + 9 + len(body)
                if not header_seen:
                    if opcode != OP_HEADER:
                        raise LogError(f"{name}: not an MCAP file (the first record is not a header)")
                    b = _Body(body)
                    log.profile = b.string()
                    log.library = b.string()
                    header_seen = True
                    if log.profile != PROFILE and "manipctl" not in log.library:
                        # another writer's header (a flipped bit spoils only one of the two strings)
                        break
                    continue
                if opcode == OP_DATA_END:
                    data_end_seen = True
                    crc = _u32(body, 0) if len(body) >= 4 else 0
                    if crc != 0 and zlib.crc32(memoryview(data)[:offset]) != crc:
                        parser.damage(offset, "data section CRC mismatch: some record is damaged")
                    summary_start = pos
                    continue
                if opcode == OP_FOOTER:
                    _footer(parser, data, offset, body, summary_start if data_end_seen else offset)
                    end = offset + 9 + len(body)
                    if data[end:end + len(MAGIC)] == MAGIC and end + len(MAGIC) == len(data):
                        log.complete = True
                    else:
                        parser.damage(end, "no closing MCAP magic after the footer")
                    break
                if data_end_seen:
                    continue  # the summary section repeats what the data section had
                try:
                    parser.record(offset, opcode, body)
                except (_Cut, struct.error, UnicodeDecodeError):
                    parser.damage(offset, f"record (opcode 0x{opcode:02x}) is malformed: skipped")
            else:
                if header_seen:
                    parser.damage(len(data), f"the file ends after {len(data)} bytes without a footer "
                                             "(the run was killed or the file was cut)")
            done = True
        except _Cut as cut:
            at = int(cut.args[0]) if cut.args else pos
            if resume is None:
                resume = _summary_offsets(data) if header_seen else []
            after = next((o for o in resume if o > at), None)
            if after is None:
                parser.damage(at, f"record at offset {at} runs past the end of the file ({len(data)} bytes): "
                                  "the file was cut here or a length field is damaged")
                done = True
            else:
                parser.damage(at, f"record at offset {at} has a damaged length field: skipped to offset {after}, "
                                  "the next record the summary's index lists")
                pos = after
    parser.finish()
    if not header_seen:
        raise LogError(f"{name}: an MCAP file cut off inside its header ({len(data)} bytes): nothing to replay")
    if log.profile != PROFILE and METADATA_RUN not in log.metadata:
        raise LogError(f"{name}: an MCAP file, but not a manipctl log (profile '{log.profile}', "
                       f"library '{log.library}')")
    if METADATA_RUN not in log.metadata:
        parser.damage(0, "the run metadata record is missing or damaged")
    return log


def _footer(parser: _Parser, data: Buffer, offset: int, body: bytes, summary_start: int) -> None:
    if len(body) < 20:
        parser.damage(offset, "footer is malformed")
        return
    crc = _u32(body, 16)
    if crc != 0:
        computed = zlib.crc32(memoryview(data)[summary_start:offset + 9 + 16])
        if computed != crc:
            parser.damage(offset, "summary CRC mismatch")


def read_log(path: Path, *, keep: Collection[str] | None = None) -> RunLog:
    """Read a log file (a finished `.mcap` or an interrupted `.mcap.part`). Raises LogError.

    The file is mapped, not read: a summary (`keep`: see parse_log) of a log of hundreds of MB costs little
    more memory than the messages it keeps.
    """
    path = Path(path)
    problem = regular_file_problem(path)
    if problem == "file not found":
        raise LogError(f"{printable(str(path))}: no such file")
    if problem is not None:
        raise LogError(f"{printable(str(path))}: {problem.replace('expected a file', 'expected an MCAP log')}")
    try:
        with open(path, "rb") as f:
            if os.fstat(f.fileno()).st_size == 0:
                return parse_log(b"", path, keep=keep)
            with mmap.mmap(f.fileno(), 0, access=mmap.ACCESS_READ) as mapped:
                return parse_log(mapped, path, keep=keep)
    except OSError as exc:
        raise LogError(f"{printable(str(path))}: cannot read ({exc.strerror or exc})") from None


__all__ = ["Damage", "LogError", "LogMessage", "RunLog", "parse_log", "read_log"]
