"""The static map: lidar returns on the occupancy map's walls are background."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.core.estimation import LidarProjection, lidar_centroid
from artmap.core.occupancy import OccupancyMap
from artmap.core.params import LidarCentroidParams
from artmap.core.static_map import NoStaticMap, StaticMap, dilate
from artmap.errors import InputError

#: camera 1 m above the map origin looking along map +x (optical z forward, y down)
T_MAP_CAMERA = np.array(
    [[0.0, 0.0, 1.0, 0.0], [-1.0, 0.0, 0.0, 0.0], [0.0, -1.0, 0.0, 1.0], [0.0, 0.0, 0.0, 1.0]]
)


def wall_grid(x0: float = 4.0, resolution: float = 0.05) -> OccupancyMap:
    """A 10 x 6 m free grid, origin (-1, -3), with a wall of one cell at x in [x0, x0 + res)."""
    cells = np.zeros((120, 200), dtype=np.int8)
    cells[:, round((x0 + 1.0) / resolution)] = 100
    return OccupancyMap(cells, resolution, (-1.0, -3.0, 0.0))


def test_dilate_grows_by_a_disc() -> None:
    cells = np.zeros((7, 7), dtype=bool)
    cells[3, 3] = True
    grown = dilate(cells, 2)
    # the disc of radius 2: 13 cells (1 + 4 + 4 + 4), not the 5 x 5 square's corners
    assert grown.sum() == 13
    assert grown[1, 3] and grown[3, 5] and grown[2, 2] and not grown[1, 1]
    assert (dilate(cells, 0) == cells).all()


def test_contains_by_hand() -> None:
    # 10 x 10 cells of 0.1 m, origin (0, 0); the wall column 5 (x in [0.5, 0.6)),
    # margin 0.15 m -> 2 cells: columns 3..7 are on the map
    cells = np.zeros((10, 10), dtype=np.int8)
    cells[:, 5] = 100
    sm = StaticMap.from_occupancy(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)), margin=0.15)
    x = np.array([0.25, 0.35, 0.55, 0.79, 0.85, 1.5, -0.1])
    pts = np.stack([x, np.full_like(x, 0.5), np.zeros_like(x)], axis=1)
    assert sm.contains(pts).tolist() == [False, True, True, True, False, False, False]
    # a cell of 50 % occupancy is below map_server's 65 % threshold
    cells[:, 5] = 50
    assert (
        not StaticMap.from_occupancy(OccupancyMap(cells, 0.1, (0.0, 0.0, 0.0)), 0.0)
        .contains(pts)
        .any()
    )


def test_contains_with_a_rotated_origin() -> None:
    # yaw 90 deg: the grid's columns run along map +y, its rows along map -x
    cells = np.zeros((10, 10), dtype=np.int8)
    cells[2, 5] = 100  # u = 0.5..0.6 (map y), v = 0.2..0.3 (map -x)
    sm = StaticMap.from_occupancy(OccupancyMap(cells, 0.1, (0.0, 0.0, math.pi / 2)), 0.0)
    assert sm.contains(np.array([[-0.25, 0.55, 3.0], [0.25, 0.55, 0.0]])).tolist() == [True, False]


def test_negative_margin_is_one_clear_error() -> None:
    with pytest.raises(InputError, match="margin"):
        StaticMap.from_occupancy(wall_grid(), margin=-0.1)


def scene(object_points: int = 10, wall_points: int = 30) -> LidarProjection:
    """One mask's returns: an object 3 m ahead and the wall 4 m ahead (camera frame)."""
    rng = np.random.default_rng(0)
    obj = np.column_stack(
        [rng.uniform(-0.2, 0.2, object_points), rng.uniform(-0.3, 0.3, object_points),
         np.full(object_points, 3.0)]
    )  # fmt: skip
    wall = np.column_stack(
        [rng.uniform(-0.4, 0.4, wall_points), rng.uniform(-0.3, 0.3, wall_points),
         np.full(wall_points, 4.02)]
    )  # fmt: skip
    pts = np.vstack([obj, wall])
    return LidarProjection(pts, np.arange(len(pts), dtype=np.int64))


def centroid_z(projection: LidarProjection, marked: LidarProjection) -> float:
    mask = np.ones((1, len(projection)), dtype=bool)
    est = lidar_centroid(marked.without_ground(), mask, LidarCentroidParams(), projection)
    assert est is not None
    return float(est.centroid[2])


def test_the_wall_behind_no_longer_takes_the_lidar_centroid() -> None:
    proj = scene()
    # without a map the wall (30 returns) dominates the object (10): the centroid is the wall
    assert centroid_z(proj, NoStaticMap().mark(proj, T_MAP_CAMERA)) == pytest.approx(4.02)
    marked = StaticMap.from_occupancy(wall_grid(), margin=0.15).mark(proj, T_MAP_CAMERA)
    assert marked.ground is not None and marked.ground.sum() == 30
    assert centroid_z(proj, marked) == pytest.approx(3.0)


def test_an_object_that_is_itself_in_the_map_keeps_its_points() -> None:
    # the "wall" cell is where the object stands (a SLAM map made with it in place):
    # every return is on the map, so the ground fallback uses them all, as without a map
    proj = scene(object_points=10, wall_points=0)
    marked = StaticMap.from_occupancy(wall_grid(x0=3.0), margin=0.15).mark(proj, T_MAP_CAMERA)
    assert marked.ground is not None and marked.ground.all()
    assert centroid_z(proj, marked) == pytest.approx(3.0)


def test_marks_join_the_ground_returns_and_nothing_on_the_map_changes_nothing() -> None:
    proj = scene()
    ground = np.zeros(len(proj), dtype=bool)
    ground[:3] = True
    with_ground = LidarProjection(proj.points_camera, proj.pixels, ground)
    marked = StaticMap.from_occupancy(wall_grid(), 0.15).mark(with_ground, T_MAP_CAMERA)
    assert marked.ground is not None and marked.ground.sum() == 33
    far = StaticMap.from_occupancy(wall_grid(x0=8.0), 0.15)
    assert far.mark(proj, T_MAP_CAMERA) is proj
