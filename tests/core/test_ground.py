"""Ground removal and the lidar path's safeguards, on scans built with hand-known geometry.

The two regressions of issue 11 are here: a car face 8 m away above a road (the road
filled every range bin, so the 0.4 rho correction put the centroid at 9.58 m), and a flat
surface at 12 m sampled like a 64-beam scan whose every point the radius filter deleted.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.core.estimation import LidarProjection, lidar_centroid
from artmap.core.ground import ground_points, horizontal_basis
from artmap.core.params import (
    FusionParams,
    GroundParams,
    LidarCentroidParams,
    ManagerParams,
    MapperParams,
)
from artmap.core.pipeline import ArtifactsMapper
from artmap.core.types import CameraIntrinsics, Detection, Frame, SensorSetup

K = CameraIntrinsics(fx=500.0, fy=500.0, cx=319.5, cy=239.5, width=640, height=480)
UP = np.array([0.0, -1.0, 0.0])  # camera optical frame of a level camera: y down
#: a level camera 1.7 m above the road (map: x forward, y left, z up)
T_MAP_CAMERA = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.7], [0.0, 0.0, 0.0, 1.0]]
)


def scan_grid(elev_deg: np.ndarray, azim_deg: np.ndarray, hit: callable) -> np.ndarray:  # type: ignore[valid-type]
    """Rays from the camera centre on an elevation x azimuth grid (camera frame: azimuth
    about -y from +z, elevation up), cut by ``hit(directions) -> range or inf``."""
    e, a = np.meshgrid(np.radians(elev_deg), np.radians(azim_deg), indexing="ij")
    d = np.stack([np.cos(e) * np.sin(a), -np.sin(e), np.cos(e) * np.cos(a)], -1).reshape(-1, 3)
    r = hit(d)
    ok = np.isfinite(r)
    return d[ok] * r[ok, None]


def road_and_face(d: np.ndarray, face_z: float = 8.0) -> np.ndarray:
    """Range along unit rays d to the nearer of: the road y = +1.7 (1.7 m below the camera)
    and a car's rear face z = face_z, |x| <= 0.9, 1.7 - 1.5 <= y <= 1.7 - 0.3."""
    r = np.full(len(d), np.inf)
    down = d[:, 1] > 1e-9
    r[down] = 1.7 / d[down, 1]
    t = face_z / np.maximum(d[:, 2], 1e-9)
    p = d * t[:, None]
    face = (d[:, 2] > 0) & (np.abs(p[:, 0]) <= 0.9) & (p[:, 1] >= 0.2) & (p[:, 1] <= 1.4)
    r[face] = np.minimum(r[face], t[face])
    r[r > 80] = np.inf
    return r


def lidar_frame(points: np.ndarray, T_map_camera: np.ndarray = T_MAP_CAMERA) -> Frame:
    """A lidar-only frame whose lidar is at the camera (T_camera_lidar = I)."""
    return Frame(
        stamp=1,
        intrinsics=K,
        T_map_camera=T_map_camera,
        lidar_points=points,
        T_camera_lidar=np.eye(4),
    )


def mask_of(points: np.ndarray, select: np.ndarray) -> np.ndarray:
    """An image mask holding the pixels of the selected points (and nothing else)."""
    uv = points @ K.K.T
    u = np.floor(uv[:, 0] / uv[:, 2]).astype(int)
    v = np.floor(uv[:, 1] / uv[:, 2]).astype(int)
    m = np.zeros(K.shape, dtype=bool)
    ok = select & (u >= 0) & (u < K.width) & (v >= 0) & (v < K.height)
    m[v[ok], u[ok]] = True
    return m


def box_mask(u0: int, u1: int, v0: int, v1: int) -> np.ndarray:
    m = np.zeros(K.shape, dtype=bool)
    m[v0:v1, u0:u1] = True
    return m


# --------------------------------------------------------------------------- ground_points


def test_a_flat_road_is_ground_and_an_object_on_it_is_not() -> None:
    # road 1.7 m below the camera, out to 30 m; a 1 x 1 x 1 m box standing on it at z = 10
    xs, zs = np.meshgrid(np.arange(-5, 5, 0.25), np.arange(2, 30, 0.25))
    road = np.column_stack([xs.ravel(), np.full(xs.size, 1.7), zs.ravel()])
    bx, by = np.meshgrid(np.arange(-0.5, 0.5, 0.05), np.arange(0.7, 1.7, 0.05))
    box = np.column_stack([bx.ravel(), by.ravel(), np.full(bx.size, 10.0)])
    g = ground_points(np.vstack([road, box]), UP, tolerance=0.15)
    assert g[: len(road)].all()
    # the box's points up to 0.15 m above the road are taken as ground (its bottom 3 rows
    # of 5 cm: y >= 1.55), the rest is kept
    box_ground = g[len(road) :]
    np.testing.assert_array_equal(box_ground, box[:, 1] >= 1.55 - 1e-9)


