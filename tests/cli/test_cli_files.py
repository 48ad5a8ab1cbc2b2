"""Bad input files and unwritable outputs are one line and a documented exit code (issue 10).

Item 6: a non-UTF-8, binary or non-YAML file, in every command that reads one.
Item 7: an output under /proc, under a regular file (fails for root too), or on a
full disk (``os.fsync`` raising ENOSPC), in every command that writes.
Item 9: ``evaluate`` refuses a map and ground truth in different frames.
"""

from __future__ import annotations

import errno
import os
import time
from pathlib import Path

import numpy as np
import pytest

from artmap.cli.main import main
from artmap.core.artifact_map import ArtifactMap
from artmap.core.types import Artifact
from artmap.errors import OutputError
from artmap.io.map_yaml import save_map

LATIN1 = "# caf\xe9 (Latin-1)\nsensors: fusion\n".encode("latin-1")  # byte 5 is 0xe9


@pytest.fixture
def files(tmp_path: Path) -> dict[str, Path]:
    art = Artifact(1, "chair", np.array([1.0, 2.0, 0.4]), 0.3, 0.0, 0.001, 5, 0, 1, True, {})
    f = {
        "map": save_map(ArtifactMap((art,)), tmp_path / "map.yaml"),
        "odom": save_map(ArtifactMap((art,), frame_id="odom"), tmp_path / "odom.yaml"),
        "gt": tmp_path / "gt.yaml",
        "latin1": tmp_path / "latin1.yaml",
        "binary": tmp_path / "binary.yaml",
        "badyaml": tmp_path / "bad.yaml",
        "names": tmp_path / "names.txt",
        "file": tmp_path / "plain.txt",
        "rec": tmp_path / "rec.bag",
        "img": tmp_path / "img.png",
    }
    f["gt"].write_text(
        "frame_id: map\nobjects:\n- {class: chair, position: [1, 2, 0.4], radius: 0.3}\n"
    )
    f["latin1"].write_bytes(LATIN1)
    f["binary"].write_bytes(bytes(range(128, 256)) * 8)  # 0x80 first: never UTF-8
    f["badyaml"].write_text("a: [1, 2\n")
    f["names"].write_bytes(b"chair\nsof\xe4\n")
    f["file"].write_text("not a folder\n")
    f["rec"].write_bytes(b"\x00" * 64)
    f["img"].write_bytes(b"\x89PNG" + b"\x00" * 60)
    return f


def one_error_line(capsys) -> str:  # type: ignore[no-untyped-def]
    err = capsys.readouterr().err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.startswith("error: ")]
    assert len(lines) == 1, err
    return lines[0]


#: (argv with F for the bad file, exit code): every command that reads a user's file
READERS = [
    (["show", "F"], 4),
    (["merge", "F", "{map}", "-o", "{tmp}/m.yaml"], 4),
    (["config", "check", "F"], 3),
    (["config", "dump", "-c", "F"], 3),
    (["example", "--frames", "2", "-c", "F", "-o", "{tmp}/ex"], 3),
    (["map", "{rec}", "-c", "F", "-o", "{tmp}/m"], 3),
    (["map", "{rec}", "--topics", "F", "-o", "{tmp}/m"], 7),
    (["map", "{rec}", "--segmenter", "instance-ids", "--names", "F", "-o", "{tmp}/m"], 3),
    (["evaluate", "F", "{gt}"], 4),
    (["evaluate", "{map}", "F"], 8),
    (["simulate", "--world", "F", "-o", "{tmp}/s"], 3),
    (["simulate", "--profile", "F", "-o", "{tmp}/s"], 3),
    (["simulate", "-c", "F", "-o", "{tmp}/s"], 3),
    (["experiment", "-w", "F", "-o", "{tmp}/e"], 3),
]


def concrete(argv: list[str], bad: Path, files: dict[str, Path]) -> list[str]:
    subs = {"{tmp}": str(files["map"].parent), **{f"{{{k}}}": str(v) for k, v in files.items()}}
    out = []
    for a in argv:
        a = str(bad) if a == "F" else a
        for key, value in subs.items():
            a = a.replace(key, value)
        out.append(a)
    return out


