"""Chunk checks of MCAP and ROS 1 recordings: corrupt chunks are found, counted and skipped.

``rosbags`` checks an MCAP chunk's CRC only while it reads the chunk, and then
stops the whole read; a ROS 1 bag has no checksums at all, and random bytes in
a message's payload decode to garbage images. Each chunk is checked once
(ROS 1 before mapping; MCAP at its header before mapping and at its payload while
it is read, see :mod:`artmap.io.recording.mcap_chunks`):

- MCAP: the chunk record must match its index entry (offset, length, times,
  sizes, compression), decompress to its declared size, match its
  ``uncompressed_crc`` (when the writer stored one: 0 means "not computed") and
  parse into records whose message counts per channel match the index.
- ROS 1: the chunk header and its index records must parse (a damaged one no
  longer makes the whole bag unreadable), the chunk must decompress and parse
  into records, and every index entry must point at a message record of its
  connection and time.

Corrupt chunks are dropped from the reader, so mapping goes on with the rest;
:class:`ChunkReport` counts them and the messages they held. Damage inside a
payload of a chunk without a CRC cannot be seen (ROS 1 bags, MCAP written
without CRCs); artmap's own MCAP writer stores CRCs (:func:`add_mcap_crcs`).
"""

from __future__ import annotations

import contextlib
import struct
import zlib
from collections import defaultdict
from collections.abc import Callable, Collection
from dataclasses import dataclass
from pathlib import Path
from typing import Any

_U64 = struct.Struct("<Q")
_U32 = struct.Struct("<I")
_MCAP_CHUNK_HEAD = struct.Struct("<BQQQQI")  # op, record length, start, end, size, crc


@dataclass
class ChunkReport:
    """What the chunk checks found (counts)."""

    chunks: int = 0
    corrupt: int = 0
    messages_lost: int = 0
    without_crc: int = 0  # chunks whose payload could not be checked (no CRC stored)
    first_error: str = ""

    def bad(self, why: str, messages: int) -> None:
        self.corrupt += 1
        self.messages_lost += messages
        self.first_error = self.first_error or why

    def summary(self, path: str | Path) -> str:
        """One line: ``recording X: 2 of 130 chunks corrupt (first: ...); 57 messages lost``."""
        return (
            f"recording {path}: {self.corrupt} of {self.chunks} chunks corrupt "
            f"(first: {self.first_error}); {self.messages_lost} messages lost and skipped"
        )


class _Damaged(Exception):
    pass


# ---------------------------------------------------------------------------- MCAP


def _decompress(data: bytes, compression: str, size: int) -> bytes:
    """A chunk's records, decompressed the way ``rosbags`` reads them ('', lz4, zstd)."""
    from rosbags.rosbag2.storage_mcap import DECOMPRESSORS

    if compression not in DECOMPRESSORS:
        raise _Damaged(f"unknown chunk compression {compression!r}")
    return bytes(DECOMPRESSORS[compression](data, size))


def _mcap_records(raw: bytes) -> dict[int, int]:
    """Messages per channel of an uncompressed MCAP chunk; raises _Damaged on a bad record."""
    return mcap_chunk_records(raw)[0]


def mcap_chunk_records(
    raw: bytes, wanted: Collection[int] = (), start: int = -(2**63), stop: int = 2**63
) -> tuple[dict[int, int], list[tuple[int, int, bytes]]]:
    """Messages per channel of an uncompressed MCAP chunk, and the messages of the
    ``wanted`` channel ids with ``start <= log time < stop`` as ``(log time, channel id,
    payload)`` in file order; raises _Damaged on a record that does not parse."""
    counts: dict[int, int] = {}
    out = []
    pos, end = 0, len(raw)
    while pos < end:
        if pos + 9 > end:
            raise _Damaged(f"record header cut at byte {pos}")
        op = raw[pos]
        (length,) = _U64.unpack_from(raw, pos + 1)
        body = pos + 9
        if body + length > end:
            raise _Damaged(f"record of {length} bytes at byte {pos} runs past the chunk")
        if op == 0x05:
            if length < 22:
                raise _Damaged(f"message record of {length} bytes at byte {pos}")
            channel = raw[body] | raw[body + 1] << 8
            counts[channel] = counts.get(channel, 0) + 1
            if channel in wanted:
                (log_time,) = _U64.unpack_from(raw, body + 6)
                if start <= log_time < stop:
                    out.append((log_time, channel, raw[body + 22 : body + length]))
        elif op not in (0x03, 0x04):  # schema, channel
            raise _Damaged(f"unexpected record op 0x{op:02x} at byte {pos}")
        pos = body + length
    return counts, out


