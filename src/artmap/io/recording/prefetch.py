"""The recording read in a second process: a :class:`artmap.run.FrameSource` adapter.

``artmap map`` spends about half its CPU time on the source side of the run loop: reading
the MCAP (decompression, CRCs), CDR deserialisation, frame assembly (TF, depth / lidar /
id-image decoding, the ``Frame`` checks) and the ``instance-ids`` segmenter. All of it
holds the GIL, so a thread cannot overlap it with the mapping. :class:`ProcessSource` runs
a :class:`~artmap.io.recording.mapping.RecordingSource` in a forked *producer* process
and hands its items to the run loop of the main process, which only maps (estimation,
manager, sinks): the same loop, the same items, in the same order, so the same map.

The hand-over:

- a ring of ``slots`` preallocated slots in an anonymous shared memory mapping (made
  before the fork, so no named segment can be left behind by a killed run); an item's
  arrays (depth, lidar, masks: pickle protocol 5 out-of-band buffers) are copied into a
  free slot once, 64-byte aligned, and the main process copies them out of the slot into
  arrays of its own (one memcpy, about 0.2 ms for 2.4 MB; only a small pickled header goes
  through a pipe). They are copied, not mapped in the slot, because a mapper may keep a
  frame's arrays past its step (``lidar.extrinsic_refinement`` keeps the first frames'
  depth and scans): arrays in a slot would change under it when the slot is reused. An
  item larger than a slot goes through the pipe whole (correct, slower).
- backpressure: the producer takes a slot only when the main process has given one back
  (once it has copied the item out); at most ``slots`` items wait in the ring and one is
  mapped, so memory is bounded.
- the ``instance-ids`` segmenter runs in the producer (it is numpy and follows the
  recording's label topic); any other segmenter (a network) runs in the main process on
  the image the item carries, as without the producer.
- errors: a damaged recording ends the items as before (:attr:`ProcessSource.corrupt`, the
  chunk report of the producer copied to the reader's); any other exception in the
  producer is raised in the main process (the same exception when it pickles, with the
  producer's traceback as its cause); a producer that dies is a :class:`RecordingError`.
  The producer's log records are handled by the main process' loggers; it writes nothing
  to stdout or stderr itself.
- stopping: the producer ignores SIGINT (Ctrl-C reaches the whole process group; the main
  process decides) and is ended by :meth:`ProcessSource.close`, which the run calls on
  every exit; a producer whose main process is gone ends at its next hand-over (the
  pipe is closed).

The producer is forked (no re-import: start-up costs a few milliseconds), after the
recording is opened and before its reading starts (no reader thread exists yet).
"""

from __future__ import annotations

import contextlib
import logging
import mmap
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from collections.abc import Iterator
from multiprocessing import connection
from typing import Any

from artmap.io.recording.errors import RecordingError
from artmap.io.recording.readers import CorruptRecordingError
from artmap.run import SourceItem

log = logging.getLogger(__name__)

#: items in flight between the producer and the mapping (shared memory slots)
SLOTS = 6
#: bytes of one slot (an item's arrays: 640x480 depth + a 64-ring scan + 20 masks fit)
SLOT_BYTES = 32 << 20
_ALIGN = 64


def prefetch_process_available() -> bool:
    """Whether a producer process helps here and is safe: Linux (``os.fork``), 2+ cores are
    ours, and no other Python thread runs (a fork copies only the calling thread; a UI or
    server that maps in a thread of its own maps in one process)."""
    if not sys.platform.startswith("linux") or threading.active_count() > 1:
        return False  # macOS: fork is unsafe with its system frameworks (spawn is its default)
    try:
        cores = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        cores = os.cpu_count() or 1
    return cores >= 2


class RemoteTraceback(Exception):
    """The producer's traceback (the ``__cause__`` of an error raised from it)."""

    def __str__(self) -> str:
        return str(self.args[0]) if self.args else ""


