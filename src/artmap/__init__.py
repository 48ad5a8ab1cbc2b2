"""artmap: multi-modal semantic artifact mapping for mobile robots.

The public API re-exports the ROS-agnostic core (see ``artmap.core``) and the
map I/O. Adapters (perception backends, recordings, ROS, UI) live in their own
sub-packages and import the core, never the reverse.

The names are imported when first used (PEP 562): ``import artmap.cli.main`` (or any
sub-package) then does not pay for numba, pydantic and YAML unless the command needs
them.
"""

from __future__ import annotations

import importlib
from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from artmap._version import __version__
    from artmap.core.types import (
        Artifact,
        CameraIntrinsics,
        Detection,
        Frame,
        Observation,
        Sensor,
    )
    from artmap.errors import (
        ArtmapError,
        ConfigError,
        EstimationError,
        InputError,
        MapFormatError,
    )
    from artmap.io.map_yaml import load_map, save_map
    from artmap.mapper import Mapper

#: public name -> the module that defines it
_EXPORTS = {
    "__version__": "artmap._version",
    "Artifact": "artmap.core.types",
    "CameraIntrinsics": "artmap.core.types",
    "Detection": "artmap.core.types",
    "Frame": "artmap.core.types",
    "Observation": "artmap.core.types",
    "Sensor": "artmap.core.types",
    "ArtmapError": "artmap.errors",
    "ConfigError": "artmap.errors",
    "EstimationError": "artmap.errors",
    "InputError": "artmap.errors",
    "MapFormatError": "artmap.errors",
    "load_map": "artmap.io.map_yaml",
    "save_map": "artmap.io.map_yaml",
    "Mapper": "artmap.mapper",
}


def __getattr__(name: str) -> Any:
    module = _EXPORTS.get(name)
    if module is None:
        raise AttributeError(f"module 'artmap' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next access is a plain module attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_EXPORTS))


__all__ = [
    "Artifact",
    "ArtmapError",
    "CameraIntrinsics",
    "ConfigError",
    "Detection",
    "EstimationError",
    "Frame",
    "InputError",
    "MapFormatError",
    "Mapper",
    "Observation",
    "Sensor",
    "__version__",
    "load_map",
    "save_map",
]
