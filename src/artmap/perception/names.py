"""Class names of segmentation models: COCO-80, metadata and names files, alias maps.

A model predicts class *ids*; its *model names* say what each id is (e.g. COCO's
``"potted plant"``), and an *alias map* renames them to the artifact classes the
map uses (``"potted plant" -> "plant"``). The runtime class filter works on the
aliased names.
"""

from __future__ import annotations

import ast
import json
import logging
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from types import MappingProxyType
from typing import Any

from artmap.errors import ConfigError
from artmap.perception.errors import PerceptionError

logger = logging.getLogger(__name__)

#: The 80 COCO class names in the order of Ultralytics / Darknet models (id 0 = "person").
COCO80_NAMES: tuple[str, ...] = (
    "person", "bicycle", "car", "motorcycle", "airplane", "bus", "train", "truck", "boat",
    "traffic light", "fire hydrant", "stop sign", "parking meter", "bench", "bird", "cat", "dog",
    "horse", "sheep", "cow", "elephant", "bear", "zebra", "giraffe", "backpack", "umbrella",
    "handbag", "tie", "suitcase", "frisbee", "skis", "snowboard", "sports ball", "kite",
    "baseball bat", "baseball glove", "skateboard", "surfboard", "tennis racket", "bottle",
    "wine glass", "cup", "fork", "knife", "spoon", "bowl", "banana", "apple", "sandwich", "orange",
    "broccoli", "carrot", "hot dog", "pizza", "donut", "cake", "chair", "couch", "potted plant",
    "bed", "dining table", "toilet", "tv", "laptop", "mouse", "remote", "keyboard", "cell phone",
    "microwave", "oven", "toaster", "sink", "refrigerator", "book", "clock", "vase", "scissors",
    "teddy bear", "hair drier", "toothbrush",
)  # fmt: skip

#: Default model-label -> artifact-class renames (COCO and Pascal VOC spellings).
DEFAULT_ALIASES: Mapping[str, str] = MappingProxyType(
    {
        "potted plant": "plant",
        "pottedplant": "plant",
        "tv": "monitor",
        "tvmonitor": "monitor",
        "cell phone": "phone",
        "dining table": "table",
        "diningtable": "table",
        "couch": "sofa",
        "sports ball": "ball",
        "hair drier": "hair dryer",
    }
)

NamesSpec = str | Path | Sequence[str] | Mapping[int, str]
AliasSpec = str | Path | Mapping[str, str]


def names_from_mapping(value: Any, source: str) -> tuple[str, ...]:
    """Turn a list of names or an ``{id: name}`` dict into an id-ordered tuple.

    Args:
        value: a sequence of strings, or a mapping whose keys are the ids
            ``0..n-1`` (ints or digit strings) and whose values are strings.
        source: where the value came from, for error messages.

    Raises:
        PerceptionError: when the ids are not exactly ``0..n-1`` or a name is not
            a non-empty string.
    """
    if isinstance(value, Mapping):
        try:
            ids = {int(k): v for k, v in value.items()}
        except (TypeError, ValueError) as exc:
            raise PerceptionError(f"{source}: class ids must be integers ({exc})") from exc
        if sorted(ids) != list(range(len(ids))):
            raise PerceptionError(
                f"{source}: class ids must be 0..{len(ids) - 1} without gaps, got {sorted(ids)}"
            )
        names = [ids[i] for i in range(len(ids))]
    elif isinstance(value, Sequence) and not isinstance(value, (str, bytes)):
        names = list(value)
    else:
        raise PerceptionError(
            f"{source}: expected a list of names or an {{id: name}} mapping, "
            f"got {type(value).__name__}"
        )
    if not names:
        raise PerceptionError(f"{source}: no class names")
    for i, name in enumerate(names):
        if not isinstance(name, str) or not name.strip():
            raise PerceptionError(f"{source}: class {i} has an invalid name {name!r}")
    return tuple(n.strip() for n in names)


