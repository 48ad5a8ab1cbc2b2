"""The validated artmap configuration (pydantic v2), loadable from YAML and dumpable.

Components are the core's plain-value parameter dataclasses
(:mod:`artmap.core.params`), validated by pydantic: unknown keys, wrong types
and out-of-range values fail at load time with a message naming the field.
Defaults are the paper's, with artmap's documented refinements on (see
:mod:`artmap.core.params`; ``artmap/sim/configs/paper.yaml`` turns them off).

One file for every entry point: the mapping options at the top, and a section per entry
point that needs more (``recording:``, the :class:`RecordingConfig` of ``artmap map`` and
the live node; ``live:``, the node-only :class:`LiveConfig`). Command-line flags and ROS
parameters change it through :func:`with_overrides` (dotted keys, validated once). The
recording model lives here, not in :mod:`artmap.io.recording`, because ``artmap.config``
may import only the core (``docs/architecture.md``) and io imports the config: both see
one model. See ``docs/config.md``.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from pathlib import Path
from typing import Any, Literal

import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from artmap.core.params import (
    CameraCentroidParams,
    FusionParams,
    LidarCentroidParams,
    ManagerParams,
    MapperParams,
    UncertaintyParams,
)
from artmap.core.types import SensorSetup
from artmap.errors import ConfigError, describe_validation_error

#: the RealSense ROS driver's topics: the live node's defaults and the export's names
REALSENSE_RGB = "/camera/color/image_raw"
REALSENSE_DEPTH = "/camera/aligned_depth_to_color/image_raw"
REALSENSE_CAMERA_INFO = "/camera/color/camera_info"


#: checks of names whose registry lives above the config layer (the config may not import
#: it): field -> a function raising ValueError for an unknown name. ``artmap.io.recording``
#: registers ``depth_decoder`` (``artmap.io.depth.DEPTH_DECODERS``) when it is imported,
#: which every user of the recording section does first.
NAME_CHECKS: dict[str, Callable[[str], None]] = {}


class _Model(BaseModel):
    # every number finite, each in a documented range (beyond it a run is broken, not slow:
    # a lookahead of 1e9 s buffers the whole recording in memory)
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


class TopicsConfig(_Model):
    """Topic names; ``None`` means auto-detect by message type (see ``docs/recordings.md``)."""

    rgb: str | None = Field(None, description="sensor_msgs/Image or CompressedImage (colour)")
    depth: str | None = Field(None, description="sensor_msgs/Image 16UC1/32FC1 aligned to rgb")
    camera_info: str | None = Field(None, description="sensor_msgs/CameraInfo of the camera")
    lidar: str | None = Field(None, description="sensor_msgs/PointCloud2")
    instance_ids: str | None = Field(
        None, description="sensor_msgs/Image mono8/16UC1 instance ids (simulated/labelled data)"
    )
    instance_classes: str | None = Field(
        None, description="std_msgs/String JSON {id: class} for the instance ids"
    )
    pose_covariance: str | None = Field(
        None,
        description="geometry_msgs/PoseWithCovarianceStamped or nav_msgs/Odometry: the robot "
        "pose's covariance per frame (nearest within sync.pose_covariance_tolerance_s); "
        "never auto-detected; None: frames carry no pose covariance",
    )
    tf: str = "/tf"
    tf_static: str = "/tf_static"
    use_depth: bool = True
    use_lidar: bool = True


class FramesConfig(_Model):
    """TF frame names; ``None`` means the ``header.frame_id`` of the messages."""

    map: str = "map"
    base: str | None = Field(
        "base_link", description="robot base for the view angle; skipped when not in the tree"
    )
    camera: str | None = None
    lidar: str | None = None


class SyncConfig(_Model):
    """Matching tolerances [s]."""

    depth_tolerance_s: float = Field(
        0.02, ge=0.0, le=10.0, description="|t_depth - t_image| at most"
    )
    lidar_tolerance_s: float = Field(
        0.06, ge=0.0, le=10.0, description="|t_lidar - t_image| at most"
    )
    pose_covariance_tolerance_s: float = Field(
        0.1, ge=0.0, le=10.0, description="|t_pose - t_image| at most (topics.pose_covariance)"
    )
    tf_extrapolation_s: float = Field(
        0.05, ge=0.0, le=10.0, description="TF lookups may pass the buffered span by this much"
    )
    lookahead_s: float = Field(
        1.0,
        ge=0.0,
        le=600.0,
        description="wait this long (recording time) for late partners and TF",
    )
    motion_compensation: bool = Field(
        True, description="use T_camera(t_image)_lidar(t_scan) through the map frame"
    )
    tf_cache_s: float | None = Field(
        60.0,
        gt=0.0,
        le=1e6,
        description="keep TF samples this long behind the newest (memory stays flat on long "
        "recordings: ~340 bytes per sample); must exceed lookahead_s + tf_extrapolation_s; "
        "None: keep all",
    )

    @model_validator(mode="after")
    def _cache_covers_lookahead(self) -> SyncConfig:
        if self.tf_cache_s is not None and self.tf_cache_s <= (
            self.lookahead_s + self.tf_extrapolation_s
        ):
            raise ValueError(
                f"sync.tf_cache_s ({self.tf_cache_s}) must exceed lookahead_s + "
                f"tf_extrapolation_s ({self.lookahead_s + self.tf_extrapolation_s})"
            )
        return self


class RecordingConfig(_Model):
    """Everything :func:`artmap.io.recording.map_recording` needs to know about a recording."""

    topics: TopicsConfig = Field(default_factory=TopicsConfig)
    frames: FramesConfig = Field(default_factory=FramesConfig)
    sync: SyncConfig = Field(default_factory=SyncConfig)
    depth_scale: float = Field(0.001, gt=0.0, le=10.0, description="metres per unit of 16UC1 depth")
    depth_decoder: str = Field(
        "linear",
        description="decoder of 16UC1 depth before depth_scale (artmap.io.depth.DEPTH_DECODERS)",
    )

    @field_validator("depth_decoder")
    @classmethod
    def _known_decoder(cls, v: str) -> str:
        check = NAME_CHECKS.get("depth_decoder")
        if check is not None:
            check(v)
        return v

    checkpoint_every_s: float = Field(
        10.0,
        gt=0.0,
        le=1e9,
        description="wall-clock checkpoint period: a kill loses at most this much (1e9: never)",
    )
    checkpoint_every_frames: int | None = Field(
        100,
        ge=1,
        le=10**9,
        description="also checkpoint after this many frames (None: by time only)",
    )
    markers_every_s: float = Field(
        0.5, gt=0.0, le=3600.0, description="recording-time period of the MarkerArray output"
    )


class LiveConfig(_Model):
    """The live node's own options (``live:``; ROS parameters of the same names, docs/ros.md).

    Frames, sync tolerances, depth scale and checkpoints are the ``recording:`` section's;
    ``sensors`` and ``classes`` the top level's.
    """

    image_topic: str = Field(REALSENSE_RGB, description="sensor_msgs/Image to segment")
    depth_topic: str = Field(REALSENSE_DEPTH, description="aligned depth ('': none)")
    camera_info_topic: str = REALSENSE_CAMERA_INFO
    lidar_topic: str = Field("", description="sensor_msgs/PointCloud2 ('': camera only)")
    ids_topic: str = Field("", description="instance-id image (segmenter instance-ids)")
    labels_topic: str = Field("", description="std_msgs/String JSON labels of the ids")
    map_topic: str = Field(
        "/map",
        description="nav_msgs/OccupancyGrid the robot is localized in, for lidar.static_map "
        "('': none)",
    )
    pose_covariance_topic: str = Field(
        "", description="the robot pose's covariance per frame ('': frames carry none)"
    )
    pose_covariance_type: Literal["PoseWithCovarianceStamped", "Odometry"] = (
        "PoseWithCovarianceStamped"
    )
    sync_slop_s: float = Field(0.05, ge=0.0, le=10.0, description="approximate time sync slop")
    queue_size: int = Field(10, ge=1, le=10**6, description="approximate time sync queue")
    segmenter: str = Field("onnx", description="a registered segmenter (artmap.perception)")
    model: str = ""
    names: str = ""
    conf: float = Field(0.25, ge=0.0, le=1.0)
    iou: float = Field(0.45, ge=0.0, le=1.0)
    providers: str = Field("", description="comma-separated onnxruntime providers")
    output: str = Field("artifacts.yaml", description="the map, checkpointed and saved at exit")
    markers_rate_hz: float = Field(
        2.0, ge=0.0, le=1000.0, description="~markers period and Rviz refresh (min 0.01 Hz)"
    )


class IdentityConfig(_Model):
    """Where a map belongs and who made it: the map file's ``environment`` and each artifact's
    provenance (``docs/map_format.md``). ``artmap merge`` refuses maps of different
    environments."""

    robot: str = Field(
        "robot", min_length=1, max_length=200, description="the robot's name, in the provenance"
    )
    session: str = Field(
        "",
        max_length=200,
        description="the session's name in the provenance ('': the run's start time, UTC "
        "ISO 8601 to the second, e.g. 2026-12-23T20:15:37Z)",
    )
    environment: str = Field(
        "",
        max_length=200,
        description="the environment's name ('': the stem of occupancy_map when one is "
        "given, else the map's environment is unknown)",
    )
    occupancy_map: str = Field(
        "",
        description="a map_server YAML (+ its image) of the environment: their SHA-256 "
        "goes into the map's environment id, and its walls are the lidar's static map "
        "(lidar.static_map; over a recording's /map) ('': none)",
    )

    @field_validator("robot", "session", "environment")
    @classmethod
    def _one_line(cls, v: str) -> str:
        from artmap.core.artifact_map import text_problem

        problem = text_problem(v)
        if problem:
            raise ValueError(problem)
        return v


class ArtmapConfig(BaseModel):
    """Everything that shapes a mapping run.

    Attributes:
        sensors: ``camera`` | ``lidar`` | ``fusion``: the paper's three sensor configurations.
        classes: the classes to map (None: every class the segmenter reports).
        min_score: detections below this confidence are ignored.
        border_margin_px: ignore detections whose mask is within this many pixels of the
            image border (truncated views; 0: off, as the paper).
        map_up: the map frame's up axis (default +z).
        camera, lidar: per-sensor centroid estimation; fusion: Eq. (4)-(5); manager: Section III-B.
        recording: topics, frames, matching, depth and checkpoints of ``artmap map`` and the
            live node; live: the live node's own options (topics, sync, segmenter, rates).
        identity: robot, session and environment written into the map (provenance).
    """

    model_config = ConfigDict(extra="forbid", frozen=True)

    sensors: SensorSetup = SensorSetup.FUSION
    classes: list[str] | None = None
    min_score: float = Field(0.0, ge=0.0, le=1.0)
    border_margin_px: int = Field(0, ge=0)
    truncated_views: Literal["drop", "update"] = "drop"
    map_up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    camera: CameraCentroidParams = Field(default_factory=CameraCentroidParams)
    lidar: LidarCentroidParams = Field(default_factory=LidarCentroidParams)
    fusion: FusionParams = Field(default_factory=FusionParams)
    manager: ManagerParams = Field(default_factory=ManagerParams)
    uncertainty: UncertaintyParams = Field(default_factory=UncertaintyParams)
    recording: RecordingConfig = Field(default_factory=RecordingConfig)
    live: LiveConfig = Field(default_factory=LiveConfig)
    identity: IdentityConfig = Field(default_factory=IdentityConfig)

    @model_validator(mode="after")
    def _cross_checks(self) -> ArtmapConfig:
        self.to_params()  # MapperParams checks the relations between components
        return self

    def to_params(self) -> MapperParams:
        """The plain-value parameters the core receives."""
        return MapperParams(
            sensors=self.sensors,
            classes=None if self.classes is None else tuple(self.classes),
            min_score=self.min_score,
            border_margin_px=self.border_margin_px,
            truncated_views=self.truncated_views,
            map_up=self.map_up,
            camera=self.camera,
            lidar=self.lidar,
            fusion=self.fusion,
            manager=self.manager,
            uncertainty=self.uncertainty,
        )


def config_from_dict(data: dict[str, Any] | None, source: str = "<dict>") -> ArtmapConfig:
    """Validate plain data into an :class:`ArtmapConfig`; raises :class:`ConfigError`."""
    try:
        return ArtmapConfig.model_validate(data or {})
    except ValidationError as exc:
        raise ConfigError(
            f"invalid config {source}: " + describe_validation_error(exc, own_messages=True)
        ) from None
    except ConfigError as exc:
        raise ConfigError(f"invalid config {source}: {exc}") from None


def load_config(path: str | Path) -> ArtmapConfig:
    """Load and validate a YAML config file (safe YAML); raises :class:`ConfigError`."""
    from artmap.io.yamlfile import read_yaml_file

    p = Path(path)
    data = read_yaml_file(p, ConfigError, "config")
    if data is not None and not isinstance(data, dict):
        raise ConfigError(f"config {p}: the top level must be a mapping, got {type(data).__name__}")
    return config_from_dict(data, str(p))


#: the entry points' sections: left out of :func:`config_to_dict` while at their defaults
ENTRY_POINT_SECTIONS = ("recording", "live", "identity")


def config_to_dict(config: ArtmapConfig) -> dict[str, Any]:
    """Plain JSON/YAML-able data of a config (round-trips through :func:`config_from_dict`).

    The entry points' sections (``recording``, ``live``, ``identity``) are left out while they hold their
    defaults, so a map's ``config:`` and a run's ``config.yaml`` show only what shaped it.
    """
    data = config.model_dump(mode="json")
    for name in ENTRY_POINT_SECTIONS:
        if getattr(config, name) == type(getattr(config, name))():
            del data[name]
    return data


def with_overrides(
    config: ArtmapConfig, overrides: Mapping[str, Any], source: str = "<overrides>"
) -> ArtmapConfig:
    """``config`` with fields replaced, validated once: the one way flags and parameters apply.

    Args:
        overrides: dotted key -> value (``{"sensors": "camera", "recording.depth_scale":
            0.001, "manager.stabilizer": "inline"}``); a mapping value is merged into the
            section it names (``{"recording.sync": {"lookahead_s": 2.0}}`` keeps the other
            sync fields). ``None`` is a value (``recording.frames.camera: None``): leave out
            the options that were not given.
        source: what the values came from, for the message (``<node params>``, a file name).

    Raises:
        ConfigError: one line naming the bad key (``invalid config SOURCE: recording.sync.
            lookahead_s: Input should be less than or equal to 600``).
    """
    if not overrides:
        return config
    data = config.model_dump(mode="json")
    for key, value in overrides.items():
        *parents, leaf = key.split(".")
        node = data
        for depth, part in enumerate(parents):
            node = node.setdefault(part, {})
            if not isinstance(node, dict):
                raise ConfigError(
                    f"invalid config {source}: {key}: {'.'.join(parents[: depth + 1])} is a "
                    "value, not a section"
                )
        _merge(node, leaf, value)
    return config_from_dict(data, source)


def _merge(node: dict[str, Any], key: str, value: Any) -> None:
    if isinstance(value, Mapping) and isinstance(node.get(key), dict):
        for k, v in value.items():
            _merge(node[key], k, v)
    else:
        node[key] = value


def dump_config(config: ArtmapConfig | None = None) -> str:
    """YAML text of a config (the defaults when omitted)."""
    return yaml.safe_dump(config_to_dict(config or ArtmapConfig()), sort_keys=False)
