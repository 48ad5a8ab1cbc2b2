"""``artmap doctor``: check a recording before mapping it, and say what to fix.

:func:`diagnose_recording` runs the recording through the same code as
``artmap map`` (:func:`~artmap.io.recording.mapping.map_recording`: topic
auto-detection, time matching, TF, frame assembly) with a mapper that only
watches the frames, and a reader wrapper that watches every message the run
reads. From what it saw it makes one :class:`Check` per question (topics,
depth units, CameraInfo, TF, time offsets, the map's up axis, the lidar-camera
extrinsic, skipped frames), each ``ok``, ``warn`` or ``fail``. A ``fail`` means
``artmap map`` would stop, map nothing, or make a wrong map.
"""

from __future__ import annotations

import logging
import math
import tempfile
from collections.abc import Iterable, Iterator
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any, Literal

import numpy as np

from artmap.config import ArtmapConfig
from artmap.core.extrinsic_check import (
    LidarDepthSample,
    depth_edges,
    refine_extrinsic,
    robust_spread,
)
from artmap.core.geometry import transform_points
from artmap.core.types import CameraIntrinsics, Detection, Frame, SensorSetup
from artmap.io.recording.config import RecordingConfig, TopicsConfig
from artmap.io.recording.errors import RecordingError, TfLookupError
from artmap.io.recording.mapping import (
    CAMERA_INFO,
    Progress,
    map_recording,
    resolve_topics,
)
from artmap.io.recording.messages import (
    camera_info_to_intrinsics,
    header_stamp,
    image_to_depth,
    strip_slash,
)
from artmap.io.recording.messages import field as msg_field
from artmap.io.recording.readers import RecordedMessage, RecordingReader, TopicInfo, open_recording
from artmap.io.recording.tf import TfBuffer
from artmap.mapper import Mapper

log = logging.getLogger(__name__)

Verdict = Literal["ok", "warn", "fail"]
_RANK = {"ok": 0, "warn": 1, "fail": 2}

#: exit code of ``artmap doctor`` when a check failed (0: none failed)
EXIT_FAILED = 1

#: typical depth scales [m per 16UC1 unit]: millimetres, TUM's 1/5000, 1/10000, metres
KNOWN_DEPTH_SCALES = (0.001, 0.0002, 0.0001, 1.0)
#: medians of an RGB-D camera's valid depth outside this range mean wrong units [m]
PLAUSIBLE_DEPTH_M = (0.15, 12.0)
#: an extrinsic correction above these is reported as an error
MAX_ANGLE_DEG = 1.5
MAX_SHIFT_M = 0.04


@dataclass(frozen=True, slots=True)
class Check:
    """One line of the report: what was checked, the verdict and what to do."""

    name: str
    verdict: Verdict
    message: str
    details: dict[str, Any] = field(default_factory=dict)


@dataclass(frozen=True, slots=True)
class TopicRow:
    """A topic of the recording; ``rate_hz`` from its stamps (None: not read), ``role`` when picked."""

    name: str
    msgtype: str
    count: int
    rate_hz: float | None
    role: str | None