class ProcessSource:
    """``source`` (a ``RecordingSource``) iterated in a forked producer process.

    Args:
        source: the recording source, built but not iterated (its reader open).
        segment: run ``source.segmenter`` in the producer (the ``instance-ids`` one);
            the items then carry detections.
        slots, slot_bytes: the shared memory ring.

    Attributes mirror the source's for the run's sinks: ``total``, ``images`` (anchor
    images read by the producer so far), ``notes``, ``corrupt``; after the end,
    ``producer_cpu_s``: the producer's CPU time [s].
    """

    def __init__(
        self, source: Any, *, segment: bool, slots: int = SLOTS, slot_bytes: int = SLOT_BYTES
    ) -> None:
        self.source = source
        self.segment = segment
        self.slots, self.slot_bytes = slots, slot_bytes
        self.total: int = source.total
        self.images = 0
        self.notes: dict[str, int] = {}
        self.corrupt: CorruptRecordingError | None = None
        self.producer_cpu_s: float | None = None
        self._pid: int | None = None
        self._conn: Any = None
        self._ring: mmap.mmap | None = None

    # ------------------------------------------------------------------ main process
    def start(self) -> None:
        """Fork the producer (called by the first ``iter``)."""
        if self._pid is not None:
            return
        self._ring = mmap.mmap(-1, self.slots * self.slot_bytes)
        ours, theirs = connection.Pipe(duplex=True)
        if threading.active_count() > 1:
            log.debug("forking the producer with %d threads running", threading.active_count())
        pid = os.fork()
        if pid == 0:  # the producer: never returns
            code = 1
            try:
                ours.close()
                _produce(self, theirs)
                code = 0
            except BaseException:
                pass  # reported through the pipe when it could be; never printed
            finally:
                os._exit(code)
        theirs.close()
        self._pid, self._conn = pid, ours

    def __iter__(self) -> Iterator[SourceItem]:
        self.start()
        ring = memoryview(self._ring)  # type: ignore[arg-type]
        try:
            while True:
                msg = self._recv()
                kind = msg[0]
                if kind == "item":
                    _, slot, head, spans, self.images, notes = msg
                    if notes is not None:
                        self.notes = notes
                    if slot is None:
                        item = pickle.loads(head)
                    else:  # copied out: the mapper may keep a frame's arrays (see above)
                        base = slot * self.slot_bytes
                        item = pickle.loads(
                            head,
                            buffers=[bytearray(ring[base + o : base + o + n]) for o, n in spans],
                        )
                        with contextlib.suppress(OSError):  # the slot is free again; a
                            self._conn.send(slot)  # producer that ended: its last words next
                    yield item
                elif kind == "log":
                    record = logging.makeLogRecord(msg[1])
                    logging.getLogger(record.name).handle(record)
                elif kind == "end":
                    _, corrupt, report, self.notes, self.images, self.producer_cpu_s = msg
                    if corrupt is not None:
                        self.corrupt = CorruptRecordingError(corrupt)
                    mine = getattr(self.source.reader, "chunk_report", None)
                    if report is not None and mine is not None:
                        vars(mine).update(vars(report))
                    return
                else:  # "error"
                    _, blob, name, text, tb = msg
                    exc: BaseException | None = None
                    if blob is not None:
                        with contextlib.suppress(Exception):
                            exc = pickle.loads(blob)
                    if exc is None:
                        exc = RecordingError(f"reading the recording failed: {name}: {text}")
                    raise exc from RemoteTraceback(tb)
        finally:
            self.close()

    def _recv(self) -> Any:
        try:
            return self._conn.recv()
        except (EOFError, OSError):
            status = self._reap(wait_s=2.0)
            why = (
                f"killed by signal {-status}"
                if status is not None and status < 0
                else f"exit code {status}"
            )
            raise RecordingError(
                f"the process reading recording {self.source.reader.path} ended "
                f"unexpectedly ({why})"
            ) from None

    def _reap(self, wait_s: float) -> int | None:
        """Wait up to ``wait_s`` for the producer; its exit status (-signal), None if alive."""
        if self._pid is None:
            return None
        deadline = time.monotonic() + wait_s
        while True:
            try:
                pid, status = os.waitpid(self._pid, os.WNOHANG)
            except ChildProcessError:
                self._pid = None
                return None
            if pid:
                self._pid = None
                return os.waitstatus_to_exitcode(status)
            if time.monotonic() >= deadline:
                return None
            time.sleep(0.005)

    def close(self) -> None:
        """End the producer (SIGTERM, then SIGKILL after 2 s) and reap it; idempotent."""
        if self._conn is not None:
            with contextlib.suppress(OSError):
                self._conn.close()
            self._conn = None
        if self._pid is None:
            return
        if self._reap(wait_s=0.5 if self.producer_cpu_s is not None else 0.0) is not None:
            return  # it had ended (after its last item, or on its own)
        for sig, wait_s in ((signal.SIGTERM, 2.0), (signal.SIGKILL, 5.0)):
            pid = self._pid
            if pid is None:
                return
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, sig)
            if self._reap(wait_s) is not None or self._pid is None:
                return


