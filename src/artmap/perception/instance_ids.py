"""The ``instance-ids`` segmenter: detections from an instance-id image, no neural network.

For simulated or labelled recordings only: each pixel of the input holds the
id of the object it shows (0: background), and a labels table maps ids to
classes. ``artmap simulate --bag`` / :func:`artmap.io.recording.write_recording`
store both in the recording (an ``16UC1`` image topic and a ``std_msgs/String``
JSON topic), so ``artmap map --segmenter instance-ids`` maps the recording with
the simulator's ground-truth masks. The detector settings (mask dilation
``bleed_px``, ``min_pixels``, ``score``) reproduce the simulator's own
detections exactly when they match its settings.

Registered in :mod:`artmap.perception.base` as a lazy entry (this module is
imported when the segmenter is first built), marked as reading instance-id
images: :func:`artmap.perception.base.reads_instance_ids`. Numpy only: the mask
dilation works on each mask's bounding box, not the whole image.
"""

from __future__ import annotations

import json
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from artmap.core.class_filter import ClassFilter
from artmap.core.types import Detection
from artmap.errors import ConfigError, InputError
from artmap.perception.base import as_class_filter


def parse_labels(value: Any, source: str) -> dict[int, str]:
    """``{id: class}`` from a mapping (ids as ints or digit strings) or a list (index = id)."""
    if isinstance(value, Mapping) and "classes" in value:
        value = value["classes"]
    items: Any
    if isinstance(value, Mapping):
        items = value.items()
    elif isinstance(value, (list, tuple)):
        items = enumerate(value)
    else:
        raise ConfigError(f"{source}: expected an {{id: class}} mapping or a list of classes")
    out = {}
    for k, v in items:
        try:
            key = int(k)
        except (TypeError, ValueError):
            raise ConfigError(f"{source}: instance id {k!r} is not an integer") from None
        if v is None or v == "":
            continue
        out[key] = str(v)
    return out


def load_labels_file(path: str | Path) -> dict[int, str]:
    """Labels from a YAML or JSON file: ``{id: class}``, a list, or ``{classes: ...}``."""

    from artmap.io.yamlfile import read_yaml_file

    p = Path(path)
    data = read_yaml_file(p, ConfigError, "labels file")  # YAML reads JSON too
    return parse_labels(data, str(p))


