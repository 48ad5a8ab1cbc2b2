"""The compiled kernels on hostile inputs: huge / tiny finite coordinates, non-finite points.

Regression tests for issue 10 item 1 (grid dimensions and cell keys that
overflowed int64 wrote out of bounds) and hypothesis properties that compare
every kernel with a brute-force reference. ``test_kernel_boundscheck.py`` runs
this module again with ``NUMBA_BOUNDSCHECK=1``, so an out-of-bounds access
raises ``IndexError`` there instead of corrupting memory.
"""

from __future__ import annotations

from types import SimpleNamespace
from typing import Any

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from artmap.core import _kernels
from artmap.core.estimation import (
    camera_centroid,
    radius_outlier_filter,
    voxel_downsample,
)
from artmap.core.params import CameraCentroidParams, DepthClusterParams
from artmap.errors import InputError

REPRO = np.array([[0.0, 0.0, 0.0], [1e300, 1e300, 0.0], [-1e300, 5.0, 0.01]] * 3)


def brute_counts(pts: np.ndarray, radius: float) -> tuple[np.ndarray, bool]:
    """Other points within ``radius`` of each point (inclusive), and whether a pair is on the sphere."""
    with np.errstate(over="ignore", invalid="ignore"):
        diff = pts[:, None, :] - pts[None, :, :]
        d2 = diff[..., 0] * diff[..., 0] + diff[..., 1] * diff[..., 1] + diff[..., 2] * diff[..., 2]
        r2 = radius * radius
        tie = bool((np.abs(d2 - r2) <= 1e-9 * r2).any())
        return (d2 <= r2).sum(1) - 1, tie


