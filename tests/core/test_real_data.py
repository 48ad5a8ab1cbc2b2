"""The core on real recordings (``../shared/data``, see its README): calibration, projection, mapping.

* ``lidar-camera-road``: a real 78,238-point scan projected into the real road image
  with the shipped calibration (Eq. 2) lands where the scene is.
* ``rgbd-dining-room``: the wingback armchair seen in 5 real RGB-D views becomes one
  artifact where the depth data puts it (Eq. 1, the mapper end to end).
* ``tum-desk``: camera centroids of a monitor and a cup on real Kinect depth.

Every constant below (boxes, planes, pixel rectangles) was read off the data by
back-projecting it and looking at the images; the comments say how.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage, stats
from scipy.spatial import cKDTree

from artmap.config import config_from_dict
from artmap.core.estimation import LidarProjection, camera_centroid, lidar_centroid
from artmap.core.geometry import backproject, invert_transform, pixel_index, project
from artmap.core.params import CameraCentroidParams, LidarCentroidParams
from artmap.core.types import CameraIntrinsics, Detection, Frame, check_transform
from artmap.mapper import Mapper
from tests import _data as data


def _angle_deg(a: np.ndarray, b: np.ndarray) -> float:
    cos = float(a @ b / (np.linalg.norm(a) * np.linalg.norm(b)))
    return math.degrees(math.acos(min(1.0, max(-1.0, cos))))


def _rotated_camera(T_camera_lidar: np.ndarray, axis: int, degrees: float) -> np.ndarray:
    """``T_camera_lidar`` with the camera turned by ``degrees`` about its own ``axis``."""
    a = math.radians(degrees)
    c, s = math.cos(a), math.sin(a)
    i, j = [k for k in range(3) if k != axis]
    R = np.eye(4)
    R[i, i], R[i, j], R[j, i], R[j, j] = c, -s, s, c
    return R @ T_camera_lidar


# =========================================================================== lidar-camera-road

# The lead car, read off 0.png at 4x zoom: body and mirrors span columns 940-1040,
# roof to tyres rows 603-680 (inclusive pixel box x1, y1, x2, y2).
CAR_BOX = (940, 603, 1040, 680)


@dataclass(frozen=True)
class RoadScene:
    root: Path
    fields: list[str]
    scan: np.ndarray  # (N, 4) x y z intensity, lidar frame
    K: np.ndarray
    dist: np.ndarray
    json_size: tuple[int, int]
    png_size: tuple[int, int]
    T_camera_lidar: np.ndarray
    intrinsics: CameraIntrinsics

    @property
    def points(self) -> np.ndarray:
        return self.scan[:, :3]


@dataclass(frozen=True)
class GroundPlane:
    peak_fractions: tuple[float, float, float]  # per lidar axis: densest 10 cm slab / near points
    normal: np.ndarray  # unit, lidar frame, pointing up (towards the sensor)
    offset: float  # normal . p == offset on the plane
    mask: np.ndarray  # (N,) scan points within 20 cm of the plane


@pytest.fixture(scope="module")
def road() -> RoadScene:
    root = data.require("lidar-camera-road")
    fields, scan = data.read_pcd_ascii(root / "0.pcd")
    K, dist, json_size = data.read_camera_intrinsic_json(root / "center_camera-intrinsic.json")
    T = data.read_extrinsic_json(root / "top_center_lidar-to-center_camera-extrinsic.json")
    width, height = data.png_size(root / "0.png")
    # The JSON says 1920x1080 but 0.png is 1920x1200; the image is what the lidar is
    # projected into, and the checks below (ground rows past 1080, the car box) show
    # K fits the full 1200-row image, not a crop of it.
    intrinsics = CameraIntrinsics(K[0, 0], K[1, 1], K[0, 2], K[1, 2], width, height)
    return RoadScene(root, fields, scan, K, dist, json_size, (width, height), T, intrinsics)


@pytest.fixture(scope="module")
def ground(road: RoadScene) -> GroundPlane:
    """The road surface, found without assuming which lidar axis is up.

    Within 30 m the road is the densest thin slab: along the up axis a 10 cm
    histogram bin holds far more points than along any horizontal axis. A
    least-squares plane through that slab gives the up normal.
    """
    pts = road.points
    rng = np.linalg.norm(pts, axis=1)
    near = pts[(rng > 1.0) & (rng < 30.0)]
    bins = np.arange(-30.0, 30.05, 0.1)
    fractions, levels = [], []
    for axis in range(3):
        hist, edges = np.histogram(near[:, axis], bins=bins)
        fractions.append(hist.max() / len(near))
        levels.append(edges[hist.argmax()] + 0.05)
    up = int(np.argmax(fractions))
    slab = near[np.abs(near[:, up] - levels[up]) < 0.15]
    centre = slab.mean(axis=0)
    normal = np.linalg.svd(slab - centre, full_matrices=False)[2][2]
    if normal @ -centre < 0:  # the sensor is above the road
        normal = -normal
    offset = float(normal @ centre)
    mask = np.abs(pts @ normal - offset) < 0.2
    return GroundPlane(tuple(fractions), normal, offset, mask)


@pytest.fixture(scope="module")
def road_gray_undistorted(road: RoadScene) -> np.ndarray:
    """0.png as grey levels, undistorted (OpenCV k1 k2 p1 p2 model) to the pinhole K.

    LidarProjection is a pinhole projection (Eq. 2), so its pixels index the
    undistorted image; the distortion moves image corners by ~30 px.
    """
    rgb = data.read_png(road.root / "0.png")
    gray = rgb.astype(np.float64) @ np.array([0.299, 0.587, 0.114])
    k1, k2, p1, p2 = road.dist
    intr = road.intrinsics
    v, u = np.mgrid[0 : intr.height, 0 : intr.width].astype(np.float64)
    x, y = (u - intr.cx) / intr.fx, (v - intr.cy) / intr.fy
    r2 = x * x + y * y
    radial = 1 + k1 * r2 + k2 * r2 * r2
    xd = x * radial + 2 * p1 * x * y + p2 * (r2 + 2 * x * x)
    yd = y * radial + p1 * (r2 + 2 * y * y) + 2 * p2 * x * y
    coords = [yd * intr.fy + intr.cy, xd * intr.fx + intr.cx]
    return ndimage.map_coordinates(gray, coords, order=1, mode="nearest")


def _project_indexed(
    points: np.ndarray, T_camera_lidar: np.ndarray, intrinsics: CameraIntrinsics
) -> tuple[LidarProjection, np.ndarray]:
    """``LidarProjection.from_scan`` plus the index into ``points`` of every projected point."""
    proj = LidarProjection.from_scan(points, T_camera_lidar, intrinsics, LidarCentroidParams())
    # np.linalg.inv, not invert_transform: the JSON's rotation is orthonormal only to
    # ~1e-5 (6 printed digits), so R^T is off by ~3e-5 m on points 40 m away.
    T_lidar_camera = np.linalg.inv(T_camera_lidar)
    back = proj.points_camera @ T_lidar_camera[:3, :3].T + T_lidar_camera[:3, 3]
    dist, idx = cKDTree(points).query(back)
    assert np.all(dist < 1e-6), "a projected point is not a transformed scan point"
    return proj, idx


def test_road_files_are_what_the_readme_says(road: RoadScene) -> None:
    assert road.fields == ["x", "y", "z", "intensity"]
    assert road.scan.shape == (78238, 4)
    assert np.all(np.isfinite(road.scan))
    np.testing.assert_allclose(
        [road.K[0, 0], road.K[1, 1], road.K[0, 2], road.K[1, 2]],
        [2109.75, 2071.72, 949.828, 576.237],
    )
    assert road.dist.shape == (4,)
    assert np.all(np.abs(road.dist) < 0.2)
    check_transform("T_camera_lidar", road.T_camera_lidar)  # a proper rigid transform
    assert road.json_size == (1920, 1080)
    assert road.png_size == (1920, 1200)  # the JSON's image height is not the image's


def test_projection_puts_the_forward_field_of_view_into_the_image(road: RoadScene) -> None:
    proj, idx = _project_indexed(road.points, road.T_camera_lidar, road.intrinsics)
    # 9,745 of 78,238 points: the camera's ~49 degree horizontal field of a 360 degree scan.
    assert 9000 < len(proj) < 11000
    # The extrinsic maps lidar forward (+x) to the optical axis: every projected point
    # lies ahead of the lidar, none behind it.
    assert np.all(road.points[idx, 0] > 0)
    assert np.all(proj.points_camera[:, 2] > 0)
    rows = proj.pixels // road.intrinsics.width
    assert np.count_nonzero(rows >= 1080) > 50  # 68: the rows past the JSON's 1080 are used


def test_projection_round_trip_through_eq1(road: RoadScene) -> None:
    proj, _ = _project_indexed(road.points, road.T_camera_lidar, road.intrinsics)
    p = proj.points_camera
    u, v = project(p, road.intrinsics)
    pix, inside = pixel_index(u, v, road.intrinsics)
    assert np.all(inside)
    np.testing.assert_array_equal(pix, proj.pixels)
    # Eq. (1) undoes Eq. (2) exactly with the points' own depths ...
    np.testing.assert_allclose(backproject(u, v, p[:, 2], road.intrinsics), p, rtol=0, atol=1e-9)
    # ... and from the integer pixel centres to within half a pixel at that depth.
    w = road.intrinsics.width
    q = backproject(
        (proj.pixels % w).astype(float), (proj.pixels // w).astype(float), p[:, 2], road.intrinsics
    )
    half_pixel = 0.5 * p[:, 2] / min(road.intrinsics.fx, road.intrinsics.fy)
    assert np.all(np.abs(q - p)[:, :2].max(axis=1) <= half_pixel + 1e-12)


def test_ground_points_fill_the_lower_image_and_nearer_ground_lands_lower(
    road: RoadScene, ground: GroundPlane
) -> None:
    # The lidar's up axis is z: its densest slab holds ~11% of the near points, x's and
    # y's hold ~1% and ~3%. The fitted road normal is within 1 degree of +z and puts
    # the lidar 1.98 m above the road.
    fractions = ground.peak_fractions
    assert int(np.argmax(fractions)) == 2
    assert fractions[2] > 3 * max(fractions[0], fractions[1])
    assert _angle_deg(ground.normal, np.array([0.0, 0.0, 1.0])) < 1.0
    assert 1.8 < -ground.offset < 2.2
    # The extrinsic maps road-up to camera-up (-y of the optical frame): 0.75 degrees.
    n_cam = road.T_camera_lidar[:3, :3] @ ground.normal
    assert _angle_deg(n_cam, np.array([0.0, -1.0, 0.0])) < 2.0

    proj, _ = _project_indexed(road.points[ground.mask], road.T_camera_lidar, road.intrinsics)
    assert len(proj) > 4000  # 5,209 road points in view
    intr = road.intrinsics
    cols = (proj.pixels % intr.width).astype(float)
    rows = (proj.pixels // intr.width).astype(float)
    # The road's horizon at each column: the image of the plane's directions at infinity.
    x = (cols - intr.cx) / intr.fx
    horizon = intr.cy + intr.fy * (-(n_cam[0] * x + n_cam[2]) / n_cam[1])
    assert np.all(rows > horizon)  # every road point lies below the horizon (~599)
    assert np.median(rows) > np.median(horizon) + 100  # median row 777
    ranges = np.linalg.norm(proj.points_camera, axis=1)
    assert stats.spearmanr(ranges, rows)[0] < -0.95  # -0.99: nearer road lands lower


def test_lidar_intensity_of_road_paint_matches_image_brightness(
    road: RoadScene, ground: GroundPlane, road_gray_undistorted: np.ndarray
) -> None:
    """Lane lines and zebra stripes reflect the laser strongly and look bright.

    So the rank correlation of lidar intensity with image brightness over the road
    points peaks at the right calibration: 0.38 with the shipped extrinsic, while a
    camera turned by 1 or 2 degrees about any of its axes scores 0.00-0.30.
    """
    pts = road.points[ground.mask]
    intensity = road.scan[ground.mask, 3]
    gray = road_gray_undistorted.ravel()

    def score(T: np.ndarray) -> float:
        proj, idx = _project_indexed(pts, T, road.intrinsics)
        return float(stats.spearmanr(intensity[idx], gray[proj.pixels])[0])

    true_score = score(road.T_camera_lidar)
    assert true_score > 0.3
    for axis in range(3):
        for degrees in (-2.0, -1.0, 1.0, 2.0):
            wrong = score(_rotated_camera(road.T_camera_lidar, axis, degrees))
            assert wrong < true_score - 0.05, (axis, degrees, wrong, true_score)


def test_lead_car_points_land_on_the_car(road: RoadScene, ground: GroundPlane) -> None:
    pts = road.points
    height = pts @ ground.normal - ground.offset
    car = (pts[:, 0] > 38) & (pts[:, 0] < 44) & (np.abs(pts[:, 1]) < 1.5)
    car &= (height > 0.2) & (height < 1.8)
    assert np.count_nonzero(car) >= 100  # 120 returns from the car 40.5 m ahead
    x1, y1, x2, y2 = CAR_BOX
    width = road.intrinsics.width

    def car_pixels(T: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        proj, _ = _project_indexed(pts[car], T, road.intrinsics)
        return proj.pixels % width, proj.pixels // width

    cols, rows = car_pixels(road.T_camera_lidar)
    assert len(cols) == np.count_nonzero(car)
    # All of them inside the car's image box (6 px slack), covering most of it
    # (projected span 941-1036 x 608-670).
    assert cols.min() >= x1 - 6 and cols.max() <= x2 + 6
    assert rows.min() >= y1 - 6 and rows.max() <= y2 + 6
    assert np.ptp(cols) >= 0.85 * (x2 - x1) and np.ptp(rows) >= 0.7 * (y2 - y1)
    # A 2 degree yaw error (73 px) moves most of them off the car.
    cols_w, rows_w = car_pixels(_rotated_camera(road.T_camera_lidar, 1, 2.0))
    inside_w = (cols_w >= x1 - 6) & (cols_w <= x2 + 6) & (rows_w >= y1 - 6) & (rows_w <= y2 + 6)
    assert inside_w.mean() < 0.5

    # The lidar centroid of a mask on the car box (grown by 10 px onto the road and
    # the background) lies on the car.
    proj = LidarProjection.from_scan(
        pts, road.T_camera_lidar, road.intrinsics, LidarCentroidParams()
    )
    mask = np.zeros(road.intrinsics.shape, dtype=bool)
    mask[y1 - 10 : y2 + 11, x1 - 10 : x2 + 11] = True
    est = lidar_centroid(proj, mask, LidarCentroidParams())
    assert est is not None
    assert 39.5 < est.centroid[2] < 41.5  # optical-axis depth of the car's rear: 39.95 m
    u, v = project(est.centroid[None], road.intrinsics)
    assert x1 <= u[0] <= x2 and y1 <= v[0] <= y2


# =========================================================================== rgbd-dining-room

DINING_INTRINSICS = CameraIntrinsics(518.0, 519.0, 325.5, 253.5, 640, 480)
# The floor in the pose file's world frame (which is camera 1's optical frame, so
# "down" is roughly +y): RANSAC on the back-projected points of all 5 views (3 cm
# inliers, then a least-squares refit). It holds 11-36% of each view's valid pixels
# and puts the 5 cameras 1.33-1.39 m above it. normal . p == offset on the floor.
FLOOR_NORMAL = (-0.0909, -0.9508, -0.2963)  # pointing up
FLOOR_OFFSET = -1.378
# The wingback armchair (cream, in all 5 views), in the floor frame (x: world x along
# the floor, y = up x x, z: height): a top view of the back-projected points shows it
# as the only thing within these bounds in every view; the 6 cm floor margin is
# twice the plane fit's inlier band.
CHAIR_BOX_LO = np.array([-3.25, 3.55, 0.06])
CHAIR_BOX_HI = np.array([-2.15, 4.75, 1.50])


def _floor_frame() -> np.ndarray:
    """T_floor_world: z along the floor normal (height above the floor), x along world x."""
    n = np.array(FLOOR_NORMAL) / np.linalg.norm(FLOOR_NORMAL)
    e1 = np.array([1.0, 0.0, 0.0]) - n[0] * n
    e1 /= np.linalg.norm(e1)
    T = np.eye(4)
    T[0, :3], T[1, :3], T[2, :3] = e1, np.cross(n, e1), n
    T[2, 3] = -FLOOR_OFFSET / np.linalg.norm(FLOOR_NORMAL)
    return T


@dataclass(frozen=True)
class DiningView:
    depth_raw: np.ndarray  # uint16 mm
    depth: np.ndarray  # float32 m
    T_world_camera: np.ndarray
    points_floor: np.ndarray  # (H, W, 3) in the floor frame; depth 0 maps to the camera
    object_mask: np.ndarray  # valid depth whose point lies in the chair box
    seg_mask: np.ndarray  # object mask closed and dilated by 3 px: the "segmentation"


@pytest.fixture(scope="module")
def dining() -> list[DiningView]:
    root = data.require("rgbd-dining-room")
    poses = data.read_pose_list(root / "pose.txt")
    assert len(poses) == 5
    T_floor_world = _floor_frame()
    intr = DINING_INTRINSICS
    v, u = np.mgrid[0 : intr.height, 0 : intr.width].astype(np.float64)
    views = []
    for i, T_world_camera in enumerate(poses, start=1):
        raw = data.read_pgm(root / "depth" / f"{i}.pgm")
        assert raw.dtype == np.uint16 and raw.shape == intr.shape
        z = raw.astype(np.float64) / 1000.0
        p_cam = np.stack([(u - intr.cx) * z / intr.fx, (v - intr.cy) * z / intr.fy, z], axis=-1)
        T = T_floor_world @ T_world_camera
        p_floor = p_cam @ T[:3, :3].T + T[:3, 3]
        in_box = np.all((p_floor >= CHAIR_BOX_LO) & (p_floor <= CHAIR_BOX_HI), axis=-1)
        obj = in_box & (raw > 0)
        seg = ndimage.binary_dilation(ndimage.binary_closing(obj, iterations=3), iterations=3)
        views.append(DiningView(raw, z.astype(np.float32), T_world_camera, p_floor, obj, seg))
    return views


def _object_mean_floor(view: DiningView) -> np.ndarray:
    return view.points_floor[view.object_mask].mean(axis=0)


def test_dining_floor_plane_and_chair_box_fit_the_data(dining: list[DiningView]) -> None:
    heights = []
    for view in dining:
        valid = view.depth_raw > 0
        on_floor = np.abs(view.points_floor[..., 2][valid]) < 0.03
        assert on_floor.mean() > 0.1
        heights.append((_floor_frame() @ view.T_world_camera)[2, 3])
        assert view.object_mask.sum() > 5000  # 6.8k (4.4 m away) to 24k pixels (2.6 m)
    assert np.all((np.array(heights) > 1.25) & (np.array(heights) < 1.45))
    assert np.ptp(heights) < 0.1
    # The box holds one compact object about a metre tall.
    for view in dining:
        pts = view.points_floor[view.object_mask]
        assert np.percentile(pts[:, 2], 99) > 1.0
        assert np.all(np.ptp(pts[:, :2], axis=0) < 1.2)


def _voxel_mean(points: np.ndarray, size: float) -> np.ndarray:
    """Mean of per-voxel centroids, grid origin min - size / 2 (PCL / Open3D), numpy only."""
    keys = np.floor((points - (points.min(axis=0) - size / 2)) / size).astype(np.int64)
    _, inverse = np.unique(keys, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    counts = np.bincount(inverse)
    centroids = np.stack(
        [np.bincount(inverse, weights=points[:, k]) / counts for k in range(3)], axis=1
    )
    return centroids.mean(axis=0)


@pytest.mark.parametrize("view_index", range(5))
def test_dining_camera_centroid_of_the_exact_mask(
    dining: list[DiningView], view_index: int
) -> None:
    """On a mask that is exactly the chair, X_C is the 2 cm voxel mean of its points (1 cm)."""
    view = dining[view_index]
    params = CameraCentroidParams()
    est = camera_centroid(view.object_mask, view.depth, DINING_INTRINSICS, 0.3, params)
    assert est is not None
    v, u = np.nonzero(view.object_mask)
    z = view.depth[v, u].astype(np.float64)
    pts = backproject(u.astype(float), v.astype(float), z, DINING_INTRINSICS)
    expected = _voxel_mean(pts, params.voxel_size)
    assert np.linalg.norm(est.centroid - expected) < 0.01


@pytest.mark.parametrize("view_index", range(5))
def test_dining_bleeding_mask_with_depth_holes(dining: list[DiningView], view_index: int) -> None:
    """The segmentation-like mask bleeds onto the wall metres behind and onto no-depth pixels.

    Kinect-class depth has 0 holes at object borders: the 3 px bleed picks up
    930-1,380 of them and 240-515 background pixels. X_C must ignore the holes
    (not pull toward the camera) and the background (not pull away): it stays
    within 5 cm of the exact-mask estimate (measured 1.5-3.8 cm, mostly 1.3-3 cm
    downward: the floor around the legs, at the chair's own depth, which no depth
    filter can separate).
    """
    view = dining[view_index]
    params = CameraCentroidParams()
    exact = camera_centroid(view.object_mask, view.depth, DINING_INTRINSICS, 0.3, params)
    est = camera_centroid(view.seg_mask, view.depth, DINING_INTRINSICS, 0.3, params)
    assert exact is not None and est is not None
    seg_depth = view.depth[view.seg_mask]
    obj_depth = view.depth[view.object_mask]
    assert np.count_nonzero(seg_depth == 0) > 500
    assert np.count_nonzero(seg_depth > obj_depth.max() + 0.3) > 100
    assert np.linalg.norm(est.centroid - exact.centroid) < 0.05
    lo, hi = np.percentile(obj_depth, [5, 95])
    assert lo <= est.centroid[2] <= hi
    # Averaging the holes in as depth 0 would have pulled it 9-42 cm toward the camera.
    assert seg_depth.mean() < est.centroid[2] - 0.05


@pytest.mark.parametrize("frame_name", ["pose-file world", "floor-aligned map"])
def test_dining_chair_becomes_one_artifact(dining: list[DiningView], frame_name: str) -> None:
    """5 views of the armchair through the camera-only mapper: one stable chair artifact.

    Its position is within 10 cm of the mean of the box's points over the views
    (measured 6.6 cm): the poses are good to 2-5 cm, and the estimator averages
    voxels rather than pixels (-3 to -6 cm in height) and sees the floor bleed
    under the legs (-1 to -3 cm). The per-view centroids agree to 15 cm (max
    11 cm, view 1: 4.4 m away, it sees the chair's back only).
    """
    T_map_world = np.eye(4) if frame_name == "pose-file world" else _floor_frame()
    T_map_floor = T_map_world @ invert_transform(_floor_frame())
    # the reference is the mean of the visible box points, so compare the surface centroid
    # itself (fusion.surface_offset moves it away from the camera; tested in test_geometry)
    mapper = Mapper(
        config_from_dict(
            {
                "sensors": "camera",
                "fusion": {"surface_offset": 0.0},
                "manager": {"stabilizer": "inline"},
            }
        )
    )
    centroids, refs = [], []
    for i, view in enumerate(dining):
        frame = Frame(
            stamp=(i + 1) * 1_000_000_000,
            intrinsics=DINING_INTRINSICS,
            T_map_camera=T_map_world @ view.T_world_camera,
            depth=view.depth_raw,
            depth_scale=0.001,
        )
        observations = mapper.process(frame, [Detection("chair", 0.9, view.seg_mask)])
        assert len(observations) == 1
        obs = observations[0]
        assert obs.class_name == "chair" and obs.camera_centroid is not None
        centroids.append(obs.camera_centroid)
        ref_floor = _object_mean_floor(view)
        refs.append(T_map_floor[:3, :3] @ ref_floor + T_map_floor[:3, 3])
    artifacts = mapper.finalize()
    assert mapper.temporary_artifacts() == []
    assert len(artifacts) == 1
    chair = artifacts[0]
    assert chair.class_name == "chair" and chair.stable and chair.observations == 5
    assert chair.sensors == ["camera"]
    assert np.linalg.norm(chair.position - np.mean(refs, axis=0)) < 0.10
    centroids = np.array(centroids)
    assert np.linalg.norm(centroids - centroids.mean(axis=0), axis=1).max() < 0.15


# =========================================================================== tum-desk

TUM_INTRINSICS = CameraIntrinsics(520.9, 521.0, 325.1, 249.7, 640, 480)
# Pixel rectangles (x1, y1, x2, y2 inclusive) checked by drawing them on 1.png:
# the monitor's panel with its bezel, and the white cup's body inside its outline.
TUM_OBJECTS = {"monitor": (237, 95, 388, 228), "cup": (447, 295, 475, 348)}


@pytest.fixture(scope="module")
def tum_depth() -> np.ndarray:
    root = data.require("tum-desk")
    raw = data.read_png(root / "1_depth.png")
    assert raw.dtype == np.uint16 and raw.shape == TUM_INTRINSICS.shape
    return raw.astype(np.float32) / 5000.0


@pytest.mark.parametrize("name", sorted(TUM_OBJECTS))
def test_tum_camera_centroid_depth_is_the_objects(tum_depth: np.ndarray, name: str) -> None:
    """X_C sits at the object's depth (within 3 cm of the median valid depth in the box).

    Monitor: median 1.527 m, X_C 1.530 m; cup: 1.181 m, 1.186 m. Its image lies in
    the rectangle, and the monitor's radius matches the rectangle's metric size.
    """
    x1, y1, x2, y2 = TUM_OBJECTS[name]
    mask = np.zeros(TUM_INTRINSICS.shape, dtype=bool)
    mask[y1 : y2 + 1, x1 : x2 + 1] = True
    # the paper's radius (two largest extents): the panel's width and height
    params = CameraCentroidParams(radius_axes="largest")
    est = camera_centroid(mask, tum_depth, TUM_INTRINSICS, 0.3, params)
    assert est is not None
    z = tum_depth[mask]
    median = float(np.median(z[z > 0]))
    assert abs(est.centroid[2] - median) < 0.03
    u, v = project(est.centroid[None], TUM_INTRINSICS)
    assert x1 <= u[0] <= x2 and y1 <= v[0] <= y2
    if name == "monitor":
        width_m = (x2 - x1 + 1) * median / TUM_INTRINSICS.fx
        height_m = (y2 - y1 + 1) * median / TUM_INTRINSICS.fy
        expected = 0.5 * 0.5 * (width_m + height_m)  # 0.21 m for a 0.45 x 0.39 m panel
        assert abs(est.radius - expected) < 0.25 * expected


def _dining_view_positions(dining: list[DiningView], surface: float) -> np.ndarray:
    """Per-view positions of the armchair (floor-aligned map, z up), camera-only mapper."""
    T_map_world = _floor_frame()
    out = []
    for i, view in enumerate(dining):
        mapper = Mapper(
            config_from_dict(
                {
                    "sensors": "camera",
                    "fusion": {"surface_offset": surface},
                    "manager": {"stabilizer": "inline"},
                }
            )
        )
        frame = Frame(
            stamp=(i + 1) * 1_000_000_000,
            intrinsics=DINING_INTRINSICS,
            T_map_camera=T_map_world @ view.T_world_camera,
            depth=view.depth_raw,
            depth_scale=0.001,
        )
        (obs,) = mapper.process(frame, [Detection("chair", 0.9, view.seg_mask)])
        mapper.close()
        out.append(obs.position)
    return np.array(out)


def _spread_xy(p: np.ndarray) -> float:
    """Largest horizontal distance of a view's estimate from the views' mean [m]."""
    return float(np.linalg.norm(p[:, :2] - p[:, :2].mean(axis=0), axis=1).max())


def test_dining_per_view_centroids_agree_and_the_surface_correction_helps(
    dining: list[DiningView],
) -> None:
    """The same armchair from 5 real views (1.9-4.4 m, Kinect-class depth, poses good to
    2-5 cm, all from the same side): per-view horizontal estimates, camera-only mapper.

    Measured 2026-12-16, largest horizontal distance of a view from the views' mean: with
    the default surface correction 11.4 cm (views 2-5: 3.9 cm), without it 10.8 cm, the
    median of the mask's points 8.5 cm; view 1, 4.4 m away, sees the chair's back only.
    Distance from the centre of the box that isolates the chair's points: corrected
    2-10 cm, uncorrected 13-26 cm, median 15-27 cm: both sensors see the near side, and
    the correction moves the estimate towards the middle.
    """
    corrected = _dining_view_positions(dining, 0.3)
    plain = _dining_view_positions(dining, 0.0)
    medians = np.array(
        [np.median(v.points_floor[v.seg_mask & (v.depth_raw > 0)], axis=0) for v in dining]
    )
    assert max(_spread_xy(corrected), _spread_xy(plain), _spread_xy(medians)) < 0.15
    assert _spread_xy(corrected[1:]) < 0.10  # the views that see more than the back
    centre = 0.5 * (CHAIR_BOX_LO + CHAIR_BOX_HI)[:2]

    def dist(p: np.ndarray) -> np.ndarray:
        return np.linalg.norm(p[:, :2] - centre, axis=1)

    assert dist(corrected).max() < 0.12
    assert dist(corrected).mean() < 0.5 * dist(plain).mean()
    assert dist(corrected).mean() < 0.5 * dist(medians).mean()


@pytest.mark.parametrize("window", [2, 3])
def test_dining_chair_all_views_position_beside_the_window(
    dining: list[DiningView], window: int
) -> None:
    """The all-views position on real depth: a window shorter than the 5 views forgets the
    first ones; the precision-weighted mean of all of them stays within 10 cm of the box
    points' mean, and no farther from it than the window's mean."""
    T_map_floor = invert_transform(_floor_frame())
    errors = {}
    for position in ("window", "all_views"):
        mapper = Mapper(
            config_from_dict(
                {
                    "sensors": "camera",
                    "fusion": {"surface_offset": 0.0},
                    "manager": {"stabilizer": "inline", "window": window,
                                "track_position": position},
                }
            )
        )  # fmt: skip
        refs = []
        for i, view in enumerate(dining):
            frame = Frame(
                stamp=(i + 1) * 1_000_000_000,
                intrinsics=DINING_INTRINSICS,
                T_map_camera=view.T_world_camera,
                depth=view.depth_raw,
                depth_scale=0.001,
            )
            assert len(mapper.process(frame, [Detection("chair", 0.9, view.seg_mask)])) == 1
            refs.append(T_map_floor[:3, :3] @ _object_mean_floor(view) + T_map_floor[:3, 3])
        (chair,) = mapper.finalize()
        errors[position] = float(np.linalg.norm(chair.position - np.mean(refs, axis=0)))
    # measured: window 2 0.111 m, window 3 0.101 m, all views 0.072 m
    assert errors["all_views"] < 0.10
    assert errors["all_views"] <= errors["window"] + 1e-9
