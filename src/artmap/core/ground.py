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


def horizontal_basis(up: FloatArray) -> tuple[FloatArray, FloatArray, FloatArray]:
    """A right-handed orthonormal basis ``(e1, e2, up)`` with ``e1, e2`` horizontal."""
    u = np.asarray(up, dtype=np.float64)
    u = u / np.linalg.norm(u)
    helper = np.array([1.0, 0.0, 0.0]) if abs(u[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    e1 = np.cross(helper, u)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1), u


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
    gx = np.floor(P @ e1 / cell)
    gy = np.floor(P @ e2 / cell)
    ok = np.isfinite(h) & np.isfinite(gx) & np.isfinite(gy)
    if not ok.any():
        return out
    x0, y0 = gx[ok].min(), gy[ok].min()
    nx, ny = gx[ok].max() - x0 + 1, gy[ok].max() - y0 + 1
    if nx * ny > max_cells:  # keep the cells nearest the sensor
        side = int(np.sqrt(max_cells)) // 2
        ok &= (np.abs(gx) < side) & (np.abs(gy) < side)
        if not ok.any():
            return out
        x0, y0 = gx[ok].min(), gy[ok].min()
        nx, ny = gx[ok].max() - x0 + 1, gy[ok].max() - y0 + 1
    nx_i, ny_i = int(nx), int(ny)
    ix = (gx[ok] - x0).astype(np.int64)
    iy = (gy[ok] - y0).astype(np.int64)
    key = ix * ny_i + iy
    lowest = np.full(nx_i * ny_i, np.inf)
    np.minimum.at(lowest, key, h[ok])
    grid = lowest.reshape(nx_i, ny_i)
    level = _neighbourhood_quantile(grid, neighbourhood, quantile)
    g = level.reshape(-1)[key]
    hor = np.hypot(P[ok] @ e1, P[ok] @ e2)
    below_sensor = g <= -min_depth_below
    out[np.flatnonzero(ok)] = below_sensor & (h[ok] <= g + tolerance + slope * hor)
    return out


def _neighbourhood_quantile(grid: FloatArray, k: int, q: float) -> FloatArray:
    """Per cell, the ``q`` quantile of the finite values in its (2k+1)^2 neighbourhood.

    Empty cells are ``inf`` in ``grid``; cells without any finite neighbour get ``-inf``
    (no ground level: nothing there is ground).
    """
    nx, ny = grid.shape
    pad = np.pad(grid, k, constant_values=np.inf)
    stack: npt.NDArray[np.float64] = np.stack(
        [pad[i : i + nx, j : j + ny] for i in range(2 * k + 1) for j in range(2 * k + 1)]
    )
    stack.sort(axis=0)  # inf (empty) last
    count = np.isfinite(stack).sum(axis=0)
    idx = np.clip(np.floor(q * (count - 1)).astype(np.int64), 0, stack.shape[0] - 1)
    level = np.take_along_axis(stack, idx[None], axis=0)[0]
    return np.where(count > 0, level, -np.inf)