def brute_voxels(pts: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """Voxel centroids by grouping the float voxel coordinates (lexicographic order), and
    each voxel's largest coordinate magnitude (the scale of its rounding errors)."""
    origin = pts.min(axis=0) - voxel / 2
    cells = np.floor((pts - origin) * (1.0 / voxel))
    uniq, inv = np.unique(cells, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    groups = [pts[inv == k] for k in range(len(uniq))]
    return np.array([g.mean(axis=0) for g in groups]), np.array([np.abs(g).max() for g in groups])


# --------------------------------------------------------------------------- regressions


def test_radius_filter_on_the_issue_repro_keeps_every_duplicated_point() -> None:
    # each point has exactly two exact duplicates and nothing else within 1e299 m
    np.testing.assert_array_equal(radius_outlier_filter(REPRO, 0.1, 2), REPRO)
    assert len(radius_outlier_filter(REPRO, 0.1, 3)) == 0


def test_voxel_grid_on_the_issue_repro_has_three_voxels() -> None:
    out = voxel_downsample(REPRO, 0.1)
    # lexicographic voxel order: x = -1e300, then 0, then 1e300
    np.testing.assert_array_equal(out, [[-1e300, 5.0, 0.01], [0.0, 0.0, 0.0], [1e300, 1e300, 0.0]])


def test_voxel_grid_near_the_float_limit_does_not_overflow() -> None:
    big = np.finfo(np.float64).max / 2  # max - min would overflow; the centroid sums too
    pts = np.array([[big, 0, 0], [big, 0, 0], [-big, 0, 0], [0.0, 0.0, 0.0]])
    np.testing.assert_array_equal(
        voxel_downsample(pts, 0.5), [[-big, 0, 0], [0.0, 0.0, 0.0], [big, 0, 0]]
    )


def test_a_far_outlier_does_not_change_the_counts_of_a_cluster() -> None:
    # a 3 x 3 x 3 lattice of 0.1 m spacing: with r = 0.1 the centre has 6 neighbours,
    # a face centre 5, an edge centre 4, a corner 3; one point at 1e200 has none
    g = np.arange(3) * 0.1
    lattice = np.stack(np.meshgrid(g, g, g, indexing="ij"), -1).reshape(-1, 3)
    pts = np.vstack([lattice, [[1e200, -1e200, 1e200]]])
    counts = _kernels.radius_neighbor_counts(pts, 0.1 + 1e-12, 99)
    middle = (np.abs(lattice - 0.1) < 1e-9).sum(1)  # axes on which the point is the middle one
    np.testing.assert_array_equal(counts[:-1], 3 + middle)
    assert counts[-1] == 0


def test_non_finite_points_have_no_neighbours() -> None:
    pts = np.array([[0.0, 0, 0], [0.0, 0, 0], [np.inf, 0, 0], [np.inf, 0, 0], [np.nan, 0, 0]])
    np.testing.assert_array_equal(_kernels.radius_neighbor_counts(pts, 0.5, 5), [1, 1, 0, 0, 0])


def test_bad_radius_and_voxel_size_are_input_errors() -> None:
    with pytest.raises(InputError, match="radius"):
        radius_outlier_filter(REPRO, 0.0, 2)
    with pytest.raises(InputError, match="voxel_size"):
        voxel_downsample(REPRO, float("nan"))


def fake_camera(fx: float, size: int = 5) -> Any:
    """Intrinsics the dataclass would refuse (fx far below 1 px): the kernel must still be safe."""
    c = (size - 1) / 2
    return SimpleNamespace(fx=fx, fy=fx, cx=c, cy=c, width=size, height=size)


def test_camera_kernel_with_a_tiny_focal_length_does_not_write_out_of_bounds() -> None:
    # column 2 = cx: x = 0; rows 0..4: y = (r - 2) * 1 m / 1e-200 = -2e200 .. 2e200
    mask = np.zeros((5, 5), bool)
    mask[:, 2] = True
    depth = np.ones((5, 5), np.float32)
    params = CameraCentroidParams(
        min_points=1,
        outlier_min_neighbors=0,
        depth_cluster=DepthClusterParams(enabled=False),
    )
    est = camera_centroid(mask, depth, fake_camera(1e-200), 0.3, params)
    assert est is not None and est.n_points == 5
    assert est.centroid[0] == 0.0 and est.centroid[2] == 1.0
    # and with the radius filter on, no point has a neighbour within 10 cm
    params = CameraCentroidParams(min_points=1, depth_cluster=DepthClusterParams(enabled=False))
    assert camera_centroid(mask, depth, fake_camera(1e-200), 0.3, params) is None


def test_lidar_pixels_outside_the_mask_image_are_ignored() -> None:
    pts = np.array([[0.0, 0, 1], [0.0, 0, 1], [0.0, 0, 1]])
    pixels = np.array([0, 10**12, -5], dtype=np.int64)
    mask = np.ones(4, np.uint8)
    n_in, sel = _kernels.lidar_mask_select(
        pts, pixels, mask, 1, False, 0.4, 0.02, 20.0, 0.05, 1, 0.3
    )
    assert n_in == 1 and sel.tolist() == [[0.0, 0.0, 1.0]]


def test_depth_cluster_with_a_huge_depth_keeps_the_near_cluster() -> None:
    # linear bins of 0.05 m: 1 m is bin 20, 1e300 m is clamped far away and pooled
    depth = np.array([1.0, 1.0, 1.0, 1e300])
    sel = _kernels.cluster_select(depth, 0.0, 0.0, 20.0, 0.05, 1, 0.3)
    assert sel.tolist() == [True, True, True, False]


# --------------------------------------------------------------------------- properties

wild = st.one_of(
    st.floats(-1e300, 1e300, allow_nan=False),
    st.floats(-1.0, 1.0),
    st.floats(-1e-300, 1e-300),
    st.sampled_from([0.0, 1e18, -1e18, 2.0**63, 1e-12]),
)


@st.composite
def clouds(draw: st.DrawFn, max_n: int = 60) -> np.ndarray:
    """Points with huge and tiny coordinates, plus near-copies so that neighbours exist."""
    base = draw(arrays(np.float64, st.tuples(st.integers(1, max_n), st.just(3)), elements=wild))
    k = draw(st.integers(0, len(base)))
    jitter = draw(arrays(np.float64, (k, 3), elements=st.floats(-0.2, 0.2)))
    return np.vstack([base, base[:k] + jitter])


@settings(max_examples=150, deadline=None)
@given(pts=clouds(), radius=st.floats(1e-3, 10.0), cap=st.integers(1, 8))
def test_radius_counts_match_brute_force_for_wild_coordinates(
    pts: np.ndarray, radius: float, cap: int
) -> None:
    expected, tie = brute_counts(pts, radius)
    if tie:
        return  # a pair exactly on the sphere: either answer is right
    got = _kernels.radius_neighbor_counts(pts, radius, cap)
    np.testing.assert_array_equal(got, np.minimum(expected, cap))


@settings(max_examples=150, deadline=None)
@given(pts=clouds(), voxel=st.floats(1e-3, 10.0))
def test_voxel_grid_matches_brute_force_for_wild_coordinates(pts: np.ndarray, voxel: float) -> None:
    expected, scale = brute_voxels(pts, voxel)
    got = voxel_downsample(pts, voxel)
    assert got.shape == expected.shape
    # a mean of up to ~100 points, summed in another order: errors of ~n ulps of the largest
    assert (np.abs(got - expected) <= 1e-12 * scale[:, None] + 1e-12).all()


@settings(max_examples=80, deadline=None)
@given(
    fx=st.one_of(st.floats(1e-300, 1e-3), st.floats(1.0, 1e6)),
    depth=arrays(np.float32, (6, 6), elements=st.floats(0.0, 30.0, width=32)),
    mask=arrays(np.bool_, (6, 6)),
    voxel=st.floats(1e-3, 0.5),
    neighbours=st.integers(0, 3),
)
def test_camera_kernel_matches_the_step_functions(
    fx: float, depth: np.ndarray, mask: np.ndarray, voxel: float, neighbours: int
) -> None:
    K = fake_camera(fx, 6)
    params = CameraCentroidParams(
        min_points=1,
        voxel_size=voxel,
        outlier_radius=0.5,
        outlier_min_neighbors=neighbours,
        depth_cluster=DepthClusterParams(enabled=False),
    )
    est = camera_centroid(mask, depth, K, 0.3, params)
    rows, cols = np.nonzero(mask & (depth >= np.float32(0.3)) & (depth <= np.float32(20.0)))
    z = depth[rows, cols].astype(np.float64)
    pts = np.stack([(cols - K.cx) * z / fx, (rows - K.cy) * z / fx, z], -1)
    if len(pts) == 0:
        assert est is None
        return
    vox = voxel_downsample(pts, voxel)
    with np.errstate(over="ignore", invalid="ignore"):
        kept = radius_outlier_filter(vox, 0.5, neighbours) if neighbours else vox
        if len(kept) == 0:
            assert est is None
            return
        assert est is not None and est.n_points == len(kept)
        np.testing.assert_allclose(est.centroid, kept.sum(0) / len(kept), rtol=1e-9, atol=1e-9)
