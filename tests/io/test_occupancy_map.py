"""A world's floor plan written as a map_server map and read back by artmap's own reader.

Only the world spec is needed: no ray caster, so these run without the simulator's extras.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import yaml
from scipy import ndimage

from artmap.core.occupancy import FREE, OCCUPIED, UNKNOWN
from artmap.io.occupancy_map import save_occupancy
from artmap.sim.floorplan import world_occupancy
from artmap.sim.world_spec import load_world, world_from_dict

Image = pytest.importorskip("PIL.Image")

#: floor 2 m x 1 m; a 0.1 m wall along y = 0 (its rectangle: x -0.05..2.05, y -0.05..0.05);
#: a 0.2 m x 0.2 m obstacle at (1.5, 0.5) (x 1.4..1.6, y 0.4..0.6)
SMALL = {
    "name": "small",
    "floor": {"min": [0, 0], "max": [2, 1]},
    "walls": [{"from": [0, 0], "to": [2, 0], "thickness": 0.1}],
    "obstacles": [{"position": [1.5, 0.5], "size": [0.2, 0.2, 1.0]}],
    "path": {"waypoints": [[0.3, 0.6], [0.9, 0.6]]},
}


def test_tiny_world_rasterises_to_hand_computed_cells() -> None:
    grid = world_occupancy(world_from_dict(SMALL), resolution=0.1, margin=0.2)
    # extent: (-0.05, -0.05) - 0.2 snapped down to (-0.3, -0.3); (2.05, 1.0) + 0.2 -> 26 x 15
    assert grid.origin == (-0.3, -0.3, 0.0)
    assert grid.cells.shape == (15, 26)
    # cell (i, j) spans x -0.3 + 0.1 j .. -0.2 + 0.1 j, y -0.3 + 0.1 i .. -0.2 + 0.1 i
    wall = {(i, j) for i in (2, 3) for j in range(2, 24)}
    obstacle = {(i, j) for i in (7, 8) for j in (17, 18)}
    occupied = {(int(i), int(j)) for i, j in zip(*np.nonzero(grid.cells == OCCUPIED), strict=True)}
    assert occupied == wall | obstacle
    # free: centres on the floor (cols 3..22, rows 3..12: 200 cells) less the 24 occupied there
    free = grid.cells == FREE
    assert free.sum() == 200 - 20 - 4
    assert free[3:13, 3:23].sum() == 176
    assert (grid.cells == UNKNOWN).sum() == 26 * 15 - 176 - 48


def test_written_map_loads_with_artmaps_reader(tmp_path: Path) -> None:
    from artmap.ui.occupancy import load_occupancy

    grid = world_occupancy(world_from_dict(SMALL), resolution=0.1, margin=0.2)
    path = save_occupancy(grid, tmp_path / "occupancy.yaml")
    assert path == tmp_path / "occupancy.yaml"
    meta = yaml.safe_load(path.read_text())
    assert meta == {"image": "occupancy.pgm", "resolution": 0.1, "origin": [-0.3, -0.3, 0.0],
                    "negate": 0, "occupied_thresh": 0.65, "free_thresh": 0.196}  # fmt: skip
    raw = (tmp_path / "occupancy.pgm").read_bytes()
    assert raw.startswith(b"P5\n") and b"\n26 15\n255\n" in raw
    assert len(raw) == raw.index(b"\n26 15\n255\n") + len(b"\n26 15\n255\n") + 26 * 15
    loaded = load_occupancy(path)
    assert (loaded.width, loaded.height, loaded.resolution) == (26, 15, 0.1)
    assert loaded.origin == (-0.3, -0.3, 0.0)
    pixels = np.asarray(Image.open(io.BytesIO(loaded.png)))
    # image row r holds grid row 14 - r: the wall (grid rows 2, 3) is image rows 11, 12
    assert (pixels[11:13, 2:24] == 0).all()
    assert (pixels[6:8, 17:19] == 0).all()  # the obstacle (grid rows 7, 8)
    assert (pixels == 0).sum() == 48
    assert (pixels == 254).sum() == 176 and pixels[2, 3] == 254  # grid row 12: the floor
    assert pixels[0, 0] == 205  # outside the floor: unknown


@pytest.mark.parametrize("resolution", [0.05, 0.3])
def test_office_walls_seal_the_floor_at_any_resolution(resolution: float) -> None:
    # the outer walls are 0.15 m thick; at 0.3 m cells they would fall between cell centres
    grid = world_occupancy(load_world("office"), resolution=resolution)
    labels, _ = ndimage.label(grid.cells != OCCUPIED)
    outside = labels[0, 0]
    assert outside > 0
    inside = labels[grid.cells == FREE]
    assert outside not in set(inside.tolist())


def test_bad_resolution_is_an_error() -> None:
    from artmap.sim.errors import SimulationError

    with pytest.raises(SimulationError, match="resolution"):
        world_occupancy(world_from_dict(SMALL), resolution=0.0)


def test_read_occupancy_gives_back_the_grid_written(tmp_path: Path) -> None:
    from artmap.core.occupancy import OccupancyMap
    from artmap.io.occupancy_map import read_occupancy

    # 3 rows (row 0 lowest y): occupied, free, unknown; and one 50 % cell, which the trinary
    # image writes as unknown (205): p = 50/255 = 0.196 is neither > 0.65 nor < 0.196
    cells = np.array([[100, 100, 0], [0, 0, 50], [-1, -1, 0]], dtype=np.int8)
    grid = OccupancyMap(cells, 0.05, (-1.5, 2.0, 0.25))
    back = read_occupancy(save_occupancy(grid, tmp_path / "m.yaml"))
    assert back.cells.tolist() == [[100, 100, 0], [0, 0, -1], [-1, -1, 0]]
    assert back.resolution == 0.05 and back.origin == pytest.approx((-1.5, 2.0, 0.25))


def test_read_occupancy_names_the_problem(tmp_path: Path) -> None:
    from artmap.errors import MapFormatError
    from artmap.io.occupancy_map import read_occupancy

    (tmp_path / "a.yaml").write_text("image: missing.pgm\nresolution: 0.05\norigin: [0, 0, 0]\n")
    with pytest.raises(MapFormatError, match=r"a.yaml: cannot read image .*missing.pgm"):
        read_occupancy(tmp_path / "a.yaml")
    (tmp_path / "b.yaml").write_text("image: b.pgm\nresolution: 0.05\n")
    with pytest.raises(MapFormatError, match="bad map_server geometry"):
        read_occupancy(tmp_path / "b.yaml")


def test_the_config_s_occupancy_map_is_the_mappers_static_map(tmp_path: Path) -> None:
    from artmap.config import config_from_dict
    from artmap.mapper import Mapper
    from artmap.sim.synthetic import example_path, example_scene
    from tests.io.recording.test_occupancy import example_walls

    path = save_occupancy(example_walls(), tmp_path / "room.yaml")
    scene = example_scene(seed=0)
    counts = []
    for occupancy_map in ("", str(path)):
        m = Mapper(config_from_dict({"sensors": "lidar", "manager": {"stabilizer": "inline"},
                                     "identity": {"occupancy_map": occupancy_map}}))  # fmt: skip
        for i, T in enumerate(example_path(4)):
            r = scene.render(T, stamp=10**18 + i * 100_000_000)
            m.process(r.frame, r.detections)
        counts.append(m.stats.lidar_static_returns)
    assert counts[0] == 0 and counts[1] > 0  # the room's walls seen behind the objects
