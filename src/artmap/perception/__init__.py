"""Perception adapters: instance segmentation backends behind one interface.

Backends register under a name (``onnx``, ``ultralytics``, ``null``, and
``instance-ids``, a lazy entry that reads instance-id images; others register
with :func:`register_segmenter` or :func:`register_lazy_segmenter`) and are built with :func:`build_segmenter` or
:func:`create_segmenter`. Every backend returns
:class:`artmap.core.types.Detection` objects in original image pixels and
applies the runtime :class:`artmap.core.class_filter.ClassFilter` before mask
decoding. Optional dependencies (``onnxruntime``, ``ultralytics``) are imported
only when a backend is built, and so is numba: the ONNX backend and the letterbox
(``OnnxSegmenter``, ``Letterbox``, ``letterbox``) are imported when first used (PEP 562),
so the command line's ``--help`` and the commands that build no network do not load it.
"""

from __future__ import annotations

import importlib
import sys
import types
from typing import TYPE_CHECKING, Any

from artmap.perception.base import (
    Segmenter,
    SegmentTimings,
    available_segmenters,
    build_segmenter,
    create_segmenter,
    reads_instance_ids,
    register_lazy_segmenter,
    register_segmenter,
)
from artmap.perception.errors import PerceptionError
from artmap.perception.names import (
    COCO80_NAMES,
    DEFAULT_ALIASES,
    load_names_file,
    parse_names_metadata,
)
from artmap.perception.null import NullSegmenter
from artmap.perception.ultralytics_backend import UltralyticsSegmenter

if TYPE_CHECKING:
    from artmap.perception.letterbox import Letterbox, letterbox
    from artmap.perception.onnx_backend import OnnxSegmenter

#: public names imported when first used -> the module that defines them
_LAZY_EXPORTS = {
    "Letterbox": "artmap.perception.letterbox",
    "OnnxSegmenter": "artmap.perception.onnx_backend",
}


class _Package(types.ModuleType):
    """This package, with ``letterbox`` the function, not its module of the same name:
    importing the module binds the package's ``letterbox`` to it, which would shadow the
    function; a property on the package's class holds its own against that binding."""

    @property
    def letterbox(self) -> Any:
        from artmap.perception.letterbox import letterbox

        return letterbox

    @letterbox.setter
    def letterbox(self, value: Any) -> None:  # the import system binding the module
        pass


sys.modules[__name__].__class__ = _Package


def __getattr__(name: str) -> Any:
    module = _LAZY_EXPORTS.get(name)
    if module is None:  # a submodule (``from artmap.perception import postprocess``) next
        raise AttributeError(f"module 'artmap.perception' has no attribute {name!r}")
    value = getattr(importlib.import_module(module), name)
    globals()[name] = value  # the next access is a plain module attribute
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY_EXPORTS) | {"letterbox"})


__all__ = [
    "COCO80_NAMES",
    "DEFAULT_ALIASES",
    "Letterbox",
    "NullSegmenter",
    "OnnxSegmenter",
    "PerceptionError",
    "SegmentTimings",
    "Segmenter",
    "UltralyticsSegmenter",
    "available_segmenters",
    "build_segmenter",
    "create_segmenter",
    "letterbox",
    "load_names_file",
    "parse_names_metadata",
    "reads_instance_ids",
    "register_lazy_segmenter",
    "register_segmenter",
]