class InstanceIdSegmenter:
    """Turns an (H, W) integer instance-id image into one Detection per labelled id.

    Args:
        names: labels ``{id: class}`` (or a YAML/JSON file of them); may also
            arrive later through :meth:`update_labels` (the recording's labels topic).
        classes: runtime class filter / wanted class names.
        bleed_px: dilate each mask by this many pixels (4-connected), like the
            simulator's mask bleed. min_pixels: ids covering fewer pixels are not
            reported. score: the detections' confidence.
        Each of the three, when None, takes the labels message's value (else 0, 1, 1.0).
    """

    def __init__(
        self,
        *,
        names: str | Path | Mapping[int, str] | Iterable[str] | None = None,
        classes: ClassFilter | Iterable[str] | None = None,
        bleed_px: int | None = None,
        min_pixels: int | None = None,
        score: float | None = None,
    ) -> None:
        self._explicit = {"bleed_px": bleed_px, "min_pixels": min_pixels, "score": score}
        self.bleed_px = 0 if bleed_px is None else int(bleed_px)
        self.min_pixels = 1 if min_pixels is None else int(min_pixels)
        self.score = 1.0 if score is None else float(score)
        self.scores: dict[int, float] = {}
        if names is None:
            self.labels: dict[int, str] = {}
        elif isinstance(names, (str, Path)):
            self.labels = load_labels_file(names)
        else:
            self.labels = parse_labels(names, "names option")
        self.class_filter = as_class_filter(classes)

    @property
    def class_names(self) -> tuple[str, ...]:
        """The distinct classes of the labels, sorted."""
        return tuple(sorted(set(self.labels.values())))

    @property
    def input_size(self) -> tuple[int, int] | None:
        return None

    def update_labels(self, data: str | Mapping[str, Any]) -> None:
        """Take labels (and detector settings not set explicitly) from a labels message.

        ``data``: the JSON text of the recording's labels topic, or its parsed value:
        ``{"classes": {id: class}, "scores": {id: score}, "bleed_px": .., "min_pixels": .., "score": ..}``.
        """
        if isinstance(data, str):
            try:
                data = json.loads(data)
            except ValueError as exc:
                raise InputError(f"instance labels message is not JSON: {exc}") from None
        if not isinstance(data, Mapping):
            raise InputError("instance labels message: expected a JSON object")
        self.labels = parse_labels(data.get("classes", {}), "instance labels message")
        self.scores = {int(k): float(v) for k, v in (data.get("scores") or {}).items()}
        for key, cast in (("bleed_px", int), ("min_pixels", int), ("score", float)):
            if self._explicit[key] is None and key in data:
                setattr(self, key, cast(data[key]))

    def segment(self, image: npt.NDArray[Any]) -> list[Detection]:
        """Detections of an (H, W) integer id image, in increasing id order."""
        ids = np.asarray(image)
        if ids.ndim != 2 or ids.dtype.kind not in "iu":
            raise InputError(
                f"instance-ids segmenter: expected an (H, W) integer id image, got "
                f"{ids.dtype} {ids.shape} (it maps instance-id topics, not RGB images)"
            )
        if ids.size == 0:
            return []
        flat = ids.ravel()
        where = np.flatnonzero(flat > 0)  # negative ids are background too
        values = flat[where]
        counts = np.bincount(values)
        dets = []
        for inst in np.flatnonzero(counts >= max(self.min_pixels, 1)):
            cls = self.labels.get(int(inst))
            if cls is None or not self.class_filter.accepts(cls):
                continue
            pixels = where[values == inst]
            mask = np.zeros(ids.shape, dtype=bool)
            mask.ravel()[pixels] = True  # the pixels of this id (ids == inst)
            if self.bleed_px > 0:
                rows, cols = np.divmod(pixels, ids.shape[1])
                box = (int(rows.min()), int(rows.max()), int(cols.min()), int(cols.max()))
                dilate_in_place(mask, self.bleed_px, box)
            dets.append(Detection(cls, self.scores.get(int(inst), self.score), mask))
        return dets


def dilate_in_place(
    mask: npt.NDArray[np.bool_], iterations: int, box: tuple[int, int, int, int] | None = None
) -> None:
    """Dilate an (H, W) bool mask by ``iterations`` 4-connected steps, in place.

    The same pixels as ``scipy.ndimage.binary_dilation`` with the cross structure and
    ``iterations`` (pixels within city-block distance ``iterations`` of the mask, inside
    the image), worked on the mask's bounding box grown by ``iterations`` only.
    ``box``: the mask's ``(first row, last row, first column, last column)`` when known.
    """
    if box is None:
        rows = np.flatnonzero(mask.any(axis=1))
        if len(rows) == 0:
            return
        cols = np.flatnonzero(mask.any(axis=0))
        box = (int(rows[0]), int(rows[-1]), int(cols[0]), int(cols[-1]))
    if iterations <= 0:
        return
    r0, r1 = max(box[0] - iterations, 0), min(box[1] + iterations + 1, mask.shape[0])
    c0, c1 = max(box[2] - iterations, 0), min(box[3] + iterations + 1, mask.shape[1])
    m = mask[r0:r1, c0:c1].copy()
    for _ in range(iterations):
        grown = m.copy()
        grown[1:] |= m[:-1]
        grown[:-1] |= m[1:]
        grown[:, 1:] |= m[:, :-1]
        grown[:, :-1] |= m[:, 1:]
        m = grown
    mask[r0:r1, c0:c1] = m
