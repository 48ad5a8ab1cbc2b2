"""Camera and lidar centroids (Section III-A) on hand-built scenes with known answers."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays
from scipy import ndimage

from artmap.core.estimation import (
    LidarProjection,
    camera_centroid,
    exclusive_lidar_points,
    lidar_centroid,
    lidar_outlier_parameters,
    nearest_dominant_cluster,
    radius_from_extents,
    radius_outlier_filter,
    voxel_downsample,
)
from artmap.core.params import CameraCentroidParams, DepthClusterParams, LidarCentroidParams
from artmap.core.types import CameraIntrinsics

# The object: a fronto-parallel plate at z = 2 m covering columns 200..299 and rows 150..349.
U0, U1, V0, V1, Z_OBJ, Z_WALL = 200, 300, 150, 350, 2.0, 5.0


def plate_scene(
    K: CameraIntrinsics, rng: np.random.Generator | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Depth (wall at 5 m, plate at 2 m, optional D455-like noise 0.005 z^2) and the plate's exact mask."""
    depth = np.full(K.shape, Z_WALL)
    depth[V0:V1, U0:U1] = Z_OBJ
    if rng is not None:
        depth = depth + rng.normal(0.0, 1.0, depth.shape) * 0.005 * depth**2
    mask = np.zeros(K.shape, bool)
    mask[V0:V1, U0:U1] = True
    return depth.astype(np.float32), mask


def plate_surface_centroid(K: CameraIntrinsics) -> np.ndarray:
    """Hand-computed: mean column 249.5, mean row 249.5 -> x = (249.5 - 319.5) 2 / 500, y = (249.5 - 239.5) 2 / 500."""
    return np.array([(249.5 - K.cx) * Z_OBJ / K.fx, (249.5 - K.cy) * Z_OBJ / K.fy, Z_OBJ])


def test_camera_centroid_of_a_plate(K: CameraIntrinsics) -> None:
    depth, mask = plate_scene(K)
    est = camera_centroid(mask, depth, K, 0.3, CameraCentroidParams(radius_axes="largest"))
    assert est is not None
    np.testing.assert_allclose(est.centroid, [-0.28, 0.04, 2.0], atol=5e-3)
    np.testing.assert_allclose(est.centroid, plate_surface_centroid(K), atol=5e-3)
    # extents 0.396 (x) and 0.796 (y) m: rho = 0.5 * (0.796 + 0.396) / 2 = 0.298 m
    assert est.radius == pytest.approx(0.298, abs=0.01)


def test_mask_bleeding_onto_a_wall_behind_keeps_the_object(
    K: CameraIntrinsics, rng: np.random.Generator
) -> None:
    """A 3-px bleed puts a dense band of wall pixels 3 m behind the plate into the mask."""
    depth, mask = plate_scene(K, rng)
    bled = ndimage.binary_dilation(mask, iterations=3)
    assert (bled & ~mask).sum() > 1500  # ~1800 px: a dense band, not a few outliers
    est = camera_centroid(bled, depth, K, 0.3, CameraCentroidParams())
    assert est is not None
    assert np.linalg.norm(est.centroid - plate_surface_centroid(K)) < 0.02
    # The paper's pipeline alone (voxel grid + radius filter) keeps the dense band:
    paper_only = CameraCentroidParams(depth_cluster=DepthClusterParams(enabled=False))
    naive = camera_centroid(bled, depth, K, 0.3, paper_only)
    assert naive is not None
    assert np.linalg.norm(naive.centroid - plate_surface_centroid(K)) > 0.10


