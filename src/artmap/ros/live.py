"""The ROS-independent core of a live node: frames in, artifacts and markers out.

A node's callbacks hand synchronised messages to :meth:`LiveMapper.submit`,
which never blocks: the newest frame waits in a one-slot mailbox (an older
waiting one is dropped and counted) for the worker thread that decodes,
segments and maps it. The core's stabilizer runs in its own thread
(``manager.stabilizer: thread``). Checkpoints are written from the worker;
:meth:`LiveMapper.shutdown` finalizes and saves the map.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Iterable
from pathlib import Path
from typing import Any

from artmap.config import ArtmapConfig, LiveConfig, RecordingConfig, load_config, with_overrides
from artmap.core.class_filter import ClassFilter
from artmap.core.types import Artifact
from artmap.errors import ArtmapError
from artmap.io.recording.assemble import FrameBuilder, FrameParts, PoseCovariances, SkipFrame
from artmap.io.recording.markers import MarkerSpec, artifact_markers
from artmap.io.recording.tf import TfBuffer
from artmap.run import RunLoop, SaveMap, SourceItem

log = logging.getLogger(__name__)

#: every node parameter that sets a config field -> its dotted key (the ``live:`` section's
#: fields keep their names); ``~config`` names the YAML file they override
PARAM_KEYS: dict[str, str] = {
    "sensors": "sensors",
    "classes": "classes",
    "map_frame": "recording.frames.map",
    "base_frame": "recording.frames.base",
    "camera_frame": "recording.frames.camera",
    "lidar_frame": "recording.frames.lidar",
    "depth_scale": "recording.depth_scale",
    "motion_compensation": "recording.sync.motion_compensation",
    "pose_covariance_tolerance_s": "recording.sync.pose_covariance_tolerance_s",
    "checkpoint_every_s": "recording.checkpoint_every_s",
    "checkpoint_every_frames": "recording.checkpoint_every_frames",
    **{name: f"live.{name}" for name in LiveConfig.model_fields},
}
#: parameters whose empty value ("", 0) means None in the config (a ROS parameter has no null)
_EMPTY_IS_NONE = {"sensors", "base_frame", "camera_frame", "lidar_frame", "checkpoint_every_frames"}


class NodeParams:
    """The node's parameters as given (ROS private parameters; docs/ros.md), over ``~config``.

    ``NodeParams(config="artmap.yaml", lidar_topic="/velodyne_points", depth_scale=0.001)``:
    every name of :data:`PARAM_KEYS` overrides one field of the config file (or of the
    defaults); nothing here has a default of its own. Reading a parameter
    (``params.map_frame``) gives the value in effect, from :meth:`artmap_config`.
    """

    def __init__(self, config: str = "", **values: Any) -> None:
        unknown = set(values) - set(PARAM_KEYS)
        if unknown:
            raise TypeError(f"NodeParams: unknown parameters {sorted(unknown)}")
        self.config = config
        self.values = values
        self.extra: dict[str, Any] = {}
        self._resolved: ArtmapConfig | None = None

    @classmethod
    def from_mapping(cls, values: dict[str, Any]) -> NodeParams:
        """Parameters from a dict (unknown keys are kept in ``extra``)."""
        p = cls(
            config=str(values.get("config") or ""),
            **{k: v for k, v in values.items() if k in PARAM_KEYS},
        )
        p.extra = {k: v for k, v in values.items() if k not in PARAM_KEYS and k != "config"}
        return p

    @staticmethod
    def names() -> list[str]:
        """Every parameter name the node reads (``config`` and :data:`PARAM_KEYS`)."""
        return ["config", *PARAM_KEYS]

    def overrides(self) -> dict[str, Any]:
        """The given parameters as :func:`artmap.config.with_overrides` keys."""
        out: dict[str, Any] = {}
        for name, value in self.values.items():
            if name == "classes" and isinstance(value, str):
                value = [c.strip() for c in value.split(",") if c.strip()] or None
            elif name in _EMPTY_IS_NONE and value in ("", 0):
                value = None
            if name in ("sensors", "classes") and value is None:
                continue  # "" / None: the config's sensors and classes
            out[PARAM_KEYS[name]] = value
        return out

    def artmap_config(self) -> ArtmapConfig:
        """``~config`` (or the defaults) with the given parameters applied, validated once."""
        if self._resolved is None:
            cfg = load_config(self.config) if self.config else ArtmapConfig()
            source = f"{self.config or '<defaults>'} with the node parameters"
            self._resolved = with_overrides(cfg, self.overrides(), source)
        return self._resolved

    def recording_config(self) -> RecordingConfig:
        """The ``recording:`` section in effect (frames, sync, depth scale, checkpoints)."""
        return self.artmap_config().recording

    def __getattr__(self, name: str) -> Any:
        if name.startswith("_") or name not in PARAM_KEYS:
            raise AttributeError(name)
        value: Any = self.artmap_config()
        for part in PARAM_KEYS[name].split("."):
            value = getattr(value, part)
        return value

    def __repr__(self) -> str:
        return f"NodeParams(config={self.config!r}, {self.values!r})"

    def build_segmenter(self, classes: ClassFilter | None = None) -> Any:
        """The segmenter the parameters name; ``classes``: the runtime class filter it shares
        (the mapper's, so a class change reaches the segmenter before mask decoding)."""
        from artmap.perception import build_segmenter

        live = self.artmap_config().live
        return build_segmenter(
            live.segmenter,
            model=live.model or None,
            names=live.names or None,
            classes=classes,
            conf=live.conf,
            iou=live.iou,
            providers=[p for p in live.providers.split(",") if p] or None,
        )


class LiveMapper:
    """Mapper + segmenter + TF for a live node; thread-safe, callbacks never block.

    Args:
        params: the node parameters; segmenter: overrides ``params.segmenter``.
    """

    def __init__(self, params: NodeParams, segmenter: Any | None = None) -> None:
        from artmap.mapper import Mapper

        self.params = params
        self.config = params.artmap_config()
        self.tf = TfBuffer(max_extrapolation_s=0.05, cache_s=30.0)
        self.recording = self.config.recording
        self.builder = FrameBuilder(self.recording, self.tf)
        self.mapper = Mapper(self.config, frame_id=self.recording.frames.map)
        if segmenter is None:  # shares the mapper's class filter: set_classes reaches it
            segmenter = params.build_segmenter(self.mapper.class_filter)
        self.segmenter = segmenter
        self.wants_ids = hasattr(self.segmenter, "update_labels")
        self.output = Path(self.config.live.output).expanduser()
        self.camera_info: Any = None
        self.poses = PoseCovariances(int(self.recording.sync.pose_covariance_tolerance_s * 1e9))
        self.frames_dropped = 0
        # the run loop's step (the segmenter runs outside the lock, so no detections here)
        self.loop = RunLoop(self.mapper, sinks=[SaveMap(
            self.output, every_s=self.recording.checkpoint_every_s,
            every_frames=self.recording.checkpoint_every_frames, final=False,
        )])  # fmt: skip
        self._slot: FrameParts | None = None
        self._cond = threading.Condition()
        self._lock = threading.Lock()  # guards the mapper between worker and class changes
        self._stop = False
        self._saved: Path | None = None
        self._worker = threading.Thread(target=self._run, name="artmap-live", daemon=True)
        self._worker.start()

    # ------------------------------------------------------------------ inputs
    def add_tf(self, msg: Any, static: bool = False) -> None:
        try:
            self.tf.add_tf_message(msg, static=static)
        except Exception as exc:  # a bad transform must not kill the callback thread
            log.warning("dropping TF message: %s", exc)

    def set_camera_info(self, msg: Any) -> None:
        self.camera_info = msg

    @property
    def processed(self) -> int:
        """Frames mapped so far."""
        return self.loop.state.processed

    @property
    def skipped(self) -> dict[str, int]:
        """Frames skipped so far, by reason."""
        return self.loop.state.skipped

    def add_pose_covariance(self, msg: Any) -> None:
        """A PoseWithCovarianceStamped or Odometry message (``pose_covariance_topic``)."""
        self.poses.add(msg)

    def set_occupancy_grid(self, msg: Any) -> None:
        """A ``nav_msgs/OccupancyGrid`` (``map_topic``): the mapper's static map from now on
        (``lidar.static_map``); a bad grid or one in another frame is logged and ignored."""
        from artmap.io.recording.occupancy import grid_from_message

        try:
            grid = grid_from_message(msg)
        except ArtmapError as exc:
            log.warning("static map not used: %s", exc)
            return
        if grid.frame_id != self.recording.frames.map:
            log.warning("static map not used: the grid is in frame %r, the map frame is %r",
                        grid.frame_id, self.recording.frames.map)  # fmt: skip
            return
        self.mapper.set_static_map(grid)
        log.info("static map: %d x %d cells at %g m", grid.width, grid.height, grid.resolution)

    def set_labels(self, text: str) -> None:
        if self.wants_ids:
            self.segmenter.update_labels(text)

    def submit(self, anchor: Any, depth: Any = None, lidar: Any = None) -> None:
        """Queue one synchronised set (non-blocking; an unprocessed older set is dropped)."""
        from artmap.io.recording.messages import header_stamp

        stamp = header_stamp(anchor)
        parts = FrameParts(
            stamp=stamp,
            anchor=anchor,
            anchor_is_ids=self.wants_ids,
            depth=depth,
            lidar=lidar,
            camera_info=self.camera_info,
            pose_covariance=self.poses.nearest(stamp),
        )
        with self._cond:
            if self._slot is not None:
                self.frames_dropped += 1
            self._slot = parts
            self._cond.notify()

    def set_classes(self, classes: Iterable[str] | None) -> None:
        """Change the mapped classes at run time (None or empty: all)."""
        wanted = None if classes is None else [c for c in classes if c]
        self.mapper.set_classes(wanted or None)

    # ------------------------------------------------------------------ outputs
    def markers(self) -> list[MarkerSpec]:
        return artifact_markers(self.mapper.stable_artifacts(), self.mapper.temporary_artifacts())

    def stable_artifacts(self) -> list[Artifact]:
        return self.mapper.stable_artifacts()

    def save(self) -> Path:
        with self._lock:
            return self.mapper.save(self.output)

    # ------------------------------------------------------------------ worker
    def _run(self) -> None:
        while True:
            with self._cond:
                while self._slot is None and not self._stop:
                    self._cond.wait(0.5)
                if self._stop and self._slot is None:
                    return
                parts, self._slot = self._slot, None
            try:
                self._process(parts)
            except Exception:  # keep the node alive; the traceback goes to the log
                log.exception("frame at %s failed", parts.stamp if parts else "?")

    def _process(self, parts: FrameParts | None) -> None:
        """One frame through the run loop's step (its checkpoint sink saves the map)."""
        if parts is None:
            return
        try:
            inputs = self.builder.build(parts)
        except SkipFrame as skip:
            item = SourceItem(parts.stamp, skip=skip.reason)
        else:
            detections = self.segmenter.segment(inputs.segmenter_input)
            item = SourceItem(parts.stamp, frame=inputs.frame, detections=detections)
        with self._lock:
            if self._saved is None:
                self.loop.step(item)

    def shutdown(self) -> Path:
        """Stop the worker (after the frame in progress), finalize and save the map.

        Raises:
            ArtmapError: the save failed (one line naming the last good checkpoint).
        """
        with self._cond:
            self._stop = True
            self._slot = None
            self._cond.notify()
        self._worker.join(timeout=30.0)
        with self._lock:
            if self._saved is None:
                self.mapper.finalize()
                self._saved = self.mapper.save_final(self.output)
        return self._saved
