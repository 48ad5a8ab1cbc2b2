"""Fleet merge of N maps (core/fleet.py) and provenance / environment in the two-map merge."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from artmap.core.artifact_map import (
    ArtifactMap,
    Environment,
    Provenance,
    Tombstone,
    combine_provenance,
    merge_maps,
)
from artmap.core.fleet import merge_fleet
from artmap.core.types import Artifact
from artmap.errors import MapFormatError

LAB = Environment("lab", "a" * 64)


def art(i: int, cls: str, x: float, y: float, n: int, angle: float = 0.0) -> Artifact:
    return Artifact(
        i, cls, np.array([x, y, 0.5]), 0.3, angle, 0.01 * n, n, 100 * i, 100 * i + 50, True,
        {"camera": n},
    )  # fmt: skip


def run_map(robot: str, session: str, artifacts: list[Artifact], **kw: object) -> ArtifactMap:
    """A run's own map: every artifact from (robot, session)."""
    m = ArtifactMap(artifacts=tuple(artifacts), **kw)  # type: ignore[arg-type]
    return m.stamped(kw.get("environment", LAB), (robot, session))  # type: ignore[arg-type]


def three_maps() -> list[ArtifactMap]:
    a = run_map("r1", "s1", [
        art(1, "chair", 0.0, 0.0, 30),
        art(2, "chair", 0.5, 0.0, 10),  # overlaps chair 1, but seen in the same run: two chairs
        art(3, "plant", 5.0, 5.0, 4),  # deleted in map B: suppressed
        art(4, "person", 10.0, 0.0, 10),
    ])  # fmt: skip
    b = run_map(
        "r2", "s2",
        [art(1, "chair", 0.2, 0.0, 10), art(2, "person", 10.3, 0.0, 5)],
        tombstones=(Tombstone(7, "plant", (5.1, 5.0, 0.0), 0.3, "2026-12-23T10:00:00Z", "ops"),),
    )  # fmt: skip
    c = run_map("r1", "s3", [art(1, "person", 10.0, 0.25, 5), art(2, "chair", 0.5, 0.1, 10)])
    return [a, b, c]


def test_three_maps_hand_computed() -> None:
    merged, report = merge_fleet(three_maps())
    # chairs, round 1: A2-C2 (0.1 m) and A1-B1 (0.2 m) merge; round 2: the two clusters overlap
    # (0.45 m < 0.6 m) but both hold an artifact of map A: two chairs.
    # persons, round 1: A4-C1 (0.25 m); round 2: with B2 (0.31 m, no common map).
    assert report.artifacts_in == 8 and report.suppressed == ((0, 3),) and report.merges == 4
    chair1, chair2, person = merged.artifacts
    assert [a.id for a in merged.artifacts] == [1, 2, 3]  # class, then x
    assert chair1.position == pytest.approx([(30 * 0.0 + 10 * 0.2) / 40, 0.0, 0.5])
    assert chair1.observations == 40 and chair1.sensor_counts == {"camera": 40}
    assert chair1.variance == pytest.approx((30 * 0.3 + 10 * 0.1) / 40)
    assert chair2.position == pytest.approx([0.5, (10 * 0.0 + 10 * 0.1) / 20, 0.5])
    assert person.position == pytest.approx(
        [(10 * 10.0 + 5 * 10.3 + 5 * 10.0) / 20, (5 * 0.25) / 20, 0.5]
    )
    assert (person.first_seen, person.last_seen) == (100, 450)  # C1 first, A4 last
    assert merged.provenance == {
        1: (Provenance("r1", "s1", 30), Provenance("r2", "s2", 10)),
        2: (Provenance("r1", "s1", 10), Provenance("r1", "s3", 10)),
        3: (Provenance("r1", "s1", 10), Provenance("r1", "s3", 5), Provenance("r2", "s2", 5)),
    }
    assert all(a.class_name != "plant" for a in merged.artifacts)
    assert [(t.id, t.class_name, t.deleted_by) for t in merged.tombstones] == [(4, "plant", "ops")]
    assert merged.environment == LAB and report.warnings == ()


def test_input_order_does_not_matter() -> None:
    maps = three_maps()
    first, _ = merge_fleet(maps)
    for order in itertools.permutations(range(3)):
        other, _ = merge_fleet([maps[k] for k in order])
        assert other.provenance == first.provenance and other.tombstones == first.tombstones
        for a, b in zip(other.artifacts, first.artifacts, strict=True):
            assert (a.id, a.class_name, a.observations, a.sensor_counts) == (
                b.id, b.class_name, b.observations, b.sensor_counts,
            )  # fmt: skip
            assert a.position.tolist() == b.position.tolist()  # exactly: sums in one order
            assert (a.radius, a.variance, a.view_angle) == (b.radius, b.variance, b.view_angle)


