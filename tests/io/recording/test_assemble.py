"""Frame assembly from messages: matching tolerances, lidar motion compensation, skips."""

from __future__ import annotations

from types import SimpleNamespace as NS

import numpy as np
import pytest

from artmap.core.geometry import invert_transform
from artmap.io.recording import RecordingConfig, TfBuffer
from artmap.io.recording.assemble import FrameBuilder, FrameParts, SkipFrame, StreamMatcher
from artmap.io.recording.messages import (
    array_to_image_fields,
    intrinsics_to_camera_info_fields,
    xyz_to_pointcloud2_fields,
)
from artmap.sim.synthetic import Rig, base_pose

S = 1_000_000_000


def _hdr(t: int, frame: str) -> NS:
    return NS(stamp=NS(sec=t // S, nanosec=t % S), frame_id=frame)


def _tf() -> tuple[TfBuffer, Rig]:
    rig = Rig()
    tf = TfBuffer()
    tf.set_transform("map", "base_link", 0, base_pose(0.0, 0.0, 0.0))
    tf.set_transform("map", "base_link", S, base_pose(1.0, 0.0, 0.0))
    tf.set_transform("base_link", "cam", 0, rig.T_base_camera, static=True)
    tf.set_transform("base_link", "lidar", 0, rig.T_base_lidar, static=True)
    return tf, rig


def _parts(rig: Rig, t_img: int, t_scan: int) -> FrameParts:
    K = rig.intrinsics
    info = NS(header=_hdr(t_img, "cam"), **intrinsics_to_camera_info_fields(K))
    depth = NS(header=_hdr(t_img, "cam"),
               **array_to_image_fields(np.full(K.shape, 2.0, np.float32), "32FC1"))  # fmt: skip
    rgb = NS(header=_hdr(t_img, "cam"),
             **array_to_image_fields(np.zeros((*K.shape, 3), np.uint8), "rgb8"))  # fmt: skip
    pc = xyz_to_pointcloud2_fields(np.array([[3.0, 0.0, 0.0], [4.0, 1.0, 0.0]]))
    pc["fields"] = [NS(name=n, offset=o, datatype=d, count=c) for n, o, d, c in pc["fields"]]
    lidar = NS(header=_hdr(t_scan, "lidar"), **pc)
    return FrameParts(t_img, rgb, depth=depth, lidar=lidar, camera_info=info)


def test_motion_compensated_lidar_transform() -> None:
    tf, rig = _tf()
    t_img, t_scan = int(0.6 * S), int(0.2 * S)
    inputs = FrameBuilder(RecordingConfig(), tf).build(_parts(rig, t_img, t_scan))
    f = inputs.frame
    T_map_cam = base_pose(0.6, 0.0, 0.0) @ rig.T_base_camera
    T_map_lidar_scan = base_pose(0.2, 0.0, 0.0) @ rig.T_base_lidar
    assert np.allclose(f.T_map_camera, T_map_cam, atol=1e-12)
    assert np.allclose(f.T_camera_lidar, invert_transform(T_map_cam) @ T_map_lidar_scan, atol=1e-12)
    assert np.allclose(f.T_map_base, base_pose(0.6, 0.0, 0.0), atol=1e-12)
    assert f.rgb is not None and f.depth is not None and len(f.lidar_points) == 2
    off = RecordingConfig.model_validate({"sync": {"motion_compensation": False}})
    f2 = FrameBuilder(off, tf).build(_parts(rig, t_img, t_scan)).frame
    assert np.allclose(f2.T_camera_lidar, rig.T_camera_lidar, atol=1e-12)


def test_skips() -> None:
    tf, rig = _tf()
    b = FrameBuilder(RecordingConfig(), tf)
    parts = _parts(rig, int(0.5 * S), int(0.5 * S))
    parts.camera_info = None
    with pytest.raises(SkipFrame, match="camera_info"):
        b.build(parts)
    with pytest.raises(SkipFrame, match="no TF map -> cam"):
        b.build(_parts(rig, 5 * S, 5 * S))  # after the last pose
    parts = _parts(rig, int(0.5 * S), int(0.5 * S))
    parts.depth = parts.lidar = None
    with pytest.raises(SkipFrame, match="no depth or lidar"):
        b.build(parts)


def test_stream_matcher_tolerance_and_lookahead() -> None:
    m = StreamMatcher({"depth": 10, "lidar": 50}, lookahead_ns=100)
    m.add_anchor(1000, "img", log_time=1000)
    m.add("depth", 1008, "d1")
    m.add("depth", 995, "d0")
    m.add("lidar", 1200, "far")
    assert m.ready(1050) == []
    ((stamp, msg, partners),) = m.ready(1100)
    assert (stamp, msg, partners) == (1000, "img", {"depth": "d0", "lidar": None})
    m.add_anchor(2000, "img2", log_time=2000)
    assert m.flush()[0][2] == {"depth": None, "lidar": None}
