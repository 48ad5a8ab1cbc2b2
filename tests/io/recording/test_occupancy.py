"""The OccupancyGrid on /map of a recording: converted, and written by ``artmap map``."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest
import yaml

from artmap.cli import main as cli
from artmap.core.occupancy import OccupancyMap
from artmap.io.recording.occupancy import (
    OCCUPANCY_GRID,
    find_map_topic,
    grid_from_message,
    grid_message_values,
    occupancy_from_recording,
)
from artmap.io.recording.readers import TopicInfo
from artmap.io.recording.writer import MessageBuilder, RecordingWriter, header

Image = pytest.importorskip("PIL.Image")


def ros1_types():  # type: ignore[no-untyped-def]
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.ROS1_NOETIC)


def grid_values(data: list[int], width: int, height: int, *, yaw: float = 0.0,
                origin: tuple[float, float] = (1.0, 2.0), stamp: int = 0) -> dict:  # fmt: skip
    """A nav_msgs/OccupancyGrid as plain values (0.05 m cells)."""
    return {
        "header": header(stamp, "map"),
        "info": {
            "resolution": 0.05,
            "width": width,
            "height": height,
            "origin": {
                "position": {"x": origin[0], "y": origin[1], "z": 0.0},
                "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2), "w": math.cos(yaw / 2)},
            },
        },
        "data": np.array(data, dtype=np.int8),
    }


def test_message_becomes_a_grid_row_0_lowest_y() -> None:
    values = grid_values([0, 100, -1, 50, 0, -7], 3, 2, yaw=math.pi / 2)
    msg = MessageBuilder(ros1_types()).build(OCCUPANCY_GRID, values)
    grid = grid_from_message(msg)
    assert grid.cells.tolist() == [[0, 100, -1], [50, 0, -1]]  # -7: unknown too
    assert grid.resolution == 0.05  # the float32 0.0500000007 read back as written
    assert grid.origin[:2] == (1.0, 2.0) and grid.origin[2] == pytest.approx(math.pi / 2)
    assert grid.frame_id == "map"
    assert grid.image().tolist() == [[205, 254, 205], [254, 0, 205]]


def test_short_data_is_an_error() -> None:
    from artmap.io.recording import RecordingError

    msg = MessageBuilder(ros1_types()).build(OCCUPANCY_GRID, grid_values([0, 0, 0], 2, 2))
    with pytest.raises(RecordingError, match="3 cells for a 2 x 2 grid"):
        grid_from_message(msg)


def test_map_topic_is_slash_map_never_a_costmap() -> None:
    def topics(*names: str) -> dict[str, TopicInfo]:
        return {n: TopicInfo(n, OCCUPANCY_GRID, 1) for n in names}

    assert find_map_topic(topics("/move_base/global_costmap/costmap", "/map")) == "/map"
    assert find_map_topic(topics("/robot1/map", "/robot1/costmap")) == "/robot1/map"
    assert find_map_topic(topics("/robot1/map", "/robot2/map")) is None  # ambiguous
    assert find_map_topic(topics("/move_base/global_costmap/costmap")) is None
    assert find_map_topic({"/map": TopicInfo("/map", "std_msgs/msg/String", 3)}) is None


def test_latest_map_of_a_ros2_bag(tmp_path: Path) -> None:
    bag = tmp_path / "bag"
    with RecordingWriter(bag) as w:
        w.write("/map", OCCUPANCY_GRID, 1, grid_values([0] * 4, 2, 2, stamp=1))
        w.write("/costmap", OCCUPANCY_GRID, 2, grid_values([100] * 9, 3, 3, stamp=2))
        w.write("/map", OCCUPANCY_GRID, 3, grid_values([100, 0, 0, 0, 0, 0], 3, 2, stamp=3))
    found = occupancy_from_recording(bag)
    assert found is not None
    topic, grid = found
    assert topic == "/map" and grid.cells.tolist() == [[100, 0, 0], [0, 0, 0]]


@pytest.fixture
def map_command() -> None:
    """``artmap map`` registered (as tests/io/recording/test_cli_map.py does)."""
    if not any(c.name == "map" for c in cli.app.registered_commands):
        from artmap.cli import map_commands

        map_commands.register(cli.app, cli.console)


def with_map(src: Path, dst: Path, grid: dict) -> Path:
    """A copy of the ROS 1 bag ``src`` with ``grid`` (any values, even invalid) on /map."""
    from rosbags.rosbag1 import Reader, Writer

    ts = ros1_types()
    data = ts.serialize_ros1(MessageBuilder(ts).build(OCCUPANCY_GRID, grid), OCCUPANCY_GRID)
    with Reader(src) as r, Writer(dst) as w:
        conns = {
            c.id: w.add_connection(
                c.topic,
                c.msgtype,
                msgdef=c.msgdef.data,
                md5sum=c.digest,
                latching=getattr(c.ext, "latching", None),
            )
            for c in r.connections
        }
        first = None
        for c, t, raw in r.messages():
            first = t if first is None else first
            w.write(conns[c.id], t, raw)
        w.write(w.add_connection("/map", OCCUPANCY_GRID, typestore=ts, latching=1), first, data)
    return dst


def test_map_command_writes_the_occupancy_map_and_prints_the_ui_command(
    rendered: list, tmp_path: Path, capsys: pytest.CaptureFixture, map_command: None
) -> None:
    from artmap.io.recording import write_recording
    from artmap.ui.occupancy import load_occupancy

    # 4 x 3 cells, turned 90 deg: a wall along the last row (highest y), the rest free
    cells = np.array([[0] * 4, [0] * 4, [100] * 4], dtype=np.int8)
    grid = OccupancyMap(cells, 0.05, (-1.0, -2.0, math.pi / 2))
    bag = write_recording(tmp_path / "with_map.bag", rendered[:3], occupancy=grid)
    out = tmp_path / "out"
    rc = cli.main(["map", str(bag), "-o", str(out), "--segmenter", "instance-ids",
                   "--max-frames", "3", "--no-markers"])  # fmt: skip
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"artmap ui {out}/artifacts.yaml --map {out}/occupancy.yaml" in lines
    meta = yaml.safe_load((out / "occupancy.yaml").read_text())
    assert meta["origin"] == [-1.0, -2.0, pytest.approx(math.pi / 2, abs=1e-9)]
    assert meta["resolution"] == 0.05 and meta["image"] == "occupancy.pgm"
    loaded = load_occupancy(out / "occupancy.yaml")
    assert (loaded.width, loaded.height) == (4, 3)
    with Image.open(out / "occupancy.pgm") as im:
        assert np.asarray(im).tolist() == [[0] * 4, [254] * 4, [254] * 4]


def test_grid_survives_the_message_round_trip() -> None:
    cells = np.array([[-1, 0, 100], [37, 0, 0]], dtype=np.int8)
    grid = OccupancyMap(cells, 0.1, (0.5, -0.25, -0.3), "odom")
    msg = MessageBuilder(ros1_types()).build(OCCUPANCY_GRID, grid_message_values(grid, 7))
    back = grid_from_message(msg)
    assert back.cells.tolist() == cells.tolist() and back.frame_id == "odom"
    assert back.resolution == 0.1
    assert back.origin == pytest.approx((0.5, -0.25, -0.3), abs=1e-12)


def test_map_command_without_a_map_prints_the_plain_ui_command(
    ros1_bag: Path, tmp_path: Path, capsys: pytest.CaptureFixture, map_command: None
) -> None:
    out = tmp_path / "out"
    rc = cli.main(["map", str(ros1_bag), "-o", str(out), "--segmenter", "instance-ids",
                   "--max-frames", "2", "--no-markers"])  # fmt: skip
    assert rc == 0
    lines = capsys.readouterr().out.splitlines()
    assert f"artmap ui {out}/artifacts.yaml" in lines
    assert not (out / "occupancy.yaml").exists()


def test_a_broken_map_costs_only_the_grid(
    ros1_bag: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture, map_command: None
) -> None:
    values = grid_values([0] * 5, 2, 3)  # 5 cells for a 2 x 3 grid
    bag = with_map(ros1_bag, tmp_path / "bad_map.bag", values)
    out = tmp_path / "out"
    rc = cli.main(["map", str(bag), "-o", str(out), "--segmenter", "instance-ids",
                   "--max-frames", "2", "--no-markers"])  # fmt: skip
    assert rc == 0 and (out / "artifacts.yaml").is_file()
    assert not (out / "occupancy.yaml").exists()
    assert "occupancy map not written: OccupancyGrid: 5 cells for a 2 x 3 grid" in caplog.text


def example_walls(frame_id: str = "map") -> OccupancyMap:
    """The example room's four walls (12 x 8 m, 0.1 m thick) on a 0.05 m grid from (-1, -1)."""
    cells = np.zeros((200, 280), dtype=np.int8)
    x = -1.0 + 0.05 * (np.arange(280) + 0.5)
    y = -1.0 + 0.05 * (np.arange(200) + 0.5)
    cells[:, ((x > -0.1) & (x < 0.0)) | ((x > 12.0) & (x < 12.1))] = 100
    cells[((y > -0.1) & (y < 0.0)) | ((y > 8.0) & (y < 8.1)), :] = 100
    return OccupancyMap(cells, 0.05, (-1.0, -1.0, 0.0), frame_id)


