"""Hypothesis over the CLI: random argv, config files and map files never escape ``main()``.

For every generated input: no exception leaves :func:`artmap.cli.main.main`, the exit
code is one the CLI documents, and stderr holds no traceback. Runs in-process in an
empty temporary folder (outputs of random ``-o`` values land there), in about 10 s.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from artmap.cli.main import main
from artmap.config import ArtmapConfig
from artmap.core.params import LIMITS

#: exit codes of README "Errors" and ``artmap.cli.main.main``
DOCUMENTED = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 130}
#: the commands fuzzed: those that fail or finish fast on bad input (not ui, demo, ...:
#: given valid defaults they serve or simulate for minutes)
COMMANDS = [["show"], ["merge"], ["config", "check"], ["config", "dump"], ["evaluate"], ["map"], ["segment"]]  # fmt: skip
OPTIONS = ["-o", "--out", "-c", "--config", "--sensors", "--metric", "--json", "--topics",
           "--segmenter", "--conf", "--iou", "--max-frames", "--distance-factor", "--help",
           "--list-topics", "--allow-frame-mismatch", "--bogus", "-v", "--version"]  # fmt: skip
WORDS = ["camera", "fusion", "xyz", "0", "-1", "1e309", "nan", "", ".", "..", "/", "/proc/x",
         "a.yaml", "m.yaml", "null", "onnx", "instance-ids", "--", "-", "\u00e9t\u00e9", "a b"]  # fmt: skip
SETTINGS = settings(
    max_examples=40,
    deadline=None,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)


@contextlib.contextmanager
def in_empty_folder() -> Iterator[Path]:
    old = Path.cwd()
    with tempfile.TemporaryDirectory(prefix="artmap-fuzz-") as tmp:
        os.chdir(tmp)
        try:
            yield Path(tmp)
        finally:
            os.chdir(old)


def check(argv: list[str], capsys) -> int:  # type: ignore[no-untyped-def]
    capsys.readouterr()
    code = main(argv)  # an exception escaping here fails the test with the input
    err = capsys.readouterr().err
    assert code in DOCUMENTED, (argv, code, err)
    assert "Traceback" not in err, (argv, err)
    if code not in (0, 2):  # a known error: one line (usage errors may print the help)
        assert len([ln for ln in err.splitlines() if ln.startswith("error: ")]) == 1, err
    return code


@SETTINGS
@given(
    command=st.sampled_from(COMMANDS),
    rest=st.lists(st.one_of(st.sampled_from(OPTIONS), st.sampled_from(WORDS), st.text(max_size=8)), max_size=6),
)  # fmt: skip
def test_random_argv(command: list[str], rest: list[str], capsys) -> None:  # type: ignore[no-untyped-def]
    with in_empty_folder():
        check(command + [a for a in rest if "\x00" not in a], capsys)


NUMBERS = st.one_of(
    st.integers(min_value=-(10**30), max_value=10**30),
    st.floats(allow_nan=True, allow_infinity=True),
    st.sampled_from([0, 1, 2, -1, 1e20, 1e-300, 10**20]),
)
VALUES = st.one_of(
    NUMBERS, st.booleans(), st.none(), st.text(max_size=5), st.lists(NUMBERS, max_size=3)
)


def config_dicts() -> st.SearchStrategy[dict[str, Any]]:
    sections = {
        name: st.dictionaries(st.sampled_from(sorted(fields)), VALUES, max_size=3)
        for name, fields in LIMITS.items()
        if name in ArtmapConfig.model_fields  # camera, lidar, fusion, manager
    }
    top = st.fixed_dictionaries(
        {},
        optional={**sections, "min_score": VALUES, "border_margin_px": VALUES, "sensors": VALUES},
    )
    return top


def dump(data: Any) -> str:
    return yaml.safe_dump(data)  # nan / inf as .nan / .inf, huge ints exactly


@SETTINGS
@given(data=config_dicts())
def test_random_config_files(data: dict[str, Any], capsys) -> None:  # type: ignore[no-untyped-def]
    with in_empty_folder() as tmp:
        path = tmp / "c.yaml"
        path.write_text(dump(data))
        code = check(["config", "check", str(path)], capsys)
        assert code in (0, 3)
        if code == 0:  # what check accepts is finite and inside the documented ranges
            for key, value in data.items():
                fields = value if key in LIMITS else {key: value}
                section = key if key in LIMITS else "mapper"
                for name, v in fields.items():
                    numeric = isinstance(v, (int, float)) and not isinstance(v, bool)
                    if name in LIMITS[section] and numeric:
                        assert LIMITS[section][name].holds(v), (key, name, v)


MAP_HEADER = "artmap_map: 1\nframe_id: map\n"
ARTIFACT = st.fixed_dictionaries(
    {"id": VALUES, "class": st.one_of(st.text(max_size=4), VALUES), "position": st.lists(NUMBERS, max_size=4),
     "radius": VALUES, "view_angle": VALUES, "variance": VALUES, "observations": VALUES,
     "first_seen": VALUES, "last_seen": VALUES},
)  # fmt: skip


@SETTINGS
@given(
    content=st.one_of(
        st.binary(max_size=300),
        st.lists(ARTIFACT, max_size=3).map(
            lambda a: (MAP_HEADER + dump({"artifacts": a})).encode()
        ),
        st.text(max_size=200).map(lambda t: (MAP_HEADER + t).encode("utf-8", "surrogatepass")),
    )
)
def test_random_map_files(content: bytes, capsys) -> None:  # type: ignore[no-untyped-def]
    with in_empty_folder() as tmp:
        path = tmp / "m.yaml"
        path.write_bytes(content)
        gt = tmp / "gt.yaml"
        gt.write_text(
            "frame_id: map\nobjects: [{class: chair, position: [0, 0, 0], radius: 0.3}]\n"
        )
        assert check(["show", str(path)], capsys) in (0, 4)
        assert check(["evaluate", str(path), str(gt)], capsys) in (0, 4, 8)
        assert check(["merge", str(path), str(path), "-o", str(tmp / "out.yaml")], capsys) in (0, 4)
