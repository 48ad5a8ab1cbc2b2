"""Message conversions: images (step, endianness, encodings), point clouds, transforms."""

from __future__ import annotations

import io
from types import SimpleNamespace as NS

import numpy as np
import pytest

from artmap.io.recording.errors import RecordingError
from artmap.io.recording.messages import (
    array_to_image_fields,
    camera_info_to_intrinsics,
    compressed_to_rgb,
    image_to_array,
    image_to_depth,
    image_to_rgb,
    matrix_to_quaternion,
    pointcloud2_to_xyz,
    quaternion_to_matrix,
    stamp_ns,
    xyz_to_pointcloud2_fields,
)


def _image(arr: np.ndarray, encoding: str, pad: int = 0, big: bool = False) -> NS:
    arr = np.ascontiguousarray(arr)
    if big:
        arr = arr.astype(arr.dtype.newbyteorder(">"))
    h, w = arr.shape[:2]
    rows = arr.reshape(h, -1).view(np.uint8)
    data = np.zeros((h, rows.shape[1] + pad), np.uint8)
    data[:, : rows.shape[1]] = rows
    return NS(height=h, width=w, encoding=encoding, is_bigendian=int(big),
              step=data.shape[1], data=data.reshape(-1))  # fmt: skip


def test_rgb_bgr_mono_with_row_padding() -> None:
    rng = np.random.default_rng(0)
    rgb = rng.integers(0, 255, (5, 7, 3), dtype=np.uint8)
    assert np.array_equal(image_to_rgb(_image(rgb, "rgb8", pad=3)), rgb)
    assert np.array_equal(image_to_rgb(_image(rgb[:, :, ::-1], "bgr8", pad=1)), rgb)
    mono = rgb[:, :, 0]
    out = image_to_rgb(_image(mono, "mono8", pad=5))
    assert out.shape == (5, 7, 3) and np.array_equal(out[:, :, 2], mono)


@pytest.mark.parametrize("big", [False, True])
def test_depth_16uc1_and_32fc1_respect_endianness(big: bool) -> None:
    mm = np.arange(12, dtype=np.uint16).reshape(3, 4) * 1000
    d, scale = image_to_depth(_image(mm, "16UC1", pad=2, big=big))
    assert d.dtype == np.uint16 and scale == 0.001 and np.array_equal(d, mm)
    m = np.linspace(0, 5, 12, dtype=np.float32).reshape(3, 4)
    d, scale = image_to_depth(_image(m, "32FC1", pad=4, big=big))
    assert scale == 1.0 and np.array_equal(d, m)


def test_unknown_encoding_and_short_data() -> None:
    with pytest.raises(RecordingError, match="yuv422"):
        image_to_array(NS(encoding="yuv422", height=1, width=1, step=2, is_bigendian=0, data=b"ab"))
    img = _image(np.zeros((4, 4), np.uint8), "mono8")
    img.data = img.data[:5]
    with pytest.raises(RecordingError, match="too short"):
        image_to_array(img)


def test_image_fields_round_trip() -> None:
    ids = np.arange(20, dtype=np.uint16).reshape(4, 5) * 300
    fields = array_to_image_fields(ids, "16UC1")
    assert np.array_equal(image_to_array(NS(**fields)), ids)


def test_compressed_png() -> None:
    from PIL import Image

    rgb = np.random.default_rng(1).integers(0, 255, (6, 8, 3), dtype=np.uint8)
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, format="PNG")
    msg = NS(format="png", data=np.frombuffer(buf.getvalue(), np.uint8))
    assert np.array_equal(compressed_to_rgb(msg), rgb)


def test_camera_info_ros1_and_ros2_spellings() -> None:
    k = [500.0, 0, 319.5, 0, 510.0, 239.5, 0, 0, 1]
    for msg in (NS(k=k, width=640, height=480), NS(K=tuple(k), width=640, height=480)):
        K = camera_info_to_intrinsics(msg)
        assert (K.fx, K.fy, K.cx, K.cy, K.shape) == (500.0, 510.0, 319.5, 239.5, (480, 640))


def test_stamps() -> None:
    assert stamp_ns(NS(sec=3, nanosec=5)) == 3_000_000_005
    assert stamp_ns(NS(secs=3, nsecs=5)) == 3_000_000_005


def _cloud(rec: np.ndarray, fields: list, height: int = 1, row_pad: int = 0, big: bool = False):
    raw = rec.view(np.uint8).reshape(height, -1)
    data = np.zeros((height, raw.shape[1] + row_pad), np.uint8)
    data[:, : raw.shape[1]] = raw
    return NS(height=height, width=len(rec) // height, point_step=rec.dtype.itemsize,
              row_step=data.shape[1], is_bigendian=big, data=data.reshape(-1),
              fields=[NS(name=n, offset=o, datatype=t, count=1) for n, o, t in fields])  # fmt: skip


def test_pointcloud2_any_layout_drops_nan() -> None:
    # float64 xyz after a uint16 ring field, 4 padding bytes, an intensity float32
    order = ">"
    dt = np.dtype({"names": ["ring", "x", "y", "z", "intensity"],
                   "formats": ["u2", f"{order}f8", f"{order}f8", f"{order}f8", f"{order}f4"],
                   "offsets": [0, 8, 16, 24, 32], "itemsize": 40})  # fmt: skip
    rec = np.zeros(6, dt)
    rec["x"] = np.arange(6)
    rec["y"] = 2 * np.arange(6)
    rec["z"] = [1, 1, np.nan, 1, 1, 1]
    rec["intensity"] = np.arange(6) * 10
    msg = _cloud(rec, [("ring", 0, 4), ("x", 8, 8), ("y", 16, 8), ("z", 24, 8),
                       ("intensity", 32, 7)], height=2, row_pad=6, big=True)  # fmt: skip
    pts, inten = pointcloud2_to_xyz(msg, with_intensity=True)
    assert pts.shape == (5, 3)
    assert np.array_equal(pts[:, 0], [0, 1, 3, 4, 5])
    assert np.array_equal(inten, [0, 10, 30, 40, 50])


def test_pointcloud2_round_trip_and_missing_field() -> None:
    pts = np.random.default_rng(2).normal(size=(50, 3))
    f = xyz_to_pointcloud2_fields(pts)
    f["fields"] = [NS(name=n, offset=o, datatype=d, count=c) for n, o, d, c in f["fields"]]
    out, _ = pointcloud2_to_xyz(NS(**f))
    assert np.allclose(out, pts, atol=1e-6)
    f["fields"] = f["fields"][:2]
    with pytest.raises(RecordingError, match="z"):
        pointcloud2_to_xyz(NS(**f))


def test_quaternion_round_trip() -> None:
    from scipy.spatial.transform import Rotation

    for R in Rotation.random(20, random_state=3).as_matrix():
        q = matrix_to_quaternion(R)
        assert np.allclose(quaternion_to_matrix(*q), R, atol=1e-12)
