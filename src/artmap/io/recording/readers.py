"""Recording readers behind one small protocol, chosen by file type.

Built in (all through the pure-Python ``rosbags`` library, no ROS install):
ROS 1 ``.bag`` files, ROS 2 bag folders (sqlite3 or MCAP storage, or a single
``.db3``) and plain ``.mcap`` files. Another format registers a reader with
:func:`register_reader`.
"""

from __future__ import annotations

import contextlib
import logging
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, runtime_checkable

from artmap.errors import require
from artmap.io.recording.errors import RecordingError
from artmap.io.recording.integrity import (
    ChunkReport,
    tolerate_damaged_ros1_index,
    verify_ros1,
)
from artmap.io.recording.mcap_chunks import read_lazily

log = logging.getLogger(__name__)


@dataclass(frozen=True, slots=True)
class TopicInfo:
    """One topic of a recording: its message type (``pkg/msg/Name``) and message count."""

    name: str
    msgtype: str
    count: int


@dataclass(frozen=True, slots=True)
class RecordedMessage:
    """A deserialized message with its topic, type and recording (log) time [int ns]."""

    topic: str
    msgtype: str
    log_time: int
    msg: Any


class CorruptRecordingError(RecordingError):
    """The recording broke off or holds undecodable data part-way through."""


@runtime_checkable
class RecordingReader(Protocol):
    """What the mapper needs from a recording."""

    path: Path
    format: str

    def topics(self) -> dict[str, TopicInfo]:
        """Every topic the recording holds."""
        ...

    def messages(self, topics: Iterable[str]) -> Iterator[RecordedMessage]:
        """The messages of ``topics`` in recording-time order (deserialized)."""
        ...

    def close(self) -> None:
        """Release the files."""
        ...


ReaderFactory = Callable[[Path], RecordingReader]
_READERS: list[tuple[str, Callable[[Path], bool], ReaderFactory]] = []


def register_reader(name: str, detect: Callable[[Path], bool], factory: ReaderFactory) -> None:
    """Register a reader: ``detect(path)`` says whether ``factory(path)`` can read it."""
    _READERS.append((name, detect, factory))


def available_readers() -> list[str]:
    """The names of the registered readers, in the order they are tried."""
    return [name for name, _, _ in _READERS]


def detect_format(path: str | Path) -> str:
    """The name of the first reader that accepts ``path``; RecordingError when none does."""
    p = Path(path)
    if not p.exists():
        raise RecordingError(f"recording {p}: no such file or folder")
    for name, detect, _ in _READERS:
        if detect(p):
            return name
    raise RecordingError(
        f"recording {p}: unknown format (expected a ROS 1 .bag, a ROS 2 bag folder or .db3, "
        f"or an .mcap file)"
    )


def open_recording(path: str | Path) -> RecordingReader:
    """Open ``path`` with the reader its file type asks for."""
    p = Path(path)
    name = detect_format(p)
    factory = next(f for n, _, f in _READERS if n == name)
    return factory(p)


# ---------------------------------------------------------------------------- rosbags


def _is_ros1(p: Path) -> bool:
    return p.is_file() and p.suffix == ".bag"


def _is_ros2(p: Path) -> bool:
    return (p.is_dir() and (p / "metadata.yaml").is_file()) or (p.is_file() and p.suffix == ".db3")


def _is_mcap(p: Path) -> bool:
    return p.is_file() and p.suffix == ".mcap"


