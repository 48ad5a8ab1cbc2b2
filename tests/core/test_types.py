"""Bad input is caught where it enters, with a message naming the field."""

from __future__ import annotations

import numpy as np
import pytest

from artmap.core.types import CameraIntrinsics, Detection, Frame
from artmap.errors import InputError


def test_intrinsics_validation() -> None:
    with pytest.raises(InputError, match="focal"):
        CameraIntrinsics(0.0, 500.0, 320.0, 240.0, 640, 480)
    with pytest.raises(InputError, match="cx"):
        CameraIntrinsics(500.0, 500.0, float("nan"), 240.0, 640, 480)
    with pytest.raises(InputError, match="width"):
        CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 0, 480)
    with pytest.raises(ValueError):  # InputError is a ValueError
        CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 640, True)  # type: ignore[arg-type]


def test_frame_rejects_non_finite_pose(K: CameraIntrinsics) -> None:
    T = np.eye(4)
    T[0, 3] = np.nan
    with pytest.raises(InputError, match=r"T_map_camera.*non-finite"):
        Frame(stamp=0, intrinsics=K, T_map_camera=T)
    T = np.eye(4)
    T[:3, :3] *= 2.0
    with pytest.raises(InputError, match="rotation"):
        Frame(stamp=0, intrinsics=K, T_map_camera=T)
    with pytest.raises(InputError, match="4x4"):
        Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(3))


def test_frame_rejects_size_mismatches(K: CameraIntrinsics) -> None:
    with pytest.raises(InputError, match=r"depth.*shape"):
        Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4), depth=np.zeros((479, 640), np.float32))
    with pytest.raises(InputError, match="rgb"):
        Frame(
            stamp=0,
            intrinsics=K,
            T_map_camera=np.eye(4),
            depth=np.zeros((480, 640), np.float32),
            rgb=np.zeros((240, 320, 3), np.uint8),
        )
    with pytest.raises(InputError, match="T_camera_lidar"):
        Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4), lidar_points=np.zeros((5, 3)))
    with pytest.raises(InputError, match=r"lidar_points.*\(N, 3\)"):
        Frame(
            stamp=0,
            intrinsics=K,
            T_map_camera=np.eye(4),
            lidar_points=np.zeros((5, 2)),
            T_camera_lidar=np.eye(4),
        )
    with pytest.raises(InputError, match="stamp"):
        Frame(stamp=1.5, intrinsics=K, T_map_camera=np.eye(4))  # type: ignore[arg-type]
    with pytest.raises(InputError, match="dtype"):
        Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4), depth=np.zeros((480, 640), np.int32))


def test_uint16_depth_scaled_to_metres(K: CameraIntrinsics) -> None:
    raw = np.full((480, 640), 1500, np.uint16)
    f = Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4), depth=raw, depth_scale=0.001)
    d = f.depth_metres()
    assert d is not None and d.dtype == np.float32
    assert d[0, 0] == pytest.approx(1.5)


def test_xyzi_lidar_split_into_points_and_intensity(K: CameraIntrinsics) -> None:
    pts = np.array([[1.0, 2.0, 3.0, 7.0], [4.0, 5.0, 6.0, 8.0]])
    f = Frame(
        stamp=0, intrinsics=K, T_map_camera=np.eye(4), lidar_points=pts, T_camera_lidar=np.eye(4)
    )
    assert f.lidar_points is not None and f.lidar_points.shape == (2, 3)
    assert f.lidar_intensity is not None and f.lidar_intensity.tolist() == [7.0, 8.0]


def test_detection_validation() -> None:
    with pytest.raises(InputError, match="score"):
        Detection("chair", 1.5, np.zeros((4, 4), bool))
    with pytest.raises(InputError, match="mask"):
        Detection("chair", 0.5, np.zeros(16, bool))
    with pytest.raises(InputError, match="class_name"):
        Detection("", 0.5, np.zeros((4, 4), bool))
    d = Detection("chair", 0.5, np.eye(4, dtype=np.uint8))
    assert d.mask.dtype == np.bool_ and d.mask.sum() == 4


def test_frames_are_immutable(K: CameraIntrinsics) -> None:
    f = Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4))
    with pytest.raises(AttributeError):
        f.stamp = 3  # type: ignore[misc]
    with pytest.raises(ValueError):
        f.T_map_camera[0, 0] = 2.0
