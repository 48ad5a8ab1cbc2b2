"""A KITTI object-detection frame reader: Velodyne scan, calibration, label_2 boxes, image.

Conventions (KITTI's devkit): ``velodyne.bin`` is N x 4 float32 (x forward, y left, z up,
reflectance) in the Velodyne frame; ``calib.txt`` gives ``P2`` (3x4, rectified camera-0
frame -> camera-2 pixels, baseline in the 4th column), ``R0_rect`` and ``Tr_velo_to_cam``
(Velodyne -> unrectified camera 0); ``label.txt`` gives each object's h, w, l [m], the
*bottom* centre of its box and its yaw about the camera's y axis, in the rectified camera-0
frame (x right, y down, z forward). Files may use CRLF line endings.

artmap's camera frame for such a frame is camera 2's optical frame:
``T_camera_velo = T_camera2_rect0 @ R0 @ Tr`` with ``T_camera2_rect0`` from
:meth:`artmap.core.types.CameraIntrinsics.from_projection` of ``P2``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import numpy.typing as npt

from artmap.core.estimation import LidarProjection
from artmap.core.geometry import invert_transform
from artmap.core.params import LidarCentroidParams
from artmap.core.types import CameraIntrinsics, FloatArray
from artmap.errors import InputError

#: label_2 types that are objects (``DontCare`` marks unlabelled regions)
OBJECT_TYPES = ("Car", "Van", "Truck", "Pedestrian", "Person_sitting", "Cyclist", "Tram", "Misc")


@dataclass(frozen=True)
class KittiCalib:
    """One frame's calibration.

    Attributes:
        P2: (3, 4) rectified camera-0 frame -> camera-2 pixels.
        R0_rect: (3, 3) camera 0 -> rectified camera 0.
        Tr_velo_to_cam: (3, 4) Velodyne -> camera 0.
    """

    P2: FloatArray
    R0_rect: FloatArray
    Tr_velo_to_cam: FloatArray

    @property
    def T_rect_velo(self) -> FloatArray:
        """(4, 4) Velodyne -> rectified camera 0 (``R0 @ Tr``)."""
        R0 = np.eye(4)
        R0[:3, :3] = self.R0_rect
        Tr = np.eye(4)
        Tr[:3] = self.Tr_velo_to_cam
        return R0 @ Tr

    def camera(self, width: int, height: int) -> tuple[CameraIntrinsics, FloatArray]:
        """Camera 2's intrinsics and ``T_camera_velo`` (Velodyne -> camera-2 optical frame)."""
        K, T_cam_rect = CameraIntrinsics.from_projection(self.P2, width, height)
        return K, T_cam_rect @ self.T_rect_velo


@dataclass(frozen=True)
class KittiObject:
    """One label_2 line.

    Attributes:
        type: ``Car``, ``Pedestrian``, ... ; line: 1-based line number in the label file.
        truncated: 0..1; occluded: 0 visible, 1 partly, 2 largely, 3 unknown.
        bbox: (4,) left, top, right, bottom [px, image 2].
        h, w, l: box height, width, length [m].
        location: (3,) bottom centre of the box, rectified camera-0 frame [m].
        rotation_y: yaw about the camera y axis [rad].
    """

    type: str
    line: int
    truncated: float
    occluded: int
    bbox: FloatArray
    h: float
    w: float
    l: float  # noqa: E741 - KITTI's name
    location: FloatArray
    rotation_y: float

    def _R(self) -> FloatArray:
        c, s = math.cos(self.rotation_y), math.sin(self.rotation_y)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    @property
    def centre_rect(self) -> FloatArray:
        """(3,) geometric centre of the box, rectified camera-0 frame [m]."""
        return self.location + np.array([0.0, -0.5 * self.h, 0.0])

    def corners_rect(self) -> FloatArray:
        """(8, 3) box corners, rectified camera-0 frame [m]."""
        x = np.array([1, 1, -1, -1, 1, 1, -1, -1]) * 0.5 * self.l
        y = np.array([0, 0, 0, 0, -1, -1, -1, -1]) * self.h
        z = np.array([1, -1, -1, 1, 1, -1, -1, 1]) * 0.5 * self.w
        return np.column_stack([x, y, z]) @ self._R().T + self.location

    def contains_rect(self, points: FloatArray, margin: float = 0.0) -> npt.NDArray[np.bool_]:
        """(N,) whether (N, 3) rectified camera-0 points lie in the box grown by ``margin`` [m]."""
        q = (np.asarray(points, dtype=float) - self.location) @ self._R()
        return (
            (np.abs(q[:, 0]) <= 0.5 * self.l + margin)
            & (q[:, 1] <= margin)
            & (q[:, 1] >= -self.h - margin)
            & (np.abs(q[:, 2]) <= 0.5 * self.w + margin)
        )


