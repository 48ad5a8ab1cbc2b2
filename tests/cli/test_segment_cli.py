"""``artmap segment`` on a real (tiny, constant-output) ONNX model and a real PNG."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

pytest.importorskip("onnxruntime")
Image = pytest.importorskip("PIL.Image")

from artmap.cli.main import main  # noqa: E402
from tests.perception.conftest import block_protos, standard_output, write_constant_model  # noqa: E402


def test_segment_lists_detections_and_writes_overlays(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    # one "chair" (class 56 of COCO -> "chair") box over input pixels 100..300 x 200..400, mask channel 0
    nc, nm = 80, 4
    scores = np.zeros(nc)
    scores[56] = 0.9
    det = standard_output([((100.0, 200.0, 300.0, 400.0), scores, [1.0, 0, 0, 0])], nc, nm)
    protos = block_protos(nm, (160, 160), {0: (0, 160, 0, 160)})
    model = write_constant_model(
        tmp_path / "m.onnx",
        [det, protos],
        metadata={"names": str(dict(enumerate(["x"] * 56 + ["chair"] + ["y"] * 23)))},
    )
    image = tmp_path / "frame.png"
    Image.fromarray(np.full((640, 640, 3), 90, np.uint8)).save(image)
    out = tmp_path / "out"
    assert main(["segment", str(image), "--model", str(model), "--out", str(out)]) == 0
    assert "chair" in capsys.readouterr().out
    (entry,) = json.loads((out / "detections.json").read_text())
    (d,) = entry["detections"]
    assert d["class"] == "chair" and d["score"] == pytest.approx(0.9)
    assert d["box"] == pytest.approx([100.0, 200.0, 300.0, 400.0])
    assert d["mask_pixels"] == 200 * 200  # the mask is cropped to its box
    assert (out / "frame_segments.png").exists()
    labels = np.asarray(Image.open(out / "frame_masks.png"))
    assert labels.dtype == np.uint8 and labels.shape == (640, 640)
    assert d["label"] == 1 and int((labels == 1).sum()) == 200 * 200
    assert labels[200:400, 100:300].all() and int(labels.sum()) == 200 * 200


def test_instance_labels_earlier_detection_wins() -> None:
    from types import SimpleNamespace

    from artmap.cli.segment import instance_labels

    a = np.zeros((2, 3), dtype=bool)
    a[:, :2] = True
    b = np.zeros((2, 3), dtype=bool)
    b[:, 1:] = True
    labels = instance_labels((2, 3), [SimpleNamespace(mask=a), SimpleNamespace(mask=b)])
    assert labels.tolist() == [[1, 1, 2], [1, 1, 2]]
    many = instance_labels((2, 3), [SimpleNamespace(mask=b)] * 256)
    assert many.dtype == np.uint16 and many.tolist() == [[0, 1, 1], [0, 1, 1]]


def test_segment_errors_are_one_line(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    assert (
        main(["segment", str(tmp_path / "x.png"), "--model", str(tmp_path / "missing.onnx")]) != 0
    )
    err = capsys.readouterr().err
    assert "missing.onnx" in err and "Traceback" not in err
    bad = tmp_path / "bad.png"
    bad.write_bytes(b"not an image")
    model = write_constant_model(
        tmp_path / "m.onnx", [standard_output([], 80, 4), block_protos(4, (160, 160), {})]
    )
    assert main(["segment", str(bad), "--model", str(model)]) == 2
    assert "cannot decode" in capsys.readouterr().err
