"""The camera kernel's work buffers and voxel grid: bounded buffers, dense and hashed grids."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from artmap.core import estimation
from artmap.core.estimation import camera_centroid
from artmap.core.params import CameraCentroidParams, DepthClusterParams
from artmap.core.types import CameraIntrinsics

K = CameraIntrinsics(500.0, 500.0, 319.5, 239.5, 640, 480)


def bleeding_scene(seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
    """A plate at 2 m, a wall 3 m behind it, noisy depth; the plate's mask bled by 3 px."""
    rng = np.random.default_rng(seed)
    depth = np.full(K.shape, 5.0)
    depth[150:350, 200:300] = 2.0
    depth = (depth + rng.normal(0.0, 1.0, depth.shape) * 0.005 * depth**2).astype(np.float32)
    mask = np.zeros(K.shape, bool)
    mask[150:350, 200:300] = True
    return depth, ndimage.binary_dilation(mask, iterations=3)


def reference(
    mask: np.ndarray, depth: np.ndarray, p: CameraCentroidParams
) -> tuple[np.ndarray, int]:
    """The same steps in numpy (no depth-cluster step): voxel centroids, brute-force radius filter."""
    rows, cols = np.nonzero(mask)
    z = depth[rows, cols].astype(np.float64)
    ok = (z >= np.float32(0.3)) & (z <= np.float32(p.max_range))
    z, u, v = z[ok], cols[ok], rows[ok]
    pts = np.stack([(u - K.cx) * z / K.fx, (v - K.cy) * z / K.fy, z], axis=1)
    origin = pts.min(axis=0) - p.voxel_size / 2
    cells = np.floor((pts - origin) * (1.0 / p.voxel_size))
    _, inv = np.unique(cells, axis=0, return_inverse=True)
    inv = inv.reshape(-1)
    cnt = np.bincount(inv)
    cent = np.stack([np.bincount(inv, pts[:, k]) for k in range(3)], axis=1) / cnt[:, None]
    d2 = ((cent[:, None, :] - cent[None, :, :]) ** 2).sum(-1)
    keep = (d2 <= p.outlier_radius**2).sum(1) - 1 >= p.outlier_min_neighbors
    return cent[keep].mean(axis=0), int(keep.sum())


def paper_params(voxel: float, neighbours: int) -> CameraCentroidParams:
    """Voxel grid + radius filter only (no depth-cluster step), radius >= 10 cm."""
    return CameraCentroidParams(
        voxel_size=voxel,
        outlier_radius=max(0.10, 2 * voxel),
        outlier_min_neighbors=neighbours,
        depth_cluster=DepthClusterParams(enabled=False),
    )


def check(mask: np.ndarray, depth: np.ndarray, p: CameraCentroidParams) -> int:
    """camera_centroid equals the numpy reference; returns the surviving voxel count."""
    est = camera_centroid(mask, depth, K, 0.3, p)
    assert est is not None
    centroid, n = reference(mask, depth, p)
    assert est.n_points == n
    np.testing.assert_allclose(est.centroid, centroid, atol=1e-9)
    return n


@pytest.mark.parametrize("voxel", [0.03, 0.005])  # a dense grid, and one too large for it (hashed)
def test_bleeding_mask_matches_numpy_reference(voxel: float) -> None:
    depth, mask = bleeding_scene()
    check(mask, depth, paper_params(voxel, 8))


def test_work_buffers_are_bounded(monkeypatch: pytest.MonkeyPatch) -> None:
    depth, mask = bleeding_scene(1)
    p = CameraCentroidParams()
    expected = camera_centroid(mask, depth, K, 0.3, p)
    assert expected is not None
    work = estimation._Work()
    monkeypatch.setattr(estimation, "_WORK", work)
    monkeypatch.setattr(estimation, "_WORK_MAX_PIXELS", 1000)  # the mask has ~22k pixels
    got = camera_centroid(mask, depth, K, 0.3, p)
    assert got is not None
    assert work.n == 0 and len(work.wsf) == 0  # a temporary allocation, nothing kept
    np.testing.assert_allclose(got.centroid, expected.centroid, atol=1e-12)
    assert got.n_points == expected.n_points
    small = np.zeros_like(mask)
    small[200:220, 240:260] = True  # 400 pixels: kept buffers, at most the cap
    assert camera_centroid(small, depth, K, 0.3, p) is not None
    assert 0 < work.n <= 1000


def test_parameter_record_is_cached_and_read_only() -> None:
    p = CameraCentroidParams()
    a, lut_a = estimation._camera_record(p, K, 0.3, "float32")
    b, lut_b = estimation._camera_record(CameraCentroidParams(), K, 0.3, "float32")
    assert a is b and lut_a is lut_b
    assert not a.flags.writeable
    assert a[estimation._kernels.P_Z_MIN] == float(np.float32(0.3))


@pytest.mark.parametrize(("voxel", "spread"), [(0.001, 2.0), (0.0041, 0.0)])
def test_more_voxels_than_the_buffers_hold(voxel: float, spread: float) -> None:
    """A point a voxel (far, noisy depth): past the buffers' voxel count, the sorted path.

    (0.0041, 0.0): a flat plate, a pixel a voxel: a grid small enough to index directly,
    still more voxels than buffered.
    """
    rng = np.random.default_rng(3)
    depth = (2.0 + rng.uniform(0.0, spread, K.shape)).astype(np.float32)
    mask = np.zeros(K.shape, bool)
    mask[100:160, 100:160] = True  # 3600 px: buffers for 2048 voxels
    assert check(mask, depth, paper_params(voxel, 2)) > 2048
    # the table is left all -1: the next call is right too
    depth2, mask2 = bleeding_scene(2)
    check(mask2, depth2, paper_params(0.03, 8))


def test_mask_count_and_span() -> None:
    """count_set: the nonzero bytes (any value) and a word-aligned span holding them."""
    mask = np.zeros(100, np.uint8)  # 12 whole words, then 4 bytes past them
    mask[[13, 40, 41, 99]] = [1, 255, 7, 2]
    n, lo, hi = estimation._kernels.count_set(*estimation._flat_mask(mask))
    assert (n, lo, hi) == (4, 8, 100)  # words 1..5, and the byte past the last word
    mask[99] = 0
    assert estimation._kernels.count_set(*estimation._flat_mask(mask)) == (3, 8, 48)
    assert estimation._kernels.count_set(*estimation._flat_mask(np.zeros(64, bool))) == (0, 0, 0)


@pytest.mark.parametrize("length", [7, 512, 513, 4099, 640 * 480])
@pytest.mark.parametrize("density", [0.0, 0.0005, 0.3, 1.0])
def test_mask_count_and_span_match_numpy(length: int, density: float) -> None:
    """count_set over blocks of 64 words: the count and a word-aligned span holding every
    set byte, for lengths around the block and word sizes and sparse to full masks."""
    rng = np.random.default_rng(length)
    mask = (rng.random(length) < density).astype(np.uint8) * rng.integers(1, 256, length).astype(
        np.uint8
    )
    n, lo, hi = estimation._kernels.count_set(*estimation._flat_mask(mask))
    set_ = np.flatnonzero(mask)
    assert n == len(set_)
    if n == 0:
        assert (lo, hi) == (0, 0)
    else:
        assert lo % 8 == 0 and lo <= set_[0] < lo + 8 and set_[-1] < hi <= length
        assert hi == length or hi - 8 <= set_[-1]
