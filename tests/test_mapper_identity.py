"""The ``identity`` config section: robot, session and environment stamped into the map."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from artmap.config import ArtmapConfig, config_from_dict, config_to_dict
from artmap.core.artifact_map import Environment, Provenance
from artmap.core.occupancy import FREE, OccupancyMap
from artmap.core.types import Observation, Sensor
from artmap.errors import ConfigError
from artmap.io.occupancy_map import grid_sha256, save_occupancy
from artmap.mapper import Mapper


def observe(mapper: Mapper, n: int) -> None:
    for k in range(n):
        mapper.manager.update([
            Observation("chair", np.array([1.0, 2.0, 0.5]), 0.3, 0.0, frozenset({Sensor.LIDAR}), 2.0, k)
        ])  # fmt: skip
    mapper.finalize()


def test_identity_reaches_the_map(tmp_path: Path) -> None:
    grid = OccupancyMap(np.full((10, 10), FREE, dtype=np.int8), 0.1, (0.0, 0.0, 0.0))
    occ = save_occupancy(grid, tmp_path / "lab.yaml")
    cfg = config_from_dict({
        "manager": {"stabilizer": "inline"},
        "identity": {"robot": "spot", "session": "monday", "occupancy_map": str(occ)},
    })  # fmt: skip
    mapper = Mapper(cfg)
    observe(mapper, 10)
    m = mapper.to_map()
    assert m.environment == Environment("lab", grid_sha256(grid))  # name: the YAML's stem
    (a,) = m.artifacts
    assert m.provenance == {a.id: (Provenance("spot", "monday", 10),)}
    assert config_to_dict(cfg)["identity"]["robot"] == "spot"


def test_defaults_unknown_environment_and_a_start_time_session() -> None:
    mapper = Mapper(ArtmapConfig(manager={"stabilizer": "inline"}))  # type: ignore[arg-type]
    assert mapper.environment is None and mapper.source[0] == "robot"
    assert len(mapper.source[1]) == 20 and mapper.source[1].endswith("Z")  # 2026-12-23T20:15:37Z
    assert "identity" not in config_to_dict(ArtmapConfig())  # defaults: left out of map configs


def test_a_control_character_in_the_robot_name_is_refused() -> None:
    with pytest.raises(ConfigError, match=r"identity\.robot"):
        config_from_dict({"identity": {"robot": "a\nb"}})
