"""2-D occupancy grids: the type, rasterising oriented rectangles, the map_server image.

:class:`OccupancyMap` holds cells the way ``nav_msgs/OccupancyGrid`` does: row 0 is the
lowest y, column 0 the lowest x, values -1 (unknown) or 0..100 (occupancy [%]). The
``origin`` is the map-frame pose ``(x, y, yaw)`` of the lower-left corner of cell (0, 0),
as in the message and in a map_server YAML. :meth:`OccupancyMap.image` gives the pixels
``map_saver`` writes to the PGM (top row first: free 254, occupied 0, unknown 205).
Numpy only, no I/O (the files are written by :mod:`artmap.io.occupancy_map`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from artmap.errors import InputError

UNKNOWN, FREE, OCCUPIED = -1, 0, 100
#: map_saver's PGM values and its YAML thresholds (negate 0: occupancy p = (255 - pixel) / 255).
PIXEL_FREE, PIXEL_OCCUPIED, PIXEL_UNKNOWN = 254, 0, 205
OCCUPIED_THRESH, FREE_THRESH = 0.65, 0.196


@dataclass(frozen=True, slots=True)
class OccupancyMap:
    """An occupancy grid in the map frame (``nav_msgs/OccupancyGrid`` layout).

    Attributes:
        cells: (H, W) int8; row 0 = lowest y; -1 unknown, 0..100 occupancy [%].
        resolution: cell size [m].
        origin: ``(x, y, yaw)`` [m, m, rad]: the pose of cell (0, 0)'s lower-left corner.
        frame_id: the frame the origin is given in.
    """

    cells: npt.NDArray[np.int8]
    resolution: float
    origin: tuple[float, float, float]
    frame_id: str = "map"

    def __post_init__(self) -> None:
        cells = self.cells
        if not isinstance(cells, np.ndarray) or cells.dtype != np.int8 or cells.ndim != 2:
            raise InputError("occupancy cells: expected an (H, W) int8 array")
        if cells.size == 0:
            raise InputError(f"occupancy cells: empty grid of shape {cells.shape}")
        if ((cells < UNKNOWN) | (cells > OCCUPIED)).any():
            raise InputError("occupancy cells: values must be -1 (unknown) or 0..100")
        if not (math.isfinite(self.resolution) and self.resolution > 0):
            raise InputError(f"occupancy resolution: must be > 0 m, got {self.resolution}")
        if len(self.origin) != 3 or not all(math.isfinite(v) for v in self.origin):
            raise InputError(f"occupancy origin: expected finite (x, y, yaw), got {self.origin}")

    @property
    def height(self) -> int:
        return int(self.cells.shape[0])

    @property
    def width(self) -> int:
        return int(self.cells.shape[1])

    def image(
        self, occupied_thresh: float = OCCUPIED_THRESH, free_thresh: float = FREE_THRESH
    ) -> npt.NDArray[np.uint8]:
        """The map_saver trinary image, top row (highest y) first.

        A cell of occupancy ``c`` [%] is occupied (0) when ``c >= 100 * occupied_thresh``,
        free (254) when ``0 <= c <= 100 * free_thresh``, else unknown (205); -1 is unknown.
        """
        c = self.cells[::-1]
        out = np.full(c.shape, PIXEL_UNKNOWN, dtype=np.uint8)
        out[(c >= 0) & (c <= 100.0 * free_thresh)] = PIXEL_FREE
        out[c >= 100.0 * occupied_thresh] = PIXEL_OCCUPIED
        return out


def rasterize_rects(
    shape: tuple[int, int],
    resolution: float,
    origin: tuple[float, float],
    rects: npt.ArrayLike,
) -> npt.NDArray[np.bool_]:
    """Cells that oriented rectangles cover with a positive area (conservative rasterising).

    A thin wall never falls between cell centres: every cell it overlaps is marked, so the
    walls of a grid stay closed at any resolution. Separating-axis test of each cell square
    against each rectangle, vectorised over the cells of the rectangle's bounding box.

    Args:
        shape: ``(H, W)`` of the grid; row 0 is the lowest y.
        resolution: cell size [m].
        origin: ``(x, y)`` of cell (0, 0)'s lower-left corner [m] (an axis-aligned grid).
        rects: (N, 5) rows ``cx, cy, hx, hy, yaw``: centre [m], half extents [m] along the
            rectangle's own axes, yaw [rad].

    Returns:
        (H, W) bool, True where a rectangle overlaps the cell.
    """
    h, w = shape
    out = np.zeros((h, w), dtype=bool)
    r = np.asarray(rects, dtype=np.float64).reshape(-1, 5)
    half = 0.5 * resolution
    eps = 1e-9 * resolution
    for cx, cy, hx, hy, yaw in r:
        c, s = math.cos(yaw), math.sin(yaw)
        ex = hx * abs(c) + hy * abs(s)  # half extents of the rectangle's bounding box
        ey = hx * abs(s) + hy * abs(c)
        j0 = max(math.floor((cx - ex - origin[0]) / resolution), 0)
        j1 = min(math.ceil((cx + ex - origin[0]) / resolution), w)
        i0 = max(math.floor((cy - ey - origin[1]) / resolution), 0)
        i1 = min(math.ceil((cy + ey - origin[1]) / resolution), h)
        if j0 >= j1 or i0 >= i1:
            continue
        dx = (origin[0] + (np.arange(j0, j1) + 0.5) * resolution - cx)[None, :]
        dy = (origin[1] + (np.arange(i0, i1) + 0.5) * resolution - cy)[:, None]
        cell = half * (abs(c) + abs(s))  # a cell's half extent along either rectangle axis
        hit = (
            (np.abs(dx) < half + ex - eps)
            & (np.abs(dy) < half + ey - eps)
            & (np.abs(dx * c + dy * s) < hx + cell - eps)
            & (np.abs(-dx * s + dy * c) < hy + cell - eps)
        )
        out[i0:i1, j0:j1] |= hit
    return out
