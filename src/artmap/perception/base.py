"""The segmenter interface and the registry of segmenter backends.

A *segmenter* turns an RGB image into :class:`artmap.core.types.Detection`
objects (class name, score, full-image boolean mask, box). Backends register a
factory under a name::

    @register_segmenter("mine")
    class MySegmenter:
        def __init__(self, *, classes=None, conf=0.25): ...

and are built with :func:`create_segmenter` (options passed as given) or
:func:`build_segmenter` (the CLI's call: standard options, each passed only
when the factory accepts it). A backend that should not be imported before it
is used is registered as a lazy entry, ``"module:attribute"``
(:func:`register_lazy_segmenter`); the built-in ``instance-ids`` segmenter is one,
registered at the end of this module, never by an import side effect.
"""

from __future__ import annotations

import importlib
import inspect
import logging
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Protocol, TypeVar, runtime_checkable

import numpy as np
import numpy.typing as npt

from artmap.core.class_filter import ClassFilter
from artmap.core.types import Detection
from artmap.errors import ConfigError, InputError

logger = logging.getLogger(__name__)


@runtime_checkable
class Segmenter(Protocol):
    """What every segmentation backend provides."""

    @property
    def class_names(self) -> tuple[str, ...]:
        """The classes it can report (after aliasing), indexed by the model's class id."""
        ...

    @property
    def input_size(self) -> tuple[int, int] | None:
        """The model input as ``(height, width)`` [px], or None when it has none."""
        ...

    def segment(self, rgb: npt.NDArray[np.uint8]) -> list[Detection]:
        """Segment one (H, W, 3) uint8 RGB image; masks are (H, W) and boxes in its pixels."""
        ...


@dataclass(frozen=True, slots=True)
class SegmentTimings:
    """Wall-clock cost of one :meth:`Segmenter.segment` call.

    Attributes:
        pre_ms, infer_ms, decode_ms: preprocessing, inference and decoding [ms].
        candidates: boxes above the confidence threshold and allowed by the filter.
        decoded: masks decoded (detections returned).
    """

    pre_ms: float
    infer_ms: float
    decode_ms: float
    candidates: int
    decoded: int


SegmenterFactory = Callable[..., Segmenter]
F = TypeVar("F", bound=Callable[..., Any])

_REGISTRY: dict[str, SegmenterFactory] = {}
#: lazy entries: name -> "module:attribute", imported (and moved to _REGISTRY) on first use
_LAZY: dict[str, str] = {}
#: backends that read instance-id images (a recording's id topic), not RGB images
_READS_IDS: set[str] = set()
#: the standard options of a network backend, meaningless for an instance-id backend
_NETWORK_OPTIONS = frozenset({"model", "conf", "iou", "providers"})


def _key(name: str) -> str:
    return name.strip().lower()


def register_segmenter(name: str, *, replace: bool = False) -> Callable[[F], F]:
    """Decorator registering a segmenter factory (a class or function) under ``name``.

    Names are case-insensitive. Registering a taken name raises ConfigError
    unless ``replace=True``.
    """
    key = _key(name)
    if not key:
        raise ConfigError("register_segmenter: the name must not be empty")

    def decorator(factory: F) -> F:
        target = f"{getattr(factory, '__module__', '')}:{getattr(factory, '__qualname__', '')}"
        lazy = key in _LAZY and _LAZY[key] != target  # a lazy entry's module registers itself
        taken = lazy or (key in _REGISTRY and _REGISTRY[key] is not factory)
        if taken and not replace:
            raise ConfigError(f"segmenter {key!r} is already registered")
        _LAZY.pop(key, None)
        _REGISTRY[key] = factory
        return factory

    return decorator


def register_lazy_segmenter(name: str, target: str, *, reads_ids: bool = False) -> None:
    """Register the factory ``target`` (``"module:attribute"``) under ``name``, imported on first use.

    ``reads_ids``: the backend segments instance-id images (see :func:`reads_instance_ids`).
    """
    key = _key(name)
    if key in _REGISTRY or key in _LAZY:
        raise ConfigError(f"segmenter {key!r} is already registered")
    _LAZY[key] = target
    if reads_ids:
        _READS_IDS.add(key)


def available_segmenters() -> list[str]:
    """The registered segmenter names (lazy ones included, none imported), sorted."""
    return sorted({*_REGISTRY, *_LAZY})


def reads_instance_ids(name: str) -> bool:
    """Whether the segmenter ``name`` reads instance-id images (a recording's id topic).

    Such a backend takes no model, thresholds or providers (:func:`build_segmenter` drops
    them silently), needs a recording rather than image files, and the frame's anchor
    image is the id image.
    """
    return _key(name) in _READS_IDS


def _factory(name: str) -> SegmenterFactory:
    key = _key(name)
    if key in _LAZY:
        module, _, attr = _LAZY[key].partition(":")
        _REGISTRY[key] = getattr(importlib.import_module(module), attr)
        _LAZY.pop(key, None)  # gone already if the module registered itself when imported
    try:
        return _REGISTRY[key]
    except KeyError:
        raise ConfigError(
            f"unknown segmenter {name!r}; available: {', '.join(available_segmenters())}"
        ) from None