def mcap_chunk_header(bio: Any, chunk: Any) -> tuple[int, str, int, int]:
    """Read one MCAP chunk's record header and compare it with its index entry.

    Leaves ``bio`` at the chunk's payload. Returns ``(crc, compression, compressed size,
    uncompressed size)``.

    Raises:
        _Damaged: with the reason.
    """
    bio.seek(chunk.chunk_start_offset)
    head = bio.read(_MCAP_CHUNK_HEAD.size)
    if len(head) < _MCAP_CHUNK_HEAD.size:
        raise _Damaged("chunk past the end of the file")
    op, length, start, end, size, crc = _MCAP_CHUNK_HEAD.unpack(head)
    if op != 0x06 or length != chunk.chunk_length - 9:
        raise _Damaged(f"no chunk record at offset {chunk.chunk_start_offset}")
    if (start, end, size) != (
        chunk.message_start_time,
        chunk.message_end_time,
        chunk.uncompressed_size,
    ):
        raise _Damaged(f"chunk at offset {chunk.chunk_start_offset} differs from its index")
    (n,) = _U32.unpack(bio.read(4))
    compression = bio.read(n).decode("utf-8", "replace") if n < 256 else None
    (csize,) = _U64.unpack(bio.read(8))
    if compression != chunk.compression or csize != chunk.compressed_size:
        raise _Damaged(f"chunk at offset {chunk.chunk_start_offset} differs from its index")
    return crc, str(compression), csize, size


def check_mcap_chunk(bio: Any, chunk: Any) -> bool:
    """Check one chunk of an MCAP file against its index entry; True when a CRC was verified.

    Raises:
        _Damaged: with the reason.
    """
    crc, compression, csize, size = mcap_chunk_header(bio, chunk)
    data = bio.read(csize)
    try:
        raw = _decompress(data, compression, size)
    except _Damaged:
        raise
    except Exception as exc:
        raise _Damaged(f"chunk at offset {chunk.chunk_start_offset} does not decompress") from exc
    if len(raw) != size:
        raise _Damaged(f"chunk at offset {chunk.chunk_start_offset}: wrong size")
    if crc and zlib.crc32(raw) != crc:
        raise _Damaged(f"chunk at offset {chunk.chunk_start_offset}: CRC mismatch")
    counts = _mcap_records(raw)
    expected = {k: v for k, v in chunk.channel_count.items() if v}
    if dict(counts) != expected:
        raise _Damaged(f"chunk at offset {chunk.chunk_start_offset}: message counts differ")
    return bool(crc)


def add_mcap_crcs(path: str | Path) -> int:
    """Store each chunk's ``uncompressed_crc`` in an MCAP file written without them (in place).

    Returns the number of chunks updated. Walks the data section's top-level
    records; stops at the data end record.
    """
    updated = 0
    with open(path, "r+b") as fh:
        fh.seek(8)  # magic
        while True:
            head = fh.read(9)
            if len(head) < 9:
                break
            op = head[0]
            (length,) = _U64.unpack_from(head, 1)
            body = fh.tell()
            if op == 0x0F:  # data end
                break
            if op == 0x06:
                rest = fh.read(28)
                size, crc = struct.unpack_from("<QI", rest, 16)
                (n,) = _U32.unpack(fh.read(4))
                compression = fh.read(n).decode()
                (csize,) = _U64.unpack(fh.read(8))
                if crc == 0:
                    raw = _decompress(fh.read(csize), compression, size)
                    fh.seek(body + 24)
                    fh.write(_U32.pack(zlib.crc32(raw)))
                    updated += 1
            fh.seek(body + length)
    return updated


