"""The ROS-independent live core (no ROS needed): mailbox, class filter, shutdown save."""

from __future__ import annotations

from pathlib import Path

import pytest

pytest.importorskip("rosbags")

from artmap.io.map_yaml import load_map
from artmap.perception.instance_ids import InstanceIdSegmenter
from artmap.ros import LiveMapper, NodeParams
from tests._ros import feed_live

from ._frames import render


def test_live_mapper_maps_and_saves(tmp_path: Path) -> None:
    params = NodeParams(segmenter="instance-ids", output=str(tmp_path / "a.yaml"),
                        checkpoint_every_s=0.2)  # fmt: skip
    live = LiveMapper(params, segmenter=InstanceIdSegmenter())
    feed_live(live, render(12))
    assert live.processed == 12 and not live.skipped and live.frames_dropped == 0
    assert any(m.ns == "temporary" or m.ns == "stable" for m in live.markers())
    live.set_classes(["couch"])
    path = live.shutdown()
    m = load_map(path)
    assert m.artifacts and m.frame_id == "map"
    assert live.shutdown() == path  # idempotent


def test_live_final_save_failure_is_one_error_naming_the_checkpoint(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import artmap.mapper
    from artmap.errors import ArtmapError

    monkeypatch.setattr(artmap.mapper, "CHECKPOINT_MAX_SHARE", 0.0)  # exactly by frames

    out = tmp_path / "a.yaml"
    params = NodeParams(segmenter="instance-ids", output=str(out), checkpoint_every_s=1e9,
                        checkpoint_every_frames=1)  # fmt: skip
    live = LiveMapper(params, segmenter=InstanceIdSegmenter())
    feed_live(live, render(4))  # one frame at a time: no drops
    assert live.processed == 4 and live.mapper.last_checkpoint == out

    def disk_full(path: object) -> Path:
        raise OSError(28, "No space left on device")

    live.mapper.save = disk_full  # type: ignore[method-assign]
    with pytest.raises(ArtmapError) as info:
        live.shutdown()
    assert str(info.value) == (
        f"cannot save the map to {out}: No space left on device; "
        f"the last good checkpoint (4 frames) is {out}"
    )
    load_map(out)  # the checkpoint is intact


def test_live_segmenter_shares_the_mappers_class_filter(tmp_path: Path) -> None:
    """Built from the parameters, the segmenter filters with the mapper's ClassFilter, so a
    runtime class change (~set_classes) stops mask decoding of the dropped classes."""
    import numpy as np

    params = NodeParams(segmenter="instance-ids", classes=["chair"],
                        output=str(tmp_path / "a.yaml"))  # fmt: skip
    live = LiveMapper(params)
    try:
        assert live.segmenter.class_filter is live.mapper.class_filter
        live.set_labels('{"classes": {"1": "chair", "2": "couch"}}')
        ids = np.zeros((6, 6), np.uint16)
        ids[:2, :2], ids[4:, 4:] = 1, 2
        assert [d.class_name for d in live.segmenter.segment(ids)] == ["chair"]
        live.set_classes(["couch"])
        assert [d.class_name for d in live.segmenter.segment(ids)] == ["couch"]
        live.set_classes(None)
        assert [d.class_name for d in live.segmenter.segment(ids)] == ["chair", "couch"]
    finally:
        live.shutdown()


def test_live_frames_carry_the_pose_covariance_received(tmp_path: Path) -> None:
    from types import SimpleNamespace

    import numpy as np

    params = NodeParams(segmenter="instance-ids", output=str(tmp_path / "a.yaml"),
                        pose_covariance_topic="/amcl_pose")  # fmt: skip
    live = LiveMapper(params, segmenter=InstanceIdSegmenter())
    frames: list = []
    process = live.mapper.process

    def recording(frame, dets, **kw):  # type: ignore[no-untyped-def]
        frames.append(frame)
        return process(frame, dets, **kw)

    live.mapper.process = recording  # type: ignore[method-assign,assignment]
    rendered = render(2)
    C = np.diag([0.04, 0.04, 1e-4, 1e-5, 1e-5, 0.01])
    sec, nsec = divmod(rendered[0].frame.stamp, 10**9)
    live.add_pose_covariance(SimpleNamespace(
        header=SimpleNamespace(stamp=SimpleNamespace(sec=sec, nanosec=nsec)),
        pose=SimpleNamespace(covariance=list(C.reshape(-1))),
    ))  # fmt: skip
    feed_live(live, rendered)
    live.shutdown()
    assert len(frames) == 2
    assert np.array_equal(frames[0].pose_covariance, C)
    tol = int(params.pose_covariance_tolerance_s * 1e9)
    near = abs(rendered[1].frame.stamp - rendered[0].frame.stamp) <= tol
    assert (frames[1].pose_covariance is not None) == near


@pytest.mark.parametrize("frame_id", ["map", "odom"])
def test_the_map_topic_gives_the_mapper_its_static_map(
    tmp_path: Path, frame_id: str, caplog: pytest.LogCaptureFixture
) -> None:
    from artmap.core.occupancy import OccupancyMap
    from artmap.io.recording.occupancy import OCCUPANCY_GRID, grid_message_values
    from artmap.io.recording.writer import MessageBuilder
    from tests.io.recording.test_occupancy import example_walls, ros1_types

    grid = example_walls()
    grid = OccupancyMap(grid.cells, grid.resolution, grid.origin, frame_id)
    msg = MessageBuilder(ros1_types()).build(OCCUPANCY_GRID, grid_message_values(grid, 0))
    params = NodeParams(segmenter="instance-ids", output=str(tmp_path / "a.yaml"), sensors="lidar")
    live = LiveMapper(params, segmenter=InstanceIdSegmenter())
    with caplog.at_level("WARNING"):
        live.set_occupancy_grid(msg)
    feed_live(live, render(4))
    live.shutdown()
    if frame_id == "map":
        assert live.mapper.stats.lidar_static_returns > 0  # the room's walls behind the objects
    else:
        assert live.mapper.stats.lidar_static_returns == 0
        assert "the grid is in frame 'odom', the map frame is 'map'" in caplog.text
