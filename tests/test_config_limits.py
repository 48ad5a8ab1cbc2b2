"""Every numeric config field has a documented range, refused beyond it (issue 10, item 9)."""

from __future__ import annotations

import dataclasses
import subprocess
import sys
from pathlib import Path

import pytest

from artmap.config import ArtmapConfig, config_from_dict, load_config
from artmap.core import params
from artmap.core.params import LIMITS, Limit
from artmap.errors import ConfigError

SECTIONS = {
    "depth_cluster": params.DepthClusterParams,
    "camera": params.CameraCentroidParams,
    "lidar": params.LidarCentroidParams,
    "ground": params.GroundParams,
    "static_map": params.StaticMapParams,
    "extrinsic_refinement": params.ExtrinsicRefinementParams,
    "fusion": params.FusionParams,
    "manager": params.ManagerParams,
    "uncertainty": params.UncertaintyParams,
    "mapper": params.MapperParams,
}


def numeric_fields(cls: type) -> set[str]:
    return {
        f.name
        for f in dataclasses.fields(cls)
        if str(f.type).replace(" | None", "") in ("int", "float")
    }


def test_every_numeric_field_has_a_limit_and_no_limit_is_stale() -> None:
    for section, cls in SECTIONS.items():
        assert set(LIMITS[section]) == numeric_fields(cls), section
    assert set(LIMITS) == set(SECTIONS)


def test_the_defaults_and_shipped_configs_are_inside_the_limits() -> None:
    ArtmapConfig()
    root = Path(params.__file__).parents[1] / "sim" / "configs"
    shipped = sorted(root.glob("*.yaml"))
    assert len(shipped) >= 2
    for path in shipped:
        load_config(path)


def test_limit_bounds_are_inclusive_except_an_open_lower_bound() -> None:
    closed, open_lo = Limit(2, 10), Limit(0, 10, lo_open=True)
    assert closed.holds(2) and closed.holds(10) and not closed.holds(1) and not closed.holds(11)
    assert not open_lo.holds(0) and open_lo.holds(1e-9) and open_lo.holds(10)
    assert not closed.holds(float("nan")) and not open_lo.holds(float("inf"))
    assert not closed.holds(10**400)  # compared exactly, no OverflowError
    assert str(closed) == "[2, 10]" and str(open_lo) == "(0, 10]"


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"manager": {"window": 10_001}}, "manager.window: must be in [2, 10000], got 10001"),
        ({"manager": {"window": 10**20}}, "manager.window: must be in [2, 10000], got 100000000000000000000"),
        ({"manager": {"window": 10**400}}, "manager.window: must be in [2, 10000], got 10000000... (401 digits)"),
        ({"manager": {"temporary_timeout": 2e6}}, "manager.temporary_timeout: must be in (0, 1e+06], got 2000000.0"),
        ({"camera": {"voxel_size": 11.0, "outlier_radius": 11.0}}, "camera.voxel_size: must be in (0, 10], got 11.0"),
        ({"lidar": {"max_range": 20_000.0}}, "lidar.max_range: must be in (0, 10000], got 20000.0"),
        ({"lidar": {"outlier_neighbors_max": 0}}, "lidar.outlier_neighbors_max: must be in [1, 10000], got 0"),
        ({"fusion": {"consistency_gate": 1001.0}}, "fusion.consistency_gate: must be in [0, 1000], got 1001.0"),
        ({"camera": {"depth_cluster": {"max_gap_bins": 1001}}}, "depth_cluster.max_gap_bins: must be in [0, 1000], got 1001"),
        ({"border_margin_px": 100_001}, "mapper.border_margin_px: must be in [0, 100000], got 100001"),
    ],
)  # fmt: skip
def test_a_value_beyond_its_limit_is_a_config_error_naming_it(data, message) -> None:  # type: ignore[no-untyped-def]
    with pytest.raises(ConfigError) as exc:
        config_from_dict(data)
    assert message in str(exc.value)


def test_values_at_the_limits_are_accepted() -> None:
    cfg = config_from_dict(
        {"manager": {"window": 10_000, "temporary_timeout": 1e6}, "border_margin_px": 100_000}
    )
    assert cfg.manager.window == 10_000 and cfg.manager.min_fill == 5_000


def test_config_check_refuses_window_1e20_in_one_line(tmp_path: Path) -> None:
    bad = tmp_path / "w.yaml"
    bad.write_text("manager: {window: 100000000000000000000}\n")  # 1e20: passed before
    res = subprocess.run(
        [sys.executable, "-m", "artmap.cli.main", "config", "check", str(bad)],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert res.returncode == 3
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "manager.window: must be in [2, 10000]" in lines[0]


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"sync": {"lookahead_s": 1e9}}, "sync.lookahead_s: Input should be less than or equal to 600"),
        ({"sync": {"depth_tolerance_s": 11.0}}, "sync.depth_tolerance_s: Input should be less than or equal to 10"),
        ({"depth_scale": float("inf")}, "depth_scale: Input should be a finite number"),
        ({"markers_every_s": float("nan")}, "markers_every_s: Input should be a finite number"),
        ({"checkpoint_every_frames": 10**10}, "checkpoint_every_frames: Input should be less than or equal to 1000000000"),
    ],
)  # fmt: skip
def test_recording_config_numbers_have_ranges(data, field) -> None:  # type: ignore[no-untyped-def]
    from artmap.io.recording.config import recording_config_from_dict
    from artmap.io.recording.errors import RecordingError

    with pytest.raises(RecordingError) as exc:
        recording_config_from_dict(data, "rec.yaml")
    assert str(exc.value).startswith("invalid recording config rec.yaml: ")
    assert field in str(exc.value)
    recording_config_from_dict({"checkpoint_every_s": 1e9}, "rec.yaml")  # "by frames only"
