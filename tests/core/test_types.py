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


@pytest.mark.parametrize(
    ("fx", "match"),
    [(1e-200, "focal lengths must be in"), (0.5, "focal"), (2e6, "focal"), ("500", "finite")],
)
def test_implausible_focal_lengths_are_refused(fx: object, match: str) -> None:
    with pytest.raises(InputError, match=match):
        CameraIntrinsics(fx, 500.0, 320.0, 240.0, 640, 480)  # type: ignore[arg-type]


def test_intrinsics_limits_on_principal_point_and_size() -> None:
    with pytest.raises(InputError, match="principal point"):
        CameraIntrinsics(500.0, 500.0, 2e6, 240.0, 640, 480)
    with pytest.raises(InputError, match="width"):
        CameraIntrinsics(500.0, 500.0, 320.0, 240.0, 100_001, 480)
    CameraIntrinsics(1.0, 1e6, -1e6, 1e6, 100_000, 1)  # the limits themselves are accepted


def test_numpy_scalar_intrinsics_are_accepted_as_floats() -> None:
    K = CameraIntrinsics(np.float32(500.5), np.float64(501.0), np.int64(320), 239.5, 640, 480)
    assert (K.fx, K.fy, K.cx) == (500.5, 501.0, 320.0)
    assert all(type(v) is float for v in (K.fx, K.fy, K.cx, K.cy))


def test_far_translations_are_refused(K: CameraIntrinsics) -> None:
    T = np.eye(4)
    T[1, 3] = 1e200  # finite, but a map of it has an infinite variance
    with pytest.raises(InputError, match=r"T_map_camera: translation .* beyond"):
        Frame(stamp=0, intrinsics=K, T_map_camera=T)
    T[1, 3] = -1e8  # the limit itself is fine (a UTM northing is < 1e7 m)
    Frame(stamp=0, intrinsics=K, T_map_camera=T)


def test_depth_scale_limits(K: CameraIntrinsics) -> None:
    raw = np.zeros((480, 640), np.uint16)
    for bad in (1e-300, 100.0, float("nan"), None):
        with pytest.raises(InputError, match="depth_scale"):
            Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4), depth=raw, depth_scale=bad)  # type: ignore[arg-type]
    f = Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4), depth=raw, depth_scale=np.float32(0.5))
    assert f.depth_scale == 0.5


@pytest.mark.parametrize("score", [None, "0.5", True, float("nan")])
def test_detection_score_of_the_wrong_type_is_an_input_error(score: object) -> None:
    with pytest.raises(InputError, match=r"Detection\.score"):
        Detection("chair", score, np.zeros((4, 4), bool))  # type: ignore[arg-type]
    assert Detection("chair", np.float32(0.25), np.zeros((4, 4), bool)).score == 0.25


def test_process_rejects_missing_or_foreign_detections(K: CameraIntrinsics) -> None:
    from artmap.core.pipeline import ArtifactsMapper

    frame = Frame(stamp=0, intrinsics=K, T_map_camera=np.eye(4))
    with ArtifactsMapper() as mapper:
        with pytest.raises(InputError, match="sequence of Detection"):
            mapper.process(frame, None)  # type: ignore[arg-type]
        with pytest.raises(InputError, match="detection 0: expected a Detection"):
            mapper.process(frame, ["chair"])  # type: ignore[list-item]
        with pytest.raises(InputError, match="expected a Frame"):
            mapper.process(None, [])  # type: ignore[arg-type]
