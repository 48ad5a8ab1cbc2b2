"""The TF buffer: chains, interpolation (slerp), extrapolation limits, motion compensation."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.io.recording import TfBuffer, TfLookupError
from artmap.sim.synthetic import base_pose

S = 1_000_000_000


def test_chain_and_interpolation() -> None:
    tf = TfBuffer()
    tf.set_transform("map", "base", 0, base_pose(0.0, 0.0, 0.0))
    tf.set_transform("map", "base", 2 * S, base_pose(2.0, 0.0, math.pi / 2))
    T_base_cam = np.eye(4)
    T_base_cam[:3, 3] = (0.5, 0.0, 1.0)
    tf.set_transform("base", "cam", 0, T_base_cam, static=True)
    T = tf.lookup("map", "base", S)
    assert np.allclose(T, base_pose(1.0, 0.0, math.pi / 4), atol=1e-12)
    T = tf.lookup("map", "cam", S)
    assert np.allclose(T, base_pose(1.0, 0.0, math.pi / 4) @ T_base_cam, atol=1e-12)
    assert np.allclose(tf.lookup("cam", "map", S) @ T, np.eye(4), atol=1e-12)


def test_extrapolation_limits_and_unknown_frames() -> None:
    tf = TfBuffer(max_extrapolation_s=0.1)
    tf.set_transform("map", "base", S, base_pose(1.0, 0.0, 0.0))
    tf.set_transform("map", "base", 2 * S, base_pose(2.0, 0.0, 0.0))
    assert np.allclose(tf.lookup("map", "base", 2 * S + S // 20)[0, 3], 2.0)
    with pytest.raises(TfLookupError, match="outside"):
        tf.lookup("map", "base", 3 * S)
    with pytest.raises(TfLookupError, match="not in the TF tree"):
        tf.lookup("map", "lidar", S)
    tf.set_transform("odom", "x", 0, np.eye(4), static=True)
    with pytest.raises(TfLookupError, match="not connected"):
        tf.lookup("map", "x", S)


def test_lookup_full_compensates_motion() -> None:
    tf = TfBuffer()
    tf.set_transform("map", "base", 0, base_pose(0.0, 0.0, 0.0))
    tf.set_transform("map", "base", S, base_pose(1.0, 0.0, 0.0))
    tf.set_transform("base", "lidar", 0, np.eye(4), static=True)
    tf.set_transform("base", "cam", 0, np.eye(4), static=True)
    # the scan at t=0.2 s, the image at t=0.6 s: the robot moved 0.4 m forward meanwhile
    T = tf.lookup_full("cam", int(0.6 * S), "lidar", int(0.2 * S), "map")
    assert np.allclose(T[:3, 3], (-0.4, 0.0, 0.0), atol=1e-12)
    assert np.allclose(tf.lookup("cam", "lidar", int(0.6 * S)), np.eye(4))


def test_cache_prunes_old_samples() -> None:
    tf = TfBuffer(cache_s=1.0)
    for k in range(10):
        tf.set_transform("map", "base", k * S, base_pose(float(k), 0.0, 0.0))
    with pytest.raises(TfLookupError):
        tf.lookup("map", "base", S)
    assert np.allclose(tf.lookup("map", "base", int(8.5 * S))[0, 3], 8.5)


def test_chain_and_edge_for_diagnostics() -> None:
    tf = TfBuffer()
    tf.set_transform("map", "base", 0, base_pose(0.0, 0.0, 0.0))
    tf.set_transform("map", "base", 2 * S, base_pose(1.0, 0.0, 0.0))
    tf.set_transform("base", "cam", 0, np.eye(4), static=True)
    tf.set_transform("odom", "lidar", 0, np.eye(4), static=True)
    assert tf.chain("cam") == ["cam", "base", "map"]
    assert tf.chain("lidar") == ["lidar", "odom"]  # a second tree: not connected to map
    assert tf.chain("map") == ["map"]
    assert tf.edge("base") == ("map", False, [0, 2 * S])
    assert tf.edge("cam") == ("base", True, [0])
    assert tf.edge("map") is None