@pytest.mark.parametrize("frame_id", ["map", "odom"])
def test_artmap_map_gives_the_mapper_the_recordings_map_for_the_lidar(
    rendered: list, tmp_path: Path, frame_id: str, caplog: pytest.LogCaptureFixture
) -> None:
    from artmap.config import config_from_dict
    from artmap.io.recording import write_recording
    from artmap.io.recording.mapping import map_recording
    from artmap.mapper import Mapper
    from artmap.perception.instance_ids import InstanceIdSegmenter

    bag = write_recording(tmp_path / "walls.bag", rendered[:4], occupancy=example_walls(frame_id))
    mapper = Mapper(config_from_dict({"sensors": "lidar", "manager": {"stabilizer": "inline"}}))
    with caplog.at_level("WARNING"):
        map_recording(
            bag, mapper=mapper, segmenter=InstanceIdSegmenter(), out_map=tmp_path / "m.yaml"
        )
    if frame_id == "map":
        # the camera sees the walls behind the objects: their returns are dropped
        assert mapper.stats.lidar_static_returns > 0
        # the map's environment is that grid (issue 14): maps of the same /map merge
        from artmap.core.artifact_map import Environment
        from artmap.io.occupancy_map import grid_sha256

        assert mapper.environment == Environment("map", grid_sha256(example_walls()))
    else:
        assert mapper.stats.lidar_static_returns == 0 and mapper.environment is None
        assert "static map not used: /map is in frame 'odom', the map frame is 'map'" in caplog.text


def test_the_recordings_map_is_read_once_for_the_static_map_and_the_output(
    rendered: list, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from artmap.io.recording import occupancy, write_recording

    bag = write_recording(tmp_path / "m.bag", rendered[:2], occupancy=example_walls())
    opened: list[Path] = []
    real = occupancy.open_recording
    monkeypatch.setattr(occupancy, "open_recording", lambda p: opened.append(p) or real(p))
    first = occupancy_from_recording(bag)
    second = occupancy_from_recording(bag)
    assert first is not None and second is first and len(opened) == 1
    write_recording(tmp_path / "m.bag", rendered[:2], occupancy=example_walls("odom"),
                    overwrite=True)  # fmt: skip
    third = occupancy_from_recording(bag)
    assert len(opened) == 2 and third is not None and third[1].frame_id == "odom"
