"""Occupancy grids: conservative rasterising of oriented rectangles, the map_saver image."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.core.occupancy import OccupancyMap, rasterize_rects
from artmap.errors import InputError


def cells(mask: np.ndarray) -> set[tuple[int, int]]:
    """(row, col) of the True cells."""
    return {(int(i), int(j)) for i, j in zip(*np.nonzero(mask), strict=True)}


def test_axis_aligned_rect_marks_the_cells_it_covers_not_those_it_touches() -> None:
    # x 0.2..0.8, y 0.2..0.3 on 0.1 m cells from (0, 0): cols 2..7 of row 2; cols 1 and 8 and
    # rows 1 and 3 only touch its edges
    out = rasterize_rects((10, 10), 0.1, (0.0, 0.0), [(0.5, 0.25, 0.3, 0.05, 0.0)])
    assert cells(out) == {(2, j) for j in range(2, 8)}


def test_a_wall_thinner_than_a_cell_is_not_lost() -> None:
    # x 0.51..0.53 lies inside column 5 (0.5..0.6) without covering its centre 0.55
    out = rasterize_rects((10, 10), 0.1, (0.0, 0.0), [(0.52, 0.5, 0.01, 0.3, 0.0)])
    assert cells(out) == {(i, 5) for i in range(2, 8)}


def test_rotated_rect_skips_the_corners_of_its_bounding_box() -> None:
    # a 0.2 m square turned 45 deg about the cell corner (0.5, 0.5): a diamond reaching
    # 0.1414 m along x and y. Its bounding box spans cols/rows 3..6 (16 cells); the four
    # corner cells such as [0.3, 0.4]^2 are 0.2 m (L1) from the centre, outside the diamond.
    out = rasterize_rects((10, 10), 0.1, (0.0, 0.0), [(0.5, 0.5, 0.1, 0.1, math.pi / 4)])
    block = {(i, j) for i in range(3, 7) for j in range(3, 7)}
    assert cells(out) == block - {(3, 3), (3, 6), (6, 3), (6, 6)}


def test_rects_are_clipped_to_the_grid_and_the_origin_shifts_them() -> None:
    # x -0.5..0.15 from origin (-0.2, 0): cols 0..3 (cell 3 is -0.2+0.3 = 0.1..0.2)
    out = rasterize_rects((2, 5), 0.1, (-0.2, 0.0), [(-0.175, 0.05, 0.325, 0.04, 0.0)])
    assert cells(out) == {(0, j) for j in range(4)}
    assert not rasterize_rects((2, 5), 0.1, (0.0, 0.0), [(5.0, 5.0, 0.1, 0.1, 0.0)]).any()
    assert not rasterize_rects((2, 5), 0.1, (0.0, 0.0), np.zeros((0, 5))).any()


def test_image_is_map_savers_trinary_top_row_first() -> None:
    grid = OccupancyMap(
        np.array([[0, 100, -1, 19], [20, 64, 65, 50]], dtype=np.int8), 0.05, (0.0, 0.0, 0.0)
    )
    # row 0 (lowest y) is the image's bottom row; free <= 19.6 %, occupied >= 65 %
    assert grid.image().tolist() == [[205, 205, 0, 205], [254, 0, 205, 254]]
    assert (grid.width, grid.height) == (4, 2)


@pytest.mark.parametrize(
    ("cells_", "resolution", "origin", "message"),
    [
        (np.zeros((2, 2), dtype=np.int16), 0.05, (0.0, 0.0, 0.0), "int8"),
        (np.zeros((0, 2), dtype=np.int8), 0.05, (0.0, 0.0, 0.0), "empty"),
        (np.full((2, 2), 101, dtype=np.int8), 0.05, (0.0, 0.0, 0.0), "0..100"),
        (np.zeros((2, 2), dtype=np.int8), 0.0, (0.0, 0.0, 0.0), "resolution"),
        (np.zeros((2, 2), dtype=np.int8), 0.05, (0.0, math.nan, 0.0), "origin"),
    ],
)
def test_invalid_grids_are_rejected(cells_, resolution, origin, message) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(InputError, match=message):
        OccupancyMap(cells_, resolution, origin)
