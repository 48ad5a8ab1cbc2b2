"""The experiment on a local Ray cluster (started by the test, 2 workers) gives the serial
run's numbers, every one of them."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import pytest
from typer.testing import CliRunner

from tests._ray import local_ray  # noqa: F401 (the fixture below)

pytestmark = pytest.mark.usefixtures("local_ray")  # one Ray for the module


def _numbers(summary: dict[str, Any]) -> dict[str, Any]:
    """summary.json without what may differ between two runs: timings and the command."""
    out = {k: v for k, v in summary.items() if k != "command"}
    out["runs"] = [{k: v for k, v in r.items() if k != "seconds"} for r in summary["runs"]]
    return out


def test_two_tasks_on_ray_equal_the_serial_run(
    tmp_path: Path,
    tiny_world_file: Path,
    small_profile_file: Path,
) -> None:
    from artmap.cli.main import app

    common = ["experiment", "--worlds", str(tiny_world_file), "--profiles",
              str(small_profile_file), "--seeds", "0-1", "--no-pictures", "--max-frames", "20"]  # fmt: skip
    serial = CliRunner().invoke(app, [*common, "--workers", "1", "--out", str(tmp_path / "s")])
    assert serial.exit_code == 0, serial.output
    on_ray = CliRunner().invoke(app, [*common, "--ray", "local", "--out", str(tmp_path / "r")])
    assert on_ray.exit_code == 0, on_ray.output
    a = json.loads((tmp_path / "s" / "summary.json").read_text())
    b = json.loads((tmp_path / "r" / "summary.json").read_text())
    assert len(a["runs"]) == 2 and a["aggregates"]["small"]["fusion"]["objects"] == 12
    assert _numbers(b) == _numbers(a)
    for run in ("tiny-s0", "tiny-s1"):
        for setup in ("camera", "lidar", "fusion"):
            ev = Path("small") / run / setup / "evaluation.json"
            assert (tmp_path / "r" / ev).read_text() == (tmp_path / "s" / ev).read_text()