@dataclass(frozen=True, slots=True)
class DoctorReport:
    """Everything :func:`diagnose_recording` found."""

    recording: str
    format: str
    topics: tuple[TopicRow, ...]
    checks: tuple[Check, ...]
    images: int
    processed: int
    skipped: dict[str, int]
    notes: dict[str, int]

    @property
    def verdict(self) -> Verdict:
        """The worst verdict of the checks."""
        worst: Verdict = "ok"
        for c in self.checks:
            if _RANK[c.verdict] > _RANK[worst]:
                worst = c.verdict
        return worst

    def check(self, name: str) -> Check:
        """The check called ``name`` (KeyError when it was not made)."""
        for c in self.checks:
            if c.name == name:
                return c
        raise KeyError(name)

    def exit_code(self, strict: bool = False) -> int:
        """0 unless a check failed (or, with ``strict``, warned): then :data:`EXIT_FAILED`."""
        bad = ("warn", "fail") if strict else ("fail",)
        return EXIT_FAILED if self.verdict in bad else 0

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-able data, with the overall verdict."""
        return {**asdict(self), "verdict": self.verdict}


# ----------------------------------------------------------------------------- watching the run


class _Watch:
    """What the run read: stamps per topic, CameraInfo, sampled depth, the TF tree."""

    def __init__(self, cfg: RecordingConfig, depth_topic: str | None, depth_every: int) -> None:
        self.cfg = cfg
        self.tf = TfBuffer(max_extrapolation_s=cfg.sync.tf_extrapolation_s)
        self.log_times: dict[str, list[int]] = {}
        self.stamps: dict[str, list[int]] = {}
        self.frame_ids: dict[str, str] = {}
        self.sizes: dict[str, set[tuple[int, int]]] = {}
        self.encodings: dict[str, set[str]] = {}
        self.depth_topic = depth_topic
        self.depth_every = max(1, depth_every)
        self.depths: list[tuple[Any, float]] = []
        self.bad_tf = 0
        self.camera_info: Any = None
        self.camera_info_time: int | None = None
        self.camera_matrices: set[tuple[float, ...]] = set()

    def see(self, rm: RecordedMessage) -> None:
        msg = rm.msg
        self.log_times.setdefault(rm.topic, []).append(rm.log_time)
        if rm.topic in (self.cfg.topics.tf, self.cfg.topics.tf_static):
            try:
                self.tf.add_tf_message(msg, static=rm.topic == self.cfg.topics.tf_static)
            except RecordingError:
                self.bad_tf += 1
            return
        head = getattr(msg, "header", None)
        if head is not None:
            self.stamps.setdefault(rm.topic, []).append(header_stamp(msg))
            self.frame_ids.setdefault(rm.topic, strip_slash(head.frame_id))
        if hasattr(msg, "height") and hasattr(msg, "width"):
            self.sizes.setdefault(rm.topic, set()).add((int(msg.height), int(msg.width)))
        if hasattr(msg, "encoding"):
            self.encodings.setdefault(rm.topic, set()).add(str(msg.encoding))
        if rm.msgtype == CAMERA_INFO:
            if self.camera_info is None:
                self.camera_info, self.camera_info_time = msg, rm.log_time
            self.camera_matrices.add(tuple(np.asarray(msg_field(msg, "k", "K"), float).tolist()))
        if (
            rm.topic == self.depth_topic
            and (len(self.stamps[rm.topic]) - 1) % self.depth_every == 0
        ):
            try:
                self.depths.append(image_to_depth(msg, self.cfg.depth_scale))
            except RecordingError as exc:
                log.info("undecodable depth image: %s", exc)


class _TapReader:
    """A :class:`RecordingReader` that shows each message it yields to a :class:`_Watch`."""

    def __init__(self, inner: RecordingReader, watch: _Watch) -> None:
        self.inner = inner
        self.watch = watch
        self.path = inner.path
        self.format = inner.format

    def topics(self) -> dict[str, TopicInfo]:
        return self.inner.topics()

    def messages(self, topics: Iterable[str]) -> Iterator[RecordedMessage]:
        for rm in self.inner.messages(topics):
            self.watch.see(rm)
            yield rm

    @property
    def chunk_report(self) -> Any:
        """The wrapped reader's chunk checks (None where it makes none)."""
        return getattr(self.inner, "chunk_report", None)

    def close(self) -> None:
        """Nothing: :func:`diagnose_recording` closes the reader it opened."""


class _ProbeMapper(Mapper):
    """A mapper that maps nothing: it counts what the frames lack and keeps a sample of them."""

    def __init__(self, config: ArtmapConfig, frame_id: str, every: int, keep: int) -> None:
        super().__init__(config, frame_id=frame_id)
        self.every, self.keep = max(1, every), keep
        self.seen = 0
        self.without: dict[str, int] = {}
        self.sample: list[Frame] = []

    def process(self, frame: Frame, detections: Any, *, on_error: str = "raise") -> list[Any]:
        self.seen += 1
        for what, value in (("depth", frame.depth), ("lidar", frame.lidar_points)):
            if value is None:
                self.without[what] = self.without.get(what, 0) + 1
        if (self.seen - 1) % self.every == 0 and len(self.sample) < self.keep:
            self.sample.append(frame)
        return []


class _NoDetections:
    """Stands in for the segmenter: the doctor does not segment."""

    def segment(self, image: Any) -> list[Detection]:
        return []


class _NoDetectionsFromIds(_NoDetections):
    """Stands in for the ``instance-ids`` segmenter (it reads the id topic, not the colour)."""

    def update_labels(self, data: Any) -> None:
        return None


# ----------------------------------------------------------------------------- the diagnosis


@dataclass
class _ProbeRun:
    """What running ``artmap map``'s loop over the recording (mapping nothing) left."""

    watch: _Watch
    tap: _TapReader
    probe: _ProbeMapper
    progress: Progress
    error: str | None  # why ``artmap map`` would stop (None: it would not)


def _probe_run(
    path: str | Path,
    reader: RecordingReader,
    cfg: RecordingConfig,
    acfg: ArtmapConfig,
    resolved: TopicsConfig,
    topics: dict[str, TopicInfo],
    anchor: str,
    *,
    instance_ids: bool,
    max_frames: int | None,
    sample_frames: int,
) -> _ProbeRun:
    """Run ``map_recording`` over the recording with a probe mapper and no segmenter."""
    n_anchor = topics[anchor].count
    if max_frames is not None:
        n_anchor = min(n_anchor, max_frames)
    every = max(1, math.ceil(n_anchor / max(sample_frames, 1)))
    n_depth = topics[resolved.depth].count if resolved.depth else 0
    watch = _Watch(cfg, resolved.depth, math.ceil(n_depth / max(sample_frames, 1)))
    tap = _TapReader(reader, watch)
    probe = _ProbeMapper(acfg, cfg.frames.map, every, sample_frames)
    seg = _NoDetectionsFromIds() if instance_ids else _NoDetections()
    progress = Progress()

    def keep(p: Progress) -> None:
        nonlocal progress
        progress = p

    run_error = None
    with tempfile.TemporaryDirectory(prefix="artmap-doctor-") as tmp:
        try:
            result = map_recording(
                path, mapper=probe, segmenter=seg, recording=cfg,
                out_map=Path(tmp) / "artifacts.yaml", progress=keep,
                max_frames=max_frames, open_reader=lambda _p: tap,
            )  # fmt: skip
            progress = result.progress
        except RecordingError as exc:
            run_error = _first_line(exc)
            log.info("artmap map would stop: %s", exc)
            if not watch.log_times:  # it stopped before reading: read for the statistics
                _read_all(tap, resolved, cfg, topics, anchor, max_frames)
    return _ProbeRun(watch, tap, probe, progress, run_error)