def test_a_foreign_environment_is_refused_unless_forced() -> None:
    office = run_map("r9", "s9", [art(1, "chair", 0.05, 0.0, 5)], environment=Environment("office"))
    maps = [*three_maps(), office]
    names = ["a.yaml", "b.yaml", "c.yaml", "office.yaml"]
    with pytest.raises(MapFormatError) as info:
        merge_fleet(maps, names=names)
    assert str(info.value) == (
        "cannot merge maps of different environments: a.yaml is 'lab@sha256:aaaaaaaaaaaa', "
        "office.yaml is 'office' (--force merges them anyway)"
    )
    merged, report = merge_fleet(maps, names=names, force=True)
    assert merged.environment == LAB and "forced" in report.warnings[0]
    # the office chair (5 obs at x 0.05) joins the nearest chair cluster of the lab maps
    assert merged.artifacts[0].observations == 45


def test_same_name_other_occupancy_map_is_another_environment() -> None:
    a = run_map("r1", "s1", [], environment=Environment("lab", "a" * 64))
    b = run_map("r1", "s2", [], environment=Environment("lab", "b" * 64))
    with pytest.raises(
        MapFormatError, match="'lab@sha256:aaaaaaaaaaaa', map 2 is 'lab@sha256:bbbb"
    ):
        merge_fleet([a, b])
    c = run_map("r1", "s3", [], environment=Environment("lab"))  # no occupancy map: by name
    merged, _ = merge_fleet([c, a])
    assert merged.environment == Environment("lab", "a" * 64)  # the hash of the one that has it


def test_unknown_environment_warns_and_merges() -> None:
    old = ArtifactMap(artifacts=(art(5, "chair", 0.05, 0.0, 10),))  # a schema-1 file: unknown
    merged, report = merge_fleet([*three_maps(), old], names=["a", "b", "c", "old.yaml"])
    assert len(report.warnings) == 1 and report.warnings[0].startswith("old.yaml: environment")
    assert merged.environment == LAB
    # its chair fuses with the lab's chair 1; its observations have an unknown source
    assert merged.provenance[1] == (
        Provenance("", "", 10),
        Provenance("r1", "s1", 30),
        Provenance("r2", "s2", 10),
    )


def test_other_frames_are_refused() -> None:
    with pytest.raises(MapFormatError, match="different frames"):
        merge_fleet([ArtifactMap((), frame_id="map"), ArtifactMap((), frame_id="odom")])


def test_own_tombstones_do_not_suppress() -> None:
    """A map's own tombstone next to a live artifact is its operator's decision: kept."""
    m = run_map(
        "r1", "s1", [art(1, "chair", 0.0, 0.0, 10)],
        tombstones=(Tombstone(2, "chair", (0.1, 0.0, 0.0), 0.3, "t"),),
    )  # fmt: skip
    merged, report = merge_fleet([m])
    assert len(merged.artifacts) == 1 and report.suppressed == ()


def test_two_map_merge_keeps_provenance_and_checks_environment() -> None:
    base = run_map("r1", "s1", [art(1, "chair", 0.0, 0.0, 30)])
    update = run_map("r2", "s2", [art(1, "chair", 0.2, 0.0, 10), art(2, "person", 9.0, 9.0, 3)])
    merged, report = merge_maps(base, update)
    assert report.fused == {1: 1} and report.added == {2: 2}
    assert merged.provenance == {
        1: (Provenance("r1", "s1", 30), Provenance("r2", "s2", 10)),
        2: (Provenance("r2", "s2", 3),),
    }
    assert merged.environment == LAB
    office = run_map("r2", "s2", [], environment=Environment("office"))
    with pytest.raises(
        MapFormatError, match="base is 'lab@sha256:aaaaaaaaaaaa', update is 'office'"
    ):
        merge_maps(base, office)
    _, forced = merge_maps(base, office, force=True)
    assert "forced" in forced.warnings[0]


def test_combine_provenance_sums_per_source() -> None:
    assert combine_provenance(
        (Provenance("r2", "s", 1), Provenance("r1", "s", 2)), (Provenance("r1", "s", 3),)
    ) == (Provenance("r1", "s", 5), Provenance("r2", "s", 1))
