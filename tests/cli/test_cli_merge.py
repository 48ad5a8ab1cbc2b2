"""``artmap merge MAP... --out FLEET.yaml``: the fleet merge, its refusal and warnings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from artmap.cli.main import main
from artmap.core.artifact_map import ArtifactMap, Environment, Provenance
from artmap.core.types import Artifact
from artmap.io.map_yaml import load_map, save_map


def art(i: int, x: float, n: int) -> Artifact:
    return Artifact(i, "chair", np.array([x, 0.0, 0.5]), 0.3, 0.0, 0.0, n, 0, 1, True, {"lidar": n})


def write(path: Path, env: Environment | None, robot: str, x: float, n: int) -> Path:
    m = ArtifactMap((art(1, x, n),))
    return save_map(m if env is None else m.stamped(env, (robot, "s")), path)


@pytest.fixture
def maps(tmp_path: Path) -> list[Path]:
    lab = Environment("lab")
    return [
        write(tmp_path / "a.yaml", lab, "r1", 0.0, 30),
        write(tmp_path / "b.yaml", lab, "r2", 0.2, 10),
        write(tmp_path / "c.yaml", lab, "r3", 0.4, 20),
    ]


def test_fleet_merge_of_three_maps(maps: list[Path], tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    out = tmp_path / "fleet.yaml"
    assert main(["merge", *map(str, maps), "--out", str(out)]) == 0
    m = load_map(out)
    # round 1: a-b (0.2 m) merge, c alone; round 2: (a+b at 0.05) - c (0.35 m < 0.6 m)
    (chair,) = m.artifacts
    assert chair.position[0] == pytest.approx((30 * 0.0 + 10 * 0.2 + 20 * 0.4) / 60)
    assert m.provenance[chair.id] == tuple(
        Provenance(r, "s", n) for r, n in (("r1", 30), ("r2", 10), ("r3", 20))
    )
    assert m.environment == Environment("lab")
    assert "3 maps, 3 artifacts: 2 fused" in capsys.readouterr().out


def test_foreign_environment_is_refused_in_one_line(
    maps: list[Path], tmp_path: Path, capsys
) -> None:  # type: ignore[no-untyped-def]
    office = write(tmp_path / "office.yaml", Environment("office"), "r9", 0.1, 5)
    out = tmp_path / "fleet.yaml"
    assert main(["merge", *map(str, maps), str(office), "--out", str(out)]) == 4
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and not out.exists()
    assert f"{maps[0]} is 'lab', {office} is 'office'" in " ".join(err.split())
    assert main(["merge", *map(str, maps), str(office), "--out", str(out), "--force"]) == 0
    assert "forced" in capsys.readouterr().err and out.exists()


def test_unknown_environment_warns(maps: list[Path], tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    old = write(tmp_path / "old.yaml", None, "", 5.0, 5)
    assert main(["merge", str(maps[0]), str(old), "--fleet", "-o", str(tmp_path / "f.yaml")]) == 0
    assert "environment unknown" in capsys.readouterr().err
    assert len(load_map(tmp_path / "f.yaml").artifacts) == 2


def test_three_maps_need_out(maps: list[Path], capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["merge", *map(str, maps)]) == 2
    assert "--out FLEET.yaml is needed to merge 3 maps" in capsys.readouterr().err


def test_two_maps_merge_in_place_as_before(maps: list[Path]) -> None:
    assert main(["merge", str(maps[0]), str(maps[1])]) == 0
    m = load_map(maps[0])
    assert [a.id for a in m.artifacts] == [1] and m.artifacts[0].observations == 40
    assert m.provenance[1] == (Provenance("r1", "s", 30), Provenance("r2", "s", 10))
