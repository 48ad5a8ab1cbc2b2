"""3D object position estimation (Section III-A): camera centroid X_C and lidar centroid X_L.

Camera path: mask the depth, drop invalid depth, keep the nearest dominant
depth cluster (mask bleed onto the background), back-project with Eq. (1),
voxel-grid downsample, radius outlier removal, mean. Lidar path: project the
scan once per frame with Eq. (2) (:class:`LidarProjection`), then per mask keep
the points whose pixel lies in the mask, keep the nearest dominant range
cluster, radius outlier removal with count-scaled parameters, mean.

Each path runs as a few compiled passes (:mod:`artmap.core._kernels`): the
camera path goes from the mask and depth images to the centroid in one call
(no full-image index arrays, no per-step copies), the scan is projected in one
pass per frame, and the lidar path is one call to select and one to filter.
The public step functions below (:func:`nearest_dominant_cluster`,
:func:`voxel_downsample`, :func:`radius_outlier_filter`) compute the same steps
on their own, for reuse and testing.
"""

from __future__ import annotations

import functools
import math
import threading
from dataclasses import dataclass, replace

import numpy as np
import numpy.typing as npt

from artmap.core import _kernels
from artmap.core._kernels import radius_neighbor_counts, voxel_centroids
from artmap.core.ground import ground_points
from artmap.core.params import CameraCentroidParams, DepthClusterParams, LidarCentroidParams
from artmap.core.types import BoolArray, CameraIntrinsics, FloatArray
from artmap.errors import InputError


@dataclass(frozen=True, slots=True)
class CentroidEstimate:
    """One sensor's estimate of an object, in the camera optical frame.

    Attributes:
        centroid: (3,) mean of the filtered points [m], camera frame.
        radius: rho of the filtered points [m] (see :func:`radius_from_extents`).
        n_points: points that survived the filters.
        cross_radius: half the points' horizontal extent across the viewing direction
            [m] (the half width seen from the camera; for the surface correction).
        fallback: ``None``, or which safeguard gave this estimate: ``"ground"`` (the mask
            had too few points without the ground), ``"filter"`` (the radius filter would
            have removed most of the cluster, so it was not applied).
        extents: (3,) axis-aligned extents of the filtered points along the camera's x, y,
            z axes [m] (None when unknown); the uncertainty model uses them.
    """

    centroid: FloatArray
    radius: float
    n_points: int
    cross_radius: float = 0.0
    fallback: str | None = None
    extents: FloatArray | None = None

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
    return _kernels.cluster_select(
        np.ascontiguousarray(depth, dtype=np.float64), *_cluster_args(params)
    )


def _cluster_args(params: DepthClusterParams) -> tuple[float, float, float, float, int, float]:
    """``(k, g, 1 / w, valley_fraction, max_gap_bins, dominance)``: bin ``floor(log1p(k z) / g)``."""
    g = float(params.bin_growth)
    return (
        g / params.bin_width,
        g,
        1.0 / params.bin_width,
        float(params.valley_fraction),
        int(params.max_gap_bins),
        float(params.dominance),
    )


def _bin_lut(params: DepthClusterParams, z_max: float) -> tuple[npt.NDArray[np.int64], float, int]:
    """:func:`_make_bin_lut`, cached per parameters."""
    try:
        return _cached_bin_lut(params, z_max)
    except TypeError:  # unhashable parameters
        return _make_bin_lut(params, z_max)


def _make_bin_lut(
    params: DepthClusterParams, z_max: float
) -> tuple[npt.NDArray[np.int64], float, int]:
    """Bin lookup table over ``[0, z_max]`` in steps of ``bin_width / 32`` (at most 2^20 steps).

    Entry ``q`` is the bin of every depth in ``[q, q + 1) * step`` (bins are
    monotonic in depth), or -1 where a bin edge falls inside that step and the
    kernel computes the bin exactly. Returns ``(lut, 1 / step, number of bins)``.
    """
    k, g, inv_w = _cluster_args(params)[:3]

    def bins(z: npt.NDArray[np.float64]) -> npt.NDArray[np.int64]:
        t = np.log1p(z * k) / g if g > 0 else z * inv_w
        return np.floor(t).astype(np.int64)

    step = max(params.bin_width / 32.0, z_max / 2**20)
    q = np.arange(int(z_max / step) + 2, dtype=np.float64)
    lo, hi = bins(q * step * (1.0 - 1e-9)), bins((q + 1.0) * step * (1.0 + 1e-9))
    lut = np.where(lo == hi, lo, -1).astype(np.int64)
    return lut, 1.0 / step, int(bins(np.array([z_max * (1.0 + 1e-9)]))[0]) + 2


