"""3D object position estimation (Section III-A): camera centroid X_C and lidar centroid X_L.

Camera path: mask the depth, drop invalid depth, keep the nearest dominant
depth cluster (mask bleed onto the background), back-project with Eq. (1),
voxel-grid downsample, radius outlier removal, mean. Lidar path: project the
scan once per frame with Eq. (2) (:class:`LidarProjection`), then per mask keep
the points whose pixel lies in the mask, keep the nearest dominant range
cluster, radius outlier removal with count-scaled parameters, mean.

All steps are vectorized over pixels and points; the only compiled piece is
the radius-neighbour count (:mod:`artmap.core._kernels`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from artmap.core._kernels import radius_neighbor_counts, voxel_centroids
from artmap.core.geometry import backproject, pixel_index, project, transform_points
from artmap.core.params import CameraCentroidParams, DepthClusterParams, LidarCentroidParams
from artmap.core.types import BoolArray, CameraIntrinsics, FloatArray


@dataclass(frozen=True, slots=True)
class CentroidEstimate:
    """One sensor's estimate of an object, in the camera optical frame.

    Attributes:
        centroid: (3,) mean of the filtered points [m], camera frame.
        radius: rho of the filtered points [m] (see :func:`radius_from_extents`).
        n_points: points that survived the filters.
    """

    centroid: FloatArray
    radius: float
    n_points: int

    @property
    def distance(self) -> float:
        """Euclidean distance of the centroid from the camera centre [m]."""
        return float(np.linalg.norm(self.centroid))


# --------------------------------------------------------------------------- filters


def nearest_dominant_cluster(depth: FloatArray, params: DepthClusterParams) -> BoolArray:
    """Select the points of the nearest dominant depth cluster.

    A mask that bleeds a few pixels onto a wall behind the object adds a dense
    band of points metres away; a radius outlier filter keeps it (it is dense),
    so it must be cut in depth. Depths are binned with a width growing with
    depth (``w(z) = bin_width + bin_growth * z``, i.e. unit bins of
    ``t = ln(1 + bin_growth z / bin_width) / bin_growth``); runs of bins above
    ``valley_fraction`` of the peak (gaps of up to ``max_gap_bins``) are
    clusters; the nearest holding ``dominance`` of the largest is chosen and
    grown outward down its slopes to the valley floor on each side.

    Args:
        depth: (N,) depths or ranges [m], all finite and > 0.

    Returns:
        (N,) boolean selection.
    """
    n = len(depth)
    if n == 0 or not params.enabled:
        return np.ones(n, dtype=bool)
    g = params.bin_growth
    if g > 0:
        t = np.log1p(depth * (g / params.bin_width)) / g
    else:
        t = depth / params.bin_width
    bins = np.floor(t).astype(np.int64)
    bins -= bins.min()
    hist = np.bincount(bins)
    threshold = max(1.0, params.valley_fraction * float(hist.max()))
    occupied = np.flatnonzero(hist >= threshold)
    split = np.flatnonzero(np.diff(occupied) > params.max_gap_bins + 1)
    starts = occupied[np.r_[0, split + 1]]
    ends = occupied[np.r_[split, len(occupied) - 1]]
    csum = np.r_[0, np.cumsum(hist)]
    mass = csum[ends + 1] - csum[starts]
    chosen = int(np.argmax(mass >= params.dominance * mass.max()))  # first = nearest
    lo, hi = int(starts[chosen]), int(ends[chosen])
    lo -= _slope_run(hist[: lo + 1][::-1])
    hi += _slope_run(hist[hi:])
    return (bins >= lo) & (bins <= hi)


def _slope_run(h: npt.NDArray[np.int64]) -> int:
    """How many bins past ``h[0]`` the histogram keeps falling (non-increasing, non-empty)."""
    if len(h) < 2:
        return 0
    step = h[1:]
    ok = (step <= h[:-1]) & (step > 0)
    stop = np.flatnonzero(~ok)
    return int(stop[0]) if len(stop) else len(step)


def voxel_downsample(points: FloatArray, voxel_size: float) -> FloatArray:
    """Voxel-grid filter: the centroid of the points in each occupied voxel.

    The grid origin is ``min(points) - voxel_size / 2`` (the same as PCL's and
    Open3D's ``voxel_down_sample``), so results match those libraries.

    Args:
        points: (N, 3) [m]. Returns (M, 3), M <= N, in voxel-key order.
    """
    if len(points) == 0:
        return points
    return voxel_centroids(np.ascontiguousarray(points, dtype=np.float64), float(voxel_size))


def radius_outlier_filter(points: FloatArray, radius: float, min_neighbors: int) -> FloatArray:
    """Radius outlier removal: keep points with at least ``min_neighbors`` others within ``radius``.

    Same semantics as PCL's ``RadiusOutlierRemoval`` and Open3D's
    ``remove_radius_outlier(nb_points=min_neighbors + 1, radius)`` (Open3D counts the point itself).
    """
    if min_neighbors <= 0 or len(points) == 0:
        return points
    counts = radius_neighbor_counts(np.ascontiguousarray(points), float(radius), int(min_neighbors))
    return points[counts >= min_neighbors]


def radius_from_extents(points: FloatArray, scale: float) -> float:
    """rho = scale * mean of the two largest axis-aligned extents of (N, 3) points [m].

    The paper takes the mean of the two bigger dimensions along X, Y, Z; with
    ``scale = 0.5`` that size becomes a radius.
    """
    extents = np.sort(np.ptp(points, axis=0))
    return float(scale * 0.5 * (extents[1] + extents[2]))


def lidar_outlier_parameters(n: int, params: LidarCentroidParams) -> tuple[float, int]:
    """Radius-filter parameters that scale with the point count ``n`` (Section III-A).

    Returns ``(radius [m], min_neighbors)``; ``min_neighbors == 0`` disables the filter
    for clouds under ``outlier_min_points`` points.
    """
    if n < params.outlier_min_points:
        return params.outlier_radius_max, 0
    radius = min(
        max(params.outlier_radius_scale / math.sqrt(n), params.outlier_radius_min),
        params.outlier_radius_max,
    )
    k = min(max(round(params.outlier_neighbor_fraction * n), 1), params.outlier_neighbors_max)
    return radius, int(k)


# --------------------------------------------------------------------------- camera


def camera_centroid(
    mask: BoolArray,
    depth: npt.NDArray[np.float32],
    intrinsics: CameraIntrinsics,
    min_depth: float,
    params: CameraCentroidParams,
) -> CentroidEstimate | None:
    """Camera centroid X_C of one mask (Section III-A, Eq. 1), in the camera optical frame.

    Args:
        mask: (H, W) bool; depth: (H, W) float32 metres (0/NaN/inf = no depth).
        min_depth: ``min_C``: depth below it is invalid [m].

    Returns:
        The estimate, or None when fewer than ``params.min_points`` points survive.
    """
    width = intrinsics.width
    idx = np.flatnonzero(mask)
    z_raw = depth.ravel()[idx]
    valid = (z_raw >= min_depth) & (z_raw <= params.max_range)  # NaN compares False: dropped too
    idx = idx[valid]
    z = z_raw[valid].astype(np.float64)
    if len(z) < params.min_points:
        return None
    keep = nearest_dominant_cluster(z, params.depth_cluster)
    idx, z = idx[keep], z[keep]
    points = backproject(
        (idx % width).astype(np.float64), (idx // width).astype(np.float64), z, intrinsics
    )
    points = voxel_downsample(points, params.voxel_size)
    points = radius_outlier_filter(points, params.outlier_radius, params.outlier_min_neighbors)
    if len(points) < params.min_points:
        return None
    return CentroidEstimate(
        points.mean(axis=0), radius_from_extents(points, params.radius_scale), len(points)
    )


# --------------------------------------------------------------------------- lidar


@dataclass(frozen=True, slots=True)
class LidarProjection:
    """A lidar scan projected into the image once per frame, shared by all masks (Eq. 2).

    Attributes:
        points_camera: (M, 3) points in the camera optical frame, only those in
            front of the camera, inside the image and inside the lidar's range [m].
        pixels: (M,) linear pixel index ``row * width + col`` of each point.
    """

    points_camera: FloatArray
    pixels: npt.NDArray[np.int64]

    @classmethod
    def empty(cls) -> LidarProjection:
        """A projection with no points (no scan in the frame, or camera-only setup)."""
        return cls(np.empty((0, 3)), np.empty(0, dtype=np.int64))

    @classmethod
    def from_scan(
        cls,
        points_lidar: FloatArray,
        T_camera_lidar: FloatArray,
        intrinsics: CameraIntrinsics,
        params: LidarCentroidParams,
    ) -> LidarProjection:
        """Transform (N, 3) lidar-frame points into the camera frame and project them.

        Drops non-finite points, points outside ``[min_range, max_range]`` of the
        lidar, behind the camera (z <= ``min_z``) or outside the image.
        """
        pts = points_lidar
        rng2 = np.einsum("ij,ij->i", pts, pts)  # NaN stays NaN and fails both tests
        ok = (rng2 >= params.min_range**2) & (rng2 <= params.max_range**2)
        pts_c = transform_points(T_camera_lidar, pts[ok])
        front = pts_c[:, 2] > params.min_z
        pts_c = pts_c[front]
        u, v = project(pts_c, intrinsics)
        pix, inside = pixel_index(u, v, intrinsics)
        return cls(np.ascontiguousarray(pts_c[inside]), pix[inside])

    def __len__(self) -> int:
        return len(self.pixels)

    def points_in_mask(self, mask: BoolArray) -> FloatArray:
        """The camera-frame points whose pixel lies inside ``mask`` (H, W)."""
        if len(self.pixels) == 0:
            return self.points_camera
        return self.points_camera[mask.ravel()[self.pixels]]


def lidar_centroid(
    projection: LidarProjection, mask: BoolArray, params: LidarCentroidParams
) -> CentroidEstimate | None:
    """Lidar centroid X_L of one mask (Section III-A), in the camera optical frame.

    Returns None when fewer than ``params.min_points`` points survive.
    """
    points = projection.points_in_mask(mask)
    if len(points) < params.min_points:
        return None
    ranges = np.sqrt(np.einsum("ij,ij->i", points, points))
    points = points[nearest_dominant_cluster(ranges, params.depth_cluster)]
    radius, k = lidar_outlier_parameters(len(points), params)
    points = radius_outlier_filter(points, radius, k)
    if len(points) < params.min_points:
        return None
    return CentroidEstimate(
        points.mean(axis=0), radius_from_extents(points, params.radius_scale), len(points)
    )