def _mcap_string(buf: bytes, pos: int) -> tuple[str, int]:
    (n,) = _U32.unpack_from(buf, pos)
    return buf[pos + 4 : pos + 4 + n].decode("utf-8"), pos + 4 + n


def unfinished_mcap_messages(path: str | Path) -> tuple[dict[int, tuple[str, str]], list[tuple]]:
    """The messages of an MCAP file whose writer was killed (no summary, maybe cut mid-chunk).

    Reads the data section front to back and stops at the first record that is
    cut off or does not parse. Returns ``({channel id: (topic, schema name)},
    [(channel id, log time, data), ...])``.
    """
    raw = Path(path).read_bytes()
    schemas: dict[int, str] = {}
    channels: dict[int, tuple[str, str]] = {}
    messages: list[tuple[int, int, bytes]] = []

    def records(buf: bytes, pos: int, end: int) -> None:
        while pos + 9 <= end:
            op = buf[pos]
            (length,) = _U64.unpack_from(buf, pos + 1)
            body, pos = pos + 9, pos + 9 + length
            if pos > end:
                raise _Damaged("cut off")
            if op == 0x03:  # schema: id, name, encoding, data
                sid = buf[body] | buf[body + 1] << 8
                schemas[sid] = _mcap_string(buf, body + 2)[0]
            elif op == 0x04:  # channel: id, schema id, topic, ...
                cid = buf[body] | buf[body + 1] << 8
                sid = buf[body + 2] | buf[body + 3] << 8
                channels[cid] = (_mcap_string(buf, body + 4)[0], schemas.get(sid, ""))
            elif op == 0x05:  # message: channel, sequence, log time, publish time, data
                cid = buf[body] | buf[body + 1] << 8
                (log_time,) = _U64.unpack_from(buf, body + 6)
                messages.append((cid, log_time, bytes(buf[body + 22 : pos])))
            elif op == 0x06:  # chunk
                _, _, size, crc = struct.unpack_from("<QQQI", buf, body)
                compression, at = _mcap_string(buf, body + 28)
                (csize,) = _U64.unpack_from(buf, at)
                inner = _decompress(buf[at + 8 : at + 8 + csize], compression, size)
                if len(inner) != size or (crc and zlib.crc32(inner) != crc):
                    raise _Damaged("bad chunk")
                records(inner, 0, len(inner))
            elif op == 0x0F:  # data end
                return

    if raw[:8] == b"\x89MCAP0\r\n":  # everything before the first damaged record is kept
        with contextlib.suppress(_Damaged, struct.error, ValueError, RuntimeError, IndexError):
            records(raw, 8, len(raw))
    return channels, messages


# ---------------------------------------------------------------------------- ROS 1


def tolerate_damaged_ros1_index(reader1: Any) -> set[int]:
    """Make a ``rosbags`` ROS 1 reader's ``open`` skip chunks whose header or index is damaged.

    Call before ``open()``; returns the (filled-in by ``open``) set of the
    damaged chunks' positions.
    """
    from rosbags.rosbag1.reader import Chunk

    damaged: set[int] = set()
    read_chunk, read_index = reader1.read_chunk, reader1.read_index_data

    def chunk_or_stub() -> Any:
        pos = reader1.bio.tell()
        try:
            return read_chunk()
        except Exception:
            damaged.add(pos)
            return Chunk(0, 0, lambda b: b"")

    def index_or_skip(pos: int, indexes: dict[int, list[Any]]) -> None:
        if pos in damaged:
            return
        got: dict[int, list[Any]] = defaultdict(list)
        try:
            read_index(pos, got)
        except Exception:
            damaged.add(pos)
            return
        for conn, entries in got.items():
            indexes[conn].extend(entries)

    reader1.read_chunk, reader1.read_index_data = chunk_or_stub, index_or_skip
    return damaged