def parse_names_metadata(text: str, source: str = "model metadata") -> tuple[str, ...]:
    """Parse the ``names`` metadata of an Ultralytics export.

    The value is a Python literal such as ``"{0: 'person', 1: 'bicycle'}"``; it is
    read with :func:`ast.literal_eval` (never ``eval``). A JSON list or object is
    accepted too.

    Raises:
        PerceptionError: when the text is not a literal list/dict of names.
    """
    try:
        value = ast.literal_eval(text.strip())
    except (ValueError, SyntaxError, TypeError, MemoryError, RecursionError) as exc:
        try:
            value = json.loads(text)
        except ValueError:
            raise PerceptionError(
                f"{source}: 'names' is not a Python/JSON literal: {text[:80]!r}"
            ) from exc
    return names_from_mapping(value, source)


def load_names_file(path: str | Path) -> tuple[str, ...]:
    """Read class names from a file.

    Formats, chosen by suffix: ``.yaml``/``.yml`` and ``.json`` hold a list, an
    ``{id: name}`` mapping, or a mapping with a ``names`` key (an Ultralytics
    dataset YAML); any other suffix is plain text with one name per line (blank
    lines and ``#`` comment lines skipped).

    Raises:
        PerceptionError: naming the file, when it is missing or unreadable.
    """
    path = Path(path)
    if not path.is_file():
        raise PerceptionError(f"{path}: names file not found")
    from artmap.io.yamlfile import read_text_file

    text = read_text_file(path, PerceptionError, "names file")
    suffix = path.suffix.lower()
    if suffix in (".yaml", ".yml", ".json"):
        value = _load_structured(text, path)
        if isinstance(value, Mapping) and "names" in value:
            value = value["names"]
        return names_from_mapping(value, str(path))
    lines = [ln.strip() for ln in text.splitlines()]
    return names_from_mapping([ln for ln in lines if ln and not ln.startswith("#")], str(path))


def _load_structured(text: str, path: Path) -> Any:
    """Parse YAML or JSON text, raising PerceptionError naming ``path``."""
    if path.suffix.lower() == ".json":
        try:
            return json.loads(text)
        except ValueError as exc:
            raise PerceptionError(f"{path}: invalid JSON: {exc}") from exc
    from artmap.io.yamlfile import parse_yaml_text

    return parse_yaml_text(text, PerceptionError, f"names file {path}")


def resolve_names(spec: NamesSpec | None) -> tuple[str, ...] | None:
    """Class names from a user option: a file path, a list, an ``{id: name}`` dict, or None."""
    if spec is None:
        return None
    if isinstance(spec, (str, Path)):
        return load_names_file(spec)
    try:
        return names_from_mapping(spec, "names option")
    except PerceptionError as exc:
        raise ConfigError(str(exc)) from None


def resolve_aliases(spec: AliasSpec | None) -> dict[str, str]:
    """The alias map from a user option.

    Args:
        spec: None for :data:`DEFAULT_ALIASES`, a mapping (``{}`` disables
            aliasing), or the path of a YAML/JSON file holding a mapping.

    Raises:
        ConfigError: when a key or value is not a non-empty string.
        PerceptionError: when an alias file cannot be read.
    """
    if spec is None:
        return dict(DEFAULT_ALIASES)
    if isinstance(spec, (str, Path)):
        path = Path(spec)
        if not path.is_file():
            raise PerceptionError(f"{path}: alias file not found")
        from artmap.io.yamlfile import read_text_file

        spec = _load_structured(read_text_file(path, PerceptionError, "alias file"), path)
        if not isinstance(spec, Mapping):
            raise PerceptionError(f"{path}: expected a mapping of model label -> class name")
    if not isinstance(spec, Mapping):
        raise ConfigError(f"aliases: expected a mapping, got {type(spec).__name__}")
    for key, value in spec.items():
        if not (isinstance(key, str) and key and isinstance(value, str) and value):
            raise ConfigError(f"aliases: {key!r} -> {value!r} is not a pair of non-empty strings")
    return dict(spec)


def apply_aliases(names: Iterable[str], aliases: Mapping[str, str]) -> tuple[str, ...]:
    """Rename model labels to artifact classes; labels without an alias are kept."""
    return tuple(aliases.get(n, n) for n in names)


def default_names(num_classes: int) -> tuple[str, ...]:
    """Names for a model that carries none: COCO-80 for 80 classes, else ``class0, class1, ...``."""
    if num_classes == len(COCO80_NAMES):
        return COCO80_NAMES
    logger.warning("model has no class names; using class0..class%d", num_classes - 1)
    return tuple(f"class{i}" for i in range(num_classes))