# ---------------------------------------------------------------------- producer process


class _Forward(logging.Handler):
    """Sends the producer's log records to the main process (formatted there)."""

    def __init__(self, conn: Any) -> None:
        super().__init__()
        self.conn = conn

    def emit(self, record: logging.LogRecord) -> None:
        try:
            data = dict(record.__dict__)
            data["msg"], data["args"] = record.getMessage(), None
            if record.exc_info:
                data["exc_text"] = logging.Formatter().formatException(record.exc_info)
            data["exc_info"] = None
            self.conn.send(("log", data))
        except Exception:  # a log record must never break the producer
            pass


def _quiet_logging(conn: Any) -> None:
    """Every record goes to the main process; nothing is written here."""
    loggers = [logging.getLogger(), *logging.Logger.manager.loggerDict.values()]
    for logger in loggers:
        if isinstance(logger, logging.Logger):
            for h in list(logger.handlers):
                logger.removeHandler(h)
            if logger is not logging.getLogger():
                logger.propagate = True
    logging.getLogger().addHandler(_Forward(conn))
    logging.lastResort = None
    logging.captureWarnings(True)


def _produce(ps: ProcessSource, conn: Any) -> None:
    """The producer's work: the source's items into the ring, then ``end`` (or ``error``)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
    _quiet_logging(conn)
    source = ps.source
    try:
        ring = memoryview(ps._ring)  # type: ignore[arg-type]
        free = list(range(ps.slots))
        segmenter = source.segmenter
        sent_notes: dict[str, int] | None = None
        for item in source:
            if ps.segment and item.frame is not None and item.detections is None:
                item.detections = segmenter.segment(item.image)
                item.image = None
            buffers: list[pickle.PickleBuffer] = []
            head = pickle.dumps(item, protocol=5, buffer_callback=buffers.append)
            raws = [b.raw() for b in buffers]
            spans, end = [], 0
            for raw in raws:
                spans.append((end, raw.nbytes))
                end += -(-raw.nbytes // _ALIGN) * _ALIGN
            slot: int | None = None
            if end <= ps.slot_bytes:
                if not free:
                    free.append(conn.recv())  # wait for the mapping to give a slot back
                slot = free.pop()
                base = slot * ps.slot_bytes
                for (off, n), raw in zip(spans, raws, strict=True):
                    ring[base + off : base + off + n] = raw
            else:  # larger than a slot: the whole item through the pipe
                head, spans = pickle.dumps(item, protocol=5), []
            notes = None
            if source.notes != sent_notes:
                notes = sent_notes = dict(source.notes)
            conn.send(("item", slot, head, spans, source.images, notes))
        corrupt = None if source.corrupt is None else str(source.corrupt)
        report = getattr(source.reader, "chunk_report", None)
        conn.send(("end", corrupt, report, dict(source.notes), source.images, time.process_time()))
    except (BrokenPipeError, ConnectionResetError, EOFError):
        raise  # the main process is gone or closed the pipe: nothing to tell
    except BaseException as exc:
        blob = None
        with contextlib.suppress(Exception):
            blob = pickle.dumps(exc)
            pickle.loads(blob)
        with contextlib.suppress(Exception):
            conn.send(("error", blob, type(exc).__qualname__, str(exc), traceback.format_exc()))
        raise


__all__ = ["SLOTS", "SLOT_BYTES", "ProcessSource", "RemoteTraceback", "prefetch_process_available"]
