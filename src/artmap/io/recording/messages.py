"""ROS message <-> numpy conversions, shared by the offline readers and the live nodes.

Everything here is duck-typed on the message fields, so it works on the
messages ``rosbags`` deserializes (ROS 1 and ROS 2), on ``rospy`` messages and
on ``rclpy`` ones: byte buffers may be ``bytes`` or uint8 numpy arrays, stamps
``sec``/``nanosec`` (ROS 2, rosbags) or ``secs``/``nsecs`` (rospy), camera
matrices ``k`` (ROS 2) or ``K`` (ROS 1). No ROS import happens in this module.

Conversions are vectorized: images are reinterpreted in place from their row
``step`` and byte order, point clouds through a numpy structured dtype built
from the ``PointField`` offsets and datatypes (any ``point_step``).
"""

from __future__ import annotations

import io
import math
from typing import Any

import numpy as np
import numpy.typing as npt

from artmap.core.types import CameraIntrinsics
from artmap.io.depth import decode_depth
from artmap.io.recording.errors import RecordingError

# sensor_msgs/Image encodings: (channels, numpy base type)
IMAGE_ENCODINGS: dict[str, tuple[int, str]] = {
    "rgb8": (3, "u1"),
    "bgr8": (3, "u1"),
    "rgba8": (4, "u1"),
    "bgra8": (4, "u1"),
    "mono8": (1, "u1"),
    "8uc1": (1, "u1"),
    "8uc3": (3, "u1"),
    "mono16": (1, "u2"),
    "16uc1": (1, "u2"),
    "16sc1": (1, "i2"),
    "32sc1": (1, "i4"),
    "32fc1": (1, "f4"),
    "64fc1": (1, "f8"),
}

# sensor_msgs/PointField datatypes
POINT_FIELD_TYPES: dict[int, str] = {
    1: "i1",
    2: "u1",
    3: "i2",
    4: "u2",
    5: "i4",
    6: "u4",
    7: "f4",
    8: "f8",
}
FLOAT32 = 7
FLOAT64 = 8


def stamp_ns(stamp: Any) -> int:
    """A ROS time (``sec``/``nanosec``, ``secs``/``nsecs`` or ``to_nsec()``) as int nanoseconds."""
    if hasattr(stamp, "nanosec"):
        return int(stamp.sec) * 1_000_000_000 + int(stamp.nanosec)
    if hasattr(stamp, "nsecs"):
        return int(stamp.secs) * 1_000_000_000 + int(stamp.nsecs)
    if hasattr(stamp, "to_nsec"):
        return int(stamp.to_nsec())
    raise RecordingError(f"not a ROS time: {stamp!r}")


def header_stamp(msg: Any) -> int:
    """The ``header.stamp`` of a message [int ns]."""
    return stamp_ns(msg.header.stamp)


def as_bytes(data: Any) -> npt.NDArray[np.uint8]:
    """A message byte buffer (``bytes``, ``bytearray``, ``memoryview``, uint8 array) as uint8 array."""
    if isinstance(data, np.ndarray):
        return data.view(np.uint8).reshape(-1)
    return np.frombuffer(data, dtype=np.uint8)


def field(msg: Any, *names: str) -> Any:
    """The first of ``names`` that ``msg`` has (``k`` in ROS 2, ``K`` in ROS 1)."""
    for name in names:
        if hasattr(msg, name):
            return getattr(msg, name)
    raise RecordingError(f"{type(msg).__name__} has none of the fields {names}")


# ---------------------------------------------------------------------------- images


def image_to_array(msg: Any) -> np.ndarray:
    """A ``sensor_msgs/Image`` as an (H, W) or (H, W, C) native-endian array.

    Respects ``step`` (row padding) and ``is_bigendian``. Supported encodings:
    see :data:`IMAGE_ENCODINGS`.
    """
    enc = str(msg.encoding).lower()
    if enc not in IMAGE_ENCODINGS:
        raise RecordingError(
            f"image encoding {msg.encoding!r} is not supported "
            f"(supported: {', '.join(sorted(IMAGE_ENCODINGS))})"
        )
    channels, base = IMAGE_ENCODINGS[enc]
    h, w, step = int(msg.height), int(msg.width), int(msg.step)
    dtype = np.dtype(base).newbyteorder(">" if msg.is_bigendian else "<")
    row_bytes = w * channels * dtype.itemsize
    buf = as_bytes(msg.data)
    if step < row_bytes or len(buf) < h * step:
        raise RecordingError(
            f"image data too short: {len(buf)} bytes for {h} rows of step {step} "
            f"({w}x{channels} {msg.encoding})"
        )
    rows = buf[: h * step].reshape(h, step)[:, :row_bytes]
    arr = np.ascontiguousarray(rows).view(dtype).reshape(h, w, channels)
    arr = arr.astype(dtype.newbyteorder("="), copy=False)
    return arr[:, :, 0] if channels == 1 else arr