def create_segmenter(name: str, **options: Any) -> Segmenter:
    """Build the segmenter registered as ``name`` with ``options`` passed as keywords.

    Raises:
        ConfigError: for an unknown name or an option the backend does not take.
    """
    factory = _factory(name)
    try:
        inspect.signature(factory).bind(**options)
    except TypeError as exc:
        raise ConfigError(f"segmenter {name!r}: {exc}") from None
    except ValueError:  # no introspectable signature: let the call decide
        pass
    return factory(**options)


def _accepted_options(factory: SegmenterFactory) -> set[str] | None:
    """Keyword names the factory takes, or None when it takes ``**kwargs``."""
    try:
        params = inspect.signature(factory).parameters.values()
    except ValueError:
        return None
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params):
        return None
    kinds = (inspect.Parameter.KEYWORD_ONLY, inspect.Parameter.POSITIONAL_OR_KEYWORD)
    return {p.name for p in params if p.kind in kinds}


def build_segmenter(
    name: str,
    *,
    model: str | Path | None = None,
    names: str | Path | Sequence[str] | Mapping[int, str] | None = None,
    aliases: str | Path | Mapping[str, str] | None = None,
    classes: ClassFilter | Iterable[str] | None = None,
    conf: float | None = None,
    iou: float | None = None,
    providers: str | Sequence[str] | None = None,
    **options: Any,
) -> Segmenter:
    """Build a segmenter from the standard options (the CLI's entry point).

    Each standard option that is not None is passed to the backend when its
    factory accepts it, and dropped with a warning otherwise (so e.g. the
    ``null`` segmenter ignores ``model``); for a backend that reads instance ids
    (:func:`reads_instance_ids`) the network options ``model``, ``conf``, ``iou``
    and ``providers`` are dropped without one. ``options`` are backend specific and
    always passed.

    Args:
        name: a registered segmenter, see :func:`available_segmenters`.
        model: model file (``.onnx`` for ``onnx``, ``.pt`` for ``ultralytics``).
        names: class names: a names file, a list or an ``{id: name}`` dict;
            default the model's metadata.
        aliases: model label -> artifact class; None for the default aliases.
        classes: the runtime class filter, or the wanted (aliased) class names;
            None keeps every class.
        conf: confidence threshold in [0, 1].
        iou: NMS IoU threshold in [0, 1].
        providers: ONNX Runtime execution providers (``"cpu"``, ``"cuda"``,
            ``"tensorrt"``, ``"auto"`` or full names); default CPU.
    """
    factory = _factory(name)
    accepted = _accepted_options(factory)
    standard = {
        "model": model,
        "names": names,
        "aliases": aliases,
        "classes": classes,
        "conf": conf,
        "iou": iou,
        "providers": providers,
    }
    kwargs = dict(options)
    for key, value in standard.items():
        if value is None or (key in _NETWORK_OPTIONS and reads_instance_ids(name)):
            continue
        if accepted is None or key in accepted:
            kwargs[key] = value
        else:
            logger.warning("segmenter %r does not use option %r; ignored", name, key)
    return create_segmenter(name, **kwargs)


def check_rgb(rgb: Any) -> npt.NDArray[np.uint8]:
    """Validate a segmenter input: an (H, W, 3) uint8 RGB numpy array with H, W > 0.

    Raises:
        InputError: for anything else.
    """
    if not isinstance(rgb, np.ndarray):
        raise InputError(f"segment: expected an (H, W, 3) uint8 array, got {type(rgb).__name__}")
    if rgb.dtype != np.uint8:
        raise InputError(f"segment: expected a uint8 RGB image, got dtype {rgb.dtype}")
    if rgb.ndim != 3 or rgb.shape[2] != 3 or rgb.shape[0] == 0 or rgb.shape[1] == 0:
        raise InputError(f"segment: expected an (H, W, 3) RGB image, got shape {rgb.shape}")
    return rgb


def as_class_filter(classes: ClassFilter | Iterable[str] | None) -> ClassFilter:
    """The runtime class filter from a ``classes`` option (a filter is used as is, shared)."""
    if isinstance(classes, ClassFilter):
        return classes
    if isinstance(classes, str):
        raise ConfigError(f"classes: expected a list of class names, got the string {classes!r}")
    return ClassFilter(None if classes is None else list(classes))


def check_fraction(option: str, value: float) -> float:
    """Validate a threshold in [0, 1] (ConfigError otherwise) and return it as float."""
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ConfigError(f"{option}: expected a number in [0, 1], got {value!r}") from None
    if not (math.isfinite(value) and 0.0 <= value <= 1.0):
        raise ConfigError(f"{option}: must be in [0, 1], got {value}")
    return value


register_lazy_segmenter("instance-ids", "artmap.perception.instance_ids:InstanceIdSegmenter",
                        reads_ids=True)  # fmt: skip
# numba (its letterbox and mask decoding kernels): imported when built, not by `artmap --help`
register_lazy_segmenter("onnx", "artmap.perception.onnx_backend:OnnxSegmenter")
