"""The do-nothing segmenter: validates its input and finds nothing."""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from artmap.core.types import Detection
from artmap.perception.base import check_rgb, register_segmenter


@register_segmenter("null")
class NullSegmenter:
    """A segmenter that returns no detections (for pipelines run without perception).

    Args:
        class_names: what :attr:`class_names` reports; default none.
    """

    def __init__(self, *, class_names: Sequence[str] = ()) -> None:
        self._class_names = tuple(class_names)

    @property
    def class_names(self) -> tuple[str, ...]:
        """The configured class names (possibly empty)."""
        return self._class_names

    @property
    def input_size(self) -> tuple[int, int] | None:
        """None: there is no model input."""
        return None

    def segment(self, rgb: npt.NDArray[np.uint8]) -> list[Detection]:
        """Check that ``rgb`` is an (H, W, 3) uint8 image and return ``[]``."""
        check_rgb(rgb)
        return []
