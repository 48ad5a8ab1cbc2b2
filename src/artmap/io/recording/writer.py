"""Writing recordings with ``rosbags``: ROS 1 ``.bag``, plain ``.mcap`` or a ROS 2 bag folder.

:class:`RecordingWriter` hides the format: messages are built from plain
values (nested dicts for sub-messages, numpy arrays for numeric sequences;
fields left out get their zero value; ROS 1 ``K`` and ROS 2 ``k`` spellings
both match) and serialized for the target (ROS 1 or CDR).
"""

from __future__ import annotations

import contextlib
import logging
import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from artmap.errors import require
from artmap.io.recording.errors import RecordingError

log = logging.getLogger(__name__)

_NUMERIC = {
    "bool": np.bool_, "byte": np.uint8, "char": np.uint8, "int8": np.int8, "uint8": np.uint8,
    "int16": np.int16, "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32,
    "int64": np.int64, "uint64": np.uint64, "float32": np.float32, "float64": np.float64,
}  # fmt: skip


def time_fields(stamp: int) -> dict[str, int]:
    """``{sec, nanosec}`` of int nanoseconds."""
    sec, nsec = divmod(int(stamp), 1_000_000_000)
    return {"sec": sec, "nanosec": nsec}


def header(stamp: int, frame_id: str) -> dict[str, Any]:
    """A ``std_msgs/Header`` as plain values."""
    return {"stamp": time_fields(stamp), "frame_id": frame_id}


#: hidden folder an ``.mcap`` is written in before it is moved into place: ``.artmap-PID-XXXX``
PARTIAL_PREFIX = ".artmap-"


def _pid_alive(pid: int) -> bool:
    if pid == os.getpid():
        return True
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # e.g. another user's process: alive
        return True
    return True


def remove_stale_partials(folder: str | Path) -> list[Path]:
    """Remove the partial-write folders of writers that died (``kill -9``) in ``folder``.

    A folder counts as stale when the process id in its name is not running,
    or, for folders named before ids were added (``.artmap-XXXX``), when it
    holds only an unfinished ``bag/`` and is over an hour old. What its
    unfinished MCAP holds (the chunks flushed before the kill) is first saved
    as ``NAME.recovered.mcap`` beside it. Returns what was removed (each logged
    as a warning).
    """
    removed = []
    for d in Path(folder).glob(f"{PARTIAL_PREFIX}*"):
        if not d.is_dir() or d.is_symlink():
            continue
        pid_text = d.name[len(PARTIAL_PREFIX) :].split("-", 1)[0]
        if "-" in d.name[len(PARTIAL_PREFIX) :] and pid_text.isdigit():
            stale = not _pid_alive(int(pid_text))
        else:
            try:
                stale = {c.name for c in d.iterdir()} <= {"bag", "target"} and (
                    time.time() - d.stat().st_mtime > 3600
                )
            except OSError:
                stale = False
        if stale and d not in _RECOVERING:
            _RECOVERING.add(d)  # the recovery's own writer must not start on it again
            try:
                _recover(d)
            finally:
                _RECOVERING.discard(d)
            shutil.rmtree(d, ignore_errors=True)
            if not d.exists():
                log.warning("removed %s, left behind by an interrupted run", d)
                removed.append(d)
    return removed


_RECOVERING: set[Path] = set()


def _recover(partial: Path) -> Path | None:
    """Save what a killed writer's unfinished MCAP holds as ``NAME.recovered.mcap`` beside it."""
    from artmap.io.recording.integrity import unfinished_mcap_messages

    try:
        name = (partial / "target").read_text(encoding="utf-8").strip()
        (src,) = (partial / "bag").glob("*.mcap")
    except (OSError, ValueError):
        return None
    channels, messages = unfinished_mcap_messages(src)
    if not name or "/" in name or not messages:
        return None
    target = partial.parent / (Path(name).stem + ".recovered.mcap")
    kept = 0
    try:
        with RecordingWriter(target, overwrite=True) as w:
            for cid, stamp, data in messages:
                topic, msgtype = channels.get(cid, ("", ""))
                if msgtype in w.typestore.types:
                    w.write_raw(topic, msgtype, stamp, data)
                    kept += 1
    except (OSError, RecordingError) as exc:
        log.warning("could not recover %s from %s: %s", name, partial, exc)
        return None
    log.warning("recovered %d messages of the interrupted %s into %s", kept, name, target)
    return target


class MessageBuilder:
    """Builds messages of one ``rosbags`` typestore from plain values."""

    def __init__(self, typestore: Any) -> None:
        self.ts = typestore

    def build(self, msgtype: str, values: dict[str, Any] | None = None) -> Any:
        """A ``msgtype`` message; missing fields get zero values."""
        _, fields = self.ts.fielddefs[msgtype]
        given = dict(values or {})
        lower = {k.lower(): k for k in given}
        kwargs = {}
        for name, desc in fields:
            key = name if name in given else lower.get(name.lower())
            if key is not None:
                kwargs[name] = self._value(desc, given.pop(key))
            else:
                kwargs[name] = self._default(desc)
        if given:
            raise RecordingError(f"{msgtype} has no field(s) {sorted(given)}")
        return self.ts.types[msgtype](**kwargs)

    def _value(self, desc: Any, value: Any) -> Any:
        kind, spec = desc
        kind = int(kind)
        if kind == 2:  # NAME
            return self.build(spec, value) if isinstance(value, dict) else value
        if kind in (3, 4):  # ARRAY, SEQUENCE
            (ekind, espec), _n = spec
            if int(ekind) == 1 and espec[0] in _NUMERIC:
                return np.asarray(value, dtype=_NUMERIC[espec[0]]).reshape(-1)
            return [self._value((ekind, espec), v) for v in value]
        return value

    def _default(self, desc: Any) -> Any:
        kind, spec = desc
        kind = int(kind)
        if kind == 1:  # BASE
            typ = spec[0]
            return "" if typ == "string" else (False if typ == "bool" else 0)
        if kind == 2:
            return self.build(spec)
        (ekind, espec), n = spec
        if int(ekind) == 1 and espec[0] in _NUMERIC:
            return np.zeros(n if kind == 3 else 0, dtype=_NUMERIC[espec[0]])
        return [self._default((ekind, espec)) for _ in range(n if kind == 3 else 0)]


