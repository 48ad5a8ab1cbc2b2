"""YOLO segmentation models (Ultralytics ONNX exports) through ONNX Runtime."""

from __future__ import annotations

import ast
import logging
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from time import perf_counter
from typing import Any

import numpy as np
import numpy.typing as npt

from artmap.core.class_filter import ClassFilter
from artmap.core.types import Detection
from artmap.errors import ConfigError, require
from artmap.perception import postprocess
from artmap.perception.base import (
    SegmentTimings,
    as_class_filter,
    check_fraction,
    check_rgb,
    register_segmenter,
)
from artmap.perception.errors import PerceptionError
from artmap.perception.letterbox import Letterbox, letterbox
from artmap.perception.names import (
    COCO80_NAMES,
    AliasSpec,
    NamesSpec,
    apply_aliases,
    default_names,
    parse_names_metadata,
    resolve_aliases,
    resolve_names,
)
from artmap.perception.postprocess import OutputLayout, detect_layout

logger = logging.getLogger(__name__)

CPU = "CPUExecutionProvider"
PROVIDER_ALIASES: Mapping[str, str] = {
    "cpu": CPU,
    "cuda": "CUDAExecutionProvider",
    "gpu": "CUDAExecutionProvider",
    "tensorrt": "TensorrtExecutionProvider",
    "trt": "TensorrtExecutionProvider",
    "rocm": "ROCMExecutionProvider",
    "openvino": "OpenVINOExecutionProvider",
    "coreml": "CoreMLExecutionProvider",
    "dml": "DmlExecutionProvider",
}
_AUTO_ORDER = ("TensorrtExecutionProvider", "CUDAExecutionProvider")
DEFAULT_IMGSZ = 640


def resolve_providers(
    requested: str | Sequence[str] | None, available: Sequence[str], known: Sequence[str]
) -> list[str]:
    """The ONNX Runtime providers to use, best first, always ending with the CPU.

    Args:
        requested: None (CPU only), ``"auto"`` (TensorRT and CUDA when
            available), or provider names, short (``"cuda"``) or full
            (``"CUDAExecutionProvider"``), as a list or a comma-separated string.
        available: ``onnxruntime.get_available_providers()``.
        known: ``onnxruntime.get_all_providers()``.

    Raises:
        ConfigError: for a provider name ONNX Runtime does not know. A known but
            unavailable provider is skipped with a warning.
    """
    if requested is None:
        return [CPU]
    if isinstance(requested, str):
        requested = [p.strip() for p in requested.split(",") if p.strip()]
    if [r.lower() for r in requested] == ["auto"]:
        chosen = [p for p in _AUTO_ORDER if p in available]
    else:
        chosen = []
        for name in requested:
            full = PROVIDER_ALIASES.get(name.lower(), name)
            if full not in known:
                raise ConfigError(
                    f"providers: unknown ONNX Runtime provider {name!r}; "
                    f"use one of {', '.join(PROVIDER_ALIASES)}, 'auto' or a full provider name"
                )
            if full not in available:
                logger.warning("ONNX Runtime provider %s is not available here; skipped", full)
            elif full not in chosen:
                chosen.append(full)
    if CPU not in chosen:
        chosen.append(CPU)
    return chosen


def _static_shape(shape: Sequence[Any]) -> tuple[int | None, ...]:
    """An ONNX Runtime shape with symbolic / unknown dimensions as None."""
    return tuple(d if isinstance(d, int) and d > 0 else None for d in shape)


def _parse_imgsz(value: Any, source: str) -> tuple[int, int]:
    """``640``, ``[480, 640]`` or their string forms as ``(height, width)``."""
    if isinstance(value, str):
        try:
            value = ast.literal_eval(value.strip())
        except (ValueError, SyntaxError) as exc:
            raise PerceptionError(f"{source}: invalid image size {value!r}") from exc
    if isinstance(value, int) and not isinstance(value, bool):
        value = (value, value)
    if (
        isinstance(value, (list, tuple))
        and len(value) == 2
        and all(isinstance(v, int) and not isinstance(v, bool) and v > 0 for v in value)
    ):
        return int(value[0]), int(value[1])
    raise PerceptionError(f"{source}: invalid image size {value!r}, expected N or [H, W]")


