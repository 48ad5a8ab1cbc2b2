"""YOLO segmentation through the ``ultralytics`` package and a ``.pt`` checkpoint (optional).

A thin wrapper: Ultralytics does the pre- and postprocessing itself. Prefer the
``onnx`` backend, which needs no PyTorch.
"""

from __future__ import annotations

import logging
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from artmap.core.class_filter import ClassFilter
from artmap.core.types import Detection
from artmap.errors import require
from artmap.perception.base import as_class_filter, check_fraction, check_rgb, register_segmenter
from artmap.perception.errors import PerceptionError
from artmap.perception.names import (
    AliasSpec,
    NamesSpec,
    apply_aliases,
    names_from_mapping,
    resolve_aliases,
    resolve_names,
)

logger = logging.getLogger(__name__)


@register_segmenter("ultralytics")
class UltralyticsSegmenter:
    """Instance segmentation with an Ultralytics ``.pt`` model.

    Args:
        model: the ``.pt`` checkpoint (a segmentation model).
        names, aliases, classes, conf, iou: as for
            :class:`artmap.perception.onnx_backend.OnnxSegmenter`.
        device: torch device (``"cpu"``, ``"cuda:0"``); default Ultralytics' choice.
        imgsz: inference size [px].
        max_det: most detections per image.

    Raises:
        DependencyError: when ``ultralytics`` is not installed.
        PerceptionError: for a missing, non-``.pt`` or unloadable model file.
    """

    def __init__(
        self,
        model: str | Path,
        *,
        names: NamesSpec | None = None,
        aliases: AliasSpec | None = None,
        classes: ClassFilter | Iterable[str] | None = None,
        conf: float = 0.25,
        iou: float = 0.45,
        device: str | None = None,
        imgsz: int = 640,
        max_det: int = 300,
    ) -> None:
        ultralytics: Any = require("ultralytics", "ultralytics")
        self.path = Path(model)
        if not self.path.is_file():
            raise PerceptionError(f"{self.path}: model file not found")
        if self.path.suffix.lower() != ".pt":
            raise PerceptionError(f"{self.path}: the ultralytics backend needs a .pt file")
        try:
            self._model = ultralytics.YOLO(str(self.path), task="segment")
        except Exception as exc:
            raise PerceptionError(f"{self.path}: cannot load the model: {exc}") from exc
        model_names = resolve_names(names) or names_from_mapping(
            self._model.names, f"{self.path} names"
        )
        self._class_names = apply_aliases(model_names, resolve_aliases(aliases))
        self.class_filter = as_class_filter(classes)
        self.conf = check_fraction("conf", conf)
        self.iou = check_fraction("iou", iou)
        self._imgsz = int(imgsz)
        self._predict_args: dict[str, Any] = {"device": device, "imgsz": imgsz, "max_det": max_det}

    @property
    def class_names(self) -> tuple[str, ...]:
        """Aliased class names, indexed by model class id."""
        return self._class_names

    @property
    def input_size(self) -> tuple[int, int]:
        """The inference size ``(height, width)`` [px] (square)."""
        return (self._imgsz, self._imgsz)

    def _allowed_ids(self) -> list[int] | None:
        if self.class_filter.classes is None:
            return None
        return [i for i, n in enumerate(self._class_names) if self.class_filter.accepts(n)]

    def segment(self, rgb: npt.NDArray[np.uint8]) -> list[Detection]:
        """Segment an (H, W, 3) uint8 RGB image; masks and boxes in its pixels."""
        rgb = check_rgb(rgb)
        allowed = self._allowed_ids()
        if allowed == []:
            return []
        bgr = np.ascontiguousarray(rgb[..., ::-1])  # Ultralytics reads numpy images as BGR
        result = self._model.predict(
            bgr,
            conf=self.conf,
            iou=self.iou,
            classes=allowed,
            retina_masks=True,
            verbose=False,
            **self._predict_args,
        )[0]
        if result.masks is None or result.boxes is None:
            return []
        masks = result.masks.data.cpu().numpy() > 0.5
        boxes = result.boxes.xyxy.cpu().numpy().astype(np.float64)
        scores = result.boxes.conf.cpu().numpy()
        class_ids = result.boxes.cls.cpu().numpy().astype(int)
        return [
            Detection(self._class_names[c], float(s), m, tuple(float(v) for v in b))  # type: ignore[arg-type]
            for c, s, m, b in zip(class_ids, scores, masks, boxes, strict=True)
        ]