class RecordingWriter:
    """Write messages to a new recording; the format follows the path.

    ``*.bag``: ROS 1 bag; ``*.mcap``: a single MCAP file (ROS 2 CDR messages,
    embedded schemas: opens in Foxglove and plays with ``ros2 bag play``);
    anything else: a ROS 2 bag folder (``storage`` ``sqlite3`` or ``mcap``).

    Use as a context manager; an existing target is replaced only with
    ``overwrite=True``.
    """

    def __init__(self, path: str | Path, *, storage: str = "sqlite3", overwrite: bool = False):
        rosbag1: Any = require("rosbags.rosbag1", "bags")
        rosbag2: Any = require("rosbags.rosbag2", "bags")
        typesys: Any = require("rosbags.typesys", "bags")
        self.path = Path(path)
        if self.path.exists():
            if not overwrite:
                raise RecordingError(f"{self.path} exists already")
            if self.path.is_dir():
                shutil.rmtree(self.path)
            else:
                self.path.unlink()
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.ros1 = self.path.suffix == ".bag"
        self._tmp: Path | None = None
        if self.ros1:
            self.typestore = typesys.get_typestore(typesys.Stores.ROS1_NOETIC)
            if "tf2_msgs/msg/TFMessage" not in self.typestore.types:  # not in rosbags' noetic store
                self.typestore.register(
                    typesys.get_types_from_msg(
                        "geometry_msgs/TransformStamped[] transforms", "tf2_msgs/msg/TFMessage"
                    )
                )
            self._writer = rosbag1.Writer(self.path)
        else:
            self.typestore = typesys.get_typestore(typesys.Stores.ROS2_HUMBLE)
            if self.path.suffix == ".mcap":
                remove_stale_partials(self.path.parent)
                self._tmp = Path(
                    tempfile.mkdtemp(prefix=f"{PARTIAL_PREFIX}{os.getpid()}-", dir=self.path.parent)
                )
                (self._tmp / "target").write_text(self.path.name, encoding="utf-8")
                target, plugin = self._tmp / "bag", rosbag2.StoragePlugin.MCAP
            else:
                target = self.path
                plugin = {"sqlite3": rosbag2.StoragePlugin.SQLITE3,
                          "mcap": rosbag2.StoragePlugin.MCAP}[storage]  # fmt: skip
            self._writer = rosbag2.Writer(target, version=8, storage_plugin=plugin)
        self.builder = MessageBuilder(self.typestore)
        self._conns: dict[str, Any] = {}
        self._open = False

    def __enter__(self) -> RecordingWriter:
        self._writer.open()
        self._open = True
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def build(self, msgtype: str, values: dict[str, Any] | None = None) -> Any:
        """A message of this recording's typestore (see :class:`MessageBuilder`)."""
        return self.builder.build(msgtype, values)

    def write(self, topic: str, msgtype: str, stamp: int, msg: Any, latching: bool = False) -> None:
        """Write ``msg`` (a built message or plain values) on ``topic`` at log time ``stamp``."""
        if not isinstance(msg, self.typestore.types[msgtype]):
            msg = self.build(msgtype, msg)
        if self.ros1:
            data = self.typestore.serialize_ros1(msg, msgtype)
        else:
            data = self.typestore.serialize_cdr(msg, msgtype)
        self.write_raw(topic, msgtype, stamp, data, latching)

    def write_raw(
        self, topic: str, msgtype: str, stamp: int, data: bytes, latching: bool = False
    ) -> None:
        """Write an already serialized message (ROS 1 for ``.bag``, else CDR)."""
        conn = self._conns.get(topic)
        if conn is None:
            if self.ros1:
                conn = self._writer.add_connection(
                    topic, msgtype, typestore=self.typestore, latching=1 if latching else None
                )
            else:
                conn = self._writer.add_connection(topic, msgtype, typestore=self.typestore)
            self._conns[topic] = conn
        self._writer.write(conn, int(stamp), data)

    def flush(self) -> None:
        """Put what was written so far on disk as complete MCAP chunks (``.mcap`` targets).

        A writer killed later leaves them in its partial folder, from which the next
        writer in that folder recovers them (:func:`remove_stale_partials`).
        """
        storage: Any = getattr(self._writer, "storage", None)
        chunk = getattr(storage, "chunk", None)
        if self._tmp is None or chunk is None or not self._open:
            return
        if chunk.msgs:
            storage.close_chunk()
        storage.bio.flush()

    def close(self) -> None:
        """Finish the file (indexes, metadata); a ``.mcap`` target is moved into place."""
        if not self._open:
            return
        self._open = False
        self._writer.close()
        if self._tmp is not None:
            files = sorted((self._tmp / "bag").glob("*.mcap"))
            if len(files) != 1:  # pragma: no cover - rosbags writes exactly one
                raise RecordingError(f"expected one MCAP file in {self._tmp}, got {files}")
            from artmap.io.recording.integrity import add_mcap_crcs

            add_mcap_crcs(files[0])  # rosbags stores none: readers can then verify each chunk
            files[0].replace(self.path)
            with contextlib.suppress(OSError):
                shutil.rmtree(self._tmp)
