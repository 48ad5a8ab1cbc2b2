"""The artifacts map YAML: exact round trip, atomic saves, bad files rejected naming the field."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.core.artifact_map import ArtifactMap, Tombstone
from artmap.core.types import Artifact
from artmap.errors import MapFormatError
from artmap.io import atomic
from artmap.io.map_yaml import dumps_map, load_map, loads_map, map_to_dict, save_map


def artifact(i: int, x: float = 1.0, cls: str = "chair") -> Artifact:
    return Artifact(
        id=i,
        class_name=cls,
        position=np.array([x, 2.0 / 3.0, 0.1 + 0.2]),
        radius=0.35,
        view_angle=-2.5,
        variance=1e-5,
        observations=12,
        first_seen=1_700_000_000_123_456_789,
        last_seen=1_700_000_009_000_000_000,
        stable=True,
        sensor_counts={"camera": 10, "lidar": 7},
    )


def sample_map() -> ArtifactMap:
    m = ArtifactMap.create(
        [artifact(2, cls="person"), artifact(1)],
        config={"sensors": "fusion"},
        generator="artmap test",
    )
    return ArtifactMap(
        artifacts=m.artifacts,
        frame_id="map",
        created=m.created,
        generator=m.generator,
        config=m.config,
        tombstones=(
            Tombstone(
                7, "plant", (1.0, 2.0, 0.0), 0.3, "2026-12-14T10:00:00Z", "ops", "false positive"
            ),
        ),
    )


def assert_maps_equal(a: ArtifactMap, b: ArtifactMap) -> None:
    assert map_to_dict(a) == map_to_dict(b)


def test_round_trip_is_exact(tmp_path: Path) -> None:
    m = sample_map()
    path = save_map(m, tmp_path / "artifacts.yaml")
    back = load_map(path)
    assert_maps_equal(m, back)
    assert [a.id for a in back.artifacts] == [1, 2]  # sorted by id
    assert back.artifacts[0].position[1] == 2.0 / 3.0  # bit-exact float
    assert back.tombstones[0].reason == "false positive"
    assert dumps_map(back) == dumps_map(m)


@settings(max_examples=50, deadline=None)
@given(
    xyz=st.tuples(*[st.floats(-1e6, 1e6, allow_nan=False)] * 3),
    radius=st.floats(0, 100),
    angle=st.floats(-4, 4),
    stamp=st.integers(-(2**62), 2**62),
    cls=st.text(min_size=1, max_size=20).filter(lambda s: s.strip() == s and s.isprintable()),
)
def test_round_trip_property(xyz, radius, angle, stamp, cls) -> None:  # type: ignore[no-untyped-def]
    a = Artifact(1, cls, np.array(xyz), radius, angle, 0.0, 1, stamp, stamp, True, {"camera": 1})
    m = ArtifactMap.create([a])
    assert_maps_equal(loads_map(dumps_map(m)), m)


def test_file_has_the_documented_header_fields(tmp_path: Path) -> None:
    data = yaml.safe_load(save_map(sample_map(), tmp_path / "m.yaml").read_text())
    assert data["artmap_map"] == 2 and data["frame_id"] == "map"
    entry = data["artifacts"][0]
    assert set(entry) == {
        "id", "class", "position", "radius", "view_angle", "variance",
        "observations", "first_seen", "last_seen", "sensors",
    }  # fmt: skip
    assert entry["sensors"] == {"camera": 10, "lidar": 7}


@pytest.mark.parametrize(
    ("mutate", "message"),
    [
        (lambda d: d["artifacts"][1].__setitem__("radius", -1), r"artifacts\[1\]\.radius"),
        (lambda d: d["artifacts"][0].__setitem__("position", [1, 2]), r"artifacts\[0\]\.position"),
        (lambda d: d["artifacts"][0].pop("class"), r"artifacts\[0\]\.class"),
        (lambda d: d["artifacts"][0].__setitem__("sensors", {"radar": 1}), "unknown sensor"),
        (lambda d: d["artifacts"][0].__setitem__("bogus", 1), r"artifacts\[0\]\.bogus"),
        (lambda d: d.__setitem__("artmap_map", 99), "unsupported schema version 99"),
        (lambda d: d.pop("artmap_map"), "missing 'artmap_map'"),
        (lambda d: d["artifacts"][1].__setitem__("id", 1), r"duplicate id\(s\) \[1\]"),
        (
            lambda d: d["artifacts"][0].__setitem__("position", [1, ".nan", 0]),
            r"artifacts\[0\]\.position",
        ),
    ],
)
def test_bad_files_name_the_field(tmp_path: Path, mutate, message: str) -> None:  # type: ignore[no-untyped-def]
    data = map_to_dict(sample_map())
    mutate(data)
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(MapFormatError, match=message):
        load_map(path)


def test_corrupted_yaml_rejected(tmp_path: Path) -> None:
    path = save_map(sample_map(), tmp_path / "m.yaml")
    text = path.read_text()
    path.write_text(text[: len(text) // 2] + "\n  - {id: [unclosed\n")
    with pytest.raises(MapFormatError, match="not valid YAML"):
        load_map(path)
    path.write_text("- just\n- a list\n")
    with pytest.raises(MapFormatError, match="top level must be a mapping"):
        load_map(path)
    with pytest.raises(MapFormatError, match="cannot read map"):
        load_map(tmp_path / "missing.yaml")


def test_unsafe_yaml_tags_are_refused(tmp_path: Path) -> None:
    path = tmp_path / "evil.yaml"
    path.write_text("artmap_map: 1\nframe_id: !!python/object/apply:os.system ['true']\n")
    with pytest.raises(MapFormatError, match="not valid YAML"):
        load_map(path)


def test_crash_during_save_keeps_the_old_map(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    path = save_map(sample_map(), tmp_path / "m.yaml")
    before = path.read_text()

    def boom(src: str, dst: str) -> None:
        raise OSError("disk died")

    monkeypatch.setattr(atomic.os, "replace", boom)
    bigger = sample_map().with_artifacts([artifact(i) for i in range(1, 50)])
    with pytest.raises(OSError, match="disk died"):
        save_map(bigger, path)
    monkeypatch.undo()
    assert path.read_text() == before  # the old map is intact
    assert sorted(os.listdir(tmp_path)) == ["m.yaml"]  # and no temp file is left behind


def test_backup_keeps_the_previous_version(tmp_path: Path) -> None:
    path = save_map(sample_map(), tmp_path / "m.yaml")
    save_map(sample_map().with_artifacts([artifact(5)]), path, backup=True)
    assert [a.id for a in load_map(path).artifacts] == [5]
    assert [a.id for a in load_map(tmp_path / "m.yaml~").artifacts] == [1, 2]