def image_to_rgb(msg: Any) -> npt.NDArray[np.uint8]:
    """A colour or mono ``sensor_msgs/Image`` as (H, W, 3) uint8 RGB."""
    arr = image_to_array(msg)
    enc = str(msg.encoding).lower()
    if arr.dtype != np.uint8:
        raise RecordingError(f"image encoding {msg.encoding!r} is not an 8-bit colour image")
    if arr.ndim == 2:
        return np.repeat(arr[:, :, None], 3, axis=2)
    if enc.startswith("bgr"):
        arr = arr[:, :, 2::-1]
    return np.ascontiguousarray(arr[:, :, :3])


def compressed_to_rgb(msg: Any) -> npt.NDArray[np.uint8]:
    """A ``sensor_msgs/CompressedImage`` (JPEG, PNG, ...) decoded with Pillow to (H, W, 3) RGB."""
    from artmap.errors import require

    image_mod: Any = require("PIL.Image", "bags")
    try:
        with image_mod.open(io.BytesIO(as_bytes(msg.data).tobytes())) as im:
            return np.asarray(im.convert("RGB"))
    except OSError as exc:
        raise RecordingError(f"cannot decode compressed image ({msg.format}): {exc}") from None


def image_to_depth(
    msg: Any, depth_scale: float = 0.001, decoder: str = "linear"
) -> tuple[np.ndarray, float]:
    """A depth ``sensor_msgs/Image`` as ``(depth, depth_scale)`` for :class:`Frame`.

    ``32FC1``/``64FC1`` are metres (scale 1); ``16UC1``/``mono16`` raw units with
    ``depth_scale`` metres per unit (ROS' convention: millimetres, 0.001), after the
    ``decoder`` named in :data:`artmap.io.depth.DEPTH_DECODERS` (e.g. ``sunrgbd``).
    """
    arr = image_to_array(msg)
    if arr.ndim != 2:
        raise RecordingError(f"depth image encoding {msg.encoding!r} has more than one channel")
    if arr.dtype.kind == "f":
        return arr.astype(np.float32, copy=False), 1.0
    if arr.dtype == np.uint16:
        return decode_depth(arr, decoder), float(depth_scale)
    raise RecordingError(f"depth image encoding {msg.encoding!r} is neither 16UC1 nor 32FC1")


def array_to_image_fields(arr: np.ndarray, encoding: str) -> dict[str, Any]:
    """The ``height, width, encoding, is_bigendian, step, data`` fields of an Image for ``arr``."""
    arr = np.ascontiguousarray(arr)
    channels, base = IMAGE_ENCODINGS[encoding.lower()]
    arr = arr.astype(np.dtype(base).newbyteorder("<"), copy=False)
    h, w = arr.shape[:2]
    return {
        "height": int(h),
        "width": int(w),
        "encoding": encoding,
        "is_bigendian": 0,
        "step": int(w * channels * arr.dtype.itemsize),
        "data": arr.reshape(-1).view(np.uint8),
    }


# ---------------------------------------------------------------------------- camera info


def camera_info_to_intrinsics(msg: Any) -> CameraIntrinsics:
    """Pinhole intrinsics from a ``sensor_msgs/CameraInfo`` (``K``; distortion is ignored)."""
    K = np.asarray(field(msg, "k", "K"), dtype=np.float64).reshape(-1)
    if K.size != 9 or K[0] <= 0 or K[4] <= 0:
        raise RecordingError(f"CameraInfo has no valid camera matrix K: {K.tolist()}")
    return CameraIntrinsics(
        fx=float(K[0]),
        fy=float(K[4]),
        cx=float(K[2]),
        cy=float(K[5]),
        width=int(msg.width),
        height=int(msg.height),
    )


