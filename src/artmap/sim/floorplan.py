"""A world's floor plan as an occupancy map: walls and obstacles occupied, the floor free.

What a SLAM map of the world would show under the artifacts: written by ``artmap demo`` /
``artmap simulate`` as ``occupancy.yaml`` + ``occupancy.pgm`` for ``artmap ui --map``.
Only the world spec is needed (no ray casting). The mapped objects themselves are left out:
they are what the artifacts map shows. Open obstacles (racks, tables) are occupied over their
whole footprint, though the sensors see under and through them: the robot cannot drive
there, which is what a navigation map of the site shows (``docs/simulator.md``).
"""

from __future__ import annotations

import math

import numpy as np

from artmap.core.occupancy import FREE, OCCUPIED, UNKNOWN, OccupancyMap, rasterize_rects
from artmap.sim.errors import SimulationError
from artmap.sim.rects import obstacle_rect, wall_rect
from artmap.sim.world_spec import WorldSpec

#: cell size of the written map [m] (map_server's usual 5 cm)
DEFAULT_RESOLUTION = 0.05
#: unknown border around the floor and the walls [m]
DEFAULT_MARGIN = 0.25


def world_occupancy(
    spec: WorldSpec,
    resolution: float = DEFAULT_RESOLUTION,
    margin: float = DEFAULT_MARGIN,
) -> OccupancyMap:
    """Rasterise ``spec``: walls and obstacles occupied, the floor free, the rest unknown.

    The grid covers the floor and every wall and obstacle plus ``margin``; its origin is
    snapped down to a multiple of ``resolution``, so cell edges fall on round coordinates.
    A cell is free when its centre is on the floor (closed bounds), and occupied when a
    wall or obstacle footprint overlaps it with a positive area (so walls stay closed).

    Raises:
        SimulationError: for a resolution that is not > 0 or a negative margin.
    """
    if not (math.isfinite(resolution) and resolution > 0):
        raise SimulationError(f"occupancy resolution: must be > 0 m, got {resolution}")
    if not (math.isfinite(margin) and margin >= 0):
        raise SimulationError(f"occupancy margin: must be >= 0 m, got {margin}")
    rects = [wall_rect(w) for w in spec.walls] + [obstacle_rect(o) for o in spec.obstacles]
    pts = np.array([spec.floor.min, spec.floor.max, *(p for r in rects for p in r.corners())])
    lo = np.round(np.floor((pts.min(axis=0) - margin) / resolution + 1e-9) * resolution, 9)
    hi = pts.max(axis=0) + margin
    w, h = (int(v) for v in np.ceil((hi - lo) / resolution - 1e-9))
    cx = lo[0] + (np.arange(w) + 0.5) * resolution
    cy = lo[1] + (np.arange(h) + 0.5) * resolution
    (x0, y0), (x1, y1) = spec.floor.min, spec.floor.max
    on_floor = ((cy >= y0) & (cy <= y1))[:, None] & ((cx >= x0) & (cx <= x1))[None, :]
    cells = np.where(on_floor, np.int8(FREE), np.int8(UNKNOWN))
    table = np.array([(r.cx, r.cy, r.hx, r.hy, r.yaw) for r in rects]).reshape(-1, 5)
    cells[rasterize_rects((h, w), resolution, (float(lo[0]), float(lo[1])), table)] = OCCUPIED
    return OccupancyMap(cells, resolution, (float(lo[0]), float(lo[1]), 0.0))