def box_mask(obj: KittiObject, height: int, width: int) -> npt.NDArray[np.bool_]:
    """(H, W) mask of the pixels whose centre lies inside the labelled 2D box (edge coordinates)."""
    left, top, right, bottom = obj.bbox
    u = np.arange(width) + 0.5
    v = np.arange(height) + 0.5
    return ((v >= top) & (v <= bottom))[:, None] & ((u >= left) & (u <= right))[None, :]


def hull_mask(obj: KittiObject, P2: FloatArray, height: int, width: int) -> npt.NDArray[np.bool_]:
    """(H, W) mask of the pixels inside the convex hull of the 8 corners projected with P2."""
    c = np.c_[obj.corners_rect(), np.ones(8)] @ P2.T
    uv = c[:, :2] / c[:, 2:3]
    hull = _convex_hull(uv)
    vv, uu = np.mgrid[0:height, 0:width] + 0.5
    inside = np.ones((height, width), dtype=bool)
    for a, b in zip(hull, np.roll(hull, -1, axis=0), strict=True):  # counter-clockwise edges
        inside &= (b[0] - a[0]) * (vv - a[1]) - (b[1] - a[1]) * (uu - a[0]) >= 0
    return inside


def _convex_hull(p: np.ndarray) -> np.ndarray:
    """Andrew's monotone chain; (K, 2) vertices counter-clockwise in (u, v) = image axes."""
    pts = sorted(map(tuple, p))

    def half(seq: list[tuple[float, float]]) -> list[tuple[float, float]]:
        out: list[tuple[float, float]] = []
        for q in seq:
            while (
                len(out) >= 2
                and (
                    (out[-1][0] - out[-2][0]) * (q[1] - out[-2][1])
                    - (out[-1][1] - out[-2][1]) * (q[0] - out[-2][0])
                )
                <= 0
            ):
                out.pop()
            out.append(q)
        return out

    lower, upper = half(pts), half(pts[::-1])
    return np.array(lower[:-1] + upper[:-1])


def _numbers(path: Path, name: str, values: list[str], n: int) -> FloatArray:
    try:
        out = np.array([float(v) for v in values])
    except ValueError:
        raise InputError(f"{path}: {name}: not numbers") from None
    if out.size != n or not np.all(np.isfinite(out)):
        raise InputError(f"{path}: {name}: expected {n} finite numbers, got {out.size}")
    return out


def _read_text(path: Path) -> str:
    try:
        return Path(path).read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise InputError(f"cannot read {path}: {exc}") from None