def test_a_ceiling_above_the_sensor_is_never_ground() -> None:
    xs, zs = np.meshgrid(np.arange(-3, 3, 0.2), np.arange(1, 10, 0.2))
    ceiling = np.column_stack([xs.ravel(), np.full(xs.size, -1.0), zs.ravel()])
    assert not ground_points(ceiling, UP).any()


def test_ground_follows_the_up_axis_not_the_camera_axes() -> None:
    # the same road in a frame rotated 90 deg about x: "up" is then +z
    xs, zs = np.meshgrid(np.arange(-5, 5, 0.5), np.arange(2, 20, 0.5))
    road = np.column_stack([xs.ravel(), np.full(xs.size, 1.7), zs.ravel()])
    R = np.array([[1.0, 0, 0], [0, 0, -1.0], [0, 1.0, 0]])
    assert ground_points(road @ R.T, R @ UP).all()


@settings(max_examples=40, deadline=None)
@given(st.floats(-1e6, 1e6), st.floats(-1e6, 1e6), st.floats(0.3, 5.0), st.integers(0, 200))
def test_ground_points_handles_any_finite_cloud(x0: float, z0: float, h: float, n: int) -> None:
    rng = np.random.default_rng(n)
    pts = rng.normal(size=(n, 3)) * [50.0, h, 50.0] + [x0, h, z0]
    g = ground_points(pts, UP, tolerance=0.15, slope=0.002, min_depth_below=0.1)
    assert g.shape == (n,) and g.dtype == bool
    # a ground level lies >= 0.1 m below the sensor and ground points are at most
    # tolerance + slope * range above it: nothing higher is ever ground
    height = pts @ UP
    hor = np.hypot(pts[:, 0], pts[:, 2])
    assert np.all(height[g] <= -0.1 + 0.15 + 0.002 * hor[g] + 1e-9)


def test_horizontal_basis_is_orthonormal_and_right_handed() -> None:
    e1, e2, u = horizontal_basis(np.array([0.3, -2.0, 0.1]))
    M = np.stack([e1, e2, u])
    np.testing.assert_allclose(M @ M.T, np.eye(3), atol=1e-12)
    assert np.linalg.det(M) == pytest.approx(1.0)


# --------------------------------------------------------------------------- the regressions


def _road_scan() -> np.ndarray:
    # 64 rings, 0.4 deg apart from +2 to -23.2 deg; 0.1 deg azimuth steps over +-20 deg
    return scan_grid(np.linspace(2.0, -23.2, 64), np.arange(-20, 20, 0.1), road_and_face)


def _lidar_only(ground: bool, surface: float = 0.3) -> ArtifactsMapper:
    lidar = LidarCentroidParams(ground=GroundParams(enabled=ground))
    return ArtifactsMapper(
        MapperParams(
            sensors=SensorSetup.LIDAR,
            lidar=lidar,
            fusion=FusionParams(surface_offset=surface),
            manager=ManagerParams(stabilizer="inline"),
        )
    )


def test_a_car_face_above_a_road_is_not_pulled_down_the_road() -> None:
    pts = _road_scan()
    # the detector's box: the car face's pixels and the road below them, to the bottom
    face = mask_of(pts, np.abs(pts[:, 2] - 8.0) < 1e-6)
    rows = np.flatnonzero(face.any(axis=1))
    cols = np.flatnonzero(face.any(axis=0))
    mask = box_mask(cols[0], cols[-1] + 1, rows[0], K.height)
    frame = lidar_frame(pts)
    (obs,) = _lidar_only(True).process(frame, [Detection("car", 0.9, mask)])
    # centroid of the face: x = 8.0 m ahead (map x); the correction adds 0.3 x the half
    # width 0.9 m = 0.27 m; before, the road made rho 3.27 m and x 9.58 m
    assert obs.lidar_centroid[0] == pytest.approx(8.0, abs=0.02)
    assert obs.position[0] == pytest.approx(8.0 + 0.3 * 0.9, abs=0.03)
    assert obs.radius < 1.0
    # without ground removal the road runs from 6 m to the face: the centroid falls short
    (plain,) = _lidar_only(False).process(frame, [Detection("car", 0.9, mask)])
    assert plain.lidar_centroid[0] < 7.9