def _ros1_header(raw: bytes, pos: int) -> tuple[dict[str, bytes], int]:
    """The fields of the record header at ``pos`` and where its data starts."""
    (hlen,) = _U32.unpack_from(raw, pos)
    start, end = pos + 4, pos + 4 + hlen
    if end + 4 > len(raw):
        raise _Damaged(f"record header at byte {pos} runs past the chunk")
    fields = {}
    while start < end:
        (flen,) = _U32.unpack_from(raw, start)
        field = raw[start + 4 : start + 4 + flen]
        name, eq, value = field.partition(b"=")
        if not eq or start + 4 + flen > end:
            raise _Damaged(f"bad record header field at byte {start}")
        fields[name.decode("latin-1")] = value
        start += 4 + flen
    return fields, end


def _ros1_messages(raw: bytes) -> dict[int, tuple[int, int]]:
    """Offset -> (connection, time) of the message records of an uncompressed ROS 1 chunk."""
    out: dict[int, tuple[int, int]] = {}
    conns: list[int] = []  # offsets of connection records (an index may point at them)
    pos, end = 0, len(raw)
    while pos < end:
        fields, data = _ros1_header(raw, pos)
        (dlen,) = _U32.unpack_from(raw, data)
        nxt = data + 4 + dlen
        if nxt > end:
            raise _Damaged(f"record data at byte {pos} runs past the chunk")
        op = fields.get("op", b"")
        if op == b"\x02":
            conn, sec, nsec = (
                _U32.unpack(fields["conn"])[0],
                *struct.unpack("<II", fields["time"]),
            )
            msg = (conn, sec * 1_000_000_000 + nsec)
            out[pos] = msg
            for c in conns:
                out[c] = msg
            conns = []
        elif op == b"\x07":
            conns.append(pos)
        else:
            raise _Damaged(f"unexpected record op {op!r} at byte {pos}")
        pos = nxt
    return out


def verify_ros1(reader1: Any, damaged: set[int], report: ChunkReport) -> None:
    """Check every chunk of an open ``rosbags`` ROS 1 reader; drop the corrupt ones' messages."""
    by_chunk: dict[int, list[tuple[int, Any]]] = defaultdict(list)
    for conn, entries in reader1.indexes.items():
        for e in entries:
            by_chunk[e.chunk_pos].append((conn, e))
    bad: set[int] = set()
    for info in reader1.chunk_infos:
        report.chunks += 1
        report.without_crc += 1
        lost = sum(info.connection_counts.values())
        try:
            if info.pos in damaged:
                raise _Damaged(f"chunk at offset {info.pos}: header or index unreadable")
            chunk = reader1.chunks[info.pos]
            reader1.bio.seek(chunk.datapos)
            decompress: Callable[[bytes], bytes] = chunk.decompressor
            try:
                raw = decompress(reader1.bio.read(chunk.datasize))
            except Exception as exc:
                raise _Damaged(f"chunk at offset {info.pos} does not decompress") from exc
            records = _ros1_messages(raw)
            entries = by_chunk.get(info.pos, [])
            if len(entries) != lost or any(
                records.get(e.offset) != (conn, e.time) for conn, e in entries
            ):
                raise _Damaged(f"chunk at offset {info.pos}: index does not match its records")
        except (_Damaged, struct.error, KeyError, OSError) as exc:
            bad.add(info.pos)
            report.bad(str(exc), lost)
    if bad:
        reader1.indexes = {
            conn: [e for e in entries if e.chunk_pos not in bad]
            for conn, entries in reader1.indexes.items()
        }
