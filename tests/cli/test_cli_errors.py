"""Every error a user can cause is one line and a documented exit code, never a traceback.

Usage errors (issue 10, item 5), help texts that keep their square brackets
(issue 15), and error lines that keep theirs.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from artmap.cli.main import USAGE_EXIT_CODE, main

#: the repros of issue 10, item 5 (7 of 7 were tracebacks with typer 0.29), and a few more
USAGE_ERRORS = [
    (["show"], "Missing argument 'path'"),
    (["example", "--frames", "0"], "Invalid value for '--frames'"),
    (["--bogus"], "No such option: --bogus"),
    (["nosuchcmd"], "No such command 'nosuchcmd'"),
    (["example", "--sensors", "xyz"], "'xyz' is not one of 'camera', 'lidar', 'fusion'"),
    (["config", "check"], "Missing argument 'path'"),
    (["evaluate", "--metric"], "Option '--metric' requires an argument"),
    (["merge", "a.yaml"], "Missing argument 'update'"),
    (["config", "dump", "--sensors"], "Option '--sensors' requires an argument"),
    (["map", "x.bag", "--conf", "2"], "Invalid value for '--conf'"),
]


def artmap_exe() -> list[str]:
    """The installed console script (as a user runs it), else ``python -m``."""
    exe = Path(sys.executable).parent / "artmap"
    if exe.exists():
        return [str(exe)]
    found = shutil.which("artmap")
    return [found] if found else [sys.executable, "-m", "artmap.cli.main"]


def run_artmap(*args: str, cwd: Path | None = None) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*artmap_exe(), *args], capture_output=True, text=True, cwd=cwd, timeout=120
    )


def error_lines(stderr: str) -> list[str]:
    return [line for line in stderr.splitlines() if line.strip()]


@pytest.mark.parametrize(("argv", "message"), USAGE_ERRORS)
def test_usage_error_is_one_line_and_exit_2_in_process(argv, message, capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(argv) == USAGE_EXIT_CODE == 2
    err = capsys.readouterr().err
    lines = error_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith("error: ") and message in lines[0]
    assert "Traceback" not in err
    if "requires an argument" not in message:  # the parser has no command context there
        command = " ".join(
            a for a in argv[:2] if a in ("show", "example", "merge", "map", "config", "check")
        )
        assert lines[0].endswith(f"(try '{' '.join(['artmap', command]).strip()} --help')"), lines


@pytest.mark.parametrize(("argv", "message"), USAGE_ERRORS[:7])
def test_usage_error_is_one_line_and_exit_2_from_the_console_script(argv, message) -> None:  # type: ignore[no-untyped-def]
    res = run_artmap(*argv)
    assert res.returncode == 2, res.stderr
    assert "Traceback" not in res.stderr
    lines = error_lines(res.stderr)
    assert len(lines) == 1 and message in lines[0], res.stderr
    assert "--help'" in lines[0] or "requires an argument" in lines[0]


def test_no_arguments_prints_the_help_and_exits_2(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main([]) == 2
    err = capsys.readouterr().err
    assert "Usage: artmap" in err and "Commands:" in err and "Traceback" not in err


def test_version_and_help_exit_0(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["--version"]) == 0
    assert main(["config", "--help"]) == 0
    assert "check" in capsys.readouterr().out


def test_help_keeps_square_brackets(capsys) -> None:  # type: ignore[no-untyped-def]
    assert main(["map", "--help"]) == 0
    out = capsys.readouterr().out
    assert "Fixed frame [map]." in out
    assert "Robot base frame [base_link]." in out
    assert "tolerance [s]." in out  # was "tolerance ." with rich markup
    assert "[s, wall clock" in out


def test_every_command_has_plain_help(capsys) -> None:  # type: ignore[no-untyped-def]
    import typer.main

    from artmap.cli.main import app

    group = typer.main.get_command(app)
    names = sorted(group.commands)  # type: ignore[attr-defined]
    assert {"map", "show", "merge", "example", "demo", "evaluate", "config"} <= set(names)
    for name in names:
        assert main([name, "--help"]) == 0, name
        out = capsys.readouterr().out
        assert out.startswith(f"Usage: artmap {name}"), name


def test_segmenter_help_lists_the_registry(capsys) -> None:  # type: ignore[no-untyped-def]
    from artmap.perception import available_segmenters

    assert main(["map", "--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    names = available_segmenters()
    assert {"onnx", "ultralytics", "null", "instance-ids"} <= set(names)
    assert "Segmenter backend: " + " | ".join(names) + "." in text
    assert main(["segment", "--help"]) == 0  # image files only: no recording-only backend
    text = " ".join(capsys.readouterr().out.split())
    assert "Segmenter backend: null | onnx | ultralytics." in text


def test_error_line_keeps_square_brackets(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    bad = tmp_path / "cfg[x].yaml"
    bad.write_text("fusion: {min_c: 9}\n")
    assert main(["config", "check", str(bad)]) == 3
    (line,) = error_lines(capsys.readouterr().err)
    assert f"{bad}" in line and "min_c" in line


def test_the_root_help_documents_the_exit_codes(capsys) -> None:  # type: ignore[no-untyped-def]
    from artmap.errors import ConfigError, MapFormatError, OutputError

    assert main(["--help"]) == 0
    text = " ".join(capsys.readouterr().out.split())
    assert f"{ConfigError.exit_code} config, {MapFormatError.exit_code} map file" in text
    assert f"{OutputError.exit_code} an output that cannot be written" in text
    assert "130 interrupted" in text


def test_ctrl_c_is_exit_130_without_a_traceback(tmp_path: Path, monkeypatch, capsys) -> None:  # type: ignore[no-untyped-def]
    import artmap.io.map_yaml

    def interrupted(path):  # type: ignore[no-untyped-def]
        raise KeyboardInterrupt

    monkeypatch.setattr(artmap.io.map_yaml, "load_map", interrupted)
    assert main(["show", str(tmp_path / "m.yaml")]) == 130
    assert "Traceback" not in capsys.readouterr().err
