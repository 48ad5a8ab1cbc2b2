"""The node's parameters over ``~config``: one default (the config model's), every old
rosparam name still works (issue 17). No ROS needed."""

from __future__ import annotations

from pathlib import Path

import pytest

from artmap.config import ArtmapConfig
from artmap.errors import ConfigError
from artmap.ros.live import PARAM_KEYS, NodeParams


def test_no_parameter_has_a_default_of_its_own() -> None:
    defaults = ArtmapConfig()
    p = NodeParams()
    assert p.artmap_config() == defaults
    assert p.depth_scale == defaults.recording.depth_scale
    assert p.checkpoint_every_s == defaults.recording.checkpoint_every_s
    assert p.pose_covariance_tolerance_s == defaults.recording.sync.pose_covariance_tolerance_s
    assert p.image_topic == defaults.live.image_topic and p.map_frame == "map"


def test_every_old_rosparam_name_is_read() -> None:
    old = {
        "image_topic", "depth_topic", "camera_info_topic", "lidar_topic", "ids_topic",
        "labels_topic", "pose_covariance_topic", "pose_covariance_type",
        "pose_covariance_tolerance_s", "map_frame", "base_frame", "camera_frame", "lidar_frame",
        "sync_slop_s", "queue_size", "segmenter", "model", "names", "classes", "conf", "iou",
        "providers", "config", "sensors", "output", "checkpoint_every_s",
        "checkpoint_every_frames", "markers_rate_hz", "depth_scale", "motion_compensation",
    }  # fmt: skip
    new = {"map_topic"}  # issue 12: the occupancy grid of lidar.static_map
    assert set(NodeParams.names()) == old | new


def test_rosparams_override_the_config_file(tmp_path: Path) -> None:
    path = tmp_path / "artmap.yaml"
    path.write_text(
        "sensors: lidar\nclasses: [chair]\n"
        "recording: {frames: {map: odom}, depth_scale: 0.0001, checkpoint_every_s: 5}\n"
        "live: {lidar_topic: /velodyne_points, queue_size: 20}\n"
    )
    p = NodeParams.from_mapping({
        "config": str(path), "queue_size": 30, "base_frame": "", "checkpoint_every_frames": 0,
        "motion_compensation": False, "classes": "", "sensors": "", "interactive_markers": True,
    })  # fmt: skip
    cfg = p.artmap_config()
    assert p.extra == {"interactive_markers": True}
    assert cfg.sensors.value == "lidar" and cfg.classes == ["chair"]  # "" keeps the file's
    assert cfg.recording.frames.map == "odom" and cfg.recording.frames.base is None
    assert cfg.recording.depth_scale == 0.0001 and cfg.recording.checkpoint_every_s == 5
    assert cfg.recording.checkpoint_every_frames is None  # 0: by time only
    assert cfg.recording.sync.motion_compensation is False
    assert (cfg.live.lidar_topic, cfg.live.queue_size) == ("/velodyne_points", 30)
    assert p.lidar_topic == "/velodyne_points" and p.queue_size == 30
    assert NodeParams(classes="chair, couch").artmap_config().classes == ["chair", "couch"]


def test_a_bad_parameter_is_one_config_error_naming_the_key() -> None:
    with pytest.raises(ConfigError, match=r"recording\.depth_scale: Input should be greater"):
        NodeParams(depth_scale=-1.0).artmap_config()
    with pytest.raises(ConfigError, match=r"live\.pose_covariance_type"):
        NodeParams(pose_covariance_type="Pose").artmap_config()
    with pytest.raises(TypeError, match="unknown parameters"):
        NodeParams(depth_scal=0.001)


def test_param_keys_name_config_fields() -> None:
    from artmap.config import with_overrides

    cfg = ArtmapConfig()
    for key in PARAM_KEYS.values():
        value = cfg
        for part in key.split("."):
            value = getattr(value, part)
        with_overrides(cfg, {key: value if not isinstance(value, tuple) else list(value)})
