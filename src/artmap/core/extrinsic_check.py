"""Lidar-camera extrinsic sanity: lidar points against the depth image they project into.

A lidar point ``p_C`` (camera optical frame, through ``T_camera_lidar``) that
projects (Eq. 2) to pixel ``(u, v)`` should have ``z_C`` equal to the depth
there, unless the pixel is on a depth edge (the two sensors see past an
object's border differently) or one sensor sees what the other cannot. The
residual ``z_C - depth`` is robust evidence of:

* a depth unit error: the median of ``z_C / depth`` is the factor the depth
  scale is off by;
* an extrinsic error: a wrong rotation or translation shifts points onto other
  surfaces, so the residuals spread; :func:`refine_extrinsic` finds the small
  rigid correction that brings them back (coordinate descent on a truncated
  mean, fully vectorized over the points of several frames).

All lengths in metres, angles in radians; no I/O.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from artmap.core.geometry import pixel_index
from artmap.core.types import CameraIntrinsics, FloatArray

#: relative residuals |z - depth| / depth beyond this count as this much when refining
TRUNCATION = 0.1


def depth_edges(
    depth_m: npt.NDArray[np.floating], rel: float = 0.05, abs_m: float = 0.05, smooth: int = 5
) -> npt.NDArray[np.bool_]:
    """Pixels of (..., H, W) depth images on a depth discontinuity or next to a hole.

    A discontinuity is a second difference (along rows or columns) of the
    ``smooth`` x ``smooth`` median-filtered depth above ``max(abs_m, rel * depth)``:
    a step shows up, a slanted surface (a floor seen at a grazing angle) does
    not, and the median keeps per-pixel noise from looking like edges. A pixel
    with an invalid neighbour (0 or NaN depth in its 3x3 neighbourhood) is an
    edge too; invalid pixels themselves are.
    """
    from scipy import ndimage

    valid = np.isfinite(depth_m) & (depth_m > 0)
    d = np.where(valid, depth_m, 0.0).astype(np.float32)
    lead = (1,) * (d.ndim - 2)
    if smooth == 3 and d.size:  # the refinement's: compiled, the same values as scipy's
        from artmap.core._kernels import median3x3

        flat = d.reshape(-1, *d.shape[-2:])
        d = np.stack([median3x3(image) for image in flat]).reshape(d.shape)
    elif smooth > 1:
        d = ndimage.median_filter(d, size=(*lead, smooth, smooth), mode="nearest")
    second = np.zeros_like(d)  # 0 on the border rows / columns, where it is undefined
    second[..., 1:-1, :] = np.abs(d[..., :-2, :] + d[..., 2:, :] - 2.0 * d[..., 1:-1, :])
    du = np.abs(d[..., :, :-2] + d[..., :, 2:] - 2.0 * d[..., :, 1:-1])
    second[..., :, 1:-1] = np.maximum(second[..., :, 1:-1], du)
    jump = second > np.maximum(abs_m, rel * d)
    hole = ~ndimage.binary_erosion(valid, np.ones((*lead, 3, 3), bool), border_value=1)
    return jump | hole


@dataclass(frozen=True, slots=True)
class DepthMatch:
    """Lidar points matched to depth pixels (all arrays (N,) over the points given).

    Attributes:
        inside: the point is in front of the camera and projects into the image.
        valid: ``inside`` and the pixel has depth.
        edge: ``valid`` and the pixel is on a depth edge.
        z: the point's depth along the optical axis [m]; depth: the image's [m] (NaN when not valid).
    """

    inside: npt.NDArray[np.bool_]
    valid: npt.NDArray[np.bool_]
    edge: npt.NDArray[np.bool_]
    z: FloatArray
    depth: FloatArray

    @property
    def residual(self) -> FloatArray:
        """``z - depth`` of the valid points off depth edges [m]."""
        keep = self.valid & ~self.edge
        return self.z[keep] - self.depth[keep]


@dataclass(frozen=True, slots=True)
class LidarDepthSample:
    """Lidar points of several frames and the depth images they are checked against.

    Attributes:
        points_camera: (N, 3) lidar points in the camera optical frame [m].
        frame_index: (N,) which depth image each point belongs to.
        depths_m: (F, H, W) depth images [m]; edges: their :func:`depth_edges`.
        intrinsics: the camera of the depth images.
    """

    points_camera: FloatArray
    frame_index: npt.NDArray[np.int64]
    depths_m: npt.NDArray[np.float32]
    edges: npt.NDArray[np.bool_]
    intrinsics: CameraIntrinsics

    def match(self, points_camera: FloatArray | None = None, min_z: float = 0.1) -> DepthMatch:
        """Look up the depth under each point (``points_camera``: moved copies of the points)."""
        pts = self.points_camera if points_camera is None else points_camera
        K = self.intrinsics
        z = pts[:, 2]
        front = z > min_z
        zs = np.where(front, z, 1.0)
        u = K.fx * pts[:, 0] / zs + K.cx
        v = K.fy * pts[:, 1] / zs + K.cy
        idx, inside = pixel_index(u, v, K)
        inside &= front
        flat = np.where(inside, self.frame_index * (K.width * K.height) + idx, 0)
        d = self.depths_m.reshape(-1)[flat].astype(np.float64)
        valid = inside & np.isfinite(d) & (d > 0)
        edge = valid & self.edges.reshape(-1)[flat]
        return DepthMatch(inside, valid, edge, z, np.where(valid, d, np.nan))

    def subset(self, keep: npt.NDArray[np.bool_]) -> LidarDepthSample:
        """The same depth images with the points where ``keep``."""
        return LidarDepthSample(
            self.points_camera[keep], self.frame_index[keep], self.depths_m, self.edges,
            self.intrinsics,
        )  # fmt: skip


def robust_spread(x: FloatArray) -> float:
    """1.4826 x the median absolute deviation (a standard deviation robust to outliers)."""
    if x.size == 0:
        return math.nan
    return float(1.4826 * np.median(np.abs(x - np.median(x))))


def rigid(params: FloatArray) -> FloatArray:
    """4x4 transform of ``(rx, ry, rz, tx, ty, tz)``: a rotation vector [rad] and a translation [m]."""
    from scipy.spatial.transform import Rotation

    T = np.eye(4)
    T[:3, :3] = Rotation.from_rotvec(params[:3]).as_matrix()
    T[:3, 3] = params[3:]
    return T


@dataclass(frozen=True, slots=True)
class ExtrinsicFit:
    """The rigid correction ``T_fixed_camera`` that best aligns lidar points with the depth.

    Attributes:
        correction: 4x4 transform applied to camera-frame lidar points.
        angle_rad: its rotation angle; shift_m: the length of its translation.
        cost_before, cost_after: truncated mean |z - depth| / depth at identity / after.
    """

    correction: FloatArray
    angle_rad: float
    shift_m: float
    cost_before: float
    cost_after: float


def refine_extrinsic(
    sample: LidarDepthSample,
    *,
    max_angle_deg: float = 8.0,
    max_shift_m: float = 0.3,
    max_evaluations: int = 600,
) -> ExtrinsicFit:
    """Search the small rigid correction of the lidar points (camera frame) that fits the depth.

    The cost is the mean relative residual ``|z - depth| / depth``, truncated
    at :data:`TRUNCATION`, over the points that project onto valid depth at
    identity; points pushed off the image, onto a hole or an edge cost the
    truncation, so the search cannot win by losing points. Depth noise grows
    with range, hence the relative residual. Minimised with Powell's method
    (derivative-free: the cost is piecewise constant at the pixel scale) over a
    rotation vector [deg] and a translation [cm], within the given bounds; each
    evaluation is vectorized over all points.
    """
    from scipy.optimize import minimize

    used = sample.subset(sample.match().valid)
    pts = used.points_camera

    def params(x: FloatArray) -> FloatArray:
        return np.r_[np.radians(x[:3]), np.asarray(x[3:]) / 100.0]

    def cost(x: FloatArray) -> float:
        T = rigid(params(x))
        m = used.match(pts @ T[:3, :3].T + T[:3, 3])
        rel = np.abs(m.z - np.nan_to_num(m.depth)) / np.where(m.valid, m.depth, 1.0)
        return float(np.mean(np.minimum(np.where(m.valid & ~m.edge, rel, TRUNCATION), TRUNCATION)))

    if pts.shape[0] == 0:
        return ExtrinsicFit(np.eye(4), 0.0, 0.0, math.nan, math.nan)
    x0 = np.zeros(6)
    before = cost(x0)
    a, t = max_angle_deg, 100.0 * max_shift_m
    res = minimize(
        cost, x0, method="Powell", bounds=[(-a, a)] * 3 + [(-t, t)] * 3,
        options={"xtol": 0.05, "ftol": 1e-5, "maxfev": max_evaluations},
    )  # fmt: skip
    x = np.asarray(res.x) if float(res.fun) < before else x0
    p = params(x)
    after = min(float(res.fun), before)
    return ExtrinsicFit(rigid(p), float(np.linalg.norm(p[:3])), float(np.linalg.norm(p[3:])),
                        before, after)  # fmt: skip