class RosbagsReader:
    """ROS 1 / ROS 2 / MCAP recordings read with ``rosbags`` (``pip install 'artmap[bags]'``).

    Types come from the definitions the recording embeds, else from the
    ROS 1 Noetic / ROS 2 Humble standard messages.
    """

    def __init__(self, path: Path, format: str) -> None:
        highlevel: Any = require("rosbags.highlevel", "bags")
        typesys: Any = require("rosbags.typesys", "bags")
        self.path = Path(path)
        self.format = format
        store = typesys.Stores.ROS1_NOETIC if format == "ros1" else typesys.Stores.ROS2_HUMBLE
        #: what the chunk checks found (see :mod:`artmap.io.recording.integrity`)
        self.chunk_report = ChunkReport()
        try:
            self._reader = highlevel.AnyReader(
                [self.path], default_typestore=_LazyTypestore(typesys, store)
            )
            damaged = (
                tolerate_damaged_ros1_index(self._reader.readers[0]) if format == "ros1" else None
            )
            self._reader.open()
        except Exception as exc:  # rosbags raises many kinds for a damaged file
            raise CorruptRecordingError(
                f"cannot open recording {self.path} ({format}): {_why(exc)}; "
                "it may be truncated, unindexed or not a recording"
            ) from exc
        self._verify(damaged)
        self.messages_read = 0
        self.last_time: int | None = None

    def _verify(self, damaged: set[int] | None) -> None:
        """Check every chunk once (an MCAP chunk's payload while it is read, in a reader
        thread: :mod:`artmap.io.recording.mcap_chunks`); corrupt ones are dropped (counted
        in :attr:`chunk_report`)."""
        from rosbags.rosbag2.storage_mcap import McapReader

        try:
            for r in self._reader.readers:
                if damaged is not None:
                    verify_ros1(r, damaged, self.chunk_report)
                inner = getattr(r, "storage", None)  # a file reader, or a folder's
                storages = [inner, *getattr(inner, "storages", ()), *getattr(r, "storages", ())]
                for storage in storages:
                    if isinstance(storage, McapReader):
                        read_lazily(storage, self.chunk_report)
        except AttributeError as exc:  # pragma: no cover - another rosbags layout
            log.debug("chunk checks skipped: %s", exc)
        if self.chunk_report.corrupt:
            log.warning("%s", self.chunk_report.summary(self.path))

    def topics(self) -> dict[str, TopicInfo]:
        return {
            name: TopicInfo(name, info.msgtype or "?", int(info.msgcount))
            for name, info in sorted(self._reader.topics.items())
        }

    def messages(self, topics: Iterable[str]) -> Iterator[RecordedMessage]:
        wanted = set(topics)
        conns = [c for c in self._reader.connections if c.topic in wanted]
        if not conns:
            return
        it = self._reader.messages(connections=conns)
        while True:
            try:
                item = next(it)
            except StopIteration:
                return
            except Exception as exc:
                raise CorruptRecordingError(self._broke(exc)) from exc
            conn, t, raw = item
            try:
                msg = self._reader.deserialize(raw, conn.msgtype)
            except KeyError as exc:
                raise RecordingError(
                    f"recording {self.path}: no definition of message type {conn.msgtype} "
                    f"(topic {conn.topic})"
                ) from exc
            except Exception as exc:
                raise CorruptRecordingError(
                    self._broke(exc, f"undecodable {conn.msgtype} on {conn.topic}")
                ) from exc
            self.messages_read += 1
            self.last_time = int(t)
            yield RecordedMessage(conn.topic, conn.msgtype, int(t), msg)

    def _broke(self, exc: Exception, what: str = "read error") -> str:
        where = "" if self.last_time is None else f" at t={self.last_time} ns"
        return (
            f"recording {self.path} is truncated or corrupt: {what} after "
            f"{self.messages_read} messages{where}: {_why(exc)}"
        )

    def close(self) -> None:
        with contextlib.suppress(Exception):  # closing a broken reader must not hide an error
            self._reader.close()

    def __enter__(self) -> RosbagsReader:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()


class _LazyTypestore:
    """The standard-message typestore, built only when a recording embeds no definitions.

    ``rosbags.highlevel.AnyReader`` reads its default typestore's ``fielddefs`` only then
    (a recording that carries its message definitions, as MCAP files and ROS 1 bags do,
    never touches it); building the ROS 2 Humble store costs about 0.1 s of start-up.
    """

    def __init__(self, typesys: Any, store: Any) -> None:
        self._typesys, self._store = typesys, store

    def __bool__(self) -> bool:
        return True

    @property
    def fielddefs(self) -> Any:
        return self._typesys.get_typestore(self._store).fielddefs


def _why(exc: BaseException) -> str:
    text = str(exc).strip() or type(exc).__name__
    return text if len(text) < 300 else text[:300] + "..."


register_reader("ros1", _is_ros1, lambda p: RosbagsReader(p, "ros1"))
register_reader("ros2", _is_ros2, lambda p: RosbagsReader(p, "ros2"))
register_reader("mcap", _is_mcap, lambda p: RosbagsReader(p, "mcap"))
