"""MCAP chunks read once: checked while they are read, decoded ahead in a reader thread.

``rosbags`` reads an indexed MCAP chunk by chunk (decompression and CRC per chunk); the
chunk checks of :mod:`artmap.io.recording.integrity` used to read every chunk a second
time before mapping. :func:`read_lazily` replaces that on a ``rosbags`` ``McapReader``:

- at open, only each chunk's record header is compared with its index entry (offset,
  length, times, sizes, compression: a few bytes per chunk); a chunk that fails is
  dropped and counted in the :class:`ChunkReport` as before;
- while the messages are read, each chunk's payload is decompressed, its CRC checked
  and its records counted against the index, once, in a reader thread that works a few
  chunks ahead of the consumer (file reads, decompression and ``zlib.crc32`` release the
  GIL, so this overlaps the mapping); a chunk that fails is counted, logged and skipped,
  the read goes on with the next one.

The messages come in the same order as ``rosbags``' own reader gives them (chunks
merged by log time, ties by chunk offset, a chunk's messages stably sorted by log time).
A chunk the run never reads (none of its topics wanted) is checked only at its header.
"""

from __future__ import annotations

import heapq
import logging
import zlib
from collections import deque
from collections.abc import Callable, Collection, Iterator
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from artmap.io.recording.integrity import (
    ChunkReport,
    _Damaged,
    _decompress,
    mcap_chunk_header,
    mcap_chunk_records,
)

log = logging.getLogger(__name__)

#: chunks decoded ahead of the consumer in the reader thread (bounded memory: about this
#: many chunks' bytes); 0: no reader thread, each chunk decoded when the merge needs it
PREFETCH = 3


@dataclass(frozen=True, slots=True)
class DecodedChunk:
    """One chunk's wanted messages, ``(log time, channel id, bytes)``, sorted by log time;
    or ``damaged``: why the chunk was refused (its messages are skipped)."""

    messages: list[tuple[int, int, bytes]]
    damaged: str = ""


def read_lazily(storage: Any, report: ChunkReport) -> None:
    """Check ``storage``'s chunk headers now and its payloads as they are read.

    ``storage``: a ``rosbags.rosbag2.storage_mcap.McapReader``, opened; its ``messages``
    method is replaced on the instance (an unindexed file keeps rosbags' own).
    """
    good = []
    for chunk in storage.chunks:
        report.chunks += 1
        try:
            crc = mcap_chunk_header(storage.bio, chunk)[0]
        except (_Damaged, OSError, ValueError) as exc:
            report.bad(str(exc), sum(chunk.channel_count.values()))
            continue
        if not crc:
            report.without_crc += 1
        good.append(chunk)
    storage.chunks[:] = good
    if storage.chunks:
        storage.messages = lambda connections, start=None, stop=None: _messages(
            storage, report, connections, start, stop
        )


def decode_chunk(
    fh: Any, chunk: Any, wanted: Collection[int], start: int, stop: int
) -> DecodedChunk:
    """Read, decompress and check one chunk; its messages of the ``wanted`` channel ids
    with ``start <= log time < stop``, stably sorted by log time."""
    try:
        crc, compression, csize, size = mcap_chunk_header(fh, chunk)
        raw = _decompress(fh.read(csize), compression, size)
        if len(raw) != size:
            raise _Damaged(f"chunk at offset {chunk.chunk_start_offset}: wrong size")
        if crc and zlib.crc32(raw) != crc:
            raise _Damaged(f"chunk at offset {chunk.chunk_start_offset}: CRC mismatch")
        counts, messages = mcap_chunk_records(raw, wanted, start, stop)
    except _Damaged as exc:
        return DecodedChunk([], str(exc))
    except MemoryError:
        raise  # not the chunk's fault: the read stops with the error
    except Exception as exc:  # a decompressor's own error, an I/O error
        return DecodedChunk(
            [], f"chunk at offset {chunk.chunk_start_offset} does not decompress: {exc}"
        )
    if counts != {k: v for k, v in chunk.channel_count.items() if v}:
        return DecodedChunk(
            [], f"chunk at offset {chunk.chunk_start_offset}: message counts differ"
        )
    messages.sort(key=lambda m: m[0])
    return DecodedChunk(messages)


class ChunkPrefetcher:
    """Decodes chunks in the order they will be asked for, ``depth`` ahead, in one thread
    (``depth=0``: in the caller's thread, when asked for).

    ``decode(chunk)`` runs in the thread; :meth:`next` returns the results in order.
    """

    def __init__(self, chunks: list[Any], decode: Callable[[Any], Any], depth: int) -> None:
        self._todo = deque(chunks)
        self._decode = decode
        self._pool = (
            ThreadPoolExecutor(max_workers=1, thread_name_prefix="artmap-mcap") if depth else None
        )
        self._ahead: deque[Future[Any]] = deque()
        for _ in range(depth):
            self._submit()

    def _submit(self) -> None:
        if self._todo and self._pool is not None:
            self._ahead.append(self._pool.submit(self._decode, self._todo.popleft()))

    def next(self) -> Any:
        """The next chunk's result (an error in the thread is raised here)."""
        if self._pool is None:
            return self._decode(self._todo.popleft())
        future = self._ahead.popleft()
        self._submit()
        return future.result()

    def close(self) -> None:
        """Cancel what is queued, wait for the chunk being decoded (milliseconds)."""
        self._todo.clear()
        if self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)


def _messages(
    storage: Any,
    report: ChunkReport,
    connections: Collection[Any],
    start: int | None,
    stop: int | None,
) -> Iterator[tuple[Any, int, bytes]]:
    """``McapReader.messages`` with the chunks decoded ahead and checked once."""
    from rosbags.rosbag2.storage_mcap import Msg

    channel_map = {conn.id: conn for conn in connections}
    chunks = [
        c for c in storage.chunks
        if (start is None or start < c.message_end_time + 1)
        and (stop is None or c.message_start_time < stop)
        and any(c.channel_count.get(cid, 0) for cid in channel_map)
    ]  # fmt: skip
    lo, hi = -(2**63) if start is None else start, 2**63 if stop is None else stop
    # heapq.merge below asks for the chunks in this order (their first items are these keys)
    order = sorted(range(len(chunks)), key=lambda i: (chunks[i].message_start_time, i))
    with open(Path(storage.path), "rb") as fh:
        prefetch = ChunkPrefetcher(
            [chunks[i] for i in order],
            lambda c: (c, decode_chunk(fh, c, channel_map, lo, hi)),
            PREFETCH,
        )
        try:

            def source(chunk: Any) -> Iterator[Any]:
                yield Msg(chunk.message_start_time, 0, None, None)
                got, decoded = prefetch.next()
                assert got is chunk, "chunks decoded out of order"
                if decoded.damaged:
                    report.bad(decoded.damaged, sum(chunk.channel_count.values()))
                    log.warning("recording %s: %s; its messages are skipped",
                                storage.path, decoded.damaged)  # fmt: skip
                    return
                off = chunk.chunk_start_offset
                for t, cid, data in decoded.messages:
                    yield Msg(t, off, channel_map[cid], data)

            for timestamp, offset, connection, data in heapq.merge(*map(source, chunks)):
                if offset:
                    yield connection, timestamp, data
        finally:
            prefetch.close()
