"""Lidar points against depth (artmap.core.extrinsic_check): edges, matching, refinement."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.core.extrinsic_check import LidarDepthSample, depth_edges, refine_extrinsic, rigid
from artmap.core.geometry import backproject
from artmap.core.types import CameraIntrinsics


def test_depth_edges_find_steps_and_holes_not_slopes() -> None:
    step = np.full((5, 7), 2.0, np.float32)
    step[:, 4:] = 4.0
    # second differences along a row: cols 3 and 4 see 2 + 4 - 2 * 2 = 2 and 4 + 2 - 2 * 4 = -2
    e = depth_edges(step, smooth=1)
    assert e[:, 3].all() and e[:, 4].all() and not e[:, [0, 1, 2, 5, 6]].any()
    ramp = np.tile(1.0 + 0.5 * np.arange(7, dtype=np.float32), (5, 1))  # a slanted floor
    assert not depth_edges(ramp, smooth=1).any()
    assert not depth_edges(ramp).any()  # the median filter keeps a ramp a ramp
    hole = np.full((5, 7), 2.0, np.float32)
    hole[2, 5] = 0.0
    expected = np.zeros((5, 7), bool)
    expected[1:4, 4:7] = True  # the hole and its 3x3 neighbourhood
    assert (depth_edges(hole, smooth=1) == expected).all()
    assert depth_edges(np.stack([step, ramp])).shape == (2, 5, 7)  # frames stacked


def test_match_looks_up_the_depth_under_each_point() -> None:
    K = CameraIntrinsics(100.0, 100.0, 2.0, 2.0, 5, 5)
    depth = np.full((1, 5, 5), 2.0, np.float32)
    pts = np.array([
        [0.0, 0.0, 2.0],    # pixel (2, 2): residual 0
        [0.02, 0.0, 2.1],   # u = 100 * 0.02 / 2.1 + 2 = 2.95 -> pixel (3, 2): residual 0.1
        [0.0, 0.0, -1.0],   # behind the camera
        [1.0, 0.0, 1.0],    # u = 102: outside
    ])  # fmt: skip
    sample = LidarDepthSample(pts, np.zeros(4, np.int64), depth, depth_edges(depth), K)
    m = sample.match()
    assert m.inside.tolist() == [True, True, False, False]
    assert m.valid.tolist() == [True, True, False, False]
    assert m.residual == pytest.approx([0.0, 0.1])


def _corner_scene() -> tuple[np.ndarray, CameraIntrinsics, np.ndarray]:
    """Depth of a room corner (two walls at +-40 deg) with a box in front, and points on it."""
    K = CameraIntrinsics(150.0, 150.0, 99.5, 74.5, 200, 150)
    v, u = np.mgrid[0:150, 0:200].astype(np.float64)
    ray_x = (u - K.cx) / K.fx
    depth = 3.0 / (1.0 - 0.8 * np.abs(ray_x))  # z = 3 + 0.8 |x|
    floor = (v - K.cy) / K.fy
    depth = np.where(floor > 0.3, np.minimum(depth, 1.2 / np.maximum(floor, 1e-9)), depth)
    depth[50:90, 60:110] = 2.0  # a box
    vv, uu = v[::3, ::3].ravel(), u[::3, ::3].ravel()
    pts = backproject(uu, vv, depth[::3, ::3].ravel(), K)
    return depth.astype(np.float32)[None], K, pts


def test_refine_recovers_a_rotation_and_leaves_a_right_extrinsic_alone() -> None:
    depth, K, pts = _corner_scene()
    edges = depth_edges(depth)
    fidx = np.zeros(len(pts), np.int64)
    right = refine_extrinsic(LidarDepthSample(pts, fidx, depth, edges, K))
    assert right.angle_rad == 0.0 and right.shift_m == 0.0 and right.cost_before < 0.01
    error = rigid(np.array([0.0, math.radians(2.0), 0.0, 0.0, 0.0, 0.0]))  # 2 deg about camera y
    wrong = pts @ error[:3, :3].T
    fit = refine_extrinsic(LidarDepthSample(wrong, fidx, depth, edges, K))
    assert math.degrees(fit.angle_rad) == pytest.approx(2.0, abs=0.3)
    assert fit.correction[0, 2] == pytest.approx(-math.sin(math.radians(2.0)), abs=0.005)
    assert fit.cost_after < 0.3 * fit.cost_before


@settings(max_examples=60, deadline=None)
@given(
    st.integers(1, 12),
    st.integers(1, 12),
    st.integers(0, 2**32 - 1),
    st.booleans(),
)
def test_the_compiled_3x3_median_is_scipys(h: int, w: int, seed: int, ties: bool) -> None:
    from scipy import ndimage

    from artmap.core._kernels import median3x3

    rng = np.random.default_rng(seed)
    image = (rng.integers(0, 4, (h, w)) if ties else rng.random((h, w)) * 9).astype(np.float32)
    want = ndimage.median_filter(image, size=3, mode="nearest")
    assert np.array_equal(median3x3(image), want)


def test_depth_edges_with_the_compiled_median_as_with_scipys(
    monkeypatch: pytest.MonkeyPatch,
) -> None:
    # a stack of two depth images with a step, a hole and a NaN: the refinement's
    # smooth=3 (the compiled median) gives the edges scipy's median filter gives
    from scipy import ndimage

    import artmap.core._kernels as kernels

    rng = np.random.default_rng(3)
    depth = np.where(np.arange(64)[None, :] < 30, 2.0, 4.0) + rng.normal(0, 0.01, (2, 48, 64))
    depth[0, 10:14, 40:45] = 0.0
    depth[1, 20, 5] = np.nan
    got = depth_edges(depth, smooth=3)
    monkeypatch.setattr(
        kernels, "median3x3", lambda im: ndimage.median_filter(im, size=3, mode="nearest")
    )
    assert np.array_equal(got, depth_edges(depth, smooth=3))
    assert got[:, :, 29:31].all() and got[0, 10:14, 40:45].all()  # the step, the hole
    assert not got[:, 30:40, 5:25].any()  # flat, noisy depth: no edge
