"""Plain-value parameters of the core components, with the paper's defaults.

Where artmap refines the paper (depth clusters, the consistency gate and the surface
correction of the fusion, the horizontal and upper-quartile radius, the co-visibility-aware final
merge with a class majority), the refinement is on by default and documented on its
field; ``artmap/sim/configs/paper.yaml`` switches them off.

These are frozen stdlib dataclasses that validate themselves in
``__post_init__`` (raising :class:`artmap.errors.ConfigError`), so the core
receives plain, checked values and never reads a config file. The YAML-facing
configuration (``artmap.config``) wraps them in pydantic models, which gives
typed loading, field-located error messages and dumping without restating
any field here.

Every numeric field has a documented range, :data:`LIMITS` (listed in
``docs/reliability.md``): values beyond it are not a stricter choice but a broken
run (a ``manager.window`` of 1e20 overflows the moving-average buffers, a voxel of
a kilometre is one voxel), so they are refused when the config is loaded.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Literal, NamedTuple

from artmap.core.types import SensorSetup
from artmap.errors import ConfigError

# pydantic reads this attribute on stdlib dataclasses: unknown keys are errors.
_STRICT = {"extra": "forbid"}


def _positive(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value > 0):
            raise ConfigError(f"{owner}.{name}: must be > 0, got {value}")


def _non_negative(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (math.isfinite(value) and value >= 0):
            raise ConfigError(f"{owner}.{name}: must be >= 0, got {value}")


def _fraction(owner: str, **values: float) -> None:
    for name, value in values.items():
        if not (0.0 <= value <= 1.0):
            raise ConfigError(f"{owner}.{name}: must be in [0, 1], got {value}")


class Limit(NamedTuple):
    """The documented range of a numeric field: ``[lo, hi]``, or ``(lo, hi]`` when ``lo_open``."""

    lo: float
    hi: float
    lo_open: bool = False

    def __str__(self) -> str:
        return f"{'(' if self.lo_open else '['}{self.lo:g}, {self.hi:g}]"

    def holds(self, value: float) -> bool:
        """``value`` is finite and in range (compared exactly: a huge int does not overflow)."""
        if isinstance(value, float) and not math.isfinite(value):
            return False
        return (self.lo < value if self.lo_open else self.lo <= value) and value <= self.hi


_POS = True  # lo_open: strictly positive
#: the range of every numeric config field, by section [units as on the fields]; generous
#: (10-1000x the defaults) yet small enough that no run overflows, hangs or degenerates
LIMITS: dict[str, dict[str, Limit]] = {
    "depth_cluster": {
        "bin_width": Limit(0, 10, _POS),  # [m]
        "bin_growth": Limit(0, 1),  # [m per m of depth]
        "valley_fraction": Limit(0, 1),
        "max_gap_bins": Limit(0, 1000),
        "dominance": Limit(0, 1),
    },
    "camera": {
        "max_range": Limit(0, 1000, _POS),  # [m]
        "voxel_size": Limit(0, 10, _POS),  # [m]
        "outlier_radius": Limit(0, 100, _POS),  # [m]
        "outlier_min_neighbors": Limit(0, 10_000),
        "min_points": Limit(1, 10_000_000),
        "radius_scale": Limit(0, 10, _POS),
    },
    "lidar": {
        "min_range": Limit(0, 10_000),  # [m]
        "max_range": Limit(0, 10_000, _POS),  # [m]
        "min_z": Limit(0, 100, _POS),  # [m]
        "min_points": Limit(1, 10_000_000),
        "outlier_min_points": Limit(0, 10_000_000),
        "outlier_radius_scale": Limit(0, 1000, _POS),  # [m x sqrt(points)]
        "outlier_radius_min": Limit(0, 100, _POS),  # [m]
        "outlier_radius_max": Limit(0, 100, _POS),  # [m]
        "outlier_radius_per_metre": Limit(0, 1),  # [m per m of range]
        "outlier_neighbor_fraction": Limit(0, 1),
        "outlier_neighbors_max": Limit(1, 10_000),
        "radius_scale": Limit(0, 10, _POS),
        "filter_max_removed": Limit(0, 1),
        "exclusive_duplicate_iou": Limit(0, 1),
    },
    "ground": {
        "cell": Limit(0, 100, _POS),  # [m]
        "neighbourhood": Limit(0, 50),  # [cells]
        "quantile": Limit(0, 1),
        "tolerance": Limit(0, 10),  # [m]
        "slope": Limit(0, 1),  # [m per m of range]
        "min_depth_below": Limit(0, 100),  # [m]
    },
    "fusion": {
        "min_c": Limit(0, 1000),  # [m]
        "acc_c": Limit(0, 1000),  # [m]
        "max_c": Limit(0, 1000),  # [m]
        "surface_offset": Limit(0, 10),  # [x the cross-range half extent]
        "surface_offset_max": Limit(0, 100),  # [m]
        "consistency_gate": Limit(0, 1000),  # [x rho]; null: off
        "consistency_chi2": Limit(0, 1e6, _POS),  # [chi-square, 3 dof]
    },
    "uncertainty": {
        "camera_depth_k": Limit(0, 10),  # [1/m]: sigma_z = k z^2
        "camera_pixel_sigma": Limit(0, 1000),  # [px]
        "camera_floor": Limit(0, 100),  # [m]
        "lidar_range_sigma": Limit(0, 100),  # [m]
        "lidar_along_per_metre": Limit(0, 10),  # [m per m of range]
        "lidar_angle_sigma_deg": Limit(0, 90),  # [deg]
        "lidar_floor": Limit(0, 100),  # [m]
        "spread_fraction": Limit(0, 10),  # [x extent]
        "shape_fraction": Limit(0, 10),  # [x rho]
    },
    "manager": {
        "window": Limit(2, 10_000),  # [observations]
        "min_association_radius": Limit(0, 100, _POS),  # [m]
        "max_association_radius": Limit(0, 100, _POS),  # [m]
        "temporary_timeout": Limit(0, 1_000_000, _POS),  # [s, data time]
        "stabilizer_period": Limit(0, 3600, _POS),  # [s, wall time]
        "merge_distance_factor": Limit(0, 100, _POS),
        "gate_chi2": Limit(0, 1e6, _POS),  # [chi-square, 3 dof]
        "stable_standard_error": Limit(0, 10, _POS),  # [x rho]
        "stable_consistency": Limit(0, 1e6, _POS),  # [mean normalised residual^2 / 3]
        "stable_min_support": Limit(1, 10_000),  # [observations]
        "stable_min_support_far": Limit(1, 10_000),  # [observations]
        "far_support_range": Limit(0, 10_000),  # [m]
    },
    "static_map": {
        "margin": Limit(0, 10),  # [m]
        "occupied_threshold": Limit(1, 100),  # [%]
    },
    "extrinsic_refinement": {
        "frames": Limit(1, 10_000),
        "every": Limit(1, 10_000),
        "max_points": Limit(1000, 100_000_000),
        "max_angle_deg": Limit(0, 30, _POS),  # [deg]
        "max_shift_m": Limit(0, 1),  # [m]
        "min_gain": Limit(0, 0.99),  # [fraction of the depth residual]
    },
    "mapper": {
        "min_score": Limit(0, 1),
        "border_margin_px": Limit(0, 100_000),  # [px]
    },
}


def _check_limits(section: str, obj: object) -> None:
    """Raise ConfigError naming the first numeric field of ``obj`` outside :data:`LIMITS`."""
    for name, limit in LIMITS[section].items():
        value = getattr(obj, name)
        if value is not None and not limit.holds(value):
            shown = repr(value)
            if len(shown) > 24:  # a 400-digit integer
                shown = f"{shown[:8]}... ({len(shown)} digits)"
            raise ConfigError(f"{section}.{name}: must be in {limit}, got {shown}")


@dataclass(frozen=True)
class DepthClusterParams:
    """Keep the nearest dominant depth cluster of a mask (removes background bleed).

    Depths along the optical axis are histogrammed in bins of
    ``bin_width + bin_growth * z`` metres (wider far away, where depth noise
    grows); a cluster is a run of bins holding at least ``valley_fraction`` of
    the peak bin, allowing ``max_gap_bins`` thinner bins inside it. The nearest
    cluster holding at least ``dominance`` times the largest cluster's points is
    kept. ``enabled: false`` keeps every point (the paper's pipeline).
    """

    __pydantic_config__ = _STRICT

    enabled: bool = True
    bin_width: float = 0.05
    bin_growth: float = 0.02
    valley_fraction: float = 0.05
    max_gap_bins: int = 1
    dominance: float = 0.3

    def __post_init__(self) -> None:
        _positive("depth_cluster", bin_width=self.bin_width)
        _non_negative("depth_cluster", bin_growth=self.bin_growth, max_gap_bins=self.max_gap_bins)
        _fraction("depth_cluster", valley_fraction=self.valley_fraction, dominance=self.dominance)
        _check_limits("depth_cluster", self)


@dataclass(frozen=True)
class CameraCentroidParams:
    """Camera centroid X_C (Section III-A, Eq. 1): depth range, voxel grid, radius outlier filter.

    Attributes:
        max_range: depth beyond this is invalid [m] (``min_C`` of the fusion is the near limit).
        voxel_size: voxel-grid leaf size [m].
        outlier_radius: radius of the radius outlier filter [m].
        outlier_min_neighbors: a point needs at least this many other points within the radius.
        min_points: fewer surviving points give no camera centroid.
        radius_scale: rho = radius_scale * mean of two extents; the paper's "mean
            of the two bigger dimensions" is a diameter-like size, 0.5 turns it into
            a radius (1.0 reproduces the paper literally).
        radius_axes: which two extents: ``"largest"`` (the paper: the two largest of
            x, y, z) or ``"horizontal"`` (default: x and z of the camera frame turned
            level, :func:`artmap.core.geometry.level_rotation`, i.e. the footprint on the
            floor, also for a tilted camera: a person's 1.75 m height then does not make
            its radius 0.56 m and swallow a neighbour 0.9 m away).
    """

    __pydantic_config__ = _STRICT

    max_range: float = 20.0
    voxel_size: float = 0.02
    outlier_radius: float = 0.08
    outlier_min_neighbors: int = 3
    min_points: int = 5
    radius_scale: float = 0.5
    radius_axes: Literal["largest", "horizontal"] = "horizontal"
    depth_cluster: DepthClusterParams = field(default_factory=DepthClusterParams)

    def __post_init__(self) -> None:
        _positive(
            "camera",
            max_range=self.max_range,
            voxel_size=self.voxel_size,
            outlier_radius=self.outlier_radius,
            radius_scale=self.radius_scale,
        )
        _non_negative("camera", outlier_min_neighbors=self.outlier_min_neighbors)
        if self.min_points < 1:
            raise ConfigError(f"camera.min_points: must be >= 1, got {self.min_points}")
        if self.outlier_radius < self.voxel_size:
            raise ConfigError(
                f"camera.outlier_radius ({self.outlier_radius}) must be >= camera.voxel_size "
                f"({self.voxel_size}): with a smaller radius no voxel has a neighbour"
            )
        _check_limits("camera", self)


@dataclass(frozen=True)
class GroundParams:
    """Ground returns removed from the lidar points before the lidar centroid
    (:func:`artmap.core.ground.ground_points`; the map's up axis is ``map_up``).

    On a real scan the road fills every range bin between the sensor and an object, so a
    mask's range cluster runs from the road in front to the wall behind. A cell's ground
    level is the ``quantile`` of the lowest returns of the cells within ``neighbourhood``
    cells (``cell`` m on a side); points up to ``tolerance + slope * range`` above it are
    ground, where that level is at least ``min_depth_below`` below the sensor. When a mask
    keeps fewer than ``lidar.min_points`` points without its ground points, its points
    with them are used (counted in ``MapperStats.lidar_ground_fallbacks``). Chosen on the
    8 KITTI frames of ``real-lidar-boxes`` (benchmarks/real_boxes.py, tolerance
    0.1-0.25 m equally good) and checked on the simulator's held-out seeds.
    ``enabled: false`` is the paper's pipeline.
    """

    __pydantic_config__ = _STRICT

    enabled: bool = True
    cell: float = 1.0
    neighbourhood: int = 2
    quantile: float = 0.25
    tolerance: float = 0.15
    slope: float = 0.002
    min_depth_below: float = 0.1

    def __post_init__(self) -> None:
        _check_limits("ground", self)


@dataclass(frozen=True)
class StaticMapParams:
    """Lidar returns on the occupancy map the robot is localized in are background
    (:mod:`artmap.core.static_map`): they join the ground returns before the lidar centroid.

    A return whose map-frame x-y lies on a cell of occupancy >= ``occupied_threshold`` [%]
    (map_server's 0.65), or within ``margin`` [m] of one, is dropped from the masks' lidar
    points; a mask keeping fewer than ``lidar.min_points`` points without them uses all its
    points (the ground fallback), so an object that is itself in the map keeps its lidar
    centroid. Applies only when a map is given (``artmap map`` reads the recording's
    ``nav_msgs/OccupancyGrid`` or ``--occupancy-map``; the simulator its world's floor
    plan). ``enabled: false`` is the paper's pipeline.
    """

    __pydantic_config__ = _STRICT

    enabled: bool = True
    margin: float = 0.15
    occupied_threshold: int = 65

    def __post_init__(self) -> None:
        _check_limits("static_map", self)


@dataclass(frozen=True)
class ExtrinsicRefinementParams:
    """The lidar-camera extrinsic refined on the run's own frames
    (:mod:`artmap.core.extrinsic_refinement`).

    Every ``every``-th frame that has both depth and a scan is kept (its depth image and
    its scan in the camera frame through the given ``T_camera_lidar``) until ``frames``
    are kept; then the small rigid correction that best puts the lidar points on the depth
    (:func:`artmap.core.extrinsic_check.refine_extrinsic`, within ``max_angle_deg`` /
    ``max_shift_m``, on at most ``max_points`` returns that fall on depth, an even
    stride of them: on the simulated warehouse's first 90 frames, seed 1, 30k returns fit
    the true rotation to 0.18 deg in 2.2 s CPU, 400k to 0.15 deg in 11.6 s) is fitted once,
    and applied to every later frame if it lowers the truncated relative depth residual by
    ``min_gain`` (a fraction) or more (3 %: on the six tuning runs a fit given the true
    extrinsic lowered it by 0-1 %, one given a 1 deg error by 12-19 %). A degree of
    rotation error moves a lidar return 35 cm at 20 m, so far objects' lidar centroids miss
    the object without it. On by default since 2026-12-24: alone it left the simulator's
    held-out seeds 5-6 as they were, but beside the far support and the all-views position
    (``manager``) the warehouse's held-out seeds 7-8 are found 83.9 % without it and 87.5 %
    with it (benchmarks/experiment_targets.md), for about 2 s CPU and 47 MB once; ``artmap
    doctor`` names the error and this switch. Recordings without depth keep the
    extrinsic as given.
    """

    __pydantic_config__ = _STRICT

    enabled: bool = True
    frames: int = 30
    every: int = 3
    max_points: int = 30_000
    max_angle_deg: float = 3.0
    max_shift_m: float = 0.05
    min_gain: float = 0.03
    #: fit in a background thread: a live mapper (the ROS node) does not stall for the
    #: ~2 s fit; the frames mapped meanwhile use the extrinsic as given, so the map then
    #: depends on timing (False: the fit runs in the call that keeps the last frame)
    background: bool = False

    def __post_init__(self) -> None:
        _check_limits("extrinsic_refinement", self)


#: (horizontal, vertical) angular steps [deg] of common scanners, for
#: ``lidar.resolution_deg: NAME`` (datasheet values; non-uniform ring spacings are given as
#: their mean over the vertical field of view, horizontal steps at 10 Hz / 1024 columns)
LIDAR_RESOLUTIONS: dict[str, tuple[float, float]] = {
    "rs-helios-16": (0.2, 2.0),  # RoboSense RS-Helios-16P: 30 deg / 15
    "vlp-16": (0.2, 2.0),  # Velodyne VLP-16: 30 deg / 15
    "hdl-32e": (0.16, 1.33),  # Velodyne HDL-32E: 41.3 deg / 31
    "vlp-32c": (0.2, 1.29),  # Velodyne VLP-32C: 40 deg / 31 (0.33 deg near the horizon)
    "hdl-64e": (0.17, 0.42),  # Velodyne HDL-64E (KITTI): 26.9 deg / 63
    "os1-64": (0.35, 0.7),  # Ouster OS1-64: 45 deg / 63
    "os1-128": (0.35, 0.35),  # Ouster OS1-128: 45 deg / 127
    "os0-128": (0.35, 0.71),  # Ouster OS0-128: 90 deg / 127
}


def lidar_resolution(name: str) -> tuple[float, float]:
    """The angular steps of a scanner named in :data:`LIDAR_RESOLUTIONS` (case-insensitive)."""
    key = name.strip().lower()
    if key not in LIDAR_RESOLUTIONS:
        raise ConfigError(
            f"lidar.resolution_deg: unknown scanner {name!r}; give [horizontal, vertical] "
            f"degrees or one of {', '.join(sorted(LIDAR_RESOLUTIONS))}"
        )
    return LIDAR_RESOLUTIONS[key]


@dataclass(frozen=True)
class LidarCentroidParams:
    """Lidar centroid X_L (Section III-A, Eq. 2) and its count-scaled radius outlier filter.

    The paper makes both radius-filter parameters depend on the number ``n`` of
    lidar points inside the mask: sparse clouds (far or small objects) need a
    larger search radius and fewer neighbours. We use
    ``radius = clip(max(outlier_radius_scale / sqrt(n), outlier_radius_per_metre * d),
    outlier_radius_min, outlier_radius_max)`` (d: median distance of the points, since a
    scan's point spacing grows with range) and
    ``min_neighbors = clip(round(outlier_neighbor_fraction * n), 1, outlier_neighbors_max)``;
    below ``outlier_min_points`` points the filter is skipped (it would delete everything).

    Attributes:
        min_range, max_range: lidar range limits [m] (RS-Helios16: 0.2-150 m).
        min_z: points need camera-frame z above this to be "in front" [m].
        min_points: fewer surviving points give no lidar centroid.
        radius_scale, radius_axes: as for the camera (default ``"horizontal"``).
        resolution_deg: the scan's (horizontal, vertical) angular steps [deg], or the name
            of a sensor in :data:`LIDAR_RESOLUTIONS` (e.g. ``hdl-64e``: 0.17 / 0.42,
            ``rs-helios-16``: 0.2 / 2.0); when given, the radius filter's
            radius covers the ring spacing ``1.2 r dtheta_v`` at the cluster's range r and
            its neighbour count is capped at half the neighbours a point on that grid has
            within the radius, so a sparse 16-ring scan is not filtered away.
        filter_max_removed: a radius filter that would remove more than this fraction of a
            cluster (or leave fewer than ``min_points``) is not applied: the unfiltered
            cluster is used and counted (``MapperStats.lidar_filter_fallbacks``). A filter
            tuned for one scan density must not delete a dense object in another.
        ground: ground removal (:class:`GroundParams`).
        static_map: returns on the known occupancy map are background
            (:class:`StaticMapParams`).
        extrinsic_refinement: the lidar-camera extrinsic refined on the run's own depth
            (:class:`ExtrinsicRefinementParams`).
        exclusive_masks: where detections' masks overlap, a lidar point belongs to the
            nearest one whose range cluster holds it; farther masks do not see it
            (:func:`artmap.core.estimation.exclusive_lidar_points`). Masks that never
            overlap (instance ids) are unaffected; ``false``: every mask sees all its points
            (the paper).
        exclusive_duplicate_iou: two masks sharing at least this fraction of their points
            (intersection over union) are one object detected twice and keep their points.
    """

    __pydantic_config__ = _STRICT

    min_range: float = 0.2
    max_range: float = 150.0
    min_z: float = 0.05
    min_points: int = 3
    outlier_min_points: int = 6
    outlier_radius_scale: float = 2.0
    outlier_radius_min: float = 0.15
    outlier_radius_max: float = 0.6
    outlier_radius_per_metre: float = 0.012
    outlier_neighbor_fraction: float = 0.05
    outlier_neighbors_max: int = 5
    radius_scale: float = 0.5
    radius_axes: Literal["largest", "horizontal"] = "horizontal"
    resolution_deg: tuple[float, float] | str | None = None
    filter_max_removed: float = 0.5
    # dominance 0.5: with the ground gone, a box-shaped mask of a partly occluded object
    # holds the occluder as a nearer cluster; 0.3 kept it whenever it had a third of the
    # object's points (real-lidar-boxes: 29 -> 30 of 40 inside the box)
    depth_cluster: DepthClusterParams = field(
        default_factory=lambda: DepthClusterParams(
            bin_width=0.1, bin_growth=0.01, valley_fraction=0.0, max_gap_bins=2, dominance=0.5
        )
    )
    ground: GroundParams = field(default_factory=GroundParams)
    static_map: StaticMapParams = field(default_factory=StaticMapParams)
    extrinsic_refinement: ExtrinsicRefinementParams = field(
        default_factory=ExtrinsicRefinementParams
    )
    exclusive_masks: bool = True
    exclusive_duplicate_iou: float = 0.5

    def __post_init__(self) -> None:
        if isinstance(self.resolution_deg, str):
            object.__setattr__(self, "resolution_deg", lidar_resolution(self.resolution_deg))
        _positive(
            "lidar",
            max_range=self.max_range,
            min_z=self.min_z,
            outlier_radius_scale=self.outlier_radius_scale,
            outlier_radius_min=self.outlier_radius_min,
            outlier_radius_max=self.outlier_radius_max,
            radius_scale=self.radius_scale,
        )
        _non_negative(
            "lidar",
            min_range=self.min_range,
            outlier_radius_per_metre=self.outlier_radius_per_metre,
        )
        _fraction("lidar", outlier_neighbor_fraction=self.outlier_neighbor_fraction)
        if self.min_range >= self.max_range:
            raise ConfigError(
                f"lidar.min_range ({self.min_range}) must be < lidar.max_range ({self.max_range})"
            )
        if self.outlier_radius_min > self.outlier_radius_max:
            raise ConfigError("lidar.outlier_radius_min must be <= lidar.outlier_radius_max")
        if self.min_points < 1:
            raise ConfigError(f"lidar.min_points: must be >= 1, got {self.min_points}")
        res = self.resolution_deg
        if res is not None and not (
            not isinstance(res, str)
            and len(res) == 2
            and all(math.isfinite(a) and 0 < a <= 45 for a in res)
        ):
            raise ConfigError(
                "lidar.resolution_deg: must be two angles in (0, 45] deg "
                f"(horizontal, vertical), got {self.resolution_deg}"
            )
        _check_limits("lidar", self)


@dataclass(frozen=True)
class FusionParams:
    """Distance-based fusion of Eq. (4)-(5); defaults are the paper's experiments (0.3 / 4 / 6 m).

    ``surface_offset`` (not in the paper): the fused centroid is the mean of the *visible*
    surface, between the sensor and the object's centre; it is moved away from the camera
    along the horizontal viewing direction by ``surface_offset`` times the estimate's
    cross-range half extent (its half width seen from the camera), at most
    ``surface_offset_max`` metres (:func:`artmap.core.geometry.surface_corrected`). 0 turns
    it off (the paper). The half width, not the radius rho, because rho also counts the
    extent *along* the viewing ray, which a cluster reaching onto the road or the wall
    behind inflates (a car 8 m away on a real scan: rho 5.2 m, shift 2.1 m before).
    0.3 keeps the shift of round objects where the earlier 0.4 rho put it (rho = 0.75 R for
    the visible half of a cylinder of radius R); chosen on simulated office/maze seeds 0-2
    and checked on KITTI (benchmarks/real_boxes.py: median error 1.07 -> 0.9 m, inside
    counts unchanged) and the held-out simulated seeds (benchmarks/experiment_targets.md).

    ``mode`` (not in the paper): ``"information"`` (default) fuses the camera and lidar
    centroids by their covariances (:func:`artmap.core.uncertainty.information_fusion`),
    uses the camera beyond ``max_c`` with its large depth uncertainty instead of dropping
    it, and, when the two centroids disagree beyond ``consistency_chi2`` (Mahalanobis
    distance squared, 3 dof; 16.27 is the 0.999 quantile) while still within the
    Euclidean ``consistency_gate``, keeps the camera's up to ``max_c`` and beyond it the
    nearer of the two (the other took in the background behind the object). ``"paper"`` is Eq. (4)-(5) as written.
    ``consistency_gate`` [m]: centroids farther apart than this plus the larger radius
    saw different things; the detection is dropped (both modes).
    """

    __pydantic_config__ = _STRICT

    min_c: float = 0.3
    acc_c: float = 4.0
    max_c: float = 6.0
    surface_offset: float = 0.3
    surface_offset_max: float = 0.5
    consistency_gate: float | None = 1.5
    mode: Literal["information", "paper"] = "information"
    consistency_chi2: float = 16.27

    def __post_init__(self) -> None:
        _non_negative("fusion", min_c=self.min_c, surface_offset=self.surface_offset)
        if self.consistency_gate is not None:
            _non_negative("fusion", consistency_gate=self.consistency_gate)
        if not (self.min_c <= self.acc_c < self.max_c):
            raise ConfigError(
                f"fusion: need min_c <= acc_c < max_c, got min_c={self.min_c}, "
                f"acc_c={self.acc_c}, max_c={self.max_c}"
            )
        _check_limits("fusion", self)


@dataclass(frozen=True)
class UncertaintyParams:
    """The noise model behind every observation's covariance (docs/uncertainty.md).

    Each sensor's centroid gets a covariance in the camera frame: along the viewing ray
    and across it, plus a share of the points' own spread (``spread_fraction`` times the
    cluster's extent along each camera axis: a cluster that reached onto the wall behind
    is long along the ray, so it is trusted less there). The robot pose adds its own part
    in the map frame (``pose_rpy_deg``, ``pose_xyz_m``, or a recording's
    ``PoseWithCovariance``), and the manager adds the object's own extent
    (``shape_fraction`` x rho: where on the object the centroid of one view falls).

    Attributes:
        camera_depth_k: stereo depth error ``sigma_z = k z^2`` [1/m] (D455: <= 2 % at 4 m).
        camera_pixel_sigma: mask boundary error [px]: across the ray ``z sigma_px / f``.
        camera_floor: added to both camera sigmas (quadrature) [m].
        lidar_range_sigma: range noise [m] (Helios16: +-2 cm).
        lidar_along_per_metre: the lidar centroid's error along the ray that grows with
            range [m per m]: the scan points a mask takes in from beside and behind the
            object (mask bleed, the extrinsic error) cover more background the farther it
            is; added to ``lidar_range_sigma``.
        lidar_angle_sigma_deg: beam divergence plus the extrinsic rotation error [deg]:
            across the ray ``r sigma``.
        lidar_floor: added to both lidar sigmas (quadrature) [m].
        spread_fraction: share of each extent of the points that counts as uncertainty.
        shape_fraction: the object's part, ``shape_fraction * rho`` [m], isotropic.
        pose_rpy_deg: roll, pitch, yaw sigma of the robot pose [deg] (gait, localization).
        pose_xyz_m: x, y, z sigma of the robot pose in the base frame [m].
    """

    __pydantic_config__ = _STRICT

    camera_depth_k: float = 0.005
    camera_pixel_sigma: float = 2.0
    camera_floor: float = 0.03
    lidar_range_sigma: float = 0.02
    lidar_along_per_metre: float = 0.06
    lidar_angle_sigma_deg: float = 1.0
    lidar_floor: float = 0.03
    spread_fraction: float = 0.0
    shape_fraction: float = 0.17
    pose_rpy_deg: tuple[float, float, float] = (1.0, 1.0, 0.5)
    pose_xyz_m: tuple[float, float, float] = (0.03, 0.03, 0.02)

    def __post_init__(self) -> None:
        for name in ("pose_rpy_deg", "pose_xyz_m"):
            v = getattr(self, name)
            if len(v) != 3 or not all(math.isfinite(x) and 0 <= x <= 1000 for x in v):
                raise ConfigError(f"uncertainty.{name}: need three values in [0, 1000], got {v}")
        _check_limits("uncertainty", self)


@dataclass(frozen=True)
class ManagerParams:
    """Artifacts manager (Section III-B).

    Attributes:
        window: N, the moving-average horizon of Eq. (7)-(8).
        min_association_radius: floor on the association distance [m]; a first
            observation with a tiny radius estimate would otherwise never associate.
        max_association_radius: cap on the association distance [m] (also the
            spatial-index cell size / 2), so one bad huge radius cannot swallow a room.
        use_observation_radius: associate when the distance is below
            max(artifact radius, observation radius) instead of the artifact's alone.
        stability: ``"rms"`` compares sqrt(sigma), the RMS distance of the
            window from its mean [m], with rho/2 [m]; ``"standard_error"`` (default) is
            ``"rms"`` or the standard-error rule below; ``"paper"`` compares sigma of
            Eq. (8) itself [m^2] with rho/2 [m], as the paper writes it. The units
            differ there, and since association already keeps each observation
            within rho of the mean, sigma <= rho^2 < rho/2 for any rho < 0.5 m: the
            literal test then never rejects a small object, however noisy.
        temporary_timeout: temporary artifacts unseen this long expire [s, data time].
        stabilizer_period: how often the stabilizer thread runs [s, wall time].
        stabilizer: ``"thread"`` (asynchronous, as in the paper) or ``"inline"``
            (run after every ``process`` call: deterministic, for offline runs and tests).
        merge_on_finalize: run the final XY-overlap merge of stable artifacts.
        merge_distance_factor: same-class artifacts merge when their XY distance
            is below this times the sum of their radii (1.0: the circles overlap, the
            paper; default 1.75, safe only together with ``separate_covisible``).
        radius_statistic: an artifact's radius rho: ``"mean"`` of the window's
            observation radii (the paper's moving average), their ``"max"``, or their
            ``"upper_quartile"`` (default). A view of part of an object (one end of a
            couch seen close up or past an occluder, a self-occluded oblique view)
            under-sizes it, so the fuller views are the better bound on the object's
            extent, and the final merge needs it to join the artifacts that the two ends
            of a long object leave behind; the upper quartile ignores the one or two
            views that noise (far depth, a misaligned scan) made too big, which the max
            would let merge neighbours. Association always gates with the moving-average
            radius (the paper's), so a big radius never widens the gate.
        separate_covisible: never merge two artifacts that were observed in the same
            frame (default): the segmenter returned two masks there, so they are two
            objects, however close. Fragments of one object (its two ends, seen on
            different passes) are never observed together, so the final merge can be
            generous without joining side-by-side neighbours.
        merge_classes: after the same-class merge, also merge artifacts of different
            classes when one's centre lies inside the other's radius and they were never
            observed in the same frame: one object that the segmenter labelled two ways;
            the artifact with more observations keeps its class (a majority vote).

        association: ``"mahalanobis"`` (default): an observation with a covariance joins
            the same-class track of smallest Mahalanobis distance squared under
            ``gate_chi2`` (3 dof; 11.34 is the 0.99 quantile) against the observation's
            covariance plus the track's, never farther than ``max_association_radius``
            and always within ``min_association_radius``; so the gate widens with range
            and pose noise and stays tight up close. ``"radius"``: the paper's
            Euclidean gate on the radius (also used for observations without covariance).
        track_mean: ``"information"`` (default): each track's position is the
            precision-weighted mean of its window (weights ``3 / tr S_i``, ``S_i`` the
            covariance of observation i) with its standard error, so a close view
            outweighs a far one; ``"moving_average"``: Eq. (7).
        track_position: the position an artifact reports (the map, the final merge):
            ``"all_views"`` (default) the precision-weighted mean of every view it ever
            folded in (same weights; a running sum, O(1) per view), ``"window"`` the
            window's mean above (the paper's Eq. 7 horizon; ``paper.yaml``). Association and stability
            always use the window, so a track still follows what it sees; but a static
            object's last N views are often the ones taken while the robot drives away
            (farther, more oblique), and the window forgets the close ones. On the
            simulator's held-out seeds the median error fell from 0.073-0.080 to 0.050-0.052
            m (benchmarks/experiment_targets.md, "All-views position"); on the real dining
            room's five views with a window of 2, from 0.111 to 0.072 m.
        stable_standard_error, stable_consistency, stable_min_support: the second way
            to become stable with ``stability: standard_error`` (besides the RMS rule): at least
            ``stable_min_support`` observations in the window, the standard error of the
            track's mean on the floor plan (``sqrt(sigma_h / n)``, sigma_h the mean squared
            distance of the n windowed views from their mean across ``map_up``) below
            ``stable_standard_error * max(rho, min_association_radius)`` (a far object's
            few scan points give it a tiny rho), and the window's spread explained by
            the observations' covariances (mean normalised residual squared per axis at
            most ``stable_consistency``). A far object whose views scatter by
            pose noise becomes stable this way; a track mixing two objects does not.
        stable_min_support_far, far_support_range: the support that rule needs for a track
            only ever seen from ``far_support_range`` [m] or farther (its nearest view; the
            camera's depth is not trusted there, ``fusion.max_c`` 6 m, so it is a lidar
            track): an object the robot only passes at 15-25 m is detected a handful of
            times and its few scan points give fewer views still (the simulated warehouse:
            2-8 lidar views of objects detected 5-12 times), so 8 never comes. Its standard
            error and consistency are tested as any other's.

    ``artmap/sim/configs/paper.yaml`` sets the merge, radius, association, mean and
    stability fields back to the paper's behaviour (mean radius, factor 1.0, no
    co-visibility test, no cross-class merge, Euclidean gate, moving average).
    """

    __pydantic_config__ = _STRICT

    window: int = 10
    min_association_radius: float = 0.25
    max_association_radius: float = 1.5
    use_observation_radius: bool = True
    stability: Literal["paper", "rms", "standard_error"] = "standard_error"
    temporary_timeout: float = 30.0
    stabilizer_period: float = 0.05
    stabilizer: Literal["thread", "inline"] = "thread"
    merge_on_finalize: bool = True
    merge_distance_factor: float = 1.75
    radius_statistic: Literal["mean", "max", "upper_quartile"] = "upper_quartile"
    separate_covisible: bool = True
    merge_classes: bool = True
    association: Literal["mahalanobis", "radius"] = "mahalanobis"
    gate_chi2: float = 11.34
    track_mean: Literal["information", "moving_average"] = "information"
    track_position: Literal["window", "all_views"] = "all_views"
    stable_standard_error: float = 0.5
    stable_consistency: float = 2.0
    stable_min_support: int = 8
    stable_min_support_far: int = 5
    far_support_range: float = 12.0

    def __post_init__(self) -> None:
        if self.window < 2:
            raise ConfigError(f"manager.window: N must be >= 2, got {self.window}")
        _positive(
            "manager",
            min_association_radius=self.min_association_radius,
            max_association_radius=self.max_association_radius,
            temporary_timeout=self.temporary_timeout,
            stabilizer_period=self.stabilizer_period,
            merge_distance_factor=self.merge_distance_factor,
        )
        if self.min_association_radius > self.max_association_radius:
            raise ConfigError(
                "manager.min_association_radius must be <= manager.max_association_radius"
            )
        _check_limits("manager", self)

    @property
    def min_fill(self) -> int:
        """At least half the window must be filled before an artifact can be stable."""
        return math.ceil(self.window / 2)


@dataclass(frozen=True)
class MapperParams:
    """Everything the :class:`artmap.core.pipeline.ArtifactsMapper` (and so
    :class:`artmap.mapper.Mapper`) needs.

    Attributes:
        sensors: the paper's sensor configuration: camera only, lidar only, or fusion.
        classes: classes to map (None: all); changeable at run time on the Mapper.
        min_score: detections below this confidence are ignored.
        border_margin_px: detections whose mask comes within this many pixels of the
            image border are ignored (0: none, the paper). A mask cut by the border
            shows only part of the object, so its centroid and radius are those of the
            part; a long object seen up close then yields one artifact per end.
        truncated_views: what happens to such a partial view: ``"drop"`` it, or
            ``"update"``: it may update an existing artifact but never creates one.
        map_up: the map frame's up direction (default +z, REP 103). Ground removal uses
            it, and the final merge compares artifacts on the plane across it (for +z the
            map's x-y plane, exactly as before); a frame whose camera optical y axis is more
            than 30 deg from -map_up is logged once (a world frame that is a camera frame,
            y down, is the usual cause).
    """

    __pydantic_config__ = _STRICT

    sensors: SensorSetup = SensorSetup.FUSION
    classes: tuple[str, ...] | None = None
    min_score: float = 0.0
    border_margin_px: int = 0
    truncated_views: Literal["drop", "update"] = "drop"
    map_up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    camera: CameraCentroidParams = field(default_factory=CameraCentroidParams)
    lidar: LidarCentroidParams = field(default_factory=LidarCentroidParams)
    fusion: FusionParams = field(default_factory=FusionParams)
    manager: ManagerParams = field(default_factory=ManagerParams)
    uncertainty: UncertaintyParams = field(default_factory=UncertaintyParams)

    def __post_init__(self) -> None:
        _fraction("mapper", min_score=self.min_score)
        up = self.map_up
        if not (
            len(up) == 3
            and all(math.isfinite(v) for v in up)
            and 1e-6 < math.sqrt(sum(v * v for v in up)) < 1e6
        ):
            raise ConfigError(f"map_up: must be a finite non-zero 3-vector, got {up}")
        _non_negative("mapper", border_margin_px=self.border_margin_px)
        _check_limits("mapper", self)
        if self.fusion.min_c >= self.camera.max_range:
            raise ConfigError("fusion.min_c must be below camera.max_range")
