"""Map a recording: topics resolved, messages matched, frames mapped, map and markers written.

:func:`map_recording` is the engine of ``artmap map``. It never loses work:
the map is checkpointed periodically, and when the recording turns out to be
truncated or corrupt part-way through, everything mapped before that point is
saved before the :class:`RecordingError` is raised.
"""

from __future__ import annotations

import bisect
import contextlib
import logging
import signal
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from artmap import _startup
from artmap.core.types import Artifact, CameraIntrinsics
from artmap.io.recording.assemble import (
    ODOMETRY,
    POSE_WITH_COVARIANCE,
    FrameBuilder,
    FrameParts,
    PoseCovariances,
    SkipFrame,
    StreamMatcher,
)
from artmap.io.recording.config import RecordingConfig, TopicsConfig
from artmap.io.recording.errors import RecordingError
from artmap.io.recording.integrity import ChunkReport
from artmap.io.recording.markers import artifact_markers, marker_values
from artmap.io.recording.messages import header_stamp
from artmap.io.recording.occupancy import find_map_topic, occupancy_from_recording
from artmap.io.recording.readers import (
    CorruptRecordingError,
    RecordingReader,
    TopicInfo,
    open_recording,
)
from artmap.io.recording.tf import TfBuffer
from artmap.run import RunState, SaveMap, SourceItem, run_frames

log = logging.getLogger(__name__)

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED = "sensor_msgs/msg/CompressedImage"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
POINTCLOUD2 = "sensor_msgs/msg/PointCloud2"
TF_MESSAGE = "tf2_msgs/msg/TFMessage"
STRING = "std_msgs/msg/String"
MARKER_ARRAY = "visualization_msgs/msg/MarkerArray"

_EXPECTED = {
    "rgb": (IMAGE, COMPRESSED),
    "depth": (IMAGE,),
    "camera_info": (CAMERA_INFO,),
    "lidar": (POINTCLOUD2,),
    "instance_ids": (IMAGE,),
    "instance_classes": (STRING,),
    "pose_covariance": (POSE_WITH_COVARIANCE, ODOMETRY),
}


def describe_topics(topics: dict[str, TopicInfo]) -> str:
    """One line per topic: name, type, message count."""
    if not topics:
        return "  (no topics)"
    width = max(len(t) for t in topics)
    return "\n".join(f"  {t.name:<{width}}  {t.msgtype}  ({t.count} msgs)" for t in topics.values())


def _score(name: str, good: tuple[str, ...], bad: tuple[str, ...] = ()) -> int:
    n = name.lower()
    return sum(2 for g in good if g in n) - sum(5 for b in bad if b in n)


