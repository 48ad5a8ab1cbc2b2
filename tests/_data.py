"""Loaders for the shared real-sensor test data (``../shared/data`` beside the repository root).

The data is never copied into the repository: tests refer to it where it lies and
skip, with a reason, where the folder is absent (see ``shared/data/README.md``).
Only numpy is needed here; PNG decoding uses Pillow, imported on first use so
that tests needing only PCD / PGM / JSON files run without it.
"""

from __future__ import annotations

import json
import struct
from pathlib import Path

import numpy as np
import pytest

DATA_DIR = (Path(__file__).resolve().parents[1] / ".." / "shared" / "data").resolve()


def require(name: str) -> Path:
    """``DATA_DIR / name``, or skip the calling test when that data set is absent."""
    path = DATA_DIR / name
    if not path.is_dir():
        pytest.skip(f"real test data {name!r} not found at {path} (the shared/ folder is absent)")
    return path


# --------------------------------------------------------------------------- point clouds


def read_pcd_ascii(path: Path) -> tuple[list[str], np.ndarray]:
    """Read an ASCII PCD file: returns ``(field names, (POINTS, n_fields) float64 array)``."""
    fields: list[str] = []
    n_points = -1
    with open(path, encoding="ascii") as f:
        while line := f.readline():
            key, _, rest = line.strip().partition(" ")
            if key == "FIELDS":
                fields = rest.split()
            elif key == "POINTS":
                n_points = int(rest)
            elif key == "DATA":
                if rest.strip() != "ascii":
                    raise ValueError(f"{path}: only ASCII PCD is supported, got DATA {rest}")
                break
        else:
            raise ValueError(f"{path}: no DATA line in the PCD header")
        data = np.loadtxt(f, dtype=np.float64, ndmin=2)
    if data.shape != (n_points, len(fields)):
        raise ValueError(f"{path}: expected {n_points} x {len(fields)} values, got {data.shape}")
    return fields, data


# --------------------------------------------------------------------------- images


def read_pgm(path: Path) -> np.ndarray:
    """Read a binary (P5) PGM; 16-bit samples are big-endian per the PGM spec."""
    raw = Path(path).read_bytes()
    tokens: list[bytes] = []
    pos = 0
    while len(tokens) < 4:  # magic, width, height, maxval; '#' starts a comment
        while raw[pos : pos + 1].isspace():
            pos += 1
        if raw[pos : pos + 1] == b"#":
            pos = raw.index(b"\n", pos) + 1
            continue
        end = pos
        while not raw[end : end + 1].isspace():
            end += 1
        tokens.append(raw[pos:end])
        pos = end
    pos += 1  # exactly one whitespace byte before the raster
    if tokens[0] != b"P5":
        raise ValueError(f"{path}: not a binary PGM (magic {tokens[0]!r})")
    width, height, maxval = (int(t) for t in tokens[1:])
    dtype = np.dtype(">u2") if maxval > 255 else np.dtype(np.uint8)
    pixels = np.frombuffer(raw, dtype=dtype, count=width * height, offset=pos)
    return pixels.reshape(height, width).astype(dtype.newbyteorder("="))


def png_size(path: Path) -> tuple[int, int]:
    """``(width, height)`` of a PNG, from its IHDR chunk (no decoder needed)."""
    head = Path(path).read_bytes()[:24]
    if head[:8] != b"\x89PNG\r\n\x1a\n" or head[12:16] != b"IHDR":
        raise ValueError(f"{path}: not a PNG file")
    width, height = struct.unpack(">II", head[16:24])
    return width, height


def read_png(path: Path) -> np.ndarray:
    """Decode a PNG with Pillow: (H, W, 3) uint8 for colour, (H, W) uint16 for 16-bit grey.

    Skips the calling test when Pillow is not installed.
    """
    image_mod = pytest.importorskip("PIL.Image", reason="Pillow is needed to decode PNG files")
    with image_mod.open(path) as im:
        if im.mode in ("I;16", "I;16B", "I"):
            return np.asarray(im).astype(np.uint16)
        return np.asarray(im.convert("RGB"))


# --------------------------------------------------------------------------- calibration


def _single_entry(path: Path) -> dict:
    doc = json.loads(Path(path).read_text(encoding="utf-8"))
    if len(doc) != 1:
        raise ValueError(f"{path}: expected one top-level sensor entry, got {list(doc)}")
    return next(iter(doc.values()))["param"]


def read_camera_intrinsic_json(path: Path) -> tuple[np.ndarray, np.ndarray, tuple[int, int]]:
    """SensorsCalibration intrinsics: ``(K 3x3, distortion (k1, k2, p1, p2), (width, height))``."""
    param = _single_entry(path)
    K = np.array(param["cam_K"]["data"], dtype=np.float64)
    dist = np.array(param["cam_dist"]["data"], dtype=np.float64).reshape(-1)
    return K, dist, (int(param["img_dist_w"]), int(param["img_dist_h"]))


def read_extrinsic_json(path: Path) -> np.ndarray:
    """SensorsCalibration extrinsics: the 4x4 ``sensor_calib`` (source sensor -> target sensor)."""
    return np.array(_single_entry(path)["sensor_calib"]["data"], dtype=np.float64)


def quaternion_matrix(qx: float, qy: float, qz: float, qw: float) -> np.ndarray:
    """Rotation matrix of a (normalised here) Hamilton quaternion."""
    q = np.array([qx, qy, qz, qw], dtype=np.float64)
    x, y, z, w = q / np.linalg.norm(q)
    return np.array(
        [
            [1 - 2 * (y * y + z * z), 2 * (x * y - z * w), 2 * (x * z + y * w)],
            [2 * (x * y + z * w), 1 - 2 * (x * x + z * z), 2 * (y * z - x * w)],
            [2 * (x * z - y * w), 2 * (y * z + x * w), 1 - 2 * (x * x + y * y)],
        ]
    )


def read_pose_list(path: Path) -> list[np.ndarray]:
    """One 4x4 pose per line ``tx ty tz qx qy qz qw`` (the dining room's ``pose.txt``)."""
    poses = []
    for line in Path(path).read_text(encoding="ascii").splitlines():
        if not line.strip():
            continue
        tx, ty, tz, qx, qy, qz, qw = (float(s) for s in line.split())
        T = np.eye(4)
        T[:3, :3] = quaternion_matrix(qx, qy, qz, qw)
        T[:3, 3] = (tx, ty, tz)
        poses.append(T)
    return poses