class OnnxSegmenter:
    """Instance segmentation with a YOLO-seg ONNX model.

    Args:
        model: the ``.onnx`` file.
        names: class names (file, list or dict); default the model's ``names``
            metadata, else COCO-80 for an 80-class model.
        aliases: model label -> artifact class; None for
            :data:`artmap.perception.names.DEFAULT_ALIASES`, ``{}`` for none.
        classes: the runtime :class:`ClassFilter` (shared, may change while
            running) or the wanted aliased class names; None for every class.
            Unwanted classes are dropped before NMS and mask decoding.
        conf: keep detections with score ``>= conf``.
        iou: NMS IoU threshold (a box is suppressed above it).
        providers: ONNX Runtime providers, see :func:`resolve_providers`; default CPU.
        threads: intra-op threads (default: ONNX Runtime's choice).
        imgsz: input size N or (H, W) for models with a dynamic input; default
            the ``imgsz`` metadata, else 640.
        max_det: most detections per image.
        max_nms: most candidates passed to NMS.

    Raises:
        PerceptionError: missing or corrupt model, or inputs/outputs that are not
            those of a YOLO segmentation model.
        ConfigError: invalid option values.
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
        providers: str | Sequence[str] | None = None,
        threads: int | None = None,
        imgsz: int | Sequence[int] | None = None,
        max_det: int = 300,
        max_nms: int = 30000,
    ) -> None:
        self.conf = conf
        self.iou = iou
        if max_det < 1 or max_nms < 1:
            raise ConfigError(f"max_det and max_nms must be >= 1, got {max_det}, {max_nms}")
        self.max_det, self.max_nms = int(max_det), int(max_nms)
        if model is None:
            raise ConfigError("the onnx segmenter needs a model: the path of a .onnx file")
        self.path = Path(model)
        self._source = str(self.path)
        ort = require("onnxruntime", "onnx")
        self._session = self._open_session(ort, providers, threads)
        meta = dict(self._session.get_modelmeta().custom_metadata_map)
        self._check_task(meta)
        self._input_name, self._input_hw, self._half = self._input_spec(meta, imgsz)
        self.model_names, self._layout = self._names_and_layout(names, meta)
        self._layouts: dict[tuple[tuple[int, ...], ...], OutputLayout] = {}
        self._class_names = apply_aliases(self.model_names, resolve_aliases(aliases))
        self.class_filter = as_class_filter(classes)
        self._allowed_key: object = object()
        self._allowed: npt.NDArray[np.bool_] | None = None
        self._warn_unknown_classes()
        self.last_timings: SegmentTimings | None = None
        self._n_candidates = 0
        logger.info(
            "loaded %s: input %dx%d, %d classes, layout %s, providers %s",
            self._source,
            *self._input_hw,
            len(self._class_names),
            self._layout.kind if self._layout else "dynamic",
            self._session.get_providers(),
        )

    # -- options ---------------------------------------------------------------------------

    @property
    def conf(self) -> float:
        """Confidence threshold in [0, 1]."""
        return self._conf

    @conf.setter
    def conf(self, value: float) -> None:
        self._conf = check_fraction("conf", value)

    @property
    def iou(self) -> float:
        """NMS IoU threshold in [0, 1]."""
        return self._iou

    @iou.setter
    def iou(self, value: float) -> None:
        self._iou = check_fraction("iou", value)

    @property
    def class_names(self) -> tuple[str, ...]:
        """Aliased class names, indexed by model class id."""
        return self._class_names

    @property
    def input_size(self) -> tuple[int, int]:
        """Model input ``(height, width)`` [px]."""
        return self._input_hw

    @property
    def providers(self) -> list[str]:
        """The execution providers of the session, in priority order."""
        return list(self._session.get_providers())

    # -- loading ---------------------------------------------------------------------------

    def _open_session(self, ort: Any, providers: Any, threads: int | None) -> Any:
        """Create the inference session, with clear errors for missing / corrupt files."""
        if not self.path.exists():
            raise PerceptionError(f"{self._source}: model file not found")
        if not self.path.is_file():
            raise PerceptionError(f"{self._source}: model path is not a file")
        chosen = resolve_providers(
            providers, ort.get_available_providers(), ort.get_all_providers()
        )
        options = ort.SessionOptions()
        if threads is not None:
            if threads < 1:
                raise ConfigError(f"threads: must be >= 1, got {threads}")
            options.intra_op_num_threads = int(threads)
        options.log_severity_level = 3
        try:
            return ort.InferenceSession(os.fspath(self.path), options, providers=chosen)
        except Exception as exc:  # ORT raises its own pybind exception types
            first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
            raise PerceptionError(
                f"{self._source}: not a loadable ONNX model (corrupt or unsupported): {first}"
            ) from exc

    def _check_task(self, meta: Mapping[str, str]) -> None:
        task = meta.get("task")
        if task is not None and task != "segment":
            raise PerceptionError(
                f"{self._source}: is a {task!r} model; a segmentation ('segment') model is needed"
            )

    def _input_spec(self, meta: Mapping[str, str], imgsz: Any) -> tuple[str, tuple[int, int], bool]:
        """Input name, ``(height, width)`` and whether it takes float16."""
        inputs = self._session.get_inputs()
        if len(inputs) != 1:
            raise PerceptionError(f"{self._source}: expected 1 image input, got {len(inputs)}")
        inp = inputs[0]
        shape = _static_shape(inp.shape)
        if len(shape) != 4 or shape[1] not in (3, None) or shape[0] not in (1, None):
            raise PerceptionError(
                f"{self._source}: input {inp.name!r} has shape {inp.shape}, expected 1x3xHxW"
            )
        if inp.type not in ("tensor(float)", "tensor(float16)"):
            raise PerceptionError(f"{self._source}: input {inp.name!r} has type {inp.type}")
        wanted = None if imgsz is None else _parse_imgsz(imgsz, "imgsz option")
        if shape[2] is not None and shape[3] is not None:
            hw = (shape[2], shape[3])
            if wanted is not None and wanted != hw:
                raise ConfigError(f"imgsz: {wanted} differs from the model's fixed input {hw}")
        elif wanted is not None:
            hw = wanted
        elif "imgsz" in meta:
            hw = _parse_imgsz(meta["imgsz"], f"{self._source} metadata")
        else:
            hw = (DEFAULT_IMGSZ, DEFAULT_IMGSZ)
        return inp.name, hw, inp.type == "tensor(float16)"

    def _names_and_layout(
        self, names: NamesSpec | None, meta: Mapping[str, str]
    ) -> tuple[tuple[str, ...], OutputLayout | None]:
        """Model names (option, else metadata, else by class count) and the output layout."""
        model_names = resolve_names(names)
        if model_names is None and "names" in meta:
            model_names = parse_names_metadata(meta["names"], f"{self._source} metadata")
        shapes = [_static_shape(o.shape) for o in self._session.get_outputs()]
        n_names = None if model_names is None else len(model_names)
        layout = detect_layout(shapes, n_names, self._source)
        if model_names is None:
            if layout is not None and layout.num_classes > 0:
                model_names = default_names(layout.num_classes)
            else:
                logger.warning("%s: no class names; assuming COCO-80", self._source)
                model_names = COCO80_NAMES
        return model_names, layout

    def _warn_unknown_classes(self) -> None:
        wanted = self.class_filter.classes
        unknown = sorted(set(wanted) - set(self._class_names)) if wanted is not None else []
        if unknown:
            logger.warning("%s: the model never reports classes %s", self._source, unknown)

    # -- inference -------------------------------------------------------------------------

    def _allowed_ids(self) -> npt.NDArray[np.bool_] | None:
        """(nc,) wanted class ids from the filter's current snapshot; None for all."""
        classes = self.class_filter.classes
        if classes is not self._allowed_key:
            self._allowed_key = classes
            self._allowed = (
                None if classes is None else np.array([n in classes for n in self._class_names])
            )
        return self._allowed

    def _runtime_layout(self, outputs: Sequence[npt.NDArray[Any]]) -> OutputLayout:
        """The layout for actual outputs (checks dynamic dimensions once per shape)."""
        key = tuple(o.shape for o in outputs)
        layout = self._layouts.get(key)
        if layout is None:
            found = detect_layout([tuple(s) for s in key], len(self.model_names), self._source)
            if found is None:  # only dynamic dimensions leave it open; outputs have none
                raise PerceptionError(f"{self._source}: cannot interpret outputs {key}")
            if self._layout is not None and found.kind != self._layout.kind:
                raise PerceptionError(f"{self._source}: outputs changed layout at run time")
            self._layouts[key] = layout = found
        return layout

    def preprocess(self, rgb: npt.NDArray[np.uint8]) -> tuple[npt.NDArray[Any], Letterbox]:
        """Letterbox a checked image into the model's input tensor."""
        tensor, lb = letterbox(rgb, *self._input_hw)
        return (tensor.astype(np.float16) if self._half else tensor), lb

    def infer(self, tensor: npt.NDArray[Any]) -> list[npt.NDArray[Any]]:
        """Run the model on a (1, 3, H, W) tensor."""
        try:
            return self._session.run(None, {self._input_name: tensor})
        except Exception as exc:
            raise PerceptionError(f"{self._source}: inference failed: {exc}") from exc

    def decode(self, outputs: Sequence[npt.NDArray[Any]], lb: Letterbox) -> list[Detection]:
        """Threshold, filter, NMS and mask decoding of raw outputs, in original image pixels."""
        layout = self._runtime_layout(outputs)
        det = outputs[layout.det_index][0]
        allowed = self._allowed_ids()
        if layout.kind == "standard":
            cand = postprocess.standard_candidates(
                det, layout.num_classes, self._conf, allowed, self.max_nms
            )
            n_cand = len(cand)
            keep = postprocess.nms(
                cand.boxes, cand.scores, self._iou, cand.class_ids, max_det=self.max_det
            )
            cand = cand.take(keep)
        else:
            cand = postprocess.end2end_candidates(
                det, len(self.model_names), self._conf, allowed, self._source
            )
            n_cand = len(cand)
            cand = cand.take(slice(0, self.max_det))
        boxes = lb.boxes_to_image(cand.boxes)
        inside = (boxes[:, 2] > boxes[:, 0]) & (boxes[:, 3] > boxes[:, 1])
        cand, boxes = cand.take(inside), boxes[inside]
        masks = postprocess.decode_masks(cand.coeffs, outputs[layout.proto_index][0], boxes, lb)
        self._n_candidates = n_cand
        return [
            Detection(
                class_name=self._class_names[cid],
                score=min(max(float(s), 0.0), 1.0),
                mask=m,
                box=(float(b[0]), float(b[1]), float(b[2]), float(b[3])),
            )
            for cid, s, m, b in zip(cand.class_ids, cand.scores, masks, boxes, strict=True)
        ]

    def segment(self, rgb: npt.NDArray[np.uint8]) -> list[Detection]:
        """Segment an (H, W, 3) uint8 RGB image.

        Returns:
            Detections, best score first, with (H, W) masks and ``x1, y1, x2, y2``
            boxes in the image's pixels (clipped to it). :attr:`last_timings`
            holds the cost of the call.

        Raises:
            InputError: when ``rgb`` is not an (H, W, 3) uint8 array.
        """
        rgb = check_rgb(rgb)
        allowed = self._allowed_ids()
        if allowed is not None and not allowed.any():  # nothing wanted: skip the model
            self.last_timings = SegmentTimings(0.0, 0.0, 0.0, 0, 0)
            return []
        t0 = perf_counter()
        tensor, lb = self.preprocess(rgb)
        t1 = perf_counter()
        outputs = self.infer(tensor)
        t2 = perf_counter()
        detections = self.decode(outputs, lb)
        t3 = perf_counter()
        self.last_timings = SegmentTimings(
            pre_ms=(t1 - t0) * 1e3,
            infer_ms=(t2 - t1) * 1e3,
            decode_ms=(t3 - t2) * 1e3,
            candidates=self._n_candidates,
            decoded=len(detections),
        )
        return detections


register_segmenter("onnx")(OnnxSegmenter)
