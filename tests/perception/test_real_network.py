"""The ONNX backend on a real trained network: microwink 0.0.4's YOLOv8-seg ID-card model.

microwink (PyPI sdist, Apache-2.0) ships ``models/seg_model.onnx`` (one class, input
640x640, outputs (1, 37, 8400) and (1, 32, 160, 160), no metadata), five photos
(``assets/data``) and, for each, a reference rendering made by its own pipeline
(``tests/truth/seg_model``): the photo with each box drawn in red (3 px) and then each
mask (sigmoid > 0.5) blended 50 % with green. The reference mask is decoded back from
that rendering exactly (every pixel is explained, asserted below) and compared with
artmap's masks (IoU).

Fetch it with ``make models`` (scripts/fetch_test_models.sh); without it these tests skip.
They never download anything.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest
from scipy import ndimage

Image = pytest.importorskip("PIL.Image")
pytest.importorskip("onnxruntime")

from artmap.cli.main import main  # noqa: E402
from artmap.perception import build_segmenter  # noqa: E402
from artmap.perception.letterbox import Letterbox  # noqa: E402

REPO = Path(__file__).resolve().parents[2]
ROOT = Path(os.environ.get("ARTMAP_TEST_MODELS", REPO / ".cache")) / "microwink-0.0.4"
MODEL = ROOT / "models" / "seg_model.onnx"

pytestmark = pytest.mark.skipif(
    not MODEL.is_file(),
    reason=f"real network not fetched ({MODEL} missing): run `make models` "
    "(bash scripts/fetch_test_models.sh) once; tests never download",
)

#: microwink's own expected boxes (tests/test_samples.py), as (x, y, w, h) truncated to ints.
REFERENCE_BOXES = {
    "us_card.png": [(27, 94, 420, 298)],
    "us_card_rotated.png": [(96, 252, 297, 419)],
    "mklovin.png": [(84, 194, 715, 448)],
    "two_ids.png": [(159, 33, 400, 246), (653, 32, 384, 240)],
    "three_ids.png": [(62, 97, 391, 245), (751, 92, 393, 245), (479, 23, 246, 390)],
}
PHOTOS = sorted(REFERENCE_BOXES)

#: IoU of the union of the masks per photo, measured with onnxruntime 1.32 on x86-64 CPU.
#: Every disagreeing pixel lies within 4 px of the reference mask's boundary: the pipelines
#: differ in resampling (microwink: Lanczos letterbox, Lanczos mask upsampling; artmap:
#: bilinear, as Ultralytics). Each must stay within 0.003 of its figure: shifting us_card's
#: mask by one pixel costs 0.0025 (x) to 0.0054 (y), three pixels 0.014 to 0.022.
MEASURED_IOU = {
    "mklovin.png": 0.9939,
    "three_ids.png": 0.9932,
    "two_ids.png": 0.9888,
    "us_card.png": 0.9945,
    "us_card_rotated.png": 0.9945,
}
IOU_MARGIN = 0.003
#: Per card, measured 0.9816 (two_ids' left card) to 0.9970.
MIN_CARD_IOU = 0.975
#: Box sides, measured at most 3.6 px from the reference (two_ids' right card): the reference
#: sizes are truncated to ints, and the network sees a differently resampled input.
BOX_TOLERANCE_PX = 5.0


def reference_mask(photo: np.ndarray, rendering: np.ndarray) -> np.ndarray:
    """Decode the union of microwink's masks from its rendering of ``photo``.

    A mask pixel is ``(0.5 * base + 0.5 * (0, 255, 0))`` truncated to uint8, where base is
    the photo or the red box outline (255, 0, 0) -> (127, 127, 0). Other pixels are the photo
    or the outline. Raises AssertionError for a pixel that is none of these.
    """
    img = photo.astype(np.int16)
    ref = rendering.astype(np.int16)
    blend = (0.5 * img + np.array([0.0, 127.5, 0.0])).astype(np.int16)
    same = (ref == img).all(axis=-1)
    outline = (ref == (255, 0, 0)).all(axis=-1)
    mask = ((ref == blend).all(axis=-1) | (ref == (127, 127, 0)).all(axis=-1)) & ~same
    unexplained = ~(same | outline | mask)
    assert not unexplained.any(), f"{int(unexplained.sum())} reference pixels not decoded"
    return mask


def iou(a: np.ndarray, b: np.ndarray) -> float:
    return float((a & b).sum() / (a | b).sum())


def load(name: str) -> tuple[np.ndarray, np.ndarray]:
    with Image.open(ROOT / "assets" / "data" / name) as im:
        photo = np.asarray(im.convert("RGB"))
    with Image.open(ROOT / "tests" / "truth" / "seg_model" / name) as im:
        rendering = np.asarray(im.convert("RGB"))
    return photo, reference_mask(photo, rendering)


@pytest.fixture(scope="module")
def segmenter():  # type: ignore[no-untyped-def]
    # microwink's own thresholds (Threshold: confidence 0.6, iou 0.5), for a like-for-like check
    return build_segmenter("onnx", model=MODEL, names=["id card"], conf=0.6, iou=0.5)


def test_the_model_is_read_as_a_one_class_640_network(segmenter) -> None:  # type: ignore[no-untyped-def]
    assert segmenter.input_size == (640, 640)
    assert segmenter.class_names == ("id card",)


@pytest.mark.parametrize("name", PHOTOS)
def test_masks_match_the_reference(segmenter, name: str) -> None:  # type: ignore[no-untyped-def]
    photo, ref = load(name)
    h, w = photo.shape[:2]
    dets = segmenter.segment(photo)
    expected = REFERENCE_BOXES[name]
    assert len(dets) == len(expected)  # one detection per card, no duplicates left by NMS
    union = np.zeros((h, w), dtype=bool)
    for d in dets:
        assert d.class_name == "id card"
        assert 0.6 <= d.score <= 1.0
        assert d.mask.shape == (h, w)
        x1, y1, x2, y2 = d.box
        assert 0 <= x1 < x2 <= w and 0 <= y1 < y2 <= h
        rows, cols = np.nonzero(d.mask)  # the mask is cropped to its box (pixel edges)
        assert cols.min() >= np.floor(x1) and cols.max() < np.ceil(x2)
        assert rows.min() >= np.floor(y1) and rows.max() < np.ceil(y2)
        union |= d.mask
    # boxes: each reference box has a detection near it
    ours = np.array([d.box for d in dets])
    for x, y, bw, bh in expected:
        err = np.abs(ours - np.array([x, y, x + bw, y + bh])).max(axis=1)
        assert err.min() <= BOX_TOLERANCE_PX, f"no detection near {(x, y, bw, bh)}: {ours}"
    assert iou(union, ref) >= MEASURED_IOU[name] - IOU_MARGIN
    # per card: the reference cards are separate blobs; each matches one detection
    labels, n = ndimage.label(ref)
    assert n == len(expected)
    for k in range(1, n + 1):
        card = labels == k
        assert max(iou(d.mask, card) for d in dets) >= MIN_CARD_IOU


@pytest.mark.parametrize("name", PHOTOS)
def test_decoding_matches_microwink_given_its_input(segmenter, name: str) -> None:  # type: ignore[no-untyped-def]
    """Fed microwink's own (Lanczos) letterboxed input, the decoding alone is compared.

    Boxes then equal microwink's to the pixel where the letterbox padding is whole; where it
    is not (three_ids: (640 - 237) / 2 = 201.5 rows), microwink subtracts 201.5 while it
    pasted the image at row 201, so its boxes sit 0.5 input px (0.94 px) higher and the
    truncated ints may differ by 1. Union IoU measured 0.9928 (three_ids) to 0.9984 (two_ids).
    """
    photo, ref = load(name)
    h, w = photo.shape[:2]
    lb = Letterbox.fit(h, w, 640, 640)
    resized = Image.fromarray(photo).resize((lb.new_w, lb.new_h), Image.Resampling.LANCZOS)
    tensor = np.full((1, 3, 640, 640), 114 / 255, dtype=np.float32)
    region = np.asarray(resized).transpose(2, 0, 1) / 255.0
    tensor[0, :, lb.top : lb.top + lb.new_h, lb.left : lb.left + lb.new_w] = region
    dets = segmenter.decode(segmenter.infer(tensor), lb)
    boxes = sorted(
        (int(x1), int(y1), int(x2 - x1), int(y2 - y1)) for x1, y1, x2, y2 in (d.box for d in dets)
    )
    expected = sorted(REFERENCE_BOXES[name])
    whole = (640 - lb.new_h) % 2 == 0 and (640 - lb.new_w) % 2 == 0
    if whole:
        assert boxes == expected
    else:
        assert np.abs(np.subtract(boxes, expected)).max() <= 1
    union = np.zeros((h, w), dtype=bool)
    for d in dets:
        union |= d.mask
    assert iou(union, ref) >= 0.99


def test_segment_cli_writes_the_masks(tmp_path: Path, capsys) -> None:  # type: ignore[no-untyped-def]
    photo, ref = load("three_ids.png")
    names = tmp_path / "names.txt"
    names.write_text("# microwink's one class\nid card\n", encoding="utf-8")
    out = tmp_path / "out"
    image = ROOT / "assets" / "data" / "three_ids.png"
    args = ["segment", str(image), "--model", str(MODEL), "--names", str(names), "--out", str(out)]
    assert main(args) == 0
    assert "3 detections" in capsys.readouterr().out
    (entry,) = json.loads((out / "detections.json").read_text())
    dets = entry["detections"]
    assert [d["class"] for d in dets] == ["id card"] * 3
    assert [d["label"] for d in dets] == [1, 2, 3]
    with Image.open(out / "three_ids_masks.png") as im:
        labels = np.asarray(im)
    assert labels.shape == photo.shape[:2]
    assert sorted(np.unique(labels).tolist()) == [0, 1, 2, 3]
    for d in dets:  # the label image holds each mask (no overlaps between these cards)
        assert int((labels == d["label"]).sum()) == d["mask_pixels"]
    assert iou(labels > 0, ref) >= MEASURED_IOU["three_ids.png"] - IOU_MARGIN
    assert (out / "three_ids_segments.png").is_file()


def measure() -> None:
    """Print the per-photo and per-card IoUs (the README's figures)."""
    import time

    seg = build_segmenter("onnx", model=MODEL, names=["id card"], conf=0.6, iou=0.5)
    print(f"{'photo':<22}{'cards':>6}{'IoU':>8}  per card        segment ms")
    for name in PHOTOS:
        photo, ref = load(name)
        t0 = time.perf_counter()
        dets = seg.segment(photo)
        ms = (time.perf_counter() - t0) * 1e3
        union = np.zeros(ref.shape, dtype=bool)
        for d in dets:
            union |= d.mask
        labels, n = ndimage.label(ref)
        cards = [max(iou(d.mask, labels == k) for d in dets) for k in range(1, n + 1)]
        per_card = " ".join(f"{c:.4f}" for c in cards)
        print(f"{name:<22}{len(dets):>6}{iou(union, ref):>8.4f}  {per_card:<18}{ms:>6.0f}")


if __name__ == "__main__":
    measure()