def test_invalid_depth_is_dropped(K: CameraIntrinsics) -> None:
    depth, mask = plate_scene(K)
    # Punch holes of every invalid kind into the left half of the plate.
    depth[V0:V1, U0:250][::4] = 0.0
    depth[V0:V1, U0:250][1::4] = np.nan
    depth[V0:V1, U0:250][2::4] = np.inf
    depth[V0:V1, U0:250][3::4] = 0.1  # below min_C = 0.3
    est = camera_centroid(mask, depth, K, 0.3, CameraCentroidParams())
    assert est is not None
    # Only the right half (columns 250..299) remains: mean column 274.5 -> x = -0.18 m.
    assert est.centroid[0] == pytest.approx((274.5 - K.cx) * 2.0 / K.fx, abs=5e-3)
    assert est.centroid[2] == pytest.approx(2.0, abs=1e-6)
    far = np.full(K.shape, 25.0, np.float32)  # beyond max_range = 20 m
    assert camera_centroid(mask, far, K, 0.3, CameraCentroidParams()) is None


def test_empty_mask_gives_no_estimate(K: CameraIntrinsics) -> None:
    depth, _ = plate_scene(K)
    assert camera_centroid(np.zeros(K.shape, bool), depth, K, 0.3, CameraCentroidParams()) is None


def test_radius_from_a_known_box_of_points(rng: np.random.Generator) -> None:
    # A box 0.4 x 1.0 x 0.6 m: the two largest extents are 1.0 and 0.6 -> mean 0.8, radius 0.4.
    pts = rng.uniform([-0.2, -0.5, -0.3], [0.2, 0.5, 0.3], (5000, 3))
    pts[:8] = [[sx * 0.2, sy * 0.5, sz * 0.3] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]
    assert radius_from_extents(pts, scale=0.5) == pytest.approx(0.4, abs=1e-12)
    assert radius_from_extents(pts, scale=1.0) == pytest.approx(0.8, abs=1e-12)


def test_voxel_downsample_hand_computed() -> None:
    # voxel 1 m, origin = min - 0.5 = (-0.5, -0.5, -0.5): voxels [-0.5, 0.5) and [0.5, 1.5) along x
    pts = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [1.0, 0.0, 0.0], [1.2, 0.2, 0.0]])
    out = voxel_downsample(pts, 1.0)
    np.testing.assert_allclose(out, [[0.2, 0.0, 0.0], [1.1, 0.1, 0.0]])


