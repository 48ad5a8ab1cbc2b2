"""The artmap data model: frozen dataclasses with typed array fields.

Conventions (see ``docs/conventions.md``): metres, radians, timestamps in int
nanoseconds, transforms named ``T_target_source`` (4x4 homogeneous, so
``T_map_camera @ p_camera = p_map``), camera optical frame x right, y down,
z forward, pixel ``(u, v)`` = (column, row) with integer coordinates at pixel
centres.

Every constructor validates its input and raises :class:`artmap.errors.InputError`
naming the offending field, so bad data is caught where it enters.
"""

from __future__ import annotations

import enum
import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from artmap.errors import InputError

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class Sensor(enum.StrEnum):
    """A depth source that contributed to an observation."""

    CAMERA = "camera"
    LIDAR = "lidar"


class SensorSetup(enum.StrEnum):
    """The paper's three experiment setups (Section IV): which depth sources are used."""

    CAMERA = "camera"
    LIDAR = "lidar"
    FUSION = "fusion"


def check_transform(name: str, T: Any) -> FloatArray:
    """Validate a 4x4 rigid transform and return it as a float64 array.

    Raises:
        InputError: when the shape is wrong, an entry is not finite, the last
            row is not ``[0, 0, 0, 1]`` or the rotation block is not orthonormal.
    """
    arr = np.asarray(T, dtype=np.float64)
    if arr.shape != (4, 4):
        raise InputError(f"{name}: expected a 4x4 transform, got shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise InputError(f"{name}: transform has non-finite entries")
    if not np.allclose(arr[3], (0.0, 0.0, 0.0, 1.0), atol=1e-9):
        raise InputError(f"{name}: last row must be [0, 0, 0, 1], got {arr[3].tolist()}")
    R = arr[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-5) or np.linalg.det(R) < 0:
        raise InputError(f"{name}: rotation block is not a proper rotation matrix")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True, slots=True)