def _run_checks(
    path: str | Path, ctx: _Context, topics: dict[str, TopicInfo], run: _ProbeRun
) -> list[Check]:
    """Every check, in the report's order."""
    checks = [
        _check_topics(ctx.topics, topics, ctx.anchor, ctx.sensors),
        _check_integrity(path, run.tap.chunk_report),
        _check_camera_info(ctx, run.error),
    ]
    checks.extend(_check_depth_and_extrinsic(ctx))
    checks.extend(_check_tf(ctx))
    checks.append(_check_up_axis(ctx))
    checks.extend(_check_sync(ctx))
    checks.append(_check_skips(ctx, run.progress, run.error))
    return checks


def diagnose_recording(
    path: str | Path,
    recording: RecordingConfig | None = None,
    *,
    config: ArtmapConfig | None = None,
    instance_ids: bool = False,
    max_frames: int | None = None,
    sample_frames: int = 12,
) -> DoctorReport:
    """Check a recording the way ``artmap map`` would read it.

    Args:
        path: the recording (``.bag``, ROS 2 bag folder or ``.db3``, ``.mcap``).
        recording: topics / frames / tolerances / ``depth_scale`` (auto-detection by default).
        config: the artmap config (its ``sensors`` say whether depth or lidar is needed).
        instance_ids: check for ``--segmenter instance-ids`` (anchor: the id image).
        max_frames: read this many images at most.
        sample_frames: frames used for the depth and extrinsic statistics.

    Raises:
        RecordingError: when the recording cannot be opened at all.
    """
    cfg = recording or RecordingConfig()
    acfg = config or ArtmapConfig()
    reader = open_recording(path)
    try:
        topics = reader.topics()
        try:
            resolved = resolve_topics(
                topics, cfg.topics, want_ids=instance_ids, source=f"recording {path}"
            )
        except RecordingError as exc:
            checks = (Check("topics", "fail", _first_line(exc)),)
            rows = _topic_rows(topics, {}, None)
            return DoctorReport(str(path), reader.format, rows, checks, 0, 0, {}, {})
        anchor = resolved.instance_ids if instance_ids else resolved.rgb
        assert anchor is not None
        run = _probe_run(
            path, reader, cfg, acfg, resolved, topics, anchor,
            instance_ids=instance_ids, max_frames=max_frames, sample_frames=sample_frames,
        )  # fmt: skip
    finally:
        reader.close()

    ctx = _Context(cfg, resolved, anchor, run.watch, run.probe, instance_ids, acfg.sensors)
    progress = run.progress
    return DoctorReport(
        recording=str(path),
        format=reader.format,
        topics=_topic_rows(topics, run.watch.log_times, resolved),
        checks=tuple(_run_checks(path, ctx, topics, run)),
        images=progress.images,
        processed=progress.processed,
        skipped=dict(progress.skipped),
        notes=dict(progress.notes),
    )


def _first_line(exc: Exception) -> str:
    """An error's message without the topic listing ``artmap map`` appends."""
    return str(exc).split("; it holds:")[0].splitlines()[0].strip()


def _read_all(
    tap: _TapReader,
    resolved: TopicsConfig,
    cfg: RecordingConfig,
    topics: dict[str, TopicInfo],
    anchor: str,
    max_frames: int | None,
) -> None:
    """Read what a run would read, only to watch it (when the run stopped before reading)."""
    if cfg.topics.tf_static in topics:
        for _ in tap.messages([cfg.topics.tf_static]):
            pass
    wanted = {anchor, resolved.rgb, resolved.depth, resolved.lidar, resolved.camera_info,
              cfg.topics.tf}  # fmt: skip
    images = 0
    for rm in tap.messages([t for t in wanted if t and t in topics]):
        images += rm.topic == anchor
        if max_frames is not None and images >= max_frames:
            break