@settings(max_examples=60, deadline=None)
@given(
    pts=arrays(np.float64, st.tuples(st.integers(1, 300), st.just(3)), elements=st.floats(-3, 3)),
    voxel=st.floats(0.05, 1.0),
)
def test_voxel_downsample_matches_brute_force(pts: np.ndarray, voxel: float) -> None:
    origin = pts.min(axis=0) - voxel / 2
    # the kernel's arithmetic: (p - origin) * (1 / voxel), which can differ from / voxel by an ulp
    keys = np.floor((pts - origin) * (1.0 / voxel)).astype(np.int64)
    _, inv = np.unique(keys, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    expected = np.array([pts[inv == k].mean(axis=0) for k in range(inv.max() + 1)])
    out = voxel_downsample(pts, voxel)
    assert len(out) == len(expected)
    np.testing.assert_allclose(np.sort(out, axis=0), np.sort(expected, axis=0), atol=1e-9)


@settings(max_examples=60, deadline=None)
@given(
    pts=arrays(np.float64, st.tuples(st.integers(1, 200), st.just(3)), elements=st.floats(-1, 1)),
    radius=st.floats(0.05, 0.8),
    k=st.integers(1, 6),
)
def test_radius_outlier_filter_matches_brute_force(pts: np.ndarray, radius: float, k: int) -> None:
    d2 = ((pts[:, None, :] - pts[None, :, :]) ** 2).sum(-1)
    # inclusive radius; the tolerance avoids deciding float ties differently from the kernel
    near = d2 <= radius * radius
    neighbours = near.sum(1) - 1
    margin = np.abs(d2 - radius * radius) < 1e-9
    if margin.any():
        return  # a pair exactly on the sphere: either answer is right
    expected = pts[neighbours >= k]
    np.testing.assert_array_equal(radius_outlier_filter(pts, radius, k), expected)


def test_radius_outlier_removes_isolated_points(rng: np.random.Generator) -> None:
    cloud = rng.normal(0.0, 0.05, (500, 3))
    outliers = np.array([[1.0, 1.0, 1.0], [-1.0, 0.5, 2.0]])
    kept = radius_outlier_filter(np.vstack([cloud, outliers]), 0.1, 3)
    assert len(kept) >= 480
    assert not np.any(np.all(np.isin(kept, outliers), axis=1))


def test_nearest_dominant_cluster_prefers_the_near_object() -> None:
    params = DepthClusterParams()
    z = np.r_[
        np.full(1000, 2.0), np.full(3000, 5.0), np.full(10, 1.0)
    ]  # object, bigger wall, a few specks
    keep = nearest_dominant_cluster(z, params)
    assert keep[:1000].all() and not keep[1000:].any()
    # Dominance: a near cluster under 30 % of the largest loses.
    z = np.r_[np.full(200, 2.0), np.full(1000, 5.0)]
    keep = nearest_dominant_cluster(z, params)
    assert not keep[:200].any() and keep[200:].all()


def test_nearest_dominant_cluster_keeps_tails_down_to_the_valley(rng: np.random.Generator) -> None:
    obj = rng.normal(2.0, 0.05, 5000)
    wall = rng.normal(5.0, 0.1, 2000)
    keep = nearest_dominant_cluster(np.r_[obj, wall], DepthClusterParams())
    assert keep[:5000].mean() > 0.999 and keep[5000:].sum() == 0


def test_lidar_outlier_parameters_scale_with_point_count() -> None:
    p = (
        LidarCentroidParams()
    )  # scale 2.0, radius in [0.15, 0.6], fraction 0.05, at most 5 neighbours
    assert lidar_outlier_parameters(5, p) == (0.6, 0)  # too few points: filter off
    assert lidar_outlier_parameters(16, p) == (pytest.approx(0.5), 1)  # 2 / sqrt(16), round(0.8)
    assert lidar_outlier_parameters(100, p) == (pytest.approx(0.2), 5)  # 2 / 10, round(5)
    assert lidar_outlier_parameters(400, p) == (pytest.approx(0.15), 5)  # clipped both
    # far away the points spread out: the radius grows with distance (0.012 m per metre)
    assert lidar_outlier_parameters(400, p, distance=40.0) == (pytest.approx(0.48), 5)
    assert lidar_outlier_parameters(400, p, distance=100.0) == (pytest.approx(0.6), 5)  # capped


def test_far_sparse_object_survives_the_lidar_filter() -> None:
    # a car 40 m ahead seen by a dense lidar: 13 columns 0.14 m apart x 10 rows 0.15 m apart
    x, y = np.meshgrid(np.arange(13) * 0.14, np.arange(10) * 0.15)
    pts = np.stack([x.ravel(), y.ravel(), np.full(x.size, 40.0)], -1)
    p = LidarCentroidParams()
    # by the count alone: radius 2 / sqrt(130) = 0.175 m with 5 neighbours: a grid point has
    # only 4 within 0.175 m (the diagonal is 0.205 m) -> the whole car would be deleted
    r0, k0 = lidar_outlier_parameters(len(pts), p)
    assert len(radius_outlier_filter(pts, r0, k0)) == 0
    r, k = lidar_outlier_parameters(len(pts), p, distance=40.0)
    assert r == pytest.approx(0.48) and len(radius_outlier_filter(pts, r, k)) == len(pts)


def lidar_scene(K: CameraIntrinsics) -> tuple[np.ndarray, np.ndarray]:
    """Lidar frame = x forward, y left, z up; camera 0.1 m below the lidar. Points on plate and wall."""
    T_camera_lidar = np.eye(4)
    T_camera_lidar[:3, :3] = [[0, -1, 0], [0, 0, -1], [1, 0, 0]]
    T_camera_lidar[:3, 3] = [0.0, 0.1, 0.0]
    cols = np.linspace(-0.6, 0.3, 181)  # camera-frame x
    rows = np.linspace(-0.4, 0.45, 8)  # camera-frame y (8 "rings")
    x, y = np.meshgrid(cols, rows)
    on_plate = (x >= -0.478) & (x <= -0.082) & (y >= -0.358) & (y <= 0.438)
    z = np.where(on_plate, Z_OBJ, Z_WALL)
    # a wall point at (x, y, 5) is seen along the same ray as (x, y) * 5/z ...
    pts_c = np.stack([x * z / Z_OBJ, y * z / Z_OBJ, z], -1).reshape(-1, 3)
    R, t = T_camera_lidar[:3, :3], T_camera_lidar[:3, 3]
    pts_l = (pts_c - t) @ R  # inverse transform
    return pts_l, T_camera_lidar


def test_lidar_projection_and_centroid(K: CameraIntrinsics) -> None:
    pts_l, T = lidar_scene(K)
    behind = np.array([[-3.0, 0.0, 0.0]])  # behind the camera: must be dropped
    proj = LidarProjection.from_scan(np.vstack([pts_l, behind]), T, K, LidarCentroidParams())
    assert len(proj) == len(pts_l)
    _, mask = plate_scene(K)
    bled = ndimage.binary_dilation(mask, iterations=3)
    est = lidar_centroid(proj, bled, LidarCentroidParams())
    assert est is not None
    # only plate points (z = 2) survive the range-cluster step, even with the bleed
    assert est.centroid[2] == pytest.approx(2.0, abs=1e-9)
    pts = proj.points_in_mask(mask)
    pts = pts[pts[:, 2] < 3]
    np.testing.assert_allclose(est.centroid, pts.mean(axis=0), atol=1e-9)


def test_lidar_points_outside_the_image_or_range_are_dropped(K: CameraIntrinsics) -> None:
    T = np.eye(4)  # lidar frame == camera frame here
    pts = np.array(
        [
            [0.0, 0.0, 2.0],  # centre of the image
            [10.0, 0.0, 1.0],  # far outside the image (u = 5319.5)
            [0.0, 0.0, 0.1],  # closer than min_range 0.2
            [np.nan, 0.0, 2.0],  # invalid return
            [0.0, 0.0, 200.0],  # beyond max_range 150
        ]
    )
    proj = LidarProjection.from_scan(pts, T, K, LidarCentroidParams())
    assert len(proj) == 1
    assert proj.pixels[0] == 240 * 640 + 320  # (319.5, 239.5) rounds to column 320, row 240


def exact_projection(
    pts: np.ndarray, R: np.ndarray, t: np.ndarray, K: CameraIntrinsics, p: LidarCentroidParams
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2) in numpy, the kernel's arithmetic in the kernel's order, every test exact."""
    x, y, z = pts[:, 0], pts[:, 1], pts[:, 2]
    with np.errstate(invalid="ignore", over="ignore", divide="ignore"):
        r2 = x * x + y * y + z * z
        zc = x * R[2, 0] + y * R[2, 1] + z * R[2, 2] + t[2]
        xc = x * R[0, 0] + y * R[0, 1] + z * R[0, 2] + t[0]
        yc = x * R[1, 0] + y * R[1, 1] + z * R[1, 2] + t[1]
        col = np.floor(K.fx * xc / zc + K.cx + 0.5)
        row = np.floor(K.fy * yc / zc + K.cy + 0.5)
        keep = (r2 >= p.min_range**2) & (r2 <= p.max_range**2) & (zc > p.min_z)
        keep &= (col >= 0) & (col < K.width) & (row >= 0) & (row < K.height)
    pix = row[keep].astype(np.int64) * K.width + col[keep].astype(np.int64)
    return np.stack([xc, yc, zc], axis=1)[keep], pix


def test_scan_projection_keeps_exactly_the_points_of_the_exact_test(K: CameraIntrinsics) -> None:
    # columns u = fx x / z + cx: a point is in the image when -0.5 <= u < 639.5 (rounded)
    p = LidarCentroidParams()
    z = 2.0
    u = np.array([-0.49, -0.51, -1.4, -1.6, 639.49, 639.51, 640.4, 640.6, 320.0])
    hand = np.stack([(u - K.cx) * z / K.fx, np.zeros_like(u), np.full_like(u, z)], axis=1)
    proj = LidarProjection.from_scan(hand, np.eye(4), K, p)
    assert proj.pixels.tolist() == [240 * 640 + c for c in (0, 639, 320)]
    # a scan all around, many returns within two pixels of the image's sides, NaN and inf
    rng = np.random.default_rng(3)
    n = 20000
    pts = rng.normal(0.0, 1.0, (n, 3)) * rng.uniform(0.1, 60.0, (n, 1))
    edge = rng.random(n) < 0.3
    u_edge = np.where(rng.random(n) < 0.5, -0.5, 639.5) + rng.uniform(-2.0, 2.0, n)
    pts[edge, 0] = (u_edge[edge] - K.cx) * pts[edge, 2] / K.fx
    pts[rng.random(n) < 0.01, 1] = np.nan
    pts[rng.random(n) < 0.005, 0] = np.inf
    c, s = np.cos(0.3), np.sin(0.3)
    T = np.eye(4)
    T[:3, :3] = [[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]]
    T[:3, 3] = (0.03, -0.12, -0.06)
    proj = LidarProjection.from_scan(pts, T, K, p)
    want_pts, want_pix = exact_projection(pts, T[:3, :3], T[:3, 3], K, p)
    assert len(want_pix) > 1000
    np.testing.assert_array_equal(proj.points_camera, want_pts)
    np.testing.assert_array_equal(proj.pixels, want_pix)


def test_no_lidar_points_in_mask_gives_none(K: CameraIntrinsics) -> None:
    pts_l, T = lidar_scene(K)
    proj = LidarProjection.from_scan(pts_l, T, K, LidarCentroidParams())
    mask = np.zeros(K.shape, bool)
    mask[0:5, 600:640] = True
    assert lidar_centroid(proj, mask, LidarCentroidParams()) is None
    assert lidar_centroid(LidarProjection.empty(), mask, LidarCentroidParams()) is None


def test_horizontal_radius_ignores_the_height(K: CameraIntrinsics) -> None:
    # the plate is 0.396 m wide (x) and 0.796 m tall (y), flat in z: "largest" averages
    # 0.796 and 0.396; "horizontal" averages x (0.396) and z (0): rho = 0.5 * 0.198 = 0.099
    depth, mask = plate_scene(K)
    tall = camera_centroid(mask, depth, K, 0.3, CameraCentroidParams(radius_axes="largest"))
    foot = camera_centroid(mask, depth, K, 0.3, CameraCentroidParams())  # default: horizontal
    assert tall is not None and foot is not None
    assert tall.radius == pytest.approx(0.298, abs=0.01)
    assert foot.radius == pytest.approx(0.099, abs=0.005)
    np.testing.assert_allclose(foot.centroid, tall.centroid)


def _two_surfaces() -> tuple[LidarProjection, np.ndarray, np.ndarray]:
    """A 10 x 10 image: a near surface (z = 5 m) in columns 0-4, a far one (z = 10 m) in
    columns 5-9, rows 0-4, one return per pixel, 5 cm apart; the near object's mask
    (columns 0-4) and an occluded far object's box (columns 2-9: 15 near + 25 far returns)."""
    rows, cols = np.mgrid[0:5, 0:10]
    rows, cols = rows.ravel(), cols.ravel()
    z = np.where(cols < 5, 5.0, 10.0)
    pts = np.c_[cols * 0.05, rows * 0.05, z]
    proj = LidarProjection(pts, (rows * 10 + cols).astype(np.int64))
    near, far_box = np.zeros((10, 10), bool), np.zeros((10, 10), bool)
    near[0:5, 0:5] = True
    far_box[0:5, 2:10] = True
    return proj, near, far_box


def test_an_occluded_box_no_longer_takes_its_occluders_returns() -> None:
    proj, near, far_box = _two_surfaces()
    prm = LidarCentroidParams()
    # alone, the far box's nearest dominant cluster is the occluder (15 >= 0.5 x 25 returns)
    alone = lidar_centroid(proj, far_box, prm)
    assert alone is not None and alone.centroid[2] == pytest.approx(5.0)
    own_far, own_near = exclusive_lidar_points(proj, [far_box, near], prm)  # any order
    assert own_near is proj  # the nearer mask keeps everything
    assert len(own_far) == 50 - 15  # the 15 near returns inside the far box are the near one's
    est = lidar_centroid(own_far, far_box, prm)
    assert est is not None and est.centroid[2] == pytest.approx(10.0)
    assert est.centroid[0] == pytest.approx(np.mean(np.arange(5, 10)) * 0.05)


def test_two_detections_of_one_object_keep_their_returns() -> None:
    proj, near, _ = _two_surfaces()
    twin = near.copy()
    twin[0:5, 5] = True  # IoU 25 / 30 >= 0.5: the same object detected twice
    a, b = exclusive_lidar_points(proj, [near, twin], LidarCentroidParams())
    assert a is proj and b is proj


def test_masks_that_share_no_return_or_the_paper_setting_change_nothing() -> None:
    proj, near, far_box = _two_surfaces()
    far_only = np.zeros_like(far_box)
    far_only[:, 5:] = True
    assert all(
        p is proj for p in exclusive_lidar_points(proj, [near, far_only], LidarCentroidParams())
    )
    off = LidarCentroidParams(exclusive_masks=False)
    assert all(p is proj for p in exclusive_lidar_points(proj, [near, far_box], off))


def _tilted_box(theta: float) -> tuple[LidarProjection, np.ndarray, np.ndarray]:
    """A 0.6 x 0.9 x 0.6 m box (width x height x depth) 5 m ahead, filled with points 5 cm
    apart, seen by a camera pitched down by ``theta``: the camera-frame projection (every
    point on pixel 0), its mask and ``R_level_camera``."""
    from artmap.core.geometry import level_rotation

    g = np.arange(0.0, 0.6001, 0.05)
    x, y, z = np.meshgrid(g - 0.3, np.arange(0.0, 0.9001, 0.05) - 0.2, g + 4.7, indexing="ij")
    level_pts = np.c_[x.ravel(), y.ravel(), z.ravel()]
    R = level_rotation(np.array([0.0, -np.cos(theta), -np.sin(theta)]))
    proj = LidarProjection(level_pts @ R, np.zeros(len(level_pts), dtype=np.int64))  # R.T @ p
    mask = np.zeros((4, 4), bool)
    mask[0, 0] = True
    return proj, mask, R


def test_horizontal_radius_of_a_tilted_camera_is_the_footprint() -> None:
    """rho = 0.5 x mean(0.6, 0.6) = 0.30 m from any pitch; the optical x-z extents of a
    camera pitched 30 deg mix in the height (0.6 cos 30 + 0.9 sin 30 = 0.97 m deep)."""
    prm = LidarCentroidParams()
    for deg in (0, 15, 30):
        proj, mask, R = _tilted_box(np.radians(deg))
        est = lidar_centroid(proj, mask, prm, level=R)
        assert est is not None and est.radius == pytest.approx(0.30, abs=1e-9)
        assert est.cross_radius == pytest.approx(0.30, abs=1e-9)  # straight ahead: half width
    proj, mask, _ = _tilted_box(np.radians(30))
    unlevelled = lidar_centroid(proj, mask, prm)
    assert unlevelled is not None
    assert unlevelled.radius == pytest.approx(
        0.25 * (0.6 + 0.6 * np.cos(np.radians(30)) + 0.9 * 0.5)
    )


def test_a_level_camera_gives_the_same_estimate_bit_for_bit() -> None:
    from artmap.core.geometry import level_rotation

    proj, mask, _ = _tilted_box(0.0)
    a = lidar_centroid(proj, mask, LidarCentroidParams())
    b = lidar_centroid(
        proj, mask, LidarCentroidParams(), level=level_rotation(np.array([0, -1.0, 0]))
    )
    assert a is not None and b is not None
    assert (a.centroid.tobytes(), a.radius, a.cross_radius) == (
        b.centroid.tobytes(),
        b.radius,
        b.cross_radius,
    )


def test_camera_radius_of_an_upright_plate_from_a_pitched_camera(K: CameraIntrinsics) -> None:
    """A 0.6 m wide, 0.9 m tall upright plate 3 m ahead (level distance), camera pitched
    down 15 deg (the whole plate in view): its footprint is 0.6 x 0 m, so
    rho = 0.5 x 0.5 x 0.6 = 0.15 m; the optical x-z extents see it 0.9 sin 15 = 0.23 m deep
    (rho 0.21 m)."""
    from artmap.core.geometry import level_rotation

    t = np.radians(15)
    R = level_rotation(np.array([0.0, -np.cos(t), -np.sin(t)]))
    v, u = np.mgrid[0 : K.height, 0 : K.width]
    d_cam = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones(u.shape)], axis=-1)
    d_lvl = d_cam @ R.T
    s = 3.0 / d_lvl[..., 2]  # ray parameter where the level z is 3 m (d_cam z = 1: the depth)
    p = d_lvl * s[..., None]
    mask = (np.abs(p[..., 0]) <= 0.3) & (p[..., 1] >= -0.2) & (p[..., 1] <= 0.7) & (s > 0)
    depth = np.where(mask, s, 0.0).astype(np.float32)
    prm = CameraCentroidParams()
    level = camera_centroid(mask, depth, K, 0.1, prm, level=R)
    tilted = camera_centroid(mask, depth, K, 0.1, prm)
    assert level is not None and tilted is not None
    assert level.radius == pytest.approx(0.15, abs=0.015)  # voxel centroids: a little inside
    assert tilted.radius == pytest.approx(0.25 * (0.6 + 0.9 * np.sin(t)), abs=0.015)
    assert np.allclose(level.centroid, tilted.centroid)  # only the extents' frame differs


