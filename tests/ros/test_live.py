"""The ROS-independent live core (no ROS needed): mailbox, class filter, shutdown save."""

from __future__ import annotations

import time
from pathlib import Path

import pytest

pytest.importorskip("rosbags")

from artmap.io.map_yaml import load_map
from artmap.io.recording import InstanceIdSegmenter
from artmap.ros import LiveMapper, NodeParams

from ._frames import frame_messages, render


def test_live_mapper_maps_and_saves(tmp_path: Path) -> None:
    params = NodeParams(segmenter="instance-ids", output=str(tmp_path / "a.yaml"),
                        checkpoint_every_s=0.2)  # fmt: skip
    live = LiveMapper(params, segmenter=InstanceIdSegmenter())
    rendered = render(12)
    for r in rendered:
        msgs = frame_messages(r)
        live.add_tf(msgs["tf_static"], static=True)
        live.add_tf(msgs["tf"])
        live.set_camera_info(msgs["camera_info"])
        live.set_labels(msgs["labels"].data)
        live.submit(msgs["ids"], msgs["depth"], msgs["lidar"])
        time.sleep(0.08)
    deadline = time.time() + 10
    while live.processed + live.frames_dropped < len(rendered) and time.time() < deadline:
        time.sleep(0.05)
    assert live.processed > 0 and not live.skipped
    assert any(m.ns == "temporary" or m.ns == "stable" for m in live.markers())
    live.set_classes(["couch"])
    path = live.shutdown()
    m = load_map(path)
    assert m.artifacts and m.frame_id == "map"
    assert live.shutdown() == path  # idempotent
