"""Depth decoders: hand-computed SUN RGB-D values and the recording config's check."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from artmap.errors import ConfigError, InputError
from artmap.io.depth import DEPTH_DECODERS, decode_depth


def test_sunrgbd_rotates_right_by_three_bits() -> None:
    # 1234 mm is stored as (1234 << 3 | 1234 >> 13) & 0xFFFF = 9872
    raw = np.array([[9872, 0], [8, 0xFFFF]], dtype=np.uint16)  # 8 = 1 mm << 3
    np.testing.assert_array_equal(decode_depth(raw, "sunrgbd"), [[1234, 0], [1, 0xFFFF]])
    np.testing.assert_array_equal(decode_depth(raw), raw)  # linear: unchanged


@given(st.lists(st.integers(0, 0xFFFF), min_size=1, max_size=50))
def test_sunrgbd_inverts_its_encoding(mm: list[int]) -> None:
    a = np.array([mm], dtype=np.uint16)
    stored = ((a << np.uint16(3)) | (a >> np.uint16(13))).astype(np.uint16)
    np.testing.assert_array_equal(decode_depth(stored, "sunrgbd"), a)


def test_unknown_decoder_and_bad_images_are_one_clear_error() -> None:
    with pytest.raises(ConfigError, match=r"unknown 'bitshift'.*linear, sunrgbd"):
        decode_depth(np.zeros((2, 2), np.uint16), "bitshift")
    with pytest.raises(InputError, match="2-D uint16"):
        decode_depth(np.zeros((2, 2), np.float32), "sunrgbd")


def test_registered_decoder_is_used_by_the_recording_path() -> None:
    from types import SimpleNamespace

    from artmap.io.recording.config import RecordingConfig
    from artmap.io.recording.messages import array_to_image_fields, image_to_depth

    DEPTH_DECODERS["halve"] = lambda raw: raw // 2
    try:
        msg = SimpleNamespace(**array_to_image_fields(np.full((2, 3), 3000, np.uint16), "16UC1"))
        depth, scale = image_to_depth(msg, 0.001, "halve")
        assert scale == 0.001 and int(depth[0, 0]) == 1500
        assert RecordingConfig(depth_decoder="halve").depth_decoder == "halve"
    finally:
        del DEPTH_DECODERS["halve"]
    with pytest.raises(ValueError, match="unknown decoder"):
        RecordingConfig(depth_decoder="halve")
