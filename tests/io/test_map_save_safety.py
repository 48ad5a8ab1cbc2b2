"""Saving a map never loses the old one (issue 10, items 3, 4 and 8).

``save_map`` validates what it writes with the loader's checks (so it never
writes a map it cannot read back), keeps the file's permission bits, and on a
full disk leaves the old map byte-for-byte and no temp or backup debris.
"""

from __future__ import annotations

import errno
import os
import stat
from collections.abc import Iterator
from pathlib import Path

import numpy as np
import pytest
import yaml

from artmap.core.artifact_map import ArtifactMap, Tombstone
from artmap.core.types import Artifact
from artmap.errors import MapFormatError
from artmap.io import atomic
from artmap.io.map_yaml import load_map, map_to_dict, save_map, text_problem
from artmap.io.recording.markers import class_color
from artmap.io.yamlfile import SAFE_LOADER


def artifact(i: int, cls: str = "chair", variance: float = 1e-4) -> Artifact:
    return Artifact(
        id=i,
        class_name=cls,
        position=np.array([1.0, 2.0, 0.5]),
        radius=0.3,
        view_angle=0.5,
        variance=variance,
        observations=3,
        first_seen=0,
        last_seen=10,
        stable=True,
        sensor_counts={"camera": 3},
    )


def a_map(*artifacts: Artifact, tombstones: tuple[Tombstone, ...] = ()) -> ArtifactMap:
    return ArtifactMap(artifacts=artifacts or (artifact(1),), tombstones=tombstones)


@pytest.fixture
def saved(tmp_path: Path) -> Iterator[tuple[Path, bytes]]:
    path = save_map(a_map(), tmp_path / "artifacts.yaml")
    yield path, path.read_bytes()


def assert_untouched(path: Path, before: bytes) -> None:
    assert path.read_bytes() == before
    assert sorted(os.listdir(path.parent)) == [path.name]  # no temp, no partial backup


# ---------------------------------------------------------------------------- validation


@pytest.mark.parametrize(
    ("bad", "message"),
    [
        (a_map(artifact(1, variance=float("inf"))), r"artifacts\[0\]\.variance: .*finite"),
        (a_map(artifact(1, cls="\ud800")), r"artifacts\[0\]\.class: .*lone surrogate"),
        (a_map(artifact(1, cls="a\x85b")), r"artifacts\[0\]\.class: .*U\+0085"),
        (
            a_map(tombstones=(Tombstone(2, "x", (0.0, float("nan"), 0.0), 0.1, "t"),)),
            r"tombstones\[0\]\.position",
        ),
        (
            a_map(tombstones=(Tombstone(2, "x", (0.0, 0.0, 0.0), 0.1, "t", reason="a\u2028b"),)),
            r"tombstones\[0\]\.reason: .*U\+2028",
        ),
    ],
)
def test_a_map_that_would_not_load_back_is_refused_before_writing(
    saved: tuple[Path, bytes], bad: ArtifactMap, message: str
) -> None:
    path, before = saved
    with pytest.raises(MapFormatError, match=rf"^refusing to save {path}: {message}"):
        save_map(bad, path, backup=True)
    assert_untouched(path, before)


def test_loading_checks_tombstones_and_text_fields(tmp_path: Path) -> None:
    data = map_to_dict(a_map(tombstones=(Tombstone(2, "x", (0.0, 0.0, 0.0), 0.1, "t"),)))
    path = tmp_path / "m.yaml"
    for field, value, message in [
        ("radius", float("inf"), r"tombstones\[0\]\.radius"),
        ("position", [0.0, float("nan"), 0.0], r"tombstones\[0\]\.position"),
        ("class", "a\x85b", r"tombstones\[0\]\.class: a control character \(U\+0085\)"),
    ]:
        bad = {**data, "tombstones": [{**data["tombstones"][0], field: value}]}
        path.write_text(yaml.safe_dump(bad))
        with pytest.raises(MapFormatError, match=message):
            load_map(path)


