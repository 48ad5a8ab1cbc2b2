"""rospy glue: plain values <-> ROS 1 messages, shared by the node and its tests."""

from __future__ import annotations

from typing import Any

import numpy as np

from artmap.ros._env import import_rospy


def fill(msg: Any, values: dict[str, Any]) -> Any:
    """Set ``values`` (nested dicts, numpy arrays, ``{sec, nanosec}`` times) on a rospy message."""
    rospy = import_rospy()
    slots = {s.lower(): s for s in msg.__slots__}
    for key, value in values.items():
        name = key if key in msg.__slots__ else slots.get(key.lower())
        if name is None:
            raise AttributeError(f"{type(msg).__name__} has no field {key!r}")
        current = getattr(msg, name)
        if isinstance(value, dict) and set(value) == {"sec", "nanosec"}:
            value = rospy.Time(int(value["sec"]), int(value["nanosec"]))
        elif isinstance(value, dict):
            value = fill(current, value)
        elif isinstance(value, np.ndarray):
            value = value.tobytes() if value.dtype == np.uint8 else value.tolist()
        elif isinstance(value, list) and value and isinstance(value[0], dict):
            raise TypeError(f"{key}: build the sub-messages of a list explicitly")
        setattr(msg, name, value)
    return msg


def marker_array(specs: list[Any], frame_id: str, stamp: int) -> Any:
    """A ``visualization_msgs/MarkerArray`` of :class:`~artmap.io.recording.markers.MarkerSpec`."""
    from visualization_msgs.msg import Marker, MarkerArray

    from artmap.io.recording.markers import marker_values

    arr = MarkerArray()
    arr.markers = [fill(Marker(), marker_values(s, frame_id, stamp)) for s in specs]
    return arr