def resolve_topics(
    topics: dict[str, TopicInfo], cfg: TopicsConfig, *, want_ids: bool, source: str = "recording"
) -> TopicsConfig:
    """Fill the topics left None by message type and name; check the given ones.

    Raises:
        RecordingError: for a configured topic the recording lacks (or of the
            wrong type), or when it has no image to segment or no depth/lidar;
            the message lists the recording's topics and types.
    """
    listing = describe_topics(topics)
    chosen: dict[str, Any] = cfg.model_dump()
    for role, types in _EXPECTED.items():
        name = chosen[role]
        if name is None:
            continue
        if name not in topics:
            raise RecordingError(f"{source} has no topic {name!r} ({role}); it holds:\n{listing}")
        if topics[name].msgtype not in types:
            raise RecordingError(
                f"{source}: topic {name!r} ({role}) is {topics[name].msgtype}, expected "
                f"{' or '.join(types)}; it holds:\n{listing}"
            )

    def pick(
        types: tuple[str, ...], good: tuple[str, ...], bad: tuple[str, ...] = ()
    ) -> str | None:
        taken = {v for v in chosen.values() if isinstance(v, str)}
        cands = [t for t in topics.values() if t.msgtype in types and t.name not in taken]
        cands = [t for t in cands if _score(t.name, (), bad) == 0] if bad else cands
        if not cands:
            return None
        return max(cands, key=lambda t: (_score(t.name, good), t.count)).name

    ids_words = ("instance", "label", "segment", "ids")
    if chosen["instance_ids"] is None and want_ids:
        chosen["instance_ids"] = pick((IMAGE,), ids_words, ("depth",))
        if chosen["instance_ids"] and not any(w in chosen["instance_ids"] for w in ids_words):
            chosen["instance_ids"] = None
    if chosen["depth"] is None and cfg.use_depth:
        chosen["depth"] = pick((IMAGE,), ("depth", "aligned"), ids_words)
        if chosen["depth"] and "depth" not in chosen["depth"].lower():
            chosen["depth"] = None
    if chosen["rgb"] is None:
        chosen["rgb"] = pick(
            (IMAGE,), ("color", "rgb", "image_raw", "rect"), ("depth", *ids_words)
        ) or pick((COMPRESSED,), ("color", "rgb", "image"), ("depth",))
    if chosen["lidar"] is None and cfg.use_lidar:
        chosen["lidar"] = pick((POINTCLOUD2,), ("points", "lidar", "velodyne", "cloud"))
    if chosen["camera_info"] is None:
        anchor = chosen["instance_ids"] if want_ids else chosen["rgb"]
        ns = anchor.rsplit("/", 1)[0] if anchor else ""
        chosen["camera_info"] = pick((CAMERA_INFO,), (ns, "color", "rgb") if ns else ("color",))
    if chosen["instance_classes"] is None and chosen["instance_ids"]:
        chosen["instance_classes"] = pick((STRING,), ("classes", "labels"))
    if not cfg.use_depth:
        chosen["depth"] = None
    if not cfg.use_lidar:
        chosen["lidar"] = None

    if want_ids and not chosen["instance_ids"]:
        raise RecordingError(
            f"{source} has no instance-id image topic (sensor_msgs/Image named like "
            f"*instance*/*label*) for the instance-ids segmenter; it holds:\n{listing}"
        )
    if not want_ids and not chosen["rgb"]:
        raise RecordingError(
            f"{source} has no colour image topic (sensor_msgs/Image or CompressedImage) "
            f"to segment; it holds:\n{listing}"
        )
    if not chosen["depth"] and not chosen["lidar"]:
        raise RecordingError(
            f"{source} has no depth image (sensor_msgs/Image named *depth*) and no lidar "
            f"(sensor_msgs/PointCloud2) topic; it holds:\n{listing}"
        )
    return TopicsConfig.model_validate(chosen)


@dataclass
class Progress:
    """Where a mapping run stands (handed to the progress callback)."""

    images: int = 0
    total_images: int = 0
    processed: int = 0
    skipped: dict[str, int] = field(default_factory=dict)
    notes: dict[str, int] = field(default_factory=dict)
    #: stable artifacts (counted at most every 0.25 s while mapping; at the end: the final map)
    artifacts: int = 0

    @property
    def skipped_total(self) -> int:
        return sum(self.skipped.values())


@dataclass
class MapResult:
    """The outcome of :func:`map_recording`."""

    topics: TopicsConfig
    progress: Progress
    artifacts: list[Artifact]
    map_path: Path
    markers_path: Path | None
    stats: dict[str, Any]
    wall_s: float
    #: corrupt chunks found (and skipped) in the recording; None: the reader does not check
    chunk_report: ChunkReport | None = None
    #: checkpoints that failed during the run (each was logged and retried)
    checkpoint_failures: int = 0
    #: CPU time of the process that read the recording [s]; None: read in this process
    reader_process_cpu_s: float | None = None