_cached_bin_lut = functools.lru_cache(maxsize=32)(_make_bin_lut)


_BYTE_KINDS = (np.dtype(np.bool_), np.dtype(np.uint8), np.dtype(np.int8))


def _flat_mask(mask: BoolArray) -> tuple[np.ndarray, np.ndarray]:
    """A boolean image as flat uint8 bytes (no copy when possible) and its 8-byte words."""
    m = mask if isinstance(mask, np.ndarray) else np.asarray(mask)
    if m.dtype not in _BYTE_KINDS:
        m = m != 0
    if not m.flags.c_contiguous:
        m = np.ascontiguousarray(m)
    m = m.reshape(-1).view(np.uint8)
    if m.__array_interface__["data"][0] % 8:  # (``.ctypes`` costs several microseconds)
        m = m.copy()
    return m, m[: len(m) // 8 * 8].view(np.uint64)


# Masks up to this many pixels (more than a whole 1280x720 image) use the per-thread work
# buffers (90-130 bytes a pixel, kept between calls: 4 MB for a 10 % mask of 640x480, at
# most ~70 MB a thread); a larger mask gets buffers of its own for that call.
_WORK_MAX_PIXELS = 1 << 19


class _Work(threading.local):
    """Per-thread work buffers of the camera kernel, grown on demand (up to masks of
    ``_WORK_MAX_PIXELS`` pixels) and kept between calls."""

    def __init__(self) -> None:
        self.n = 0  # the mask size the buffers are for
        self.table: np.ndarray = np.empty(0, dtype=np.int64)  # voxel hash: keys -1 between calls
        self.ws64: np.ndarray = np.empty(0, dtype=np.int64)
        self.wsf: np.ndarray = np.empty(0, dtype=np.float64)
        self.out: np.ndarray = np.zeros(_kernels.N_STATS)

    def get(self, n: int, n_bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        if n > _WORK_MAX_PIXELS:  # bounded: a temporary allocation for this call only
            return _work_buffers(n, n_bins)
        n64 = _kernels.camera_work_sizes(n, n_bins)[1]
        if n > self.n or len(self.ws64) < n64:
            grow = min(max(n, self.n + self.n // 2), _WORK_MAX_PIXELS)
            self.table, self.ws64, self.wsf = _work_buffers(grow, n_bins)
            self.n = grow
        return self.table, self.ws64, self.wsf

    def reset(self) -> None:
        self.n = 0
        self.table = np.empty(0, dtype=np.int64)
        self.ws64 = np.empty(0, dtype=np.int64)
        self.wsf = np.empty(0, dtype=np.float64)


def _work_buffers(n: int, n_bins: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    n_table, n64, nf = _kernels.camera_work_sizes(n, n_bins)
    return np.full(n_table, -1, dtype=np.int64), np.empty(n64, np.int64), np.empty(nf)


_WORK = _Work()


def _estimate(
    stats: npt.NDArray[np.float64], scale: float, axes: str, level: FloatArray
) -> CentroidEstimate:
    """A :class:`CentroidEstimate` from the kernels' statistics record (``_kernels._stats``:
    ``[_, n, sum xyz, min xyz, max xyz, level min xyz, level max xyz]``).

    ``axes``: ``"largest"`` averages the two largest camera-frame extents (the paper),
    ``"horizontal"`` the level frame's x and z extents (the footprint on the floor,
    :func:`artmap.core.geometry.level_rotation`); the cross half width is the level
    frame's too. ``extents`` (for the uncertainty model) stay in the camera frame.
    """
    s = stats.tolist()  # Python floats: a few numpy calls on 3-vectors cost more
    n = int(s[1])
    extents = [s[8] - s[5], s[9] - s[6], s[10] - s[7]]
    flat_x, flat_z = s[14] - s[11], s[16] - s[13]
    if axes == "horizontal":
        size = 0.5 * (flat_x + flat_z)
    else:
        e = sorted(extents)
        size = 0.5 * (e[1] + e[2])
    centroid = stats[2:5] / n
    seen = centroid if level is LEVEL else level @ centroid  # the identity: exact
    return CentroidEstimate(
        centroid,
        float(scale * size),
        n,
        cross_half_extent(seen, flat_x, flat_z),
        extents=np.array(extents),
    )


#: ``R_level_camera`` of a level camera
LEVEL = np.eye(3)


def cross_half_extent(centroid: FloatArray, extent_x: float, extent_z: float) -> float:
    """Half the width across the horizontal viewing direction of an axis-aligned box [m].

    The box has extents ``extent_x``, ``extent_z`` along the level frame's x and z axes
    (the horizontal plane; :func:`artmap.core.geometry.level_rotation`); seen along the
    unit direction ``(c_x, c_z) / |c|`` of ``centroid`` (level frame), its width across that direction is ``|e_x c_z| + |e_z c_x|`` over
    ``|c|`` (straight ahead: ``e_x``; straight to the side: ``e_z``).
    """
    cx, cz = float(centroid[0]), float(centroid[2])
    n = math.hypot(cx, cz)
    if n < 1e-9:
        return 0.5 * max(float(extent_x), float(extent_z))
    return 0.5 * (abs(extent_x * cz) + abs(extent_z * cx)) / n


def voxel_downsample(points: FloatArray, voxel_size: float) -> FloatArray:
    """Voxel-grid filter: the centroid of the points in each occupied voxel.

    The grid origin is ``min(points) - voxel_size / 2`` (the same as PCL's and
    Open3D's ``voxel_down_sample``), so results match those libraries.

    Args:
        points: (N, 3) [m], any finite values (non-finite points end in voxels of their own).
        voxel_size: leaf size [m], finite and > 0.

    Returns:
        (M, 3), M <= N, in voxel-key order.

    Raises:
        InputError: for a voxel size that is not finite and > 0.
    """
    _check_size("voxel_size", voxel_size)
    if len(points) == 0:
        return points
    return voxel_centroids(np.ascontiguousarray(points, dtype=np.float64), float(voxel_size))


def radius_outlier_filter(points: FloatArray, radius: float, min_neighbors: int) -> FloatArray:
    """Radius outlier removal: keep points with at least ``min_neighbors`` others within ``radius``.

    Same semantics as PCL's ``RadiusOutlierRemoval`` and Open3D's
    ``remove_radius_outlier(nb_points=min_neighbors, radius)``: Open3D's radius search
    returns the point itself but it keeps points whose search finds *more than*
    ``nb_points``, i.e. at least ``nb_points`` others (checked against Open3D 0.20; its
    radius is strict, ours inclusive, which only matters for points exactly ``radius`` apart).

    Any finite coordinates work (also far beyond the grid an int64 can index); a
    point with a non-finite coordinate has no neighbours.

    Raises:
        InputError: for a radius that is not finite and > 0.
    """
    _check_size("radius", radius)
    if min_neighbors <= 0 or len(points) == 0:
        return points
    counts = radius_neighbor_counts(np.ascontiguousarray(points), float(radius), int(min_neighbors))
    return points[counts >= min_neighbors]


def _check_size(name: str, value: float) -> None:
    if not (isinstance(value, (int, float, np.floating, np.integer)) and 0 < value < math.inf):
        raise InputError(f"{name}: must be a finite number > 0, got {value!r}")


def radius_from_extents(points: FloatArray, scale: float) -> float:
    """rho = scale * mean of the two largest axis-aligned extents of (N, 3) points [m].

    The paper takes the mean of the two bigger dimensions along X, Y, Z; with
    ``scale = 0.5`` that size becomes a radius.
    """
    extents = np.sort(np.ptp(points, axis=0))
    return float(scale * 0.5 * (extents[1] + extents[2]))


def lidar_outlier_parameters(
    n: int, params: LidarCentroidParams, distance: float = 0.0
) -> tuple[float, int]:
    """Radius-filter parameters that scale with the point count ``n`` (Section III-A).

    The search radius also has a floor proportional to the cloud's ``distance``
    [m]: a scan's points spread apart linearly with range (0.2 deg steps are
    14 cm apart at 40 m), so a radius sized by the count alone would delete a
    whole far object's ring of points.

    Returns ``(radius [m], min_neighbors)``; ``min_neighbors == 0`` disables the filter
    for clouds under ``outlier_min_points`` points.
    """
    if n < params.outlier_min_points:
        return params.outlier_radius_max, 0
    radius = min(
        max(
            params.outlier_radius_scale / math.sqrt(n),
            params.outlier_radius_min,
            params.outlier_radius_per_metre * distance,
        ),
        params.outlier_radius_max,
    )
    k = min(max(round(params.outlier_neighbor_fraction * n), 1), params.outlier_neighbors_max)
    return radius, int(k)


# --------------------------------------------------------------------------- camera


def _camera_record(
    params: CameraCentroidParams,
    intrinsics: CameraIntrinsics,
    min_depth: float,
    dtype: str,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """:func:`_make_camera_record`, cached per parameters (the record is read-only).

    The last record is kept beside the LRU cache under the identity of its (frozen)
    parameter objects: a mapper calls with the same objects for every mask, and hashing
    the parameter models costs several microseconds a call.
    """
    last = _LAST_RECORD.value
    if (
        last is not None
        and last[0] is params
        and last[1] is intrinsics
        and last[2] == min_depth
        and last[3] == dtype
    ):
        return last[4]
    try:
        record = _cached_camera_record(params, intrinsics, min_depth, dtype)
    except TypeError:  # unhashable parameters
        return _make_camera_record(params, intrinsics, min_depth, dtype)
    _LAST_RECORD.value = (params, intrinsics, min_depth, dtype, record)
    return record


class _LastRecord(threading.local):
    value: tuple | None = None  # (params, intrinsics, min_depth, dtype, record)


_LAST_RECORD = _LastRecord()


def _make_camera_record(
    params: CameraCentroidParams,
    intrinsics: CameraIntrinsics,
    min_depth: float,
    dtype: str,
) -> tuple[npt.NDArray[np.float64], npt.NDArray[np.int64]]:
    """The camera kernel's parameter record (``_kernels.P_*``) and depth-bin LUT.

    The depth limits are rounded to the depth image's ``dtype`` (a name) first: the kernel
    compares each depth with them exactly as numpy compares in that dtype.
    """
    dc = params.depth_cluster
    lut, lut_inv_step, n_bins = _bin_lut(dc, float(params.max_range))
    k, g, inv_w, valley, gap, dominance = _cluster_args(dc)
    prm = np.zeros(_kernels.N_PARAMS)
    for index, value in (
        (_kernels.P_WIDTH, intrinsics.width),
        (_kernels.P_FX, intrinsics.fx),
        (_kernels.P_FY, intrinsics.fy),
        (_kernels.P_CX, intrinsics.cx),
        (_kernels.P_CY, intrinsics.cy),
        (_kernels.P_Z_MIN, np.dtype(dtype).type(min_depth)),
        (_kernels.P_Z_MAX, np.dtype(dtype).type(params.max_range)),
        (_kernels.P_MIN_POINTS, params.min_points),
        (_kernels.P_CLUSTER, bool(dc.enabled)),
        (_kernels.P_LUT_INV_STEP, lut_inv_step),
        (_kernels.P_N_BINS, n_bins),
        (_kernels.P_BIN_K, k),
        (_kernels.P_BIN_G, g),
        (_kernels.P_BIN_INV_W, inv_w),
        (_kernels.P_VALLEY, valley),
        (_kernels.P_MAX_GAP, gap),
        (_kernels.P_DOMINANCE, dominance),
        (_kernels.P_VOXEL, params.voxel_size),
        (_kernels.P_RADIUS, params.outlier_radius),
        (_kernels.P_CAP, params.outlier_min_neighbors),
    ):
        prm[index] = float(value)
    prm.flags.writeable = False
    return prm, lut


_cached_camera_record = functools.lru_cache(maxsize=32)(_make_camera_record)


def camera_centroid(
    mask: BoolArray,
    depth: npt.NDArray[np.float32],
    intrinsics: CameraIntrinsics,
    min_depth: float,
    params: CameraCentroidParams,
    level: FloatArray = LEVEL,
) -> CentroidEstimate | None:
    """Camera centroid X_C of one mask (Section III-A, Eq. 1), in the camera optical frame.

    Args:
        mask: (H, W) bool; depth: (H, W) float32 metres (0/NaN/inf = no depth).
        min_depth: ``min_C``: depth below it is invalid [m].
        level: (3, 3) ``R_level_camera`` (:func:`artmap.core.geometry.level_rotation`):
            the frame of the horizontal extents; the identity for a level camera.

    Returns:
        The estimate, or None when fewer than ``params.min_points`` points survive.
    """
    flat, words = _flat_mask(mask)
    d = depth if isinstance(depth, np.ndarray) and depth.flags.c_contiguous else None
    d = (np.ascontiguousarray(depth) if d is None else d).reshape(-1)
    if d.dtype.char not in "fd":
        d = d.astype(np.float64)
    if len(d) != len(flat):
        raise InputError(f"mask has {len(flat)} pixels, depth has {len(d)}")
    prm, lut = _camera_record(params, intrinsics, float(min_depth), d.dtype.char)
    n_set, px_lo, px_hi = _kernels.count_set(flat, words)
    if n_set < params.min_points:
        return None
    n_bins = int(prm[_kernels.P_N_BINS])
    table, ws64, wsf = _WORK.get(n_set, n_bins)
    stats = _WORK.out
    try:
        _kernels.camera_cloud_stats(
            flat, words, d, prm, lut, n_set, px_lo, px_hi, table, ws64, wsf, stats, _level(level)
        )
    except BaseException:
        _WORK.reset()  # the voxel table may not be all -1 any more
        raise
    if stats[0] < params.min_points or stats[1] < params.min_points:
        return None
    return _estimate(stats, params.radius_scale, params.radius_axes, level)


def _level(level: FloatArray) -> npt.NDArray[np.float64]:
    return np.ascontiguousarray(level, dtype=np.float64)


# --------------------------------------------------------------------------- lidar


@dataclass(frozen=True, slots=True)
class LidarProjection:
    """A lidar scan projected into the image once per frame, shared by all masks (Eq. 2).

    Attributes:
        points_camera: (M, 3) points in the camera optical frame, only those in
            front of the camera, inside the image and inside the lidar's range [m].
        pixels: (M,) linear pixel index ``row * width + col`` of each point.
        ground: optional (M,) bool, the ground returns among them
            (:func:`artmap.core.ground.ground_points`); None: not classified.
    """

    points_camera: FloatArray
    pixels: npt.NDArray[np.int64]
    ground: BoolArray | None = None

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
        up: FloatArray | None = None,
    ) -> LidarProjection:
        """Transform (N, 3) lidar-frame points into the camera frame and project them.

        Drops non-finite points, points outside ``[min_range, max_range]`` of the
        lidar, behind the camera (z <= ``min_z``) or outside the image. With ``up`` (the
        map's up axis in the camera frame) and ``params.ground.enabled``, the ground
        returns are classified.
        """
        pts = np.ascontiguousarray(points_lidar, dtype=np.float64)
        T = np.asarray(T_camera_lidar, dtype=np.float64)
        pts_c, pix = _kernels.project_scan(
            pts,
            np.ascontiguousarray(T[:3, :3]),
            np.ascontiguousarray(T[:3, 3]),
            float(intrinsics.fx),
            float(intrinsics.fy),
            float(intrinsics.cx),
            float(intrinsics.cy),
            intrinsics.width,
            intrinsics.height,
            float(params.min_range) ** 2,
            float(params.max_range) ** 2,
            float(params.min_z),
        )
        ground = None
        if up is not None and params.ground.enabled and len(pix):
            g = params.ground
            ground = ground_points(
                pts_c,
                up,
                cell=g.cell,
                neighbourhood=g.neighbourhood,
                quantile=g.quantile,
                tolerance=g.tolerance,
                slope=g.slope,
                min_depth_below=g.min_depth_below,
            )
        return cls(pts_c, pix, ground)

    def __len__(self) -> int:
        return len(self.pixels)

    def without_ground(self) -> LidarProjection:
        """The projection without its ground returns (itself when none were classified).

        Indexed by ``np.flatnonzero`` and ``take``: the same arrays as a boolean mask on
        the (M, 3) points, several times faster (it runs once per frame)."""
        if self.ground is None or not self.ground.any():
            return self
        keep = np.flatnonzero(~self.ground)
        return LidarProjection(self.points_camera.take(keep, axis=0), self.pixels.take(keep))

    def points_in_mask(self, mask: BoolArray) -> FloatArray:
        """The camera-frame points whose pixel lies inside ``mask`` (H, W)."""
        if len(self.pixels) == 0:
            return self.points_camera
        return self.points_camera[mask.ravel()[self.pixels]]


def _in_mask(pixels: npt.NDArray[np.int64], mask: BoolArray) -> BoolArray:
    """(M,) which of the projected points' pixels lie inside ``mask`` (H, W)."""
    flat, _ = _flat_mask(mask)
    valid = (pixels >= 0) & (pixels < len(flat))
    inside = np.zeros(len(pixels), dtype=bool)
    inside[valid] = flat[pixels[valid]] != 0
    return inside


def exclusive_lidar_points(
    projection: LidarProjection, masks: list[BoolArray], params: LidarCentroidParams
) -> list[LidarProjection]:
    """Occlusion reasoning between overlapping masks: one projection per mask, without the
    lidar returns another mask's object owns.

    A box-shaped or bleeding mask of a partly occluded object holds its occluder's
    returns as a nearer range cluster, which :func:`nearest_dominant_cluster` then keeps;
    but the occluder's own mask holds all of that surface. So each mask's nearest
    dominant cluster is found first; a return inside several masks belongs to the mask
    whose cluster holds it and is the largest (ties: the mask with fewer returns, the
    tighter one); the other masks no longer see it, and their cluster is found among the
    returns left (in :func:`lidar_centroid`). Returns in no mask's cluster stay visible
    to all. Two masks sharing ``params.exclusive_duplicate_iou`` of their returns or more
    (intersection over union) are taken for two detections of one object and never
    exclude each other's returns.

    Masks that share no return (instance-id masks) get ``projection`` itself: the step
    changes nothing there.

    Args:
        projection: the frame's projected scan (usually without the ground), M points.
        masks: the detections' (H, W) masks.

    Returns:
        One projection per mask (``projection`` itself where nothing was excluded).
    """
    n = len(masks)
    if n < 2 or len(projection) == 0 or not params.exclusive_masks:
        return [projection] * n
    inside = np.stack([_in_mask(projection.pixels, m) for m in masks])  # (n, M)
    if not (inside.sum(axis=0) > 1).any():
        return [projection] * n
    pts = projection.points_camera
    ranges = np.sqrt(np.einsum("ij,ij->i", pts, pts))
    counts = inside.sum(axis=1)
    both = inside.astype(np.int32) @ inside.T.astype(np.int32)  # (n, n) shared returns
    union = counts[:, None] + counts[None, :] - both
    duplicate = both >= params.exclusive_duplicate_iou * np.maximum(union, 1)
    cluster = np.zeros_like(inside)
    for i in range(n):
        idx = np.flatnonzero(inside[i])
        if len(idx):
            cluster[i, idx[nearest_dominant_cluster(ranges[idx], params.depth_cluster)]] = True
    size = cluster.sum(axis=1)
    # the largest cluster wins a return; among equal ones, the mask with fewer returns
    strength = np.where(cluster, (size * (len(ranges) + 1) - counts)[:, None], -1)
    owner = np.where(cluster.any(axis=0), np.argmax(strength, axis=0), -1)
    out: list[LidarProjection] = []
    for i in range(n):
        taken = inside[i] & (owner >= 0) & (owner != i)
        taken[taken] = ~duplicate[i, owner[taken]]
        if taken.any():
            keep = ~taken
            out.append(LidarProjection(pts[keep], projection.pixels[keep]))
        else:
            out.append(projection)
    return out


def lidar_centroid(
    projection: LidarProjection,
    mask: BoolArray,
    params: LidarCentroidParams,
    fallback: LidarProjection | None = None,
    level: FloatArray = LEVEL,
) -> CentroidEstimate | None:
    """Lidar centroid X_L of one mask (Section III-A), in the camera optical frame.

    Steps: the points in the mask, the nearest dominant range cluster, the radius outlier
    filter (count-scaled, and scan-resolution-aware with ``params.resolution_deg``; not
    applied when it would remove more than ``params.filter_max_removed`` of the cluster),
    the mean.

    Args:
        projection: the frame's projected scan, usually without its ground returns
            (:meth:`LidarProjection.without_ground`).
        fallback: the full projection, used when ``projection`` leaves fewer than
            ``params.min_points`` points in the mask (the estimate is then marked
            ``fallback="ground"``).
        level: (3, 3) ``R_level_camera``: the frame of the horizontal extents.

    Returns None when fewer than ``params.min_points`` points survive.
    """
    est = _lidar_centroid(projection, mask, params, level)
    if est is None and fallback is not None and fallback is not projection:
        est = _lidar_centroid(fallback, mask, params, level)
        if est is not None:
            est = replace(est, fallback="ground")
    return est


def _lidar_centroid(
    projection: LidarProjection, mask: BoolArray, params: LidarCentroidParams, level: FloatArray
) -> CentroidEstimate | None:
    if len(projection.pixels) < params.min_points:
        return None
    flat, _ = _flat_mask(mask)
    dc = params.depth_cluster
    k, g, inv_w, valley, gap, dominance = _cluster_args(dc)
    n_in, points = _kernels.lidar_mask_select(
        np.ascontiguousarray(projection.points_camera, dtype=np.float64),
        projection.pixels,
        flat,
        params.min_points,
        bool(dc.enabled),
        k,
        g,
        inv_w,
        valley,
        gap,
        dominance,
    )
    if n_in < params.min_points:
        return None
    distance = float(_kernels.median_range(points))
    radius, k_min = lidar_outlier_parameters(len(points), params, distance)
    if params.resolution_deg is not None and k_min > 0:
        radius, k_min = resolution_outlier_parameters(radius, k_min, distance, params)
    lv = _level(level)
    stats = _kernels.radius_filter_stats(points, float(radius), int(k_min), lv)
    fell_back = None
    if k_min > 0 and params.filter_max_removed < 1.0:
        kept = stats[1]
        if kept < params.min_points or kept < (1.0 - params.filter_max_removed) * len(points):
            # the filter would delete a dense object (parameters for another scan density)
            stats = _kernels.radius_filter_stats(points, float(radius), 0, lv)
            fell_back = "filter"
    if stats[1] < params.min_points:
        return None
    est = _estimate(stats, params.radius_scale, params.radius_axes, level)
    return est if fell_back is None else replace(est, fallback=fell_back)


def resolution_outlier_parameters(
    radius: float, k_min: int, distance: float, params: LidarCentroidParams
) -> tuple[float, int]:
    """Radius-filter parameters for the scan's angular grid at ``distance`` [m].

    A point of a surface facing the lidar has neighbours ``s_h = r dtheta_h`` apart along
    its ring and ``s_v = r dtheta_v`` apart across rings. The radius is raised to
    ``1.2 s_v`` (so the adjacent rings count) and the neighbour count capped at half of
    the ``2 floor(radius / s_h) + 2 floor(radius / s_v)`` neighbours a point on that grid
    has within the radius, so a clean surface always passes.

    Returns ``(radius [m], min_neighbors)``.
    """
    res = params.resolution_deg
    assert res is not None and not isinstance(res, str)  # a name is resolved on construction
    s_h, s_v = (max(distance * math.radians(a), 1e-6) for a in res)
    radius = max(radius, 1.2 * s_v)
    grid = 2 * math.floor(radius / s_h) + 2 * math.floor(radius / s_v)
    return radius, max(1, min(k_min, grid // 2))
