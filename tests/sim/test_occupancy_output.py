"""``artmap simulate`` (and so ``artmap demo``) writes the world as a map_server map and
prints the ``artmap ui`` command that shows it under the artifacts."""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest
import yaml
from typer.testing import CliRunner

pytest.importorskip("matplotlib")
Image = pytest.importorskip("PIL.Image")


def test_simulate_writes_the_floor_plan_and_prints_the_ui_command(
    tmp_path: Path, tiny_world_file: Path, small_profile_file: Path
) -> None:
    from artmap.cli.main import app
    from artmap.ui.occupancy import load_occupancy

    out = tmp_path / "run"
    res = CliRunner().invoke(
        app,
        ["simulate", "--world", str(tiny_world_file), "--profile", str(small_profile_file),
         "--sensors", "camera", "--sensors", "fusion", "--seed", "1", "--out", str(out),
         "--threads", "2"],
    )  # fmt: skip
    assert res.exit_code == 0, res.output
    lines = res.output.splitlines()
    for setup in ("camera", "fusion"):
        folder = out / setup
        assert f"artmap ui {folder}/artifacts.yaml --map {folder}/occupancy.yaml" in lines
        assert (folder / "map.png").is_file()  # the evaluation picture is still there
    meta = yaml.safe_load((out / "fusion" / "occupancy.yaml").read_text())
    assert meta["image"] == "occupancy.pgm" and meta["resolution"] == 0.05
    # the tiny world: floor 10 m x 6 m walled in by 0.1 m walls; -0.05 - 0.25 m margin
    # snaps to -0.3; 10.05 + 0.25 -> 10.3 m, so (10.3 + 0.3) / 0.05 = 212 x 132 cells
    assert meta["origin"] == [-0.3, -0.3, 0.0]
    grid = load_occupancy(out / "fusion" / "occupancy.yaml")
    assert (grid.width, grid.height) == (212, 132)
    pixels = np.asarray(Image.open(io.BytesIO(grid.png)))
    # the wall along y = 0 (y -0.05..0.05) fills grid rows 5, 6 = image rows 126, 125 from
    # x = -0.05 (col 5) to 10.05 (col 207); the wall along x = 0 fills cols 5, 6
    assert (pixels[125:127, 5:207] == 0).all()
    assert (pixels[125:127, :5] == 205).all()  # outside: unknown
    assert (pixels[5:127, 5:7] == 0).all()
    assert (pixels[60, 7:205] == 254).all()  # a free row across the room (y = 3.275)