def intrinsics_to_camera_info_fields(K: CameraIntrinsics) -> dict[str, Any]:
    """``height, width, distortion_model, D, K, R, P`` of a CameraInfo (ROS 1 capitalisation)."""
    k = np.array([K.fx, 0.0, K.cx, 0.0, K.fy, K.cy, 0.0, 0.0, 1.0])
    p = np.array([K.fx, 0.0, K.cx, 0.0, 0.0, K.fy, K.cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    return {
        "height": K.height,
        "width": K.width,
        "distortion_model": "plumb_bob",
        "D": np.zeros(5),
        "K": k,
        "R": np.eye(3).reshape(-1),
        "P": p,
    }


# ---------------------------------------------------------------------------- point clouds


def pointcloud2_to_xyz(
    msg: Any, with_intensity: bool = False
) -> tuple[np.ndarray, np.ndarray | None]:
    """x, y, z (and intensity) of a ``sensor_msgs/PointCloud2`` as float64 arrays.

    Fields are read by their offsets and datatypes through a structured dtype
    of itemsize ``point_step``, so any layout works (padding, extra fields,
    float64 coordinates, big-endian data). Points with a non-finite coordinate
    are dropped. The buffer is read in place (no copy before the float64 conversion).

    Returns:
        ((N, 3) points, (N,) intensities or None).
    """
    fields = {f.name: f for f in msg.fields}
    missing = [n for n in ("x", "y", "z") if n not in fields]
    if missing:
        raise RecordingError(f"PointCloud2 has no field(s) {missing}; fields: {sorted(fields)}")
    order = ">" if msg.is_bigendian else "<"
    wanted = ["x", "y", "z"] + (["intensity"] if with_intensity and "intensity" in fields else [])
    names, formats, offsets = [], [], []
    for name in wanted:
        f = fields[name]
        if int(f.datatype) not in POINT_FIELD_TYPES:
            raise RecordingError(f"PointCloud2 field {name!r}: unknown datatype {f.datatype}")
        names.append(name)
        formats.append(np.dtype(POINT_FIELD_TYPES[int(f.datatype)]).newbyteorder(order))  # type: ignore[arg-type]
        offsets.append(int(f.offset))
    step = int(msg.point_step)
    dtype = np.dtype({"names": names, "formats": formats, "offsets": offsets, "itemsize": step})
    h, w, row_step = int(msg.height), int(msg.width), int(msg.row_step)
    buf = as_bytes(msg.data)
    n = h * w
    if n == 0:
        return np.empty((0, 3)), (np.empty(0) if len(wanted) == 4 else None)
    if row_step < w * step or len(buf) < (h - 1) * row_step + w * step:
        raise RecordingError(
            f"PointCloud2 data too short: {len(buf)} bytes for {h}x{w} points of {step} bytes"
        )
    if row_step == w * step:
        raw = buf[: n * step]
    else:  # padded rows
        raw = np.ascontiguousarray(
            np.lib.stride_tricks.as_strided(buf, shape=(h, w * step), strides=(row_step, 1))
        ).reshape(-1)
    if step % 4 == 0 and all(
        int(fields[name].datatype) == FLOAT32 and o % 4 == 0
        for name, o in zip(names, offsets, strict=True)
    ):  # the common layout: float32 fields, read as columns of a (N, step / 4) float32 view
        flat = raw.view(np.dtype("f4").newbyteorder(order)).reshape(n, step // 4)  # type: ignore[arg-type]
        columns = [flat[:, o // 4] for o in offsets]
    else:
        rec = np.ascontiguousarray(raw).view(dtype)
        columns = [rec[name] for name in names]
    pts = np.empty((n, 3))
    for axis in range(3):
        pts[:, axis] = columns[axis]
    total = pts[:, 0] + pts[:, 1]
    total += pts[:, 2]
    ok = np.isfinite(total)  # a NaN or an infinity in any coordinate (float64: no overflow)
    inten = columns[3].astype(np.float64) if len(wanted) == 4 else None
    if ok.all():
        return pts, inten
    return pts[ok], None if inten is None else inten[ok]


def xyz_to_pointcloud2_fields(
    points: np.ndarray, intensity: np.ndarray | None = None, datatype: int = FLOAT32
) -> dict[str, Any]:
    """Fields of a PointCloud2 (besides the header) holding ``points`` (and ``intensity``).

    Returns ``fields`` as ``(name, offset, datatype, count)`` tuples for the
    caller to turn into PointField messages.
    """
    base = np.dtype(POINT_FIELD_TYPES[datatype]).newbyteorder("<")
    names = ["x", "y", "z"] + (["intensity"] if intensity is not None else [])
    size = base.itemsize
    dtype = np.dtype({"names": names, "formats": [base] * len(names),
                      "offsets": [i * size for i in range(len(names))],
                      "itemsize": size * len(names)})  # fmt: skip
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    rec = np.zeros(len(pts), dtype=dtype)
    rec["x"], rec["y"], rec["z"] = pts[:, 0], pts[:, 1], pts[:, 2]
    if intensity is not None:
        rec["intensity"] = np.asarray(intensity).reshape(-1)
    return {
        "height": 1,
        "width": len(pts),
        "fields": [(n, i * size, datatype, 1) for i, n in enumerate(names)],
        "is_bigendian": False,
        "point_step": dtype.itemsize,
        "row_step": dtype.itemsize * len(pts),
        "data": rec.view(np.uint8).reshape(-1),
        "is_dense": True,
    }


# ---------------------------------------------------------------------------- transforms


def quaternion_to_matrix(x: float, y: float, z: float, w: float) -> np.ndarray:
    """3x3 rotation of a (normalised here) quaternion."""
    n = math.sqrt(x * x + y * y + z * z + w * w)
    if not math.isfinite(n) or n < 1e-12:
        raise RecordingError(f"invalid quaternion ({x}, {y}, {z}, {w})")
    x, y, z, w = x / n, y / n, z / n, w / n
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def matrix_to_quaternion(R: np.ndarray) -> tuple[float, float, float, float]:
    """(x, y, z, w) of a 3x3 rotation matrix (Shepperd's method, w >= 0)."""
    m = np.asarray(R, dtype=np.float64)
    tr = m[0, 0] + m[1, 1] + m[2, 2]
    if tr > 0:
        s = 2.0 * math.sqrt(tr + 1.0)
        q = (
            (m[2, 1] - m[1, 2]) / s,
            (m[0, 2] - m[2, 0]) / s,
            (m[1, 0] - m[0, 1]) / s,
            0.25 * s,
        )
    elif m[0, 0] > m[1, 1] and m[0, 0] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[0, 0] - m[1, 1] - m[2, 2])
        q = (0.25 * s, (m[0, 1] + m[1, 0]) / s, (m[0, 2] + m[2, 0]) / s, (m[2, 1] - m[1, 2]) / s)
    elif m[1, 1] > m[2, 2]:
        s = 2.0 * math.sqrt(1.0 + m[1, 1] - m[0, 0] - m[2, 2])
        q = ((m[0, 1] + m[1, 0]) / s, 0.25 * s, (m[1, 2] + m[2, 1]) / s, (m[0, 2] - m[2, 0]) / s)
    else:
        s = 2.0 * math.sqrt(1.0 + m[2, 2] - m[0, 0] - m[1, 1])
        q = ((m[0, 2] + m[2, 0]) / s, (m[1, 2] + m[2, 1]) / s, 0.25 * s, (m[1, 0] - m[0, 1]) / s)
    x, y, z, w = (float(v) for v in q)
    if w < 0:
        x, y, z, w = -x, -y, -z, -w
    return x, y, z, w


def transform_msg_to_matrix(transform: Any) -> np.ndarray:
    """4x4 ``T_parent_child`` of a ``geometry_msgs/Transform`` (translation + rotation)."""
    t, q = transform.translation, transform.rotation
    T = np.eye(4)
    T[:3, :3] = quaternion_to_matrix(q.x, q.y, q.z, q.w)
    T[:3, 3] = (t.x, t.y, t.z)
    return T


def tf_message_entries(msg: Any) -> list[tuple[str, str, int, np.ndarray]]:
    """``(parent, child, stamp_ns, T_parent_child)`` of each transform in a ``tf2_msgs/TFMessage``."""
    out = []
    for ts in msg.transforms:
        out.append(
            (
                strip_slash(ts.header.frame_id),
                strip_slash(ts.child_frame_id),
                header_stamp(ts),
                transform_msg_to_matrix(ts.transform),
            )
        )
    return out


def strip_slash(frame_id: str) -> str:
    """TF frame ids without a leading slash (ROS 1 bags sometimes have ``/map``)."""
    return str(frame_id).lstrip("/")