def test_surface_correction_is_capped() -> None:
    pts = _road_scan()
    face = mask_of(pts, np.abs(pts[:, 2] - 8.0) < 1e-6)
    frame = lidar_frame(pts)
    (obs,) = _lidar_only(True, surface=2.0).process(frame, [Detection("car", 0.9, face)])
    # 2.0 x 0.9 m = 1.8 m is capped at surface_offset_max = 0.5 m
    assert obs.position[0] - obs.lidar_centroid[0] == pytest.approx(0.5, abs=1e-6)


def _ring_sampled_plane() -> np.ndarray:
    """A 4 x 3 m plane facing the sensor at 12 m: 10 rings 0.3 m apart, points 0.08 m
    apart along each ring (50 per ring): 500 points."""
    x = -2.0 + 0.08 * np.arange(50)
    y = -1.5 + 0.3 * np.arange(10) + 0.15
    gx, gy = np.meshgrid(x, y)
    return np.column_stack([gx.ravel(), gy.ravel(), np.full(gx.size, 12.0)])


def test_a_filter_that_would_delete_a_dense_object_is_not_applied() -> None:
    pts = _ring_sampled_plane()
    proj = LidarProjection.from_scan(pts, np.eye(4), K, LidarCentroidParams())
    mask = np.ones(K.shape, dtype=bool)
    # each point has 2 neighbours within the 0.15 m radius (0.08 m along its ring; the
    # next ring is 0.3 m away) and the count-scaled filter asks for 5: it removes all 500
    old = LidarCentroidParams(filter_max_removed=1.0)
    assert lidar_centroid(proj, mask, old) is None
    est = lidar_centroid(proj, mask, LidarCentroidParams())
    assert est is not None and est.fallback == "filter" and est.n_points == 500
    np.testing.assert_allclose(est.centroid, [-0.04, 0.0, 12.0], atol=1e-9)


def test_the_scan_resolution_makes_the_filter_keep_a_ring_sampled_surface() -> None:
    pts = _ring_sampled_plane()
    proj = LidarProjection.from_scan(pts, np.eye(4), K, LidarCentroidParams())
    # 0.08 m / 12 m = 0.38 deg along the ring, 0.3 m / 12 m = 1.43 deg across rings
    p = LidarCentroidParams(resolution_deg=(math.degrees(0.08 / 12), math.degrees(0.3 / 12)))
    est = lidar_centroid(proj, np.ones(K.shape, dtype=bool), p)
    assert est is not None and est.fallback is None and est.n_points == 500


def test_the_pipeline_counts_fallbacks() -> None:
    pts = _ring_sampled_plane()
    frame = lidar_frame(pts)
    mapper = _lidar_only(True)
    (obs,) = mapper.process(frame, [Detection("wall", 0.9, np.ones(K.shape, dtype=bool))])
    assert mapper.stats.lidar_filter_fallbacks == 1 and mapper.stats.no_estimate == 0
    assert obs.lidar_centroid[0] == pytest.approx(12.0)


def test_a_mask_left_empty_by_ground_removal_falls_back_to_its_points() -> None:
    # only road in the mask: without the ground nothing is left, so the ground is used
    pts = _road_scan()
    road_only = mask_of(pts, (pts[:, 2] < 7.0) & (np.abs(pts[:, 1] - 1.7) < 1e-6))
    frame = lidar_frame(pts)
    mapper = _lidar_only(True)
    (obs,) = mapper.process(frame, [Detection("puddle", 0.9, road_only)])
    assert mapper.stats.lidar_ground_fallbacks == 1
    assert obs.lidar_centroid[2] == pytest.approx(0.0, abs=0.01)  # on the road (map z = 0)


def test_a_map_that_is_not_z_up_is_reported(caplog: pytest.LogCaptureFixture) -> None:
    pts = _ring_sampled_plane()
    frame = lidar_frame(pts, np.eye(4))
    with caplog.at_level("WARNING"):
        _lidar_only(True).process(frame, [Detection("wall", 0.9, np.ones(K.shape, bool))])
        _lidar_only(True).process(frame, [Detection("wall", 0.9, np.ones(K.shape, bool))])
    msgs = [r.getMessage() for r in caplog.records if "map_up" in r.getMessage()]
    assert len(msgs) == 2  # once per mapper
    assert "90 deg" in msgs[0]
