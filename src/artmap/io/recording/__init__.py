"""Robot recordings in and out: ROS 1 ``.bag``, ROS 2 bags (sqlite3 / MCAP) and plain MCAP.

Reading and writing go through the pure-Python ``rosbags`` library
(``pip install 'artmap[bags]'``), imported only when a recording is opened.
The message conversions (:mod:`~artmap.io.recording.messages`), the TF buffer
(:mod:`~artmap.io.recording.tf`), frame assembly
(:mod:`~artmap.io.recording.assemble`) and the marker content
(:mod:`~artmap.io.recording.markers`) need no ROS and are shared with the live
nodes in :mod:`artmap.ros`. See ``docs/recordings.md``.
"""

from typing import TYPE_CHECKING

from artmap.io.recording.config import (
    FramesConfig,
    RecordingConfig,
    SyncConfig,
    TopicsConfig,
    load_recording_config,
    recording_config_from_dict,
)
from artmap.io.recording.errors import RecordingError, TfLookupError
from artmap.io.recording.mapping import MapResult, Progress, map_recording, resolve_topics
from artmap.io.recording.readers import (
    RecordedMessage,
    RecordingReader,
    TopicInfo,
    available_readers,
    open_recording,
    register_reader,
)
from artmap.io.recording.tf import TfBuffer

if TYPE_CHECKING:
    from artmap.io.recording.export import ExportTopics, write_recording

#: imported when first used (the writer side is not needed to map a recording: start-up)
_LAZY = {
    "ExportTopics": "artmap.io.recording.export",
    "write_recording": "artmap.io.recording.export",
}


def __getattr__(name: str) -> object:
    if name in _LAZY:
        import importlib

        return getattr(importlib.import_module(_LAZY[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


__all__ = [
    "ExportTopics",
    "FramesConfig",
    "MapResult",
    "Progress",
    "RecordedMessage",
    "RecordingConfig",
    "RecordingError",
    "RecordingReader",
    "SyncConfig",
    "TfBuffer",
    "TfLookupError",
    "TopicInfo",
    "TopicsConfig",
    "available_readers",
    "load_recording_config",
    "map_recording",
    "open_recording",
    "recording_config_from_dict",
    "register_reader",
    "resolve_topics",
    "write_recording",
]