@dataclass
class _Context:
    cfg: RecordingConfig
    topics: TopicsConfig
    anchor: str
    watch: _Watch
    probe: _ProbeMapper
    instance_ids: bool
    sensors: SensorSetup = SensorSetup.FUSION
    depth_factor: float = 1.0  # what the depth must be multiplied by (the depth check's finding)

    @property
    def camera_frame(self) -> str:
        if self.cfg.frames.camera:
            return self.cfg.frames.camera
        for t in (self.topics.camera_info, self.topics.depth, self.anchor):
            if t and self.watch.frame_ids.get(t):
                return self.watch.frame_ids[t]
        return ""

    @property
    def lidar_frame(self) -> str:
        if self.cfg.frames.lidar:
            return self.cfg.frames.lidar
        return self.watch.frame_ids.get(self.topics.lidar or "", "")

    def stamps(self, topic: str | None) -> np.ndarray:
        return np.sort(np.asarray(self.watch.stamps.get(topic or "", []), dtype=np.int64))

    def intrinsics(self) -> CameraIntrinsics | None:
        try:
            return (
                None
                if self.watch.camera_info is None
                else camera_info_to_intrinsics(self.watch.camera_info)
            )
        except (RecordingError, ValueError):
            return None


def _topic_rows(
    topics: dict[str, TopicInfo], log_times: dict[str, list[int]], resolved: TopicsConfig | None
) -> tuple[TopicRow, ...]:
    roles: dict[str, str] = {}
    if resolved is not None:
        for role, name in resolved.model_dump().items():
            if isinstance(name, str) and name in topics:
                roles.setdefault(name, role)
    rows = []
    for t in topics.values():
        times = log_times.get(t.name, [])
        rate = None
        if len(times) >= 2 and times[-1] > times[0]:
            rate = (len(times) - 1) / ((max(times) - min(times)) * 1e-9)
        rows.append(TopicRow(t.name, t.msgtype, t.count, rate, roles.get(t.name)))
    return tuple(rows)


def _check_topics(
    resolved: TopicsConfig, topics: dict[str, TopicInfo], anchor: str, sensors: SensorSetup
) -> Check:
    picked = {k: v for k, v in resolved.model_dump().items()
              if isinstance(v, str) and v and k not in ("tf", "tf_static")}  # fmt: skip
    text = "picked " + ", ".join(f"{k}={v}" for k, v in picked.items())
    missing_tf = [t for t in (resolved.tf, resolved.tf_static) if t not in topics]
    details = {"picked": picked, "anchor": anchor}
    if sensors == SensorSetup.CAMERA and not resolved.depth:
        return Check("topics", "fail", f"{text}; sensors: camera needs a depth image", details)
    if sensors == SensorSetup.LIDAR and not resolved.lidar:
        return Check("topics", "fail", f"{text}; sensors: lidar needs a PointCloud2", details)
    if resolved.tf not in topics and resolved.tf_static not in topics:
        return Check("topics", "fail", f"{text}; no {resolved.tf} or {resolved.tf_static}", details)
    if sensors == SensorSetup.FUSION and not (resolved.depth and resolved.lidar):
        lacking = "lidar (PointCloud2)" if resolved.depth else "depth image"
        return Check("topics", "warn", f"{text}; no {lacking}: fusion runs on one sensor", details)
    if missing_tf:
        text += f" (no {', '.join(missing_tf)})"
    return Check("topics", "ok", text, details)


def _check_integrity(path: str | Path, report: Any) -> Check:
    if report is None:
        return Check("integrity", "ok", "this format's chunks are not checked")
    details = {"chunks": report.chunks, "corrupt": report.corrupt,
               "messages_lost": report.messages_lost, "without_crc": report.without_crc}  # fmt: skip
    if report.corrupt:
        return Check("integrity", "warn", report.summary(path) + " (artmap map --strict stops)",
                     details)  # fmt: skip
    unchecked = f", {report.without_crc} without a CRC" if report.without_crc else ""
    return Check("integrity", "ok", f"{report.chunks} chunks, none corrupt{unchecked}", details)


def _check_camera_info(ctx: _Context, run_error: str | None) -> Check:
    w = ctx.watch
    if not ctx.topics.camera_info:
        return Check("camera info", "fail", "no sensor_msgs/CameraInfo topic: artmap map stops "
                     "(record the camera's camera_info topic)")  # fmt: skip
    if w.camera_info is None:
        return Check("camera info", "fail", f"{ctx.topics.camera_info} has no messages")
    K = ctx.intrinsics()
    if K is None:
        return Check("camera info", "fail", f"{ctx.topics.camera_info}: no valid camera matrix K")
    msg = w.camera_info
    model = str(getattr(msg, "distortion_model", "") or "none")
    D = np.asarray(msg_field(msg, "d", "D"), dtype=np.float64).reshape(-1)
    details: dict[str, Any] = {
        "width": K.width, "height": K.height, "fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy,
        "distortion_model": model, "D": D.tolist(),
    }  # fmt: skip
    text = f"{K.width}x{K.height}, fx {K.fx:.1f} fy {K.fy:.1f} cx {K.cx:.1f} cy {K.cy:.1f}, {model}"
    problems: list[tuple[Verdict, str]] = []
    for role, topic in (("image", ctx.anchor), ("depth", ctx.topics.depth)):
        sizes = w.sizes.get(topic or "", set())
        bad = sorted(s for s in sizes if s != K.shape)
        if bad:
            h, wd = bad[0]
            what = "every frame is skipped" if role == "image" else "depth is dropped"
            problems.append(
                ("fail", f"{role} is {wd}x{h}, CameraInfo {K.width}x{K.height}: {what}")
            )
    if len(w.camera_matrices) > 1:
        problems.append(
            ("warn", f"K changes during the recording ({len(w.camera_matrices)} values)")
        )
    if np.any(np.abs(D) > 1e-6):
        problems.append(("warn", f"distortion D={np.round(D, 4).tolist()} is ignored: use the "
                         "rectified image (image_rect) and its CameraInfo"))  # fmt: skip
    early = sum(1 for t in w.log_times.get(ctx.anchor, []) if t < (w.camera_info_time or 0))
    if early:
        problems.append(("warn", f"{early} images come before the first CameraInfo (skipped)"))
    if not problems:
        return Check(
            "camera info", "ok", text + (", no distortion" if not D.any() else ""), details
        )
    verdict: Verdict = "fail" if any(v == "fail" for v, _ in problems) else "warn"
    return Check("camera info", verdict, text + "; " + "; ".join(m for _, m in problems), details)