def test_text_problem_names_the_character() -> None:
    assert text_problem("Feuerlöscher 🧯 e\u0301") is None
    assert text_problem("tab\there") == "a control character (U+0009) at position 3 is not allowed"
    assert text_problem("x\udc80") == "a lone surrogate (U+DC80) at position 1 is not allowed"
    assert text_problem("\u2029") is not None and text_problem("\x9f") is not None


def test_class_colour_of_any_string_does_not_raise() -> None:
    assert class_color("\ud800") in class_color.__globals__["_PALETTE"]


def test_the_c_yaml_backend_is_used_when_available() -> None:
    if getattr(yaml, "__with_libyaml__", False):
        assert SAFE_LOADER is yaml.CSafeLoader
    else:  # pragma: no cover - PyYAML built without libyaml
        assert SAFE_LOADER is yaml.SafeLoader


# ---------------------------------------------------------------------------- file modes


def test_a_rewritten_map_keeps_its_mode(saved: tuple[Path, bytes]) -> None:
    path, _ = saved
    path.chmod(0o640)
    save_map(a_map(artifact(1), artifact(2)), path, backup=True)
    assert stat.S_IMODE(path.stat().st_mode) == 0o640
    assert stat.S_IMODE(path.with_name(path.name + "~").stat().st_mode) == 0o640


@pytest.mark.parametrize(("umask", "mode"), [(0o022, 0o644), (0o077, 0o600), (0o002, 0o664)])
def test_a_new_map_honours_the_umask(tmp_path: Path, umask: int, mode: int) -> None:
    old = os.umask(umask)
    try:
        path = save_map(a_map(), tmp_path / "new.yaml")
    finally:
        os.umask(old)
    assert stat.S_IMODE(path.stat().st_mode) == mode


# ---------------------------------------------------------------------------- full disk


def test_full_disk_while_writing_keeps_the_old_map(
    saved: tuple[Path, bytes], monkeypatch: pytest.MonkeyPatch
) -> None:
    path, before = saved

    def no_space(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.os, "fsync", no_space)
    with pytest.raises(OSError, match="No space left"):
        save_map(a_map(artifact(1), artifact(2)), path)
    monkeypatch.undo()
    assert_untouched(path, before)


def test_full_disk_while_backing_up_leaves_no_partial_backup(
    saved: tuple[Path, bytes], monkeypatch: pytest.MonkeyPatch
) -> None:
    path, before = saved

    def half_copy(src: str, dst: str) -> None:
        Path(dst).write_bytes(Path(src).read_bytes()[:10])  # what was written before ENOSPC
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(atomic.shutil, "copy2", half_copy)
    with pytest.raises(OSError, match="No space left"):
        save_map(a_map(artifact(1), artifact(2)), path, backup=True)
    monkeypatch.undo()
    assert_untouched(path, before)  # in particular no 0-byte .artifacts.yaml.*.bak


@pytest.mark.skipif(os.geteuid() == 0, reason="root writes into read-only folders")
def test_read_only_folder_keeps_the_old_map(saved: tuple[Path, bytes]) -> None:
    path, before = saved
    path.parent.chmod(0o555)
    try:
        with pytest.raises(PermissionError):
            save_map(a_map(artifact(1), artifact(2)), path)
    finally:
        path.parent.chmod(0o755)
    assert_untouched(path, before)


def test_broken_yaml_text_is_one_line() -> None:
    from artmap.io.map_yaml import loads_map

    with pytest.raises(MapFormatError) as exc:
        loads_map("artmap_map: 1\nframe_id: [x\n", "m.yaml")
    msg = str(exc.value)  # libyaml: "did not find expected ',' or ']' at line 3, column 1 (...)"
    assert msg.startswith("m.yaml: not valid YAML: ") and "at line 3, column 1" in msg
    assert "\n" not in msg
