"""Compiled kernels (numba) for the steps numpy cannot vectorize well.

The voxel-grid filter (numpy would need a sort or several scattered
bincounts) and the radius-neighbour count (a spatial hash with an early exit
per point, which numpy would express as an O(N^2) distance matrix or a Python
loop). Compiled with ``cache=True`` so the JIT cost is paid once
per installation, not per run.
"""

from __future__ import annotations

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def radius_neighbor_counts(points: np.ndarray, radius: float, cap: int) -> np.ndarray:
    """Count, for each point, the *other* points within ``radius`` (capped at ``cap``).

    A uniform grid of cell size ``radius`` is built by sorting cell keys; each
    point visits its 27 neighbouring cells and stops counting at ``cap``, so the
    cost is O(N log N + N * cap) for the dense clouds we filter.

    Args:
        points: (N, 3) float64 [m].
        radius: search radius [m] (inclusive: distance <= radius counts).
        cap: stop counting at this many neighbours.

    Returns:
        (N,) int64 neighbour counts, each <= cap.
    """
    n = points.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    if n == 0 or cap <= 0:
        return counts
    inv = 1.0 / radius
    r2 = radius * radius
    mins = np.empty(3)
    for k in range(3):
        mins[k] = points[:, k].min()
    cells = np.empty((n, 3), dtype=np.int64)
    dims = np.zeros(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            c = (
                np.int64(np.floor((points[i, k] - mins[k]) * inv)) + 1
            )  # +1: room for the -1 neighbour
            cells[i, k] = c
            if c + 2 > dims[k]:
                dims[k] = c + 2
    keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    order = np.argsort(keys)
    sorted_keys = keys[order]
    for i in range(n):
        cx, cy, cz = cells[i, 0], cells[i, 1], cells[i, 2]
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        count = 0
        for dx in (0, -1, 1):  # own column first: the cap is usually reached there
            for dy in (0, -1, 1):
                # the 3 cells along z are contiguous in key space: one range search
                base = ((cx + dx) * dims[1] + (cy + dy)) * dims[2]
                lo = np.searchsorted(sorted_keys, base + cz - 1)
                hi = np.searchsorted(sorted_keys, base + cz + 2)
                for j in range(lo, hi):
                    q = order[j]
                    if q == i:
                        continue
                    ddx = points[q, 0] - px
                    ddy = points[q, 1] - py
                    ddz = points[q, 2] - pz
                    if ddx * ddx + ddy * ddy + ddz * ddz <= r2:
                        count += 1
                        if count >= cap:
                            break
                if count >= cap:
                    break
            if count >= cap:
                break
        counts[i] = count
    return counts


@njit(cache=True, nogil=True)
def voxel_centroids(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Voxel-grid filter: the mean of the points in each occupied voxel.

    Grid origin ``min(points) - voxel_size / 2`` (as PCL / Open3D). A dense
    accumulator is used when the grid is small compared to the cloud, else the
    keys are sorted.

    Args:
        points: (N, 3) float64 [m], N >= 1.

    Returns:
        (M, 3) voxel centroids in increasing voxel-key order.
    """
    n = points.shape[0]
    inv = 1.0 / voxel_size
    origin = np.empty(3)
    for k in range(3):
        origin[k] = points[:, k].min() - 0.5 * voxel_size
    idx = np.empty((n, 3), dtype=np.int64)
    dims = np.ones(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            c = np.int64(np.floor((points[i, k] - origin[k]) * inv))
            idx[i, k] = c
            if c + 1 > dims[k]:
                dims[k] = c + 1
    keys = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    n_cells = dims[0] * dims[1] * dims[2]
    if n_cells <= 8 * n + 4096:
        sums = np.zeros((n_cells, 3))
        counts = np.zeros(n_cells, dtype=np.int64)
        for i in range(n):
            key = keys[i]
            counts[key] += 1
            for k in range(3):
                sums[key, k] += points[i, k]
        m = 0
        for c in range(n_cells):
            if counts[c] > 0:
                m += 1
        out = np.empty((m, 3))
        j = 0
        for c in range(n_cells):
            if counts[c] > 0:
                for k in range(3):
                    out[j, k] = sums[c, k] / counts[c]
                j += 1
        return out
    order = np.argsort(keys)
    m = 1
    for i in range(1, n):
        if keys[order[i]] != keys[order[i - 1]]:
            m += 1
    out = np.zeros((m, 3))
    j = 0
    cnt = 0
    for i in range(n):
        q = order[i]
        if i > 0 and keys[q] != keys[order[i - 1]]:
            for k in range(3):
                out[j, k] /= cnt
            j += 1
            cnt = 0
        for k in range(3):
            out[j, k] += points[q, k]
        cnt += 1
    for k in range(3):
        out[j, k] /= cnt
    return out