_UNIT_NAMES = {0.001: "millimetres", 0.0002: "1/5000 m (TUM)", 0.0001: "1/10000 m", 1.0: "metres"}


def _snap_scale(scale: float) -> float:
    """The known depth scale within 15% of ``scale``, else ``scale`` rounded to 3 digits."""
    for known in KNOWN_DEPTH_SCALES:
        if abs(math.log(scale / known)) < math.log(1.15):
            return known
    return float(f"{scale:.3g}")


def _lidar_depth_pairs(ctx: _Context, factor: float) -> LidarDepthSample | None:
    """The sampled frames with depth and lidar (depth x ``factor``)."""
    depth_list, pts = [], []
    K = None
    for f in ctx.probe.sample:
        d = f.depth_metres()
        if d is None or f.lidar_points is None or f.T_camera_lidar is None:
            continue
        if K is None:
            K = f.intrinsics
        if f.intrinsics == K:
            depth_list.append(d)
            pts.append(transform_points(f.T_camera_lidar, f.lidar_points))
    if K is None:
        return None
    depths = np.stack(depth_list).astype(np.float32) * np.float32(factor)
    fidx = np.concatenate([np.full(len(p), i, dtype=np.int64) for i, p in enumerate(pts)])
    allp = np.concatenate(pts)
    stride = max(1, len(allp) // 60_000)
    return LidarDepthSample(allp[::stride], fidx[::stride], depths, depth_edges(depths), K)


def _check_depth(ctx: _Context) -> Check:
    topic = ctx.topics.depth
    if not topic:
        return Check("depth", "ok", "no depth topic: not used")
    samples = ctx.watch.depths
    encodings = ", ".join(sorted(ctx.watch.encodings.get(topic, set()))) or "?"
    if not samples:
        return Check("depth", "fail", f"{topic}: no decodable depth image ({encodings})")
    is_float = all(np.issubdtype(a.dtype, np.floating) for a, _ in samples)
    metres = [a.astype(np.float32) * np.float32(s) for a, s in samples]
    valid = np.concatenate([m[np.isfinite(m) & (m > 0)] for m in metres])
    fill = valid.size / sum(m.size for m in metres)
    median = float(np.median(valid)) if valid.size else math.nan
    unit = "m" if is_float else f"m (x depth_scale {ctx.cfg.depth_scale:g})"
    shown = f"{median:.0f}" if median >= 100 else f"{median:.3g}"
    text = f"{encodings}, median {shown} {unit}, fill {fill:.0%} ({len(samples)} images)"
    details: dict[str, Any] = {"encoding": encodings, "median_m": median, "fill": fill}
    factor, evidence = 1.0, ""
    pairs = _lidar_depth_pairs(ctx, 1.0)
    if pairs is not None:
        m = pairs.match()
        keep = m.valid & ~m.edge
        if keep.sum() >= 50:
            ratio = float(np.median(m.z[keep] / m.depth[keep]))
            details["lidar_over_depth"] = ratio
            if abs(math.log(ratio)) > math.log(1.1):
                factor, evidence = ratio, f"lidar ranges are {ratio:.4g} x the depth"
    if (
        factor == 1.0
        and math.isfinite(median)
        and not (PLAUSIBLE_DEPTH_M[0] <= median <= PLAUSIBLE_DEPTH_M[1])
    ):
        base = 1.0 if is_float else ctx.cfg.depth_scale
        cands = [s / base for s in KNOWN_DEPTH_SCALES]
        ok = [f for f in cands if PLAUSIBLE_DEPTH_M[0] <= median * f <= PLAUSIBLE_DEPTH_M[1]]
        if ok:
            factor = min(ok, key=lambda f: abs(math.log(median * f / 2.0)))
            evidence = f"{shown} m is implausible for a depth camera"
        else:
            factor, evidence = math.nan, f"{shown} m is implausible for a depth camera"
    if fill < 0.3 and factor == 1.0:
        return Check("depth", "warn", text + f"; only {fill:.0%} of pixels have depth", details)
    if factor == 1.0:
        return Check("depth", "ok", text, details)
    if not math.isfinite(factor):
        return Check("depth", "fail", f"{text}: {evidence}; no usual depth scale fits", details)
    ctx.depth_factor = factor
    scale = _snap_scale((1.0 if is_float else ctx.cfg.depth_scale) * factor)
    details["suggested_depth_scale"] = scale
    name = _UNIT_NAMES.get(scale, f"{scale:g} m")
    if is_float:
        fix = (f"the values look like {name}, but {encodings} is read as metres (depth_scale "
               f"applies to 16UC1 only): publish metres, or 16UC1 with depth_scale: {scale:g}")  # fmt: skip
    else:
        fix = f"the values look like {name}: set depth_scale: {scale:g}"
    return Check("depth", "fail", f"{text}; {evidence}; {fix}", details)


_CAMERA_AXES = ("x (pitch)", "y (yaw)", "z (roll)")


def _check_extrinsic(ctx: _Context) -> Check:
    if not (ctx.topics.depth and ctx.topics.lidar):
        return Check("extrinsic", "ok", "needs both depth and lidar: not checked")
    factor = ctx.depth_factor if math.isfinite(ctx.depth_factor) else 1.0
    pairs = _lidar_depth_pairs(ctx, factor)
    if pairs is None:
        return Check("extrinsic", "warn", "no frame has both depth and lidar: not checked")
    m = pairs.match()
    n_valid = int(m.valid.sum())
    if n_valid < 50:
        return Check("extrinsic", "warn", f"only {n_valid} lidar points land on valid depth")
    r = m.residual
    edge_frac = float(m.edge.sum() / n_valid)
    med, spread = float(np.median(r)), robust_spread(r)
    fit = refine_extrinsic(pairs)
    angle = math.degrees(fit.angle_rad)
    details = {"points": n_valid, "median_m": med, "spread_m": spread, "edge_fraction": edge_frac,
               "correction_deg": angle, "correction_m": fit.shift_m,
               "relative_error_before": fit.cost_before,
               "relative_error_after": fit.cost_after}  # fmt: skip
    text = (f"lidar - depth at {n_valid} points: median {med:+.3f} m, spread {spread:.3f} m, "
            f"{edge_frac:.0%} on depth edges")  # fmt: skip
    if factor != 1.0:
        text += f" (depth x {factor:.4g})"
    better = fit.cost_after < 0.8 * fit.cost_before
    if better and (angle > MAX_ANGLE_DEG or fit.shift_m > MAX_SHIFT_M):
        from scipy.spatial.transform import Rotation

        rv = Rotation.from_matrix(fit.correction[:3, :3]).as_rotvec()
        axis = _CAMERA_AXES[int(np.argmax(np.abs(rv)))]
        from artmap.core.params import ExtrinsicRefinementParams

        reach = ExtrinsicRefinementParams()  # what `artmap map` corrects by default
        within = angle <= reach.max_angle_deg and fit.shift_m <= reach.max_shift_m
        mapping = (
            "artmap map corrects this much itself (lidar.extrinsic_refinement, on by default"
            if within
            else f"more than artmap map corrects itself (lidar.extrinsic_refinement: "
            f"{reach.max_angle_deg:g} deg, {100 * reach.max_shift_m:g} cm"
        )
        return Check("extrinsic", "fail", (
            f"{text}: the lidar-camera extrinsic looks off by {angle:.1f} deg (about camera "
            f"{axis}) and {100 * fit.shift_m:.1f} cm: correcting it takes the mean relative "
            f"error from {fit.cost_before:.1%} to {fit.cost_after:.1%}; check the TF "
            f"{ctx.camera_frame} -> {ctx.lidar_frame}; {mapping}; docs/calibration.md)"),
            details)  # fmt: skip
    if abs(med) > 0.1:
        return Check("extrinsic", "warn", f"{text}: a {med:+.2f} m offset between the sensors",
                     details)  # fmt: skip
    return Check("extrinsic", "ok", f"{text}; no better extrinsic nearby", details)


def _check_depth_and_extrinsic(ctx: _Context) -> list[Check]:
    depth = _check_depth(ctx)  # sets ctx.depth_factor for the extrinsic check
    return [depth, _check_extrinsic(ctx)]


def _tf_gaps(tf: TfBuffer, target: str, source: str, stamps: np.ndarray) -> np.ndarray:
    """For each stamp: the largest time to the nearest sample of a dynamic edge between the frames."""
    ct, cs = tf.chain(target), tf.chain(source)
    common = next(f for f in cs if f in set(ct))  # the frames are connected: lookups worked
    edges = cs[: cs.index(common)] + ct[: ct.index(common)]
    gap = np.zeros(len(stamps), dtype=np.int64)
    for child in edges:
        e = tf.edge(child)
        if e is None or e[1] or not e[2]:
            continue
        gap = np.maximum(gap, np.abs(_nearest_offset(np.asarray(e[2], np.int64), stamps)))
    return gap


def _nearest_offset(sorted_stamps: np.ndarray, query: np.ndarray) -> np.ndarray:
    """Signed ``nearest - query`` for each query stamp against a sorted, non-empty array."""
    i = np.searchsorted(sorted_stamps, query)
    lo = sorted_stamps[np.clip(i - 1, 0, len(sorted_stamps) - 1)]
    hi = sorted_stamps[np.clip(i, 0, len(sorted_stamps) - 1)]
    return np.where(np.abs(lo - query) <= np.abs(hi - query), lo, hi) - query


def _why_no_tf(tf: TfBuffer, target: str, source: str, stamp: int) -> str:
    try:
        tf.lookup(target, source, stamp)
    except TfLookupError as exc:
        frames = tf.frames
        if target in frames and source in frames:
            ct, cs = tf.chain(target), tf.chain(source)
            if ct[-1] != cs[-1]:
                return (f"{' -> '.join(cs)} is not connected to {' -> '.join(ct)}: a transform "
                        f"between {cs[-1]!r} and the {ct[-1]!r} tree is missing")  # fmt: skip
        if frames and (target not in frames or source not in frames):
            return f"{exc}; TF frames: {', '.join(sorted(frames))}"
        return str(exc)
    return "ok"


def _check_tf_pair(
    ctx: _Context, name: str, target: str, source: str, stamps: np.ndarray
) -> tuple[Check, np.ndarray]:
    tf = ctx.watch.tf
    if not source:
        return Check(name, "fail", f"no {name.split()[-1]} frame id"), np.zeros(0, bool)
    if len(stamps) == 0:
        return Check(name, "warn", f"{target} -> {source}: no stamps to check"), np.zeros(0, bool)
    ok = np.array([tf.can_transform(target, source, int(t)) for t in stamps], dtype=bool)
    frac = float(ok.mean())
    details: dict[str, Any] = {"target": target, "source": source, "fraction": frac}
    if not ok.any():
        why = _why_no_tf(tf, target, source, int(stamps[0]))
        return Check(name, "fail", f"{target} -> {source}: missing for every image: {why}",
                     details), ok  # fmt: skip
    gap = _tf_gaps(tf, target, source, stamps[ok]) * 1e-9
    details |= {"gap_median_s": float(np.median(gap)), "gap_max_s": float(gap.max())}
    text = (f"{target} -> {source} for {frac:.0%} of images; nearest TF sample "
            f"median {1000 * np.median(gap):.0f} ms, max {1000 * gap.max():.0f} ms")  # fmt: skip
    if frac < 0.5:
        why = _why_no_tf(tf, target, source, int(stamps[~ok][0]))
        return Check(name, "fail", f"{text}; {why}", details), ok
    if frac < 1.0:
        return Check(name, "warn", text, details), ok
    if float(np.median(gap)) > 0.25:
        return Check(name, "warn", f"{text}: stale TF (interpolated over long gaps)", details), ok
    return Check(name, "ok", text, details), ok


def _anchor_sample(ctx: _Context, most: int = 400) -> np.ndarray:
    a = ctx.stamps(ctx.anchor)
    return a[:: max(1, math.ceil(len(a) / most))]


def _check_tf(ctx: _Context) -> list[Check]:
    a = _anchor_sample(ctx)
    cam, _ = _check_tf_pair(ctx, "tf camera", ctx.cfg.frames.map, ctx.camera_frame, a)
    if ctx.watch.bad_tf:
        bad = f"; {ctx.watch.bad_tf} invalid TF messages (NaN, zero quaternion) are dropped"
        cam = Check(cam.name, "warn" if cam.verdict == "ok" else cam.verdict, cam.message + bad,
                    cam.details | {"invalid_tf_messages": ctx.watch.bad_tf})  # fmt: skip
    out = [cam]
    if ctx.topics.lidar:
        lid, _ = _check_tf_pair(ctx, "tf lidar", ctx.camera_frame, ctx.lidar_frame, a)
        if lid.verdict == "fail" and ctx.sensors != SensorSetup.LIDAR:
            lid = Check(lid.name, "warn", lid.message + " (frames are mapped without lidar)",
                        lid.details)  # fmt: skip
        out.append(lid)
    return out


def _axis_name(v: np.ndarray) -> str:
    k = int(np.argmax(np.abs(v)))
    return ("+" if v[k] > 0 else "-") + "xyz"[k]


def _check_up_axis(ctx: _Context) -> Check:
    tf, mp, cam = ctx.watch.tf, ctx.cfg.frames.map, ctx.camera_frame
    Rs = []
    for t in _anchor_sample(ctx, 100):
        try:
            Rs.append(tf.lookup(mp, cam, int(t))[:3, :3])
        except TfLookupError:
            continue
    if not Rs:
        return Check("up axis", "warn", f"no {mp} -> {cam} pose: not checked")
    R = np.stack(Rs)
    down = R[:, :, 1].mean(axis=0)
    forward = R[:, :, 2].mean(axis=0)
    up = -down / max(float(np.linalg.norm(down)), 1e-9)
    tilt = math.degrees(math.acos(max(-1.0, min(1.0, float(up[2])))))
    details = {"camera_down_in_map": down.tolist(), "tilt_deg": tilt}
    if forward[2] > 0.8:
        return Check("up axis", "fail", (
            f"{cam}'s z axis points up in {mp}: it looks like a body frame (x forward, z up), "
            "not an optical frame (x right, y down, z forward); set frames.camera to the "
            "*_optical_frame"), details)  # fmt: skip
    if tilt < 25.0:
        return Check("up axis", "ok", f"{mp} is z-up: the camera's y axis points down "
                     f"({tilt:.0f} deg from -z)", details)  # fmt: skip
    axis = _axis_name(up)
    if tilt < 50.0:
        return Check("up axis", "warn", f"the camera's y axis is {tilt:.0f} deg from {mp} -z: "
                     "a strongly tilted camera, or a map that is not level", details)  # fmt: skip
    ydown = " (a y-down, camera-style map)" if axis == "-y" else ""
    return Check("up axis", "fail", (
        f"{mp}'s up axis looks like {axis}{ydown}, not +z: a level camera's y axis points along "
        f"{mp} {_axis_name(down)}; artmap needs a z-up map frame (REP 103): use a z-up frame "
        "(frames.map) or fix the TF"), details)  # fmt: skip


def _offset_check(name: str, what: str, anchor: np.ndarray, other: np.ndarray, tol_s: float,
                  key: str) -> Check:  # fmt: skip
    if len(anchor) == 0 or len(other) == 0:
        return Check(name, "warn", f"no {what} stamps to compare")
    dt_s = _nearest_offset(other, anchor) * 1e-9
    frac = float(np.mean(np.abs(dt_s) <= tol_s + 1e-9))
    med, worst = float(np.median(dt_s)), float(np.max(np.abs(dt_s)))
    details = {"median_s": med, "max_abs_s": worst, "fraction_within": frac, "tolerance_s": tol_s}
    text = (f"{what} - image: median {med:+.3f} s, max |dt| {worst:.3f} s "
            f"(tolerance {tol_s:g} s); {frac:.0%} of images matched")  # fmt: skip
    if frac >= 0.9:
        return Check(name, "ok", text, details)
    need = math.ceil(round(worst + 0.005, 6) * 100) / 100  # the largest offset, a margin
    fix = (f"if the stamps are right, set sync.{key} to {need:g}; if the {what} is stamped "
           "late (a driver or clock offset), fix its stamps")  # fmt: skip
    verdict: Verdict = "fail" if frac < 0.5 else "warn"
    return Check(name, verdict, f"{text}: {fix}", details)


def _check_sync(ctx: _Context) -> list[Check]:
    a = ctx.stamps(ctx.anchor)
    s = ctx.cfg.sync
    out = []
    if ctx.topics.depth:
        out.append(_offset_check("sync depth", "depth", a, ctx.stamps(ctx.topics.depth),
                                 s.depth_tolerance_s, "depth_tolerance_s"))  # fmt: skip
    if ctx.topics.lidar:
        out.append(_offset_check("sync lidar", "lidar", a, ctx.stamps(ctx.topics.lidar),
                                 s.lidar_tolerance_s, "lidar_tolerance_s"))  # fmt: skip
    if ctx.instance_ids and ctx.topics.rgb:
        c = _offset_check("sync detections", "colour", a, ctx.stamps(ctx.topics.rgb),
                          s.depth_tolerance_s, "depth_tolerance_s")  # fmt: skip
        out.append(c)
    else:
        src = "the instance-id image" if ctx.instance_ids else "the colour image itself"
        out.append(Check("sync detections", "ok", f"detections come from {src} (no offset)"))
    return out


def _check_skips(ctx: _Context, progress: Progress, run_error: str | None) -> Check:
    details: dict[str, Any] = {"images": progress.images, "processed": progress.processed,
                               "skipped": dict(progress.skipped), "notes": dict(progress.notes)}  # fmt: skip
    if run_error:
        return Check("skips", "fail", f"artmap map stops: {run_error}", details)
    without = {k: v for k, v in ctx.probe.without.items()
               if (k == "depth" and ctx.topics.depth) or (k == "lidar" and ctx.topics.lidar)}  # fmt: skip
    details["used_without"] = without
    parts = [f"{r} ({n})" for r, n in sorted(progress.skipped.items(), key=lambda kv: -kv[1])]
    parts += [f"used without {k} ({n})" for k, n in without.items()]
    parts += [f"partial: {r} ({n})" for r, n in progress.notes.items()]
    n = progress.images
    if n == 0:
        return Check("skips", "fail", "no images to map", details)
    if progress.processed == 0:
        return Check("skips", "fail", f"all {n} images would be skipped: " + "; ".join(parts),
                     details)  # fmt: skip
    if parts:
        return Check("skips", "warn", f"{progress.processed} of {n} images mapped; "
                     + "; ".join(parts), details)  # fmt: skip
    return Check("skips", "ok", f"all {n} images would be mapped", details)
