"""Lidar returns on the map the robot is localized in: walls and fixed furniture.

The paper's robot drives through a map it is localized in (Section III). A mask that
bleeds past an object, or a far object only a few rings cross, holds returns from the wall
behind it; the nearest dominant range cluster then keeps the wall whenever the wall has
more returns than the object, and the lidar centroid lands in the wall (issue 12, item 3).
Those returns lie on occupied cells of the occupancy map, so they are known background
before any clustering, like the ground (:mod:`artmap.core.ground`).

:class:`StaticMap` holds the occupied cells of an ``nav_msgs/OccupancyGrid``-like
:class:`~artmap.core.occupancy.OccupancyMap` dilated by a margin (localization error, the
wall's range noise, the cell size), and marks the returns that fall on them. Marked returns
join the ground returns: a mask that keeps fewer than ``lidar.min_points`` points without
them uses all its points (the ground fallback), so an artifact that is itself in the map
(a SLAM map built with the chairs in place) still gets the lidar centroid of the paper.
:class:`NoStaticMap` is the do-nothing implementation used when no map is known.

Numpy only; the map itself is read by the adapters (recording, ROS node, simulator).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Protocol

import numpy as np
import numpy.typing as npt

from artmap.core.occupancy import OccupancyMap
from artmap.errors import InputError

if TYPE_CHECKING:
    from artmap.core.estimation import LidarProjection

BoolArray = npt.NDArray[np.bool_]
FloatArray = npt.NDArray[np.float64]


class Background(Protocol):
    """Marks the lidar returns that are known background (the map's walls)."""

    def mark(self, projection: LidarProjection, T_map_camera: FloatArray) -> LidarProjection:
        """``projection`` with its background returns added to its ``ground`` mask."""
        ...


class NoStaticMap:
    """No map known: nothing is marked (the paper's pipeline)."""

    def mark(self, projection: LidarProjection, T_map_camera: FloatArray) -> LidarProjection:
        return projection


def dilate(cells: BoolArray, radius_cells: int) -> BoolArray:
    """``cells`` (H, W) grown by a disc of ``radius_cells`` cells (binary dilation)."""
    out = cells.copy()
    h, w = cells.shape
    r = int(radius_cells)
    for di in range(-r, r + 1):
        for dj in range(-r, r + 1):
            if (di, dj) == (0, 0) or di * di + dj * dj > r * r:
                continue
            src = cells[max(-di, 0) : h - max(di, 0), max(-dj, 0) : w - max(dj, 0)]
            out[max(di, 0) : h - max(-di, 0), max(dj, 0) : w - max(-dj, 0)] |= src
    return out


@dataclass(frozen=True, slots=True)
class StaticMap:
    """The occupied cells of the map, grown by ``margin``, in the map's x-y plane.

    Attributes:
        occupied: (H, W) bool, row 0 = lowest y (the OccupancyGrid layout), dilated.
        resolution: cell size [m].
        origin: ``(x, y, yaw)`` of cell (0, 0)'s lower-left corner in the map frame.
        margin: how far beyond an occupied cell a return still counts as on it [m].
    """

    occupied: BoolArray
    resolution: float
    origin: tuple[float, float, float]
    margin: float

    @classmethod
    def from_occupancy(
        cls, grid: OccupancyMap, margin: float = 0.15, occupied_threshold: int = 65
    ) -> StaticMap:
        """Cells of occupancy >= ``occupied_threshold`` [%] (map_server's 0.65), dilated by
        ``margin`` [m] rounded up to whole cells."""
        if not (math.isfinite(margin) and margin >= 0):
            raise InputError(f"static map margin: must be >= 0 m, got {margin}")
        occupied = grid.cells >= occupied_threshold
        r = math.ceil(margin / grid.resolution - 1e-9) if margin > 0 else 0
        return cls(dilate(occupied, r), float(grid.resolution), grid.origin, float(margin))

    def contains(self, points_map: FloatArray) -> BoolArray:
        """(M,) which map-frame points (M, 3) [m] lie over an occupied (dilated) cell.

        Points outside the grid are not on it."""
        p = np.asarray(points_map, dtype=np.float64).reshape(-1, 3)
        x0, y0, yaw = self.origin
        c, s = math.cos(yaw), math.sin(yaw)
        dx, dy = p[:, 0] - x0, p[:, 1] - y0
        col = np.floor((c * dx + s * dy) / self.resolution)
        row = np.floor((-s * dx + c * dy) / self.resolution)
        h, w = self.occupied.shape
        inside = (col >= 0) & (col < w) & (row >= 0) & (row < h)
        out = np.zeros(len(p), dtype=bool)
        out[inside] = self.occupied[row[inside].astype(np.int64), col[inside].astype(np.int64)]
        return out

    def mark(self, projection: LidarProjection, T_map_camera: FloatArray) -> LidarProjection:
        """``projection`` (camera-frame returns) with the returns on the map added to its
        ``ground`` mask, so :meth:`LidarProjection.without_ground` drops both."""
        if len(projection) == 0:
            return projection
        T = np.asarray(T_map_camera, dtype=np.float64)
        on_map = self.contains(projection.points_camera @ T[:3, :3].T + T[:3, 3])
        if not on_map.any():
            return projection
        ground = on_map if projection.ground is None else projection.ground | on_map
        return replace(projection, ground=ground)
