"""Sweeps: the file format, and every variant mapped on the same frames (render once)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import yaml

from artmap.config import config_from_dict
from artmap.errors import ConfigError, InputError
from artmap.sim.sweep import load_sweep, sweep_from_dict


def test_a_grid_is_every_combination_after_the_named_variants() -> None:
    sw = sweep_from_dict(
        {
            "base": {"manager.stabilizer": "inline"},
            "variants": {"defaults": {}, "camera": {"sensors": "camera"}},
            "grid": {"manager.window": [5, 10], "fusion.min_c": [0.2, 0.3]},
        },
        "s.yaml",
    )
    assert list(sw.variants) == [
        "defaults", "camera",
        "manager.window=5,fusion.min_c=0.2", "manager.window=5,fusion.min_c=0.3",
        "manager.window=10,fusion.min_c=0.2", "manager.window=10,fusion.min_c=0.3",
    ]  # fmt: skip
    assert sw.variants["camera"] == {"manager.stabilizer": "inline", "sensors": "camera"}
    cfgs = sw.configs(config_from_dict({}, "x"))
    assert cfgs["manager.window=10,fusion.min_c=0.2"].manager.window == 10
    assert cfgs["manager.window=10,fusion.min_c=0.2"].fusion.min_c == 0.2
    assert cfgs["camera"].sensors.value == "camera"
    assert {c.manager.stabilizer for c in cfgs.values()} == {"inline"}


def test_variants_as_a_list() -> None:
    sw = sweep_from_dict({"variants": [{"name": "a", "overrides": {"manager.window": 3}},
                                       {"name": "b"}]})  # fmt: skip
    assert sw.variants == {"a": {"manager.window": 3}, "b": {}}


@pytest.mark.parametrize(
    ("data", "message"),
    [
        ({}, "a sweep needs 'grid' and/or 'variants'"),
        ({"grids": {}}, "unknown key 'grids' (known: base, grid, variants)"),
        ({"grid": {"manager.window": 5}}, "grid.manager.window must be a non-empty list"),
        ({"grid": {"manager.window": []}}, "grid.manager.window must be a non-empty list"),
        ({"variants": {"a/b": {}}}, "variant name 'a/b' cannot be a folder name"),
        ({"variants": {"a": 3}}, "variant 'a': overrides must be a mapping"),
        ({"variants": [{"name": "a"}, {"name": "a"}]}, "two variants are named 'a'"),
        ({"variants": [{"overrides": {}}]}, "variants[0] must be {name: ..., overrides:"),
    ],
)
def test_bad_sweep_files_are_one_line(data: dict, message: str) -> None:
    with pytest.raises(InputError, match="^s.yaml: " + message.replace("(", r"\(")
                       .replace(")", r"\)").replace("[", r"\[").replace("{", r"\{")):  # fmt: skip
        sweep_from_dict(data, "s.yaml")


def test_a_bad_config_key_names_the_variant(tmp_path: Path) -> None:
    p = tmp_path / "s.yaml"
    p.write_text("variants:\n  slow: {manager.window: -1}\n")
    with pytest.raises(ConfigError, match=r"s.yaml variant 'slow'.*manager.window"):
        load_sweep(p).configs(config_from_dict({}, "x"))


def test_a_sweep_maps_every_variant_on_the_same_frames(
    tmp_path: Path, tiny_world_file: Path, small_profile_file: Path
) -> None:
    """Three variants over two seeds of the tiny world (6 objects: 2 persons, 2 plants, a
    couch and a vase): ``defaults`` gives the experiment's fusion figures (same frames);
    ``classes=["chair"]`` maps no class of the world: 0 of 6 found in each run, so the
    interval across the two runs is 0 ± 0; ``plants`` maps only the plants: it finds
    exactly the plants ``defaults`` finds."""
    from typer.testing import CliRunner

    from artmap.cli.main import app

    sweep = tmp_path / "sweep.yaml"
    sweep.write_text(yaml.safe_dump(
        {"variants": {"defaults": {}, "plants": {"classes": ["plant"]}},
         "grid": {"classes": [["chair"]]}}))  # fmt: skip
    common = ["experiment", "--worlds", str(tiny_world_file), "--profiles",
              str(small_profile_file), "--seeds", "0-1", "--no-pictures", "--max-frames", "20",
              "--workers", "1"]  # fmt: skip
    res = CliRunner().invoke(app, [*common, "--sweep", str(sweep), "--out", str(tmp_path / "w")])
    assert res.exit_code == 0, res.output
    ref = CliRunner().invoke(app, [*common, "--out", str(tmp_path / "e")])
    assert ref.exit_code == 0, ref.output

    data = json.loads((tmp_path / "w" / "sweep.json").read_text())
    assert list(data["variants"]) == ["defaults", "plants", 'classes=["chair"]']
    small = data["results"]["small"]
    exp = json.loads((tmp_path / "e" / "summary.json").read_text())
    fusion = {**exp["aggregates"]["small"]["fusion"], "name": "small defaults"}
    assert small["defaults"]["pooled"] == fusion
    none = small['classes=["chair"]']
    assert none["pooled"]["objects"] == 12 and none["pooled"]["found"] == 0
    assert none["pooled"]["artifacts"] == 0
    assert none["found_pct"]["values"] == [0.0, 0.0] and none["found_pct"]["ci"] == [0.0, 0.0]
    plants_found = 0
    for seed in (0, 1):
        ev = json.loads((tmp_path / "e" / "small" / f"tiny-s{seed}" / "fusion" /
                         "evaluation.json").read_text())  # fmt: skip
        plants_found += ev["found_by_class"].get("plant", 0)
    assert small["plants"]["pooled"]["found"] == plants_found
    assert small["plants"]["pooled"]["objects"] == 12
    md = (tmp_path / "w" / "sweep.md").read_text()
    assert '| classes=["chair"] | `classes: ["chair"]` | 2 | 0.0 ± 0.0 |' in md
    assert (tmp_path / "w" / "sweep.png").stat().st_size > 1000
    assert (tmp_path / "w" / "small" / "tiny-s1" / "plants" / "artifacts.yaml").exists()