class _MarkerOutput:
    def __init__(self, path: Path | None, frame_id: str) -> None:
        self.path = path
        self.frame_id = frame_id
        self._writer: Any = None
        self._last: int | None = None
        self.error = ""
        if path is not None:
            from artmap.io.recording.writer import RecordingWriter

            self._writer = RecordingWriter(path, overwrite=True).__enter__()

    def write(self, stamp: int, stable: list[Artifact], temporary: list[Artifact]) -> None:
        """Write one MarkerArray; a write error stops the markers (one warning), not the run."""
        if self._writer is None:
            return
        try:
            self._write(stamp, stable, temporary)
        except (OSError, RecordingError) as exc:
            self.error = f"cannot write the markers {self.path}: {exc}"
            log.warning("%s; mapping goes on without markers", self.error)
            with contextlib.suppress(Exception):
                self._writer.close()
            self._writer = None

    def finish(self, stamp: int, artifacts: list[Artifact]) -> str:
        """The last MarkerArray, then close; returns the error that stopped the markers, or ''."""
        self.write(stamp, artifacts, [])
        try:
            self.close()
        except (OSError, RecordingError) as exc:
            self.error = f"cannot write the markers {self.path}: {exc}"
        return self.error

    def _write(self, stamp: int, stable: list[Artifact], temporary: list[Artifact]) -> None:
        if self._last is not None and stamp < self._last:
            stamp = self._last  # keep the output's time monotonic
        self._last = stamp
        specs = artifact_markers(stable, temporary)
        values = {"markers": [marker_values(s, self.frame_id, stamp) for s in specs]}
        self._writer.write("/artmap/markers", MARKER_ARRAY, stamp, values)

    def flush(self) -> None:
        if self._writer is None:
            return
        try:
            self._writer.flush()
        except OSError as exc:
            log.warning("cannot flush the markers %s: %s", self.path, exc)

    def due(self, stamp: int, every_ns: int) -> bool:
        return self._writer is not None and (self._last is None or stamp - self._last >= every_ns)

    def close(self) -> None:
        if self._writer is not None:
            writer, self._writer = self._writer, None
            writer.close()


def map_recording(
    path: str | Path,
    *,
    mapper: Any,
    segmenter: Any,
    recording: RecordingConfig | None = None,
    out_map: str | Path,
    markers: str | Path | None = None,
    intrinsics: CameraIntrinsics | None = None,
    progress: Callable[[Progress], None] | None = None,
    max_frames: int | None = None,
    open_reader: Callable[[Path], RecordingReader] | None = None,
    prefetch_process: bool | None = None,
) -> MapResult:
    """Map a ROS 1 / ROS 2 / MCAP recording.

    Args:
        path: the recording (``.bag``, ROS 2 bag folder or ``.db3``, ``.mcap``).
        mapper: an :class:`artmap.mapper.Mapper` (its config decides the sensors).
        segmenter: any segmenter; the ``instance-ids`` one reads the recording's
            instance-id topic instead of the colour image.
        recording: topics / frames / tolerances (auto-detection by default).
        out_map: the artifacts YAML (written atomically, checkpointed).
        markers: where to write the MarkerArray output (``.mcap`` or ``.bag``), or None.
        intrinsics: used when the recording has no CameraInfo.
        progress: called after every image with the run's :class:`Progress`.
        max_frames: stop after this many images.
        open_reader: opens the recording (default: :func:`open_recording`, by file type);
            ``artmap doctor`` passes one that watches the messages the run reads.
        prefetch_process: read, decode (and segment, for ``instance-ids``) in a second
            process while this one maps (:mod:`artmap.io.recording.prefetch`; the same
            map); None: when 2+ cores are available and ``open_reader`` is not given.

    SIGTERM stops the run as Ctrl-C does (the map so far is saved, then
    ``KeyboardInterrupt`` is raised), when this is called from the main thread.

    Raises:
        RecordingError: missing topics (listing what the recording holds), an
            unreadable recording, or one that breaks off part-way (the map up to
            that point is saved to ``out_map`` first).
    """
    t0 = time.perf_counter()
    _startup.wait_numba()  # an earlier run's set-up thread: none runs at the fork below
    cfg = recording or RecordingConfig()
    out_map = Path(out_map)
    want_ids = hasattr(segmenter, "update_labels")
    reader = (open_reader or open_recording)(Path(path))
    try:
        topics = reader.topics()
        resolved = resolve_topics(topics, cfg.topics, want_ids=want_ids, source=f"recording {path}")
        if resolved.camera_info is None and intrinsics is None:
            raise RecordingError(
                f"recording {path} has no sensor_msgs/CameraInfo topic; give the intrinsics "
                f"in the recording config; it holds:\n{describe_topics(topics)}"
            )
        if prefetch_process is None:
            from artmap.io.recording.prefetch import prefetch_process_available

            prefetch_process = open_reader is None and prefetch_process_available()
        with _sigterm_interrupts():
            return _run(
                reader, topics, resolved, cfg, mapper, segmenter, want_ids, out_map,
                Path(markers) if markers is not None else None, intrinsics, progress,
                max_frames, t0, prefetch_process,
            )  # fmt: skip
    finally:
        reader.close()