def read_calib(path: str | Path) -> KittiCalib:
    """Read a KITTI ``calib.txt`` (``name: values`` lines; CRLF accepted)."""
    p = Path(path)
    rows: dict[str, list[str]] = {}
    for line in _read_text(p).splitlines():
        if ":" in line:
            key, _, rest = line.partition(":")
            rows[key.strip()] = rest.split()
    for key in ("P2", "R0_rect", "Tr_velo_to_cam"):
        if key not in rows:
            raise InputError(f"{p}: no {key} line")
    return KittiCalib(
        _numbers(p, "P2", rows["P2"], 12).reshape(3, 4),
        _numbers(p, "R0_rect", rows["R0_rect"], 9).reshape(3, 3),
        _numbers(p, "Tr_velo_to_cam", rows["Tr_velo_to_cam"], 12).reshape(3, 4),
    )


def read_labels(path: str | Path, include_dontcare: bool = False) -> list[KittiObject]:
    """Read a KITTI ``label_2`` file (15 fields per line; ``DontCare`` lines skipped)."""
    p = Path(path)
    out = []
    for i, line in enumerate(_read_text(p).splitlines(), start=1):
        f = line.split()
        if not f:
            continue
        if len(f) < 15:
            raise InputError(f"{p}:{i}: expected 15 fields, got {len(f)}")
        if f[0] == "DontCare" and not include_dontcare:
            continue
        v = _numbers(p, f"line {i}", f[1:15], 14)
        out.append(
            KittiObject(
                type=f[0],
                line=i,
                truncated=float(v[0]),
                occluded=int(v[1]),
                bbox=v[3:7].copy(),
                h=float(v[7]),
                w=float(v[8]),
                l=float(v[9]),
                location=v[10:13].copy(),
                rotation_y=float(v[13]),
            )
        )
    return out


def read_velodyne(path: str | Path) -> npt.NDArray[np.float32]:
    """Read a ``velodyne.bin`` scan: (N, 4) float32 x, y, z [m, Velodyne frame], reflectance."""
    p = Path(path)
    try:
        raw = np.fromfile(p, dtype="<f4")
    except OSError as exc:
        raise InputError(f"cannot read {p}: {exc}") from None
    if raw.size % 4:
        raise InputError(f"{p}: size {raw.size * 4} B is not a multiple of 16 B (x y z r float32)")
    return raw.reshape(-1, 4)


@dataclass(frozen=True)
class KittiFrame:
    """A frame folder: scan, calibration, labels and (optionally) the image."""

    name: str
    scan: npt.NDArray[np.float32]
    calib: KittiCalib
    objects: list[KittiObject]
    image: npt.NDArray[np.uint8] | None
    width: int
    height: int

    def camera(self) -> tuple[CameraIntrinsics, FloatArray]:
        """Camera 2's intrinsics and ``T_camera_velo``."""
        return self.calib.camera(self.width, self.height)

    def points_in_mask(self, mask: npt.NDArray[np.bool_]) -> FloatArray:
        """(M, 3) scan points [m, Velodyne frame] whose projection lies in ``mask`` (H, W),
        selected exactly as artmap's lidar path selects them (:class:`LidarProjection`)."""
        K, T = self.camera()
        proj = LidarProjection.from_scan(
            self.scan[:, :3].astype(np.float64), T, K, LidarCentroidParams()
        )
        Ti = invert_transform(T)
        return proj.points_in_mask(mask) @ Ti[:3, :3].T + Ti[:3, 3]


def read_frame(folder: str | Path, load_image: bool = True) -> KittiFrame:
    """Read a folder with ``velodyne.bin``, ``calib.txt``, ``label.txt`` and ``image.png``."""
    from artmap.errors import require

    d = Path(folder)
    image_mod = require("PIL.Image", "bags")
    try:
        with image_mod.open(d / "image.png") as im:  # type: ignore[attr-defined]
            width, height = im.size
            image = np.asarray(im.convert("RGB")) if load_image else None
    except OSError as exc:
        raise InputError(f"cannot read {d / 'image.png'}: {exc}") from None
    return KittiFrame(
        d.name,
        read_velodyne(d / "velodyne.bin"),
        read_calib(d / "calib.txt"),
        read_labels(d / "label.txt"),
        image,
        int(width),
        int(height),
    )