@pytest.mark.parametrize("sensor", ["rs-helios-16", "hdl-32e", "hdl-64e", "os1-128"])
def test_a_surface_sampled_like_each_scanner_keeps_all_its_points(sensor: str) -> None:
    """A 2 x 1.5 m wall 10 m ahead on the scanner's angular grid (rings r dtheta_v apart,
    points r dtheta_h apart along a ring): the filter sized from ``resolution_deg: NAME``
    keeps every point, without the fallback."""
    from artmap.core.params import LIDAR_RESOLUTIONS

    dh, dv = LIDAR_RESOLUTIONS[sensor]
    s_h, s_v = 10 * np.radians(dh), 10 * np.radians(dv)
    gx, gy = np.meshgrid(np.arange(-1.0, 1.0, s_h), np.arange(-0.75, 0.75, s_v))
    pts = np.c_[gx.ravel(), gy.ravel(), np.full(gx.size, 10.0)]
    proj = LidarProjection(pts, np.zeros(len(pts), dtype=np.int64))
    mask = np.zeros((2, 2), bool)
    mask[0, 0] = True
    est = lidar_centroid(proj, mask, LidarCentroidParams(resolution_deg=sensor))
    assert est is not None and est.fallback is None and est.n_points == len(pts)


def test_an_unknown_scanner_name_is_one_clear_error() -> None:
    from artmap.errors import ConfigError

    with pytest.raises(ConfigError, match=r"unknown scanner 'hdl-65'.*hdl-64e"):
        LidarCentroidParams(resolution_deg="hdl-65")
