"""The validated configuration: paper defaults, YAML load/dump, clear errors at load time."""

from __future__ import annotations

from pathlib import Path

import pytest

from artmap.config import ArtmapConfig, config_from_dict, dump_config, load_config
from artmap.core.types import SensorSetup
from artmap.errors import ConfigError


def test_defaults_are_the_papers() -> None:
    cfg = ArtmapConfig()
    assert cfg.sensors is SensorSetup.FUSION
    assert (cfg.fusion.min_c, cfg.fusion.acc_c, cfg.fusion.max_c) == (0.3, 4.0, 6.0)
    assert cfg.manager.window >= 2 and cfg.manager.min_fill == -(
        -cfg.manager.window // 2
    )  # ceil(N / 2)


def test_dump_load_round_trip(tmp_path: Path) -> None:
    cfg = config_from_dict({"sensors": "lidar", "classes": ["chair"], "manager": {"window": 8}})
    path = tmp_path / "c.yaml"
    path.write_text(dump_config(cfg))
    assert load_config(path) == cfg


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({"fusion": {"min_c": 5.0}}, r"min_c <= acc_c < max_c.*min_c=5.0"),
        ({"fusion": {"acc_c": 7.0}}, r"min_c <= acc_c < max_c"),
        ({"camera": {"voxel_size": -0.01}}, r"camera.voxel_size: must be > 0"),
        ({"manager": {"window": 1}}, r"manager.window: N must be >= 2"),
        ({"manager": {"stability": "loose"}}, r"manager.stability"),
        ({"sensors": "radar"}, r"sensors"),
        ({"camra": {}}, r"camra: Extra inputs"),
        ({"camera": {"voxel": 0.1}}, r"camera.voxel"),
        ({"min_score": 2}, r"min_score"),
        ({"camera": {"max_range": 0.2}}, r"fusion.min_c must be below camera.max_range"),
    ],
)
def test_bad_values_fail_at_load_with_the_field(tmp_path: Path, data: dict, message: str) -> None:
    import yaml

    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(ConfigError, match=message):
        load_config(path)


def test_bad_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="cannot read config"):
        load_config(tmp_path / "none.yaml")
    p = tmp_path / "list.yaml"
    p.write_text("[1, 2]")
    with pytest.raises(ConfigError, match="top level must be a mapping"):
        load_config(p)
    p.write_text("camera: {voxel_size: [")
    with pytest.raises(ConfigError, match="not valid YAML"):
        load_config(p)


def test_paper_preset_restores_the_papers_pipeline() -> None:
    import artmap.sim

    path = Path(artmap.sim.__file__).parent / "configs" / "paper.yaml"
    paper, ours = load_config(path), ArtmapConfig()
    assert (paper.camera.radius_axes, paper.lidar.radius_axes) == ("largest", "largest")
    m = paper.manager
    assert (m.radius_statistic, m.merge_distance_factor) == ("mean", 1.0)
    assert not m.separate_covisible and not m.merge_classes
    # artmap's defaults differ from it exactly there
    assert (ours.camera.radius_axes, ours.manager.radius_statistic) == (
        "horizontal",
        "upper_quartile",
    )
    assert ours.manager.separate_covisible and ours.manager.merge_classes
    assert ours.manager.merge_distance_factor == 1.75
    assert paper.fusion.surface_offset == 0.0 and ours.fusion.surface_offset == 0.3
    assert ours.lidar.ground.enabled and not paper.lidar.ground.enabled
    assert paper.fusion.consistency_gate is None and ours.fusion.consistency_gate == 1.5
    assert (
        paper.fusion.acc_c == ours.fusion.acc_c
        and paper.camera.depth_cluster == ours.camera.depth_cluster
    )