def _interrupt(signum: int, frame: Any) -> None:
    raise KeyboardInterrupt(f"signal {signum}")


@contextlib.contextmanager
def _sigterm_interrupts() -> Iterator[None]:
    """SIGTERM raises ``KeyboardInterrupt`` while mapping (the run saves the map, as for
    Ctrl-C); the handler before is restored. Only in the main thread (Python's rule)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = signal.signal(signal.SIGTERM, _interrupt)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, before)


def _give_static_map(mapper: Any, path: Path, topics: dict[str, TopicInfo], map_frame: str) -> None:
    """Hand the mapper the recording's occupancy map (``nav_msgs/OccupancyGrid`` on ``/map``)
    for ``lidar.static_map``: the robot was localized in it, so lidar returns on its walls
    are background. Read by a reader of its own before the run (a map is latched once,
    usually at the start); a map that cannot be read or is in another frame is a warning.
    ``identity.occupancy_map`` in the config takes precedence (the Mapper read it). A map
    whose environment is unknown gets the grid's hash (name ``identity.environment`` or
    ``map``), so maps of the same site merge and maps of other sites are refused."""
    if find_map_topic(topics) is None or not hasattr(mapper, "set_static_map"):
        return
    identity = getattr(getattr(mapper, "config", None), "identity", None)
    if identity is not None and identity.occupancy_map:
        return  # the config names the map (identity.occupancy_map): the Mapper read that one
    try:
        found = occupancy_from_recording(path)
    except RecordingError as exc:
        log.warning("static map not used: %s", exc)
        return
    if found is None:
        return
    topic, grid = found
    if grid.frame_id != map_frame:
        log.warning("static map not used: %s is in frame %r, the map frame is %r", topic,
                    grid.frame_id, map_frame)  # fmt: skip
        return
    mapper.set_static_map(grid)
    if getattr(mapper, "environment", ()) is None:  # the map's identity: this grid's hash
        from artmap.core.artifact_map import Environment
        from artmap.io.occupancy_map import grid_sha256

        name = identity.environment if identity is not None and identity.environment else "map"
        mapper.environment = Environment(name, grid_sha256(grid))


class RecordingSource:
    """A recording as a :class:`artmap.run.FrameSource`: messages matched, frames built.

    Static TF is read first; then the anchor images (colour, or instance ids for the
    ``instance-ids`` segmenter) are matched with their nearest depth / lidar partners
    and built into frames with the TF so far (a frame that cannot be built is an item
    with its skip reason). A recording that breaks off part-way ends the items after
    those fully read before the damage; :attr:`corrupt` holds the error.
    """

    def __init__(
        self,
        reader: RecordingReader,
        topics: dict[str, TopicInfo],
        resolved: TopicsConfig,
        cfg: RecordingConfig,
        *,
        segmenter: Any,
        want_ids: bool,
        intrinsics: CameraIntrinsics | None = None,
        max_frames: int | None = None,
    ) -> None:
        self.reader, self.topics, self.resolved, self.cfg = reader, topics, resolved, cfg
        self.segmenter, self.want_ids, self.max_frames = segmenter, want_ids, max_frames
        self.tf = TfBuffer(
            max_extrapolation_s=cfg.sync.tf_extrapolation_s, cache_s=cfg.sync.tf_cache_s
        )
        self.builder = FrameBuilder(cfg, self.tf, intrinsics)
        self.anchor = resolved.instance_ids if want_ids else resolved.rgb
        assert self.anchor is not None
        self.roles: dict[str, str] = {}
        tolerances = {}
        if resolved.depth:
            self.roles[resolved.depth] = "depth"
            tolerances["depth"] = int(cfg.sync.depth_tolerance_s * 1e9)
        if resolved.lidar:
            self.roles[resolved.lidar] = "lidar"
            tolerances["lidar"] = int(cfg.sync.lidar_tolerance_s * 1e9)
        self.matcher = StreamMatcher(tolerances, int(cfg.sync.lookahead_s * 1e9))
        self.total = topics[self.anchor].count
        if max_frames is not None:
            self.total = min(self.total, max_frames)
        self.images = 0  # anchor images read
        self.camera_info: Any = None
        self._labels: list[tuple[int, str]] = []
        self._applied: str | None = None
        self.poses = PoseCovariances(int(cfg.sync.pose_covariance_tolerance_s * 1e9))
        #: notes the source counts between frames (merged into the run's notes)
        self.notes: dict[str, int] = {}
        #: the error that ended a damaged recording (None: read to the end)
        self.corrupt: CorruptRecordingError | None = None

    def _apply_labels(self, stamp: int) -> None:
        labels = self._labels
        i = bisect.bisect_right([t for t, _ in labels], stamp) - 1
        data = labels[max(i, 0)][1] if labels else None
        if data is not None and data is not self._applied:
            self.segmenter.update_labels(data)
            self._applied = data
        if i > 0:
            del labels[:i]  # anchors come in time order: older labels are done

    def _item(self, stamp: int, anchor: Any, partners: dict[str, Any]) -> SourceItem:
        if self.want_ids:
            self._apply_labels(stamp)
        parts = FrameParts(
            stamp=stamp,
            anchor=anchor,
            anchor_is_ids=self.want_ids,
            depth=partners.get("depth"),
            lidar=partners.get("lidar"),
            camera_info=self.camera_info,
            pose_covariance=self.poses.nearest(stamp),
        )
        try:
            inputs = self.builder.build(parts)
        except SkipFrame as skip:
            return SourceItem(stamp, skip=skip.reason)
        return SourceItem(
            stamp, frame=inputs.frame, image=inputs.segmenter_input, notes=inputs.notes
        )

    def __iter__(self) -> Iterator[SourceItem]:
        cfg, resolved, topics, matcher = self.cfg, self.resolved, self.topics, self.matcher
        try:
            if cfg.topics.tf_static in topics:  # static TF first: it is often recorded late
                for rm in self.reader.messages([cfg.topics.tf_static]):
                    self.tf.add_tf_message(rm.msg, static=True)
            wanted = [t for t in (self.anchor, resolved.depth, resolved.lidar,
                                  resolved.camera_info, resolved.instance_classes,
                                  resolved.pose_covariance, cfg.topics.tf)
                      if t and t in topics]  # fmt: skip
            stop = False
            for rm in self.reader.messages(wanted):
                self._read(rm)
                if rm.topic == self.anchor:
                    if self.max_frames is not None and self.images >= self.max_frames:
                        stop = True
                    else:
                        self.images += 1
                        matcher.add_anchor(header_stamp(rm.msg), rm.msg, rm.log_time)
                for ready in matcher.ready(rm.log_time):
                    yield self._item(*ready)
                if stop and not matcher.pending:
                    break
        except CorruptRecordingError as exc:
            self.corrupt = exc  # what was fully read before the damage is still mapped
        for ready in matcher.flush():
            yield self._item(*ready)

    def _read(self, rm: Any) -> None:
        """Take in one message that is not an anchor image."""
        topic = rm.topic
        if topic == self.cfg.topics.tf:
            try:
                self.tf.add_tf_message(rm.msg)
            except RecordingError:  # e.g. a NaN quaternion: drop it, count it
                self.notes["invalid TF message dropped"] = (
                    self.notes.get("invalid TF message dropped", 0) + 1
                )
        elif topic == self.resolved.camera_info:
            self.camera_info = rm.msg
        elif topic == self.resolved.instance_classes:  # no header: keyed by log time
            self._labels.append((rm.log_time, rm.msg.data))
        elif topic == self.resolved.pose_covariance:
            self.poses.add(rm.msg)
        elif topic in self.roles:
            self.matcher.add(self.roles[topic], header_stamp(rm.msg), rm.msg)


class _ProgressSink:
    """Keeps :class:`Progress` in step with the run and calls the progress callback."""

    #: how often the stable artifacts are counted [s, wall clock] (counting copies them all)
    COUNT_EVERY_S = 0.25

    def __init__(self, source: Any, callback: Callable[[Progress], None] | None):
        self.source = source
        self.callback = callback
        self.progress = Progress(total_images=source.total)
        self._counted = -float("inf")

    def _update(self, state: RunState) -> None:
        p = self.progress
        p.images = self.source.images
        p.processed = state.processed
        p.skipped = state.skipped
        p.notes = {**state.notes}
        for note, n in self.source.notes.items():
            p.notes[note] = p.notes.get(note, 0) + n

    def on_frame(self, state: RunState) -> None:
        self._update(state)
        now = time.perf_counter()
        if now - self._counted >= self.COUNT_EVERY_S:  # a snapshot of every stable artifact
            self._counted = now
            self.progress.artifacts = len(state.mapper.stable_artifacts())
        if self.callback is not None:
            self.callback(self.progress)

    def finish(self, state: RunState) -> None:
        self._update(state)
        self.progress.artifacts = len(state.mapper.stable_artifacts())


class _MarkerSink:
    """The MarkerArray output as a run sink: every ``every_ns`` of recording time, and last."""

    def __init__(self, out: _MarkerOutput, every_ns: int) -> None:
        self.out = out
        self.every_ns = every_ns
        self.error = ""

    def on_frame(self, state: RunState) -> None:
        stamp = state.last_stamp
        if self.out.due(stamp, self.every_ns):
            mapper: Any = state.mapper
            self.out.write(stamp, mapper.stable_artifacts(), mapper.temporary_artifacts())

    def finish(self, state: RunState) -> None:
        self.error = self.out.finish(max(state.last_stamp, 0), state.artifacts.get("map", []))


def _run(
    reader: RecordingReader,
    topics: dict[str, TopicInfo],
    resolved: TopicsConfig,
    cfg: RecordingConfig,
    mapper: Any,
    segmenter: Any,
    want_ids: bool,
    out_map: Path,
    markers_path: Path | None,
    intrinsics: CameraIntrinsics | None,
    progress_cb: Callable[[Progress], None] | None,
    max_frames: int | None,
    t0: float,
    prefetch_process: bool = False,
) -> MapResult:
    source: Any = RecordingSource(
        reader, topics, resolved, cfg, segmenter=segmenter, want_ids=want_ids,
        intrinsics=intrinsics, max_frames=max_frames,
    )  # fmt: skip
    if prefetch_process:
        from artmap.io.recording.prefetch import ProcessSource

        try:
            source = ProcessSource(source, segment=want_ids)
            source.start()  # reading starts while the static map is read here
        except OSError as exc:  # no memory for the ring, no process left (EAGAIN)
            log.warning("cannot start the reading process (%s); reading in this one", exc)
            source, prefetch_process = source.source, False
    _startup.warm_numba()  # while the static map is read and the first frame comes
    try:
        _give_static_map(mapper, reader.path, topics, cfg.frames.map)
        out = _MarkerOutput(markers_path, cfg.frames.map)
        markers = _MarkerSink(out, int(cfg.markers_every_s * 1e9))
        progress = _ProgressSink(source, progress_cb)
        save = SaveMap(
            out_map, every_s=cfg.checkpoint_every_s, every_frames=cfg.checkpoint_every_frames,
            on_checkpoint=markers.out.flush,  # the markers so far reach the disk too
        )  # fmt: skip
        state = run_frames(source, mapper, segmenter=segmenter, sinks=[markers, save, progress])
    finally:
        if prefetch_process:
            source.close()  # the producer ends with the run, however it ends
    artifacts = state.artifacts["map"]
    if markers.error:
        raise RecordingError(f"{markers.error}; the map was saved to {out_map}")
    if source.corrupt is not None:
        raise RecordingError(
            f"{source.corrupt}\nmapped {state.processed} frames before that; the map "
            f"({len(artifacts)} artifacts) was saved to {out_map}"
        ) from source.corrupt
    return MapResult(
        topics=resolved,
        progress=progress.progress,
        artifacts=artifacts,
        map_path=out_map,
        markers_path=markers_path,
        stats=dict(mapper.stats.__dict__),
        wall_s=time.perf_counter() - t0,
        chunk_report=getattr(reader, "chunk_report", None),
        checkpoint_failures=getattr(mapper, "checkpoint_failures", 0),
        reader_process_cpu_s=getattr(source, "producer_cpu_s", None),
    )
