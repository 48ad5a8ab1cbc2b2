"""Ground returns in a lidar scan, found without a map, so that masks do not pick up the road.

A mask's lidar points include the ground in front of and under the object: on a real
64-beam scan the road fills every range bin between the sensor and a car, so a range
cluster of a car 8 m away spans 6-23 m. The ground is found once per frame over the
projected scan, with the map's up axis expressed in the camera frame:

1. heights ``h = p . up`` and horizontal coordinates on a grid of ``cell`` metres;
2. each occupied cell's lowest height ``m_c`` (its lowest return);
3. the local ground level of a cell is a low quantile (``quantile``) of the lowest heights
   of the occupied cells within ``neighbourhood`` cells of it: objects raise the lowest
   height of the cells they cover, but not of the road cells beside them, so the low
   quantile follows the road (and a gentle slope, at cell resolution);
4. a point is ground when it lies less than ``tolerance + slope * range`` above its
   cell's ground level, and that level is at least ``min_depth_below`` below the sensor
   (a level ceiling or table top seen from below is never "ground").

Everything is vectorised over the points and the cells; the grid covers the occupied cells'
bounding box, which ``max_cells`` caps (farther cells are left unclassified).
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from artmap.core.types import BoolArray, FloatArray


def _cross(a: FloatArray, b: FloatArray) -> FloatArray:
    """``np.cross`` of two 3-vectors (the same products and differences, without its
    per-call overhead)."""
    return np.array(
        [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]
    )


def horizontal_basis(up: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A right-handed orthonormal basis ``(e1, e2, up)`` with ``e1, e2`` horizontal."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = _cross(helper, u)
    e1 /= np.linalg.norm(e1)
    return e1, _cross(u, e1), u


def ground_points(
    points: FloatArray,
    up: FloatArray,
    *,
    cell: float = 1.0,
    neighbourhood: int = 2,
    quantile: float = 0.25,
    tolerance: float = 0.15,
    slope: float = 0.004,
    min_depth_below: float = 0.1,
    max_cells: int = 1_000_000,
) -> BoolArray:
    """Which of the (N, 3) points [m, sensor-centred frame] are ground returns.

    Args:
        points: (N, 3) points in a frame centred on the sensor (the camera frame).
        up: (3,) the map's up direction in that frame.
        cell: grid cell size [m].
        neighbourhood: cells on each side whose lowest returns define a cell's ground.
        quantile: which quantile of those lowest returns is the ground level (0..1).
        tolerance: points up to this far above the ground level are ground [m].
        slope: extra tolerance per metre of horizontal range (unmodelled slope, range
            noise; 0.004 = 0.4 cm per metre).
        min_depth_below: the ground level must lie this far below the sensor [m].
        max_cells: cap on the grid size (cells farther out are not classified).

    Returns:
        (N,) bool, True for ground points.
    """
    n = len(points)
    out = np.zeros(n, dtype=bool)
    if n == 0:
        return out
    e1, e2, u = horizontal_basis(up)
    P = np.asarray(points, dtype=np.float64)
    h = P @ u
    a, b = P @ e1, P @ e2  # horizontal coordinates [m]
    gx = np.floor(a / cell)
    gy = np.floor(b / cell)
    ok = np.isfinite(h) & np.isfinite(gx) & np.isfinite(gy)
    if not ok.any():
        return out
    if not ok.all():
        h, a, b, gx, gy = h[ok], a[ok], b[ok], gx[ok], gy[ok]
    x0, y0 = gx.min(), gy.min()
    nx, ny = gx.max() - x0 + 1, gy.max() - y0 + 1
    if nx * ny > max_cells:  # keep the cells nearest the sensor
        side = int(np.sqrt(max_cells)) // 2
        near = (np.abs(gx) < side) & (np.abs(gy) < side)
        ok[ok] = near
        if not near.any():
            return out
        h, a, b, gx, gy = h[near], a[near], b[near], gx[near], gy[near]
        x0, y0 = gx.min(), gy.min()
        nx, ny = gx.max() - x0 + 1, gy.max() - y0 + 1
    nx_i, ny_i = int(nx), int(ny)
    key = (gx - x0).astype(np.int64) * ny_i + (gy - y0).astype(np.int64)
    grid = _lowest_per_cell(key, h, nx_i * ny_i).reshape(nx_i, ny_i)
    level = _neighbourhood_quantile(grid, neighbourhood, quantile)
    g = level.reshape(-1)[key]
    hor = np.hypot(a, b)
    below_sensor = g <= -min_depth_below
    out[ok] = below_sensor & (h <= g + tolerance + slope * hor)
    return out


def _lowest_per_cell(key: npt.NDArray[np.int64], h: FloatArray, cells: int) -> FloatArray:
    """(cells,) the smallest ``h`` per ``key`` (``inf`` where no point falls): a sort and a
    ``minimum.reduceat`` (the same minima as ``np.minimum.at``, several times faster)."""
    lowest = np.full(cells, np.inf)
    order = np.argsort(key, kind="stable")
    k = key[order]
    starts = np.flatnonzero(np.r_[True, k[1:] != k[:-1]])
    lowest[k[starts]] = np.minimum.reduceat(h[order], starts)
    return lowest


def _neighbourhood_quantile(grid: FloatArray, k: int, q: float) -> FloatArray:
    """Per cell, the ``q`` quantile of the finite values in its (2k+1)^2 neighbourhood.

    Empty cells are ``inf`` in ``grid``; cells without any finite neighbour get ``-inf``
    (no ground level: nothing there is ground).
    """
    w = 2 * k + 1
    pad = np.full((grid.shape[0] + 2 * k, grid.shape[1] + 2 * k), np.inf)
    pad[k : k + grid.shape[0], k : k + grid.shape[1]] = grid
    windows = np.lib.stride_tricks.sliding_window_view(pad, (w, w))
    stack: npt.NDArray[np.float64] = windows.reshape(*grid.shape, w * w)  # a copy (k > 0)
    if np.may_share_memory(stack, pad):
        stack = stack.copy()
    stack.sort(axis=-1)  # inf (empty) last
    count = np.count_nonzero(stack < np.inf, axis=-1)
    idx = np.clip(np.floor(q * (count - 1)).astype(np.int64), 0, w * w - 1)
    level = np.take_along_axis(stack, idx[..., None], axis=-1)[..., 0]
    return np.where(count > 0, level, -np.inf)