class CameraIntrinsics:
    """Pinhole intrinsics of the (depth-aligned) RGB camera, no distortion.

    Attributes:
        fx, fy: focal lengths [px]; cx, cy: principal point [px];
        width, height: image size [px].
    """

    fx: float
    fy: float
    cx: float
    cy: float
    width: int
    height: int

    def __post_init__(self) -> None:
        for name in ("fx", "fy", "cx", "cy"):
            value = getattr(self, name)
            if not isinstance(value, (int, float)) or not math.isfinite(value):
                raise InputError(f"CameraIntrinsics.{name}: must be a finite number, got {value!r}")
        if self.fx <= 0 or self.fy <= 0:
            raise InputError(
                f"CameraIntrinsics: focal lengths must be > 0, got fx={self.fx}, fy={self.fy}"
            )
        for name in ("width", "height"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value <= 0:
                raise InputError(
                    f"CameraIntrinsics.{name}: must be a positive integer, got {value!r}"
                )
        object.__setattr__(self, "width", int(self.width))
        object.__setattr__(self, "height", int(self.height))

    @property
    def K(self) -> FloatArray:
        """The 3x3 camera matrix of Eq. (2)."""
        return np.array([[self.fx, 0.0, self.cx], [0.0, self.fy, self.cy], [0.0, 0.0, 1.0]])

    @property
    def shape(self) -> tuple[int, int]:
        """Image shape as ``(height, width)``, the numpy order."""
        return (self.height, self.width)


@dataclass(frozen=True, slots=True, eq=False)
class Frame:
    """One synchronised sensor snapshot.

    Attributes:
        stamp: time of the image [int ns].
        intrinsics: the camera the depth image is aligned to.
        depth: (H, W) depth along the optical axis; float32/float64 in metres, or
            uint16 raw units converted with ``depth_scale`` [m per unit]. 0, NaN
            and inf mean "no depth".
        T_map_camera: (4, 4) camera optical frame -> map frame.
        rgb: optional (H, W, 3) uint8 image.
        lidar_points: optional (N, 3) points in the lidar frame [m].
        lidar_intensity: optional (N,) intensities.
        T_camera_lidar: (4, 4) lidar frame -> camera optical frame; required
            when ``lidar_points`` is given.
        T_map_base: optional (4, 4) robot base frame -> map frame, for the view
            angle of Eq. (6). When absent a level base frame is derived from the
            camera pose (see :func:`artmap.core.geometry.base_from_camera`).
        depth_scale: metres per raw unit for integer depth (e.g. 0.001 for mm).
    """

    stamp: int
    intrinsics: CameraIntrinsics
    T_map_camera: FloatArray
    depth: npt.NDArray[Any] | None = None
    rgb: npt.NDArray[np.uint8] | None = None
    lidar_points: FloatArray | None = None
    lidar_intensity: FloatArray | None = None
    T_camera_lidar: FloatArray | None = None
    T_map_base: FloatArray | None = None
    depth_scale: float = 1.0

    def __post_init__(self) -> None:
        if isinstance(self.stamp, bool) or not isinstance(self.stamp, (int, np.integer)):
            raise InputError(
                f"Frame.stamp: expected int nanoseconds, got {type(self.stamp).__name__}"
            )
        object.__setattr__(self, "stamp", int(self.stamp))
        if not isinstance(self.intrinsics, CameraIntrinsics):
            raise InputError("Frame.intrinsics: expected a CameraIntrinsics")
        object.__setattr__(
            self, "T_map_camera", check_transform("Frame.T_map_camera", self.T_map_camera)
        )
        shape = self.intrinsics.shape
        if self.depth is not None:
            depth = np.asarray(self.depth)
            if depth.ndim != 2 or depth.shape != shape:
                raise InputError(
                    f"Frame.depth: shape {depth.shape} does not match the intrinsics' {shape}"
                )
            if not (
                np.issubdtype(depth.dtype, np.floating)
                or np.issubdtype(depth.dtype, np.unsignedinteger)
            ):
                raise InputError(
                    f"Frame.depth: dtype {depth.dtype} is neither float metres nor uint raw depth"
                )
            if not (math.isfinite(self.depth_scale) and self.depth_scale > 0):
                raise InputError(f"Frame.depth_scale: must be > 0, got {self.depth_scale}")
            object.__setattr__(self, "depth", depth)
        if self.rgb is not None:
            rgb = np.asarray(self.rgb)
            if rgb.ndim != 3 or rgb.shape[:2] != shape or rgb.shape[2] != 3:
                raise InputError(
                    f"Frame.rgb: shape {rgb.shape} does not match (H, W, 3) = {(*shape, 3)}"
                )
            object.__setattr__(self, "rgb", rgb)
        if self.lidar_points is not None:
            pts = np.asarray(self.lidar_points, dtype=np.float64)
            if pts.ndim != 2 or pts.shape[1] not in (3, 4):
                raise InputError(f"Frame.lidar_points: expected (N, 3), got shape {pts.shape}")
            if pts.shape[1] == 4:  # x, y, z, intensity packed together
                if self.lidar_intensity is None:
                    object.__setattr__(self, "lidar_intensity", pts[:, 3].copy())
                pts = pts[:, :3]
            object.__setattr__(self, "lidar_points", np.ascontiguousarray(pts))
            if self.T_camera_lidar is None:
                raise InputError("Frame.T_camera_lidar: required when lidar_points are given")
        if self.lidar_intensity is not None:
            inten = np.asarray(self.lidar_intensity, dtype=np.float64).reshape(-1)
            n = 0 if self.lidar_points is None else len(self.lidar_points)
            if len(inten) != n:
                raise InputError(f"Frame.lidar_intensity: {len(inten)} values for {n} points")
            object.__setattr__(self, "lidar_intensity", inten)
        if self.T_camera_lidar is not None:
            object.__setattr__(
                self, "T_camera_lidar", check_transform("Frame.T_camera_lidar", self.T_camera_lidar)
            )
        if self.T_map_base is not None:
            object.__setattr__(
                self, "T_map_base", check_transform("Frame.T_map_base", self.T_map_base)
            )

    def depth_metres(self) -> npt.NDArray[np.float32] | None:
        """The depth image as float32 metres (raw integer depth scaled by ``depth_scale``)."""
        if self.depth is None:
            return None
        if np.issubdtype(self.depth.dtype, np.floating):
            return self.depth.astype(np.float32, copy=False)
        return self.depth.astype(np.float32) * np.float32(self.depth_scale)


@dataclass(frozen=True, slots=True, eq=False)
class Detection:
    """One instance-segmentation result.

    Attributes:
        class_name: the artifact class (after any alias mapping), e.g. ``"chair"``.
        score: confidence in [0, 1].
        mask: (H, W) boolean mask in the image of the frame it belongs to.
        box: optional (x1, y1, x2, y2) pixel box.
    """

    class_name: str
    score: float
    mask: BoolArray
    box: tuple[float, float, float, float] | None = None

    def __post_init__(self) -> None:
        if not isinstance(self.class_name, str) or not self.class_name:
            raise InputError(
                f"Detection.class_name: expected a non-empty string, got {self.class_name!r}"
            )
        if not (math.isfinite(self.score) and 0.0 <= self.score <= 1.0):
            raise InputError(f"Detection.score: must be in [0, 1], got {self.score}")
        mask = np.asarray(self.mask)
        if mask.ndim != 2:
            raise InputError(f"Detection.mask: expected a 2-D mask, got shape {mask.shape}")
        if mask.dtype != np.bool_:
            mask = mask != 0
        object.__setattr__(self, "mask", mask)


@dataclass(frozen=True, slots=True, eq=False)
class Observation:
    """One fused 3D estimate of a detected object (Eq. 4-6), in the map frame.

    Attributes:
        class_name: the detected class.
        position: (3,) fused centroid X in the map frame [m].
        radius: fused radius rho [m].
        view_angle: phi of Eq. (6), map frame [rad].
        sensors: the depth sources that contributed.
        distance: dist_C, centroid distance from the camera [m].
        stamp: frame time [int ns].
        score: detection confidence.
        camera_centroid, lidar_centroid: the per-sensor estimates in the map frame, when valid.
        partial: the mask was cut by the image border (a partial view); such an
            observation may update an artifact but never creates one.
    """

    class_name: str
    position: FloatArray
    radius: float
    view_angle: float
    sensors: frozenset[Sensor]
    distance: float
    stamp: int
    score: float = 1.0
    camera_centroid: FloatArray | None = None
    lidar_centroid: FloatArray | None = None
    partial: bool = False


@dataclass(frozen=True, slots=True, eq=False)
class Artifact:
    """A mapped object: the state of one moving-average filter (Eq. 7-8).

    Attributes:
        id: unique, stable identifier within a map.
        class_name: artifact class.
        position: (3,) moving-average centroid mu in the map frame [m].
        radius: moving-average radius [m].
        view_angle: mean view angle phi [rad], map frame.
        variance: sigma of Eq. (8) over the filter window [m^2].
        observations: total observations associated so far.
        first_seen, last_seen: [int ns].
        stable: whether it is in the stable buffer.
        sensor_counts: observations per contributing sensor (``{"camera": n, "lidar": m}``).
    """

    id: int
    class_name: str
    position: FloatArray
    radius: float
    view_angle: float
    variance: float
    observations: int
    first_seen: int
    last_seen: int
    stable: bool = False
    sensor_counts: dict[str, int] = field(default_factory=dict)

    @property
    def sensors(self) -> list[str]:
        """The sensors that contributed at least one observation, sorted."""
        return sorted(k for k, v in self.sensor_counts.items() if v > 0)
