"""The occupancy grid a recording carries on ``/map`` (``nav_msgs/OccupancyGrid``).

``artmap map`` writes the latest grid as a map_server YAML + PGM beside the artifacts,
so ``artmap ui ARTIFACTS --map occupancy.yaml`` shows the robot's own map under them.
Duck-typed on the message fields like :mod:`artmap.io.recording.messages` (``rosbags``,
``rospy`` and ``rclpy`` messages alike).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import numpy as np

from artmap.core.occupancy import OCCUPIED, UNKNOWN, OccupancyMap
from artmap.errors import InputError
from artmap.io.recording.errors import RecordingError
from artmap.io.recording.readers import RecordingReader, TopicInfo, open_recording
from artmap.io.recording.writer import header, time_fields

log = logging.getLogger(__name__)

OCCUPANCY_GRID = "nav_msgs/msg/OccupancyGrid"
MAP_TOPIC = "/map"


def find_map_topic(topics: dict[str, TopicInfo]) -> str | None:
    """The map topic: ``/map`` when it holds OccupancyGrids, else the one OccupancyGrid topic
    named ``*/map`` (a namespaced robot); None when there is none (costmaps are not maps)."""
    grids = [t.name for t in topics.values() if t.msgtype == OCCUPANCY_GRID and t.count > 0]
    if MAP_TOPIC in grids:
        return MAP_TOPIC
    named = [t for t in grids if t.endswith(MAP_TOPIC)]
    return named[0] if len(named) == 1 else None


def _float32(value: Any) -> float:
    """A float32 message field as the decimal it was written as (0.05, not 0.0500000007)."""
    return float(f"{float(value):.7g}")


def grid_from_message(msg: Any) -> OccupancyMap:
    """A ``nav_msgs/OccupancyGrid`` as an :class:`OccupancyMap`.

    The origin keeps x, y and the yaw of the orientation (a map_server YAML holds no more).
    Cell values below 0 become -1 (unknown), above 100 become 100.

    Raises:
        RecordingError: when the data length is not width x height or the geometry is invalid.
    """
    info = msg.info
    w, h = int(info.width), int(info.height)
    data = np.asarray(msg.data).astype(np.int16, copy=False).reshape(-1)
    if w < 1 or h < 1 or data.size != w * h:
        raise RecordingError(
            f"OccupancyGrid: {data.size} cells for a {w} x {h} grid (expected {w * h})"
        )
    cells = np.clip(data, UNKNOWN, OCCUPIED).astype(np.int8).reshape(h, w)
    p, q = info.origin.position, info.origin.orientation
    yaw = math.atan2(2.0 * (q.w * q.z + q.x * q.y), 1.0 - 2.0 * (q.y * q.y + q.z * q.z))
    origin = (float(p.x), float(p.y), round(yaw, 12))
    frame_id = str(getattr(msg.header, "frame_id", "") or "map")
    try:
        return OccupancyMap(cells, _float32(info.resolution), origin, frame_id)
    except InputError as exc:
        raise RecordingError(f"OccupancyGrid: {exc}") from None


def grid_message_values(grid: OccupancyMap, stamp: int) -> dict[str, Any]:
    """``grid`` as the plain values of a ``nav_msgs/OccupancyGrid`` (for a recording writer)."""
    x, y, yaw = grid.origin
    return {
        "header": header(stamp, grid.frame_id),
        "info": {
            "map_load_time": time_fields(stamp),
            "resolution": grid.resolution, "width": grid.width, "height": grid.height,
            "origin": {"position": {"x": x, "y": y, "z": 0.0},
                       "orientation": {"x": 0.0, "y": 0.0, "z": math.sin(yaw / 2),
                                       "w": math.cos(yaw / 2)}},
        },
        "data": grid.cells.reshape(-1),
    }  # fmt: skip


def latest_grid(reader: RecordingReader, topic: str) -> OccupancyMap | None:
    """The last OccupancyGrid on ``topic`` (in recording order); None when it holds none."""
    last = None
    for rm in reader.messages([topic]):
        last = rm.msg
    return None if last is None else grid_from_message(last)


#: the last recording's map, keyed by (path, mtime, size): ``artmap map`` reads it before the
#: run (the static map) and again after it (occupancy.yaml); a changed file is read anew
_last: tuple[tuple[str, int, int], tuple[str, OccupancyMap] | None] | None = None


def occupancy_from_recording(path: str | Path) -> tuple[str, OccupancyMap] | None:
    """``(topic, grid)``: the latest map of the recording at ``path``; None when it has none."""
    global _last
    try:
        st = Path(path).stat()
    except OSError:
        return _read_occupancy(path)  # open_recording names the problem in one line
    key = (str(Path(path).resolve()), st.st_mtime_ns, st.st_size)
    if _last is not None and _last[0] == key:
        return _last[1]
    found = _read_occupancy(path)
    _last = (key, found)
    return found


def _read_occupancy(path: str | Path) -> tuple[str, OccupancyMap] | None:
    reader = open_recording(path)
    try:
        topic = find_map_topic(reader.topics())
        if topic is None:
            return None
        grid = latest_grid(reader, topic)
    finally:
        reader.close()
    if grid is None:
        return None
    log.info("occupancy map from %s: %d x %d cells at %g m", topic, grid.width, grid.height,
             grid.resolution)  # fmt: skip
    return topic, grid
