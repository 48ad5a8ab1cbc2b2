"""Fixtures: tiny ONNX models with constant outputs, built with onnx.helper into tmp_path."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path

import numpy as np
import pytest

onnx = pytest.importorskip("onnx")
pytest.importorskip("onnxruntime")

from onnx import TensorProto, helper, numpy_helper  # noqa: E402


def write_constant_model(
    path: Path,
    outputs: Sequence[np.ndarray],
    input_shape: Sequence[int | str] = (1, 3, 640, 640),
    metadata: Mapping[str, str] | None = None,
) -> Path:
    """Write a model taking ``images`` and returning ``outputs`` (constants) as output0, 1, ...

    Each output is ``constant + 0 * mean(images)``, so the graph really consumes
    its input.
    """
    images = helper.make_tensor_value_info("images", TensorProto.FLOAT, list(input_shape))
    inits = [numpy_helper.from_array(np.array(0.0, dtype=np.float32), "zero")]
    nodes = [
        helper.make_node("ReduceMean", ["images"], ["mean"], keepdims=0),
        helper.make_node("Mul", ["mean", "zero"], ["nothing"]),
    ]
    graph_outputs = []
    for i, value in enumerate(outputs):
        value = np.asarray(value, dtype=np.float32)
        inits.append(numpy_helper.from_array(value, f"const{i}"))
        nodes.append(helper.make_node("Add", [f"const{i}", "nothing"], [f"output{i}"]))
        graph_outputs.append(
            helper.make_tensor_value_info(f"output{i}", TensorProto.FLOAT, list(value.shape))
        )
    graph = helper.make_graph(nodes, "constant_yolo", [images], graph_outputs, inits)
    model = helper.make_model(graph, opset_imports=[helper.make_opsetid("", 17)])
    model.ir_version = 8
    if metadata:
        helper.set_model_props(model, dict(metadata))
    onnx.checker.check_model(model)
    onnx.save(model, str(path))
    return path


def standard_output(
    anchors: Sequence[tuple[tuple[float, float, float, float], Sequence[float], Sequence[float]]],
    num_classes: int,
    num_coeffs: int,
    num_anchors: int = 16,
) -> np.ndarray:
    """A (1, 4 + nc + nm, A) output; ``anchors`` = (xyxy box [input px], class scores, coeffs).

    Unlisted anchors get class scores 0.01 and a small box.
    """
    det = np.zeros((1, 4 + num_classes + num_coeffs, num_anchors), dtype=np.float32)
    det[0, :4] = np.array([[10.0], [10.0], [4.0], [4.0]])
    det[0, 4 : 4 + num_classes] = 0.01
    for a, (box, scores, coeffs) in enumerate(anchors):
        x1, y1, x2, y2 = box
        det[0, :4, a] = ((x1 + x2) / 2, (y1 + y2) / 2, x2 - x1, y2 - y1)
        det[0, 4 : 4 + num_classes, a] = scores
        det[0, 4 + num_classes :, a] = coeffs
    return det


def block_protos(
    num_coeffs: int, proto_hw: tuple[int, int], blocks: Mapping[int, tuple[int, int, int, int]]
) -> np.ndarray:
    """(1, nm, MH, MW) prototypes: channel c is +8 on ``blocks[c]`` = (row0, row1, col0, col1), else -8."""
    protos = np.full((1, num_coeffs, *proto_hw), -8.0, dtype=np.float32)
    for c, (r0, r1, c0, c1) in blocks.items():
        protos[0, c, r0:r1, c0:c1] = 8.0
    return protos


class YoloFixtures:
    """Model builders for the tests (a fixture, so test modules need not import conftest)."""

    standard = staticmethod(standard_output)
    protos = staticmethod(block_protos)

    def __init__(self, tmp_path: Path) -> None:
        self._dir = tmp_path
        self._count = 0

    def model(self, outputs: Sequence[np.ndarray], **kwargs: object) -> Path:
        """Write a constant-output model into tmp_path; see :func:`write_constant_model`."""
        self._count += 1
        path = self._dir / f"model{self._count}.onnx"
        return write_constant_model(path, outputs, **kwargs)  # type: ignore[arg-type]


@pytest.fixture
def yolo(tmp_path: Path) -> YoloFixtures:
    """Builders of constant-output YOLO-seg models in ``tmp_path``."""
    return YoloFixtures(tmp_path)
