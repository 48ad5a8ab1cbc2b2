"""``artmap show`` on large maps: a count per class and the first --limit rows (issue 10 item 11)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from artmap.cli.main import main
from artmap.core.artifact_map import ArtifactMap
from artmap.core.types import Artifact
from artmap.io.map_yaml import save_map


def write_map(path: Path, n: int) -> Path:
    artifacts = [
        Artifact(
            id=i,
            class_name=("chair", "[bold]plant")[i % 2],  # markup in a class is printed as text
            position=np.array([float(i), 0.0, 0.0]),
            radius=0.25,
            view_angle=0.0,
            variance=0.0,
            observations=1,
            first_seen=0,
            last_seen=0,
            sensor_counts={"camera": 1},
        )
        for i in range(n)
    ]
    return save_map(ArtifactMap(artifacts=tuple(artifacts)), path)


def ids_shown(out: str) -> set[int]:
    rows = [line.split("│") for line in out.splitlines() if line.count("│") >= 9]
    return {int(r[1]) for r in rows if r[1].strip().isdigit()}


def test_show_limits_the_rows_and_counts_every_class(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = write_map(tmp_path / "m.yaml", 7)
    assert main(["show", str(path), "--limit", "3"]) == 0
    out = capsys.readouterr().out
    assert ids_shown(out) == {0, 1, 2}
    assert "the first 3 of 7 artifacts" in out
    counts = [[c.strip() for c in line.split("│")[1:3]] for line in out.splitlines()]
    assert ["[bold]plant", "3"] in counts and ["chair", "4"] in counts  # all 7, by class
    assert main(["show", str(path), "--all"]) == 0
    out = capsys.readouterr().out
    assert ids_shown(out) == set(range(7)) and "the first" not in out


def test_show_of_a_small_map_prints_every_row_without_a_summary(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    path = write_map(tmp_path / "m.yaml", 4)
    assert main(["show", str(path)]) == 0
    out = capsys.readouterr().out
    assert ids_shown(out) == {0, 1, 2, 3} and "the first" not in out
