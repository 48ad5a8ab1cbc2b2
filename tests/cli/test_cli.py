"""CLI smoke tests: the installed ``artmap`` command, its outputs and its error lines."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import yaml

from artmap import __version__
from artmap.cli.main import main
from artmap.config import ArtmapConfig, config_from_dict, config_to_dict
from artmap.io.map_yaml import load_map


def artmap(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    """Run the CLI in a fresh interpreter, as a user would."""
    return subprocess.run(
        [sys.executable, "-m", "artmap.cli.main", *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=300,
    )


def test_config_dump_prints_the_defaults(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["config", "dump"]) == 0
    data = yaml.safe_load(capsys.readouterr().out)
    assert config_from_dict(data) == ArtmapConfig()
    assert main(["config", "dump", "--sensors", "camera"]) == 0
    assert yaml.safe_load(capsys.readouterr().out)["sensors"] == "camera"


def test_version(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["--version"]) == 0
    assert __version__ in capsys.readouterr().out


def test_bad_config_is_one_clear_line_and_an_exit_code(tmp_path: Path) -> None:
    bad = tmp_path / "bad.yaml"
    bad.write_text("fusion: {min_c: 9}\n")
    res = artmap("config", "check", str(bad))
    assert res.returncode == 3
    lines = [line for line in res.stderr.splitlines() if line.strip()]
    assert len(lines) == 1 and "error:" in lines[0] and "min_c" in lines[0]
    assert "Traceback" not in res.stderr


def test_example_writes_map_config_and_version(tmp_path: Path) -> None:
    out = tmp_path / "run"
    res = artmap("example", "--frames", "30", "--out", str(out))
    assert res.returncode == 0, res.stderr
    m = load_map(out / "artifacts.yaml")
    assert len(m.artifacts) >= 6  # most of the eight objects after 30 frames
    assert m.generator == f"artmap {__version__}"
    assert config_from_dict(m.config) == config_from_dict(
        yaml.safe_load((out / "config.yaml").read_text())
    )
    run = json.loads((out / "run.json").read_text())
    assert run["artmap_version"] == __version__ and run["frames"] == 30
    gt = yaml.safe_load((out / "ground_truth.yaml").read_text())
    assert len(gt["objects"]) == 8
    assert "found" in res.stdout
    shown = artmap("show", str(out / "artifacts.yaml"))
    assert shown.returncode == 0 and "chair" in shown.stdout


def test_show_rejects_a_bad_map(tmp_path: Path) -> None:
    p = tmp_path / "m.yaml"
    p.write_text("artmap_map: 99\nframe_id: map\n")
    res = artmap("show", str(p))
    assert res.returncode == 4 and "unsupported schema version" in res.stderr


def test_config_override_reaches_the_run(tmp_path: Path) -> None:
    cfg = tmp_path / "cam.yaml"
    cfg.write_text(yaml.safe_dump({**config_to_dict(ArtmapConfig()), "sensors": "camera"}))
    out = tmp_path / "run"
    res = artmap("example", "--frames", "15", "--out", str(out), "--config", str(cfg))
    assert res.returncode == 0, res.stderr
    m = load_map(out / "artifacts.yaml")
    assert m.config is not None and m.config["sensors"] == "camera"
    assert all(a.sensors == ["camera"] for a in m.artifacts)


def test_merge_keeps_deleted_artifacts_out(tmp_path: Path) -> None:
    import numpy as np

    from artmap.core.artifact_map import ArtifactMap, Tombstone
    from artmap.core.types import Artifact
    from artmap.io.map_yaml import save_map

    def art(i: int, cls: str, x: float) -> Artifact:
        return Artifact(i, cls, np.array([x, 0.0, 0.5]), 0.3, 0.0, 0.0, 5, 0, 1, True, {"lidar": 5})

    base = save_map(
        ArtifactMap(
            (art(1, "chair", 0.0),),
            tombstones=(Tombstone(2, "plant", (4.0, 0.0, 0.0), 0.3, "t", "ops"),),
        ),
        tmp_path / "map.yaml",
    )
    update = save_map(
        ArtifactMap((art(1, "chair", 0.1), art(2, "plant", 4.0))), tmp_path / "run2.yaml"
    )
    assert main(["merge", str(base), str(update)]) == 0
    merged = load_map(base)
    assert [a.class_name for a in merged.artifacts] == ["chair"]
    assert merged.artifacts[0].observations == 10 and len(merged.tombstones) == 1
    assert (tmp_path / "map.yaml~").exists()  # the previous version is kept