@pytest.mark.parametrize(("argv", "code"), READERS, ids=[" ".join(a[:3]) for a, _ in READERS])
def test_a_non_utf8_file_is_one_line_naming_it(argv, code, files, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(concrete(argv, files["latin1"], files)) == code
    line = one_error_line(capsys)
    assert str(files["latin1"]) in line
    assert "is not UTF-8 text (byte 5: 0xe9)" in line


@pytest.mark.parametrize(
    ("argv", "code"), READERS[::3], ids=[" ".join(a[:3]) for a, _ in READERS[::3]]
)
def test_binary_and_non_yaml_files_are_one_line(argv, code, files, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(concrete(argv, files["binary"], files)) == code
    assert "is not UTF-8 text (byte 0: 0x80)" in one_error_line(capsys)
    assert main(concrete(argv, files["badyaml"], files)) == code
    line = one_error_line(capsys)
    assert "is not valid YAML: " in line and "line 2, column 1" in line


@pytest.mark.parametrize("name", ["names.txt", "names.yaml", "names.json"])
def test_a_non_utf8_names_file_is_one_perception_error(name: str, tmp_path: Path) -> None:
    from artmap.perception.errors import PerceptionError
    from artmap.perception.names import load_names_file, resolve_aliases

    path = tmp_path / name
    path.write_bytes(b"chair\nsof\xe4\n")
    with pytest.raises(PerceptionError) as exc:
        load_names_file(path)
    assert (
        str(exc.value)
        == f"names file {path} is not UTF-8 text (byte 9: 0xe4); is it the right file?"
    )
    with pytest.raises(PerceptionError, match=r"alias file .* is not UTF-8 text"):
        resolve_aliases(path)
    path.write_text("[chair, sofa\n")
    if name != "names.txt":
        with pytest.raises(
            PerceptionError, match=r"names\.(yaml|json)(: invalid JSON| is not valid YAML)"
        ):
            load_names_file(path)


#: every command that writes an output folder or file, {T} the target
WRITERS = [
    ["example", "--frames", "2", "-o", "{T}"],
    ["merge", "{map}", "{map}", "-o", "{T}/merged.yaml"],
    ["map", "{rec}", "--segmenter", "null", "-o", "{T}"],
    ["evaluate", "{map}", "{gt}", "-o", "{T}"],
    ["demo", "-o", "{T}"],
    ["simulate", "-o", "{T}"],
    ["experiment", "--seeds", "1", "-o", "{T}"],
    ["segment", "{img}", "--segmenter", "null", "-o", "{T}"],
]


@pytest.mark.parametrize("argv", WRITERS, ids=[a[0] for a in WRITERS])
@pytest.mark.parametrize("where", ["under-a-file", "proc"])
def test_an_unwritable_output_fails_at_once_in_one_line(argv, where, files, capsys) -> None:  # type: ignore[no-untyped-def]
    target = f"{files['file']}/out" if where == "under-a-file" else "/proc/artmap-test/out"
    t0 = time.perf_counter()
    code = main(concrete([a.replace("{T}", target) for a in argv], files["map"], files))
    seconds = time.perf_counter() - t0
    assert code == OutputError.exit_code == 9
    line = one_error_line(capsys)
    assert line.startswith(f"error: cannot write {target}")
    reason = "Not a directory" if where == "under-a-file" else "No such file or directory"
    assert line.endswith(f": {reason}")
    assert seconds < 30  # checked before the work: demo mapped for 184 s before failing


def full_disk(monkeypatch) -> None:  # type: ignore[no-untyped-def]
    def fsync(fd: int) -> None:
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(os, "fsync", fsync)


def test_a_full_disk_on_merge_is_one_line_and_keeps_the_map(files, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    before = files["map"].read_bytes()
    full_disk(monkeypatch)
    assert main(["merge", str(files["map"]), str(files["map"])]) == 9
    assert one_error_line(capsys) == f"error: cannot write {files['map']}: No space left on device"
    assert files["map"].read_bytes() == before


def test_a_full_disk_on_evaluate_names_the_output(files, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    out = files["map"].parent / "ev"
    out.mkdir()
    full_disk(monkeypatch)
    assert main(["evaluate", str(files["map"]), str(files["gt"]), "-o", str(out)]) == 9
    assert one_error_line(capsys) == f"error: cannot write {out}: No space left on device"


def test_any_other_os_error_is_one_line(files, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import artmap.io.map_yaml

    def load_map(path):  # type: ignore[no-untyped-def]
        raise OSError(errno.EIO, os.strerror(errno.EIO), "/dev/sdz")

    monkeypatch.setattr(artmap.io.map_yaml, "load_map", load_map)
    assert main(["show", str(files["map"])]) == 9
    assert one_error_line(capsys) == "error: I/O error on /dev/sdz: Input/output error"


def test_evaluate_refuses_an_odom_map_against_map_ground_truth(files, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["evaluate", str(files["odom"]), str(files["gt"])]) == 8
    line = one_error_line(capsys)
    assert f"{files['odom']} is in frame 'odom'" in line
    assert f"the ground truth {files['gt']} is in 'map'" in line
    assert "--allow-frame-mismatch" in line
    assert main(["evaluate", str(files["map"]), str(files["gt"]), "--json"]) == 0
    capsys.readouterr()
    argv = ["evaluate", str(files["odom"]), str(files["gt"]), "--allow-frame-mismatch", "--json"]
    assert main(argv) == 0
    captured = capsys.readouterr()
    assert "warning: comparing a map in 'odom' with ground truth in 'map'" in captured.err
    assert '"found": 1' in captured.out  # the one chair, at the same coordinates
