"""The fast map codec gives exactly what PyYAML gives (issue 10 item 11: 100k-artifact maps).

The writer must produce PyYAML's text for the entry lists; the reader must
return what the safe YAML loader returns, or None (then the YAML loader runs).
"""

from __future__ import annotations

import numpy as np
import yaml
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.core.artifact_map import ArtifactMap, Tombstone
from artmap.core.types import Artifact
from artmap.io import map_yaml
from artmap.io.map_text import parse_map_text
from artmap.io.map_yaml import map_to_dict

LOADER = yaml.SafeLoader  # the reference: pure-Python PyYAML
TRICKY = [
    "yes", "No", "ON", "off", "null", "~", "", "y", "0x1F", "012", "1_000", "1e5", "1.0e5",
    ".inf", "-.nan", "1:20", "2026-01-01", "'quoted'", "'it''s'", '"esc\\u00e9"', "a: b",
    "a #c", "#c", "[1]", "{a: 1}", "- x", "&a x", "*a", "!!str 5", "1.5", "-0", "+1", "0.", "tür",
]  # fmt: skip


def artifact(i: int, cls: str = "chair", x: float = 1.0) -> Artifact:
    return Artifact(
        id=i,
        class_name=cls,
        position=np.array([x, 2.0 / 3.0, 1e-7]),
        radius=0.35,
        view_angle=-2.5,
        variance=1e-5 * i,
        observations=12,
        first_seen=1_700_000_000_123_456_789,
        last_seen=1_700_000_009_000_000_000,
        stable=True,
        sensor_counts={"camera": 10, "lidar": i} if i % 2 else {},
    )


def a_map(classes: list[str], texts: list[str]) -> ArtifactMap:
    return ArtifactMap(
        artifacts=tuple(artifact(i, c, x=1e20 * i) for i, c in enumerate(classes)),
        frame_id="map",
        created="2026-01-01T00:00:00Z",
        config={"sensors": "fusion", "nested": {"a": [1, 2.5, "x"]}},
        tombstones=tuple(
            Tombstone(100 + i, t or "x", (1.0, -2.0, 0.5), 0.3, "2026-01-01T00:00:00Z", t, t)
            for i, t in enumerate(texts)
        ),
    )


def reference_text(m: ArtifactMap) -> str:
    data = map_to_dict(m)
    return map_yaml._HEADER + yaml.dump(
        data, Dumper=map_yaml._Dumper, sort_keys=False, allow_unicode=True
    )


def test_writer_matches_pyyaml_and_reader_matches_the_yaml_loader() -> None:
    m = a_map(["chair", "fire extinguisher", "tür", "yes", "a: b", "it's"], TRICKY)
    text = map_yaml.dumps_map(m)
    assert text == reference_text(m)
    assert parse_map_text(text, LOADER) == yaml.load(text, Loader=LOADER)
    assert map_to_dict(map_yaml.loads_map(text)) == map_to_dict(m)


def test_empty_lists_and_hand_edits_fall_back_or_agree() -> None:
    text = map_yaml.dumps_map(ArtifactMap(artifacts=()))
    assert text.endswith("artifacts: []\ntombstones: []\n")
    assert parse_map_text(text, LOADER) == yaml.load(text, Loader=LOADER)
    edited = map_yaml.dumps_map(a_map(["chair"], [])).replace(
        "  radius: 0.35\n", "  radius: 0.35 # m\n"
    )
    assert parse_map_text(edited, LOADER) is None  # a comment: the YAML loader's job
    assert parse_map_text(edited.replace("\n", "\r\n"), LOADER) is None


@settings(max_examples=150, deadline=None)
@given(
    line=st.integers(0, 10**6),
    token=st.one_of(st.sampled_from(TRICKY), st.text(max_size=8)),
)
def test_any_one_line_edit_parses_as_yaml_does_or_falls_back(line: int, token: str) -> None:
    lines = map_yaml.dumps_map(a_map(["chair", "plant"], ["ops"])).split("\n")
    i = line % len(lines)
    key, sep, _ = lines[i].partition(": ")
    lines[i] = key + sep + token if sep else token
    text = "\n".join(lines)
    fast = parse_map_text(text, LOADER)
    if fast is None:
        return
    assert fast == yaml.load(text, Loader=LOADER)


printable = st.text(
    st.characters(blacklist_categories=("Cc", "Cs", "Zl", "Zp")), min_size=1, max_size=30
)


@settings(max_examples=100, deadline=None)
@given(classes=st.lists(printable, max_size=4), texts=st.lists(printable, max_size=3))
def test_any_printable_text_round_trips(classes: list[str], texts: list[str]) -> None:
    m = a_map(classes, texts)
    text = map_yaml.dumps_map(m)
    assert yaml.load(text, Loader=LOADER) == map_to_dict(m)  # what PyYAML reads back
    fast = parse_map_text(text, LOADER)
    assert fast is None or fast == map_to_dict(m)
