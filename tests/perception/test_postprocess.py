"""Pure-numpy parts: letterbox, resizing, layout detection, NMS, mask decoding."""

from __future__ import annotations

import itertools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from artmap.perception.errors import PerceptionError
from artmap.perception.letterbox import PAD_VALUE, Letterbox, letterbox, resize_bilinear
from artmap.perception.postprocess import (
    decode_mask,
    detect_layout,
    nms,
    pixel_span,
    standard_candidates,
)

# -- letterbox -----------------------------------------------------------------------------


def test_letterbox_640x480_pads_80_rows_top_and_bottom() -> None:
    rng = np.random.default_rng(0)
    img = rng.integers(0, 256, (480, 640, 3), dtype=np.uint8)
    tensor, lb = letterbox(img, 640, 640)
    assert tensor.shape == (1, 3, 640, 640) and tensor.dtype == np.float32
    assert (lb.new_h, lb.new_w, lb.top, lb.left) == (480, 640, 80, 0)
    np.testing.assert_allclose(tensor[0, :, :80], PAD_VALUE / 255, rtol=1e-6)
    np.testing.assert_allclose(tensor[0, :, 560:], PAD_VALUE / 255, rtol=1e-6)
    np.testing.assert_allclose(tensor[0, :, 80:560], img.transpose(2, 0, 1) / 255, rtol=1e-6)


def test_letterbox_halves_1280x720_into_640_with_2x2_means() -> None:
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (720, 1280, 3), dtype=np.uint8)
    tensor, lb = letterbox(img, 640, 640)
    assert (lb.new_h, lb.new_w, lb.top, lb.left) == (360, 640, 140, 0)
    means = img.reshape(360, 2, 640, 2, 3).astype(np.float64).mean(axis=(1, 3))
    np.testing.assert_allclose(tensor[0, :, 140:500], means.transpose(2, 0, 1) / 255, atol=1e-6)


def test_letterbox_portrait_pads_columns() -> None:
    img = np.full((640, 480, 3), 255, dtype=np.uint8)
    tensor, lb = letterbox(img, 640, 640)
    np.testing.assert_allclose(tensor[0, :, :, :80], PAD_VALUE / 255, rtol=1e-6)
    np.testing.assert_allclose(tensor[0, :, :, 560:], PAD_VALUE / 255, rtol=1e-6)
    np.testing.assert_array_equal(tensor[0, :, :, 80:560], 1.0)
    small, lb_small = letterbox(img[:320, :200], 640, 640)  # upscaled 2x: 400 x 640
    assert (lb_small.new_h, lb_small.new_w, lb_small.top, lb_small.left) == (640, 400, 0, 120)
    np.testing.assert_allclose(small[0, :, :, 120:520], 1.0, rtol=1e-6)
    np.testing.assert_allclose(small[0, :, :, :120], PAD_VALUE / 255, rtol=1e-6)
    assert (lb.new_h, lb.new_w, lb.top, lb.left) == (640, 480, 0, 80)
    assert lb.boxes_to_image([[80, 0, 560, 640]])[0] == pytest.approx([0, 0, 480, 640])


def test_resize_bilinear_matches_half_pixel_interpolation() -> None:
    img = np.array([[0.0, 10.0], [20.0, 30.0]], dtype=np.float32)
    out = resize_bilinear(img, 4, 4)
    # Output centres at source coordinates -0.25, 0.25, 0.75, 1.25 -> clamped 0, .25, .75, 1.
    t = np.array([0.0, 0.25, 0.75, 1.0])
    expected = 20 * t[:, None] + 10 * t[None, :]
    np.testing.assert_allclose(out, expected, atol=1e-6)


@settings(max_examples=200, deadline=None)
@given(
    h=st.integers(1, 2000),
    w=st.integers(1, 2000),
    in_h=st.integers(32, 1280),
    in_w=st.integers(32, 1280),
)
def test_letterbox_geometry_is_consistent(h: int, w: int, in_h: int, in_w: int) -> None:
    lb = Letterbox.fit(h, w, in_h, in_w)
    assert 1 <= lb.new_h <= in_h and 1 <= lb.new_w <= in_w
    assert lb.top >= 0 and lb.top + lb.new_h <= in_h
    assert lb.left >= 0 and lb.left + lb.new_w <= in_w
    assert lb.new_h == in_h or lb.new_w == in_w  # fills one side
    corners = lb.boxes_to_input([[0, 0, w, h]])[0]
    assert corners == pytest.approx([lb.left, lb.top, lb.left + lb.new_w, lb.top + lb.new_h])
    box = np.array([[0.25 * w, 0.5 * h, 0.75 * w, h]])
    np.testing.assert_allclose(lb.boxes_to_image(lb.boxes_to_input(box)), box, atol=1e-9 * (h + w))


# -- layout detection ----------------------------------------------------------------------


@pytest.mark.parametrize(
    ("shapes", "names", "kind", "nc"),
    [
        ([(1, 116, 8400), (1, 32, 160, 160)], 80, "standard", 80),
        ([(1, 32, 160, 160), (1, 116, 8400)], None, "standard", 80),
        ([(1, 38, 8400), (1, 32, 160, 160)], 2, "standard", 2),  # 4 + 2 + 32 == 6 + 32
        ([(1, 300, 38), (1, 32, 160, 160)], 80, "end2end", 0),
        ([(1, 300, 38), (1, 32, 160, 160)], None, "end2end", 0),
    ],
)
def test_detect_layout(shapes, names, kind, nc) -> None:
    layout = detect_layout(shapes, names, "m.onnx")
    assert layout is not None
    assert (layout.kind, layout.num_classes, layout.num_coeffs) == (kind, nc, 32)
    assert shapes[layout.det_index] is not None and len(shapes[layout.proto_index]) == 4


def test_detect_layout_defers_dynamic_dims() -> None:
    assert detect_layout([(None, None, None), (None, 32, None, None)], 80, "m") is None
    assert detect_layout([(1, 116, None), (1, None, 160, 160)], 80, "m") is None
    layout = detect_layout([(None, 116, None), (None, 32, None, None)], 80, "m")
    assert layout is not None and layout.kind == "standard"


@pytest.mark.parametrize(
    ("shapes", "names", "message"),
    [
        ([(1, 116, 8400)], 80, "expected 2 outputs"),
        ([(1, 116, 8400), (1, 32, 160, 160), (1, 2)], 80, "got 3"),
        ([(1, 116, 8400), (1, 32, 160)], 80, "rank-3 detection output and a rank-4"),
        ([(2, 116, 8400), (2, 32, 160, 160)], 80, "batch size 1"),
        ([(1, 116, 8400), (1, 32, 160, 160)], 20, "116 channels.*20 class names"),
        ([(1, 30, 8400), (1, 32, 160, 160)], None, "cannot interpret"),
    ],
)
def test_detect_layout_errors_name_the_file(shapes, names, message) -> None:
    with pytest.raises(PerceptionError, match=rf"^m\.onnx: .*{message}"):
        detect_layout(shapes, names, "m.onnx")


# -- candidates and NMS --------------------------------------------------------------------


def test_standard_candidates_threshold_filter_and_gather() -> None:
    pred = np.zeros((4 + 3 + 2, 5), dtype=np.float32)
    pred[:4] = np.array([[10, 20, 30, 40, 50], [10] * 5, [4] * 5, [6] * 5])
    pred[4:7, 1] = (0.1, 0.6, 0.2)
    pred[4:7, 3] = (0.9, 0.0, 0.3)
    pred[4:7, 4] = (0.2, 0.24, 0.0)  # below 0.25
    pred[7:, 3] = (5, 6)
    cand = standard_candidates(pred, 3, 0.25)
    assert cand.class_ids.tolist() == [1, 0]
    np.testing.assert_allclose(cand.scores, [0.6, 0.9])
    np.testing.assert_allclose(cand.boxes, [[18, 7, 22, 13], [38, 7, 42, 13]])
    np.testing.assert_allclose(cand.coeffs, [[0, 0], [5, 6]])
    only_first = standard_candidates(pred, 3, 0.25, allowed=np.array([True, False, False]))
    assert only_first.class_ids.tolist() == [0]
    # The best class decides: anchor 1's class 1 is filtered out; its class 2 does not step in.
    assert len(standard_candidates(pred, 3, 0.25, allowed=np.array([False, False, True]))) == 0


def test_nms_class_aware_and_agnostic() -> None:
    boxes = np.array([[0, 0, 10, 10], [1, 1, 11, 11], [0, 0, 10, 10], [20, 20, 30, 30]], float)
    scores = np.array([0.9, 0.8, 0.7, 0.6])
    assert nms(boxes, scores, 0.5, np.array([0, 0, 1, 0])).tolist() == [0, 2, 3]
    assert nms(boxes, scores, 0.5).tolist() == [0, 3]
    assert nms(boxes, scores, 0.5, max_det=1).tolist() == [0]
    # IoU(0, 1) = 81 / 119 = 0.68: kept at a threshold above it.
    assert nms(boxes, scores, 0.7, np.zeros(4, int)).tolist() == [0, 1, 3]
    assert nms(np.zeros((0, 4)), np.zeros(0), 0.5).tolist() == []


def _iou(a: np.ndarray, b: np.ndarray) -> float:
    w = max(0.0, min(a[2], b[2]) - max(a[0], b[0]))
    h = max(0.0, min(a[3], b[3]) - max(a[1], b[1]))
    inter = w * h
    union = (a[2] - a[0]) * (a[3] - a[1]) + (b[2] - b[0]) * (b[3] - b[1]) - inter
    return inter / union if union > 0 else 0.0


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 40), thr=st.floats(0.1, 0.9))
def test_nms_invariants(seed: int, n: int, thr: float) -> None:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(0, 100, (n, 2))
    boxes = np.concatenate([xy, xy + rng.uniform(1, 50, (n, 2))], axis=1)
    scores = rng.uniform(0, 1, n)
    classes = rng.integers(0, 3, n)
    keep = nms(boxes, scores, thr, classes).tolist()
    kept = set(keep)
    assert all(scores[a] >= scores[b] for a, b in itertools.pairwise(keep))
    for i in keep:
        for j in keep:
            if i < j and classes[i] == classes[j]:
                assert _iou(boxes[i], boxes[j]) <= thr + 1e-12
    for j in set(range(n)) - kept:  # each dropped box is covered by a better kept one
        assert any(
            classes[i] == classes[j] and scores[i] >= scores[j] and _iou(boxes[i], boxes[j]) > thr
            for i in keep
        )


# -- masks ---------------------------------------------------------------------------------


def test_pixel_span_uses_pixel_centres() -> None:
    assert pixel_span(48.0, 100.0, 640) == (48, 100)
    assert pixel_span(47.6, 99.5, 640) == (48, 99)
    assert pixel_span(-5.0, 700.0, 640) == (0, 640)
    assert pixel_span(10.2, 10.4, 640) == (10, 10)  # no centre inside: empty


def test_decode_mask_rounds_block_corners_bilinearly() -> None:
    # Identity geometry (image = input = 4 x proto): value > 0.5 iff the product of the
    # per-axis weights on the + block exceeds 0.5 (sigmoid(8) + sigmoid(-8) == 1).
    protos = np.full((1, 40, 40), -8.0, dtype=np.float32)
    protos[0, 10:20, 10:20] = 8.0
    lb = Letterbox.fit(160, 160, 160, 160)
    mask = decode_mask(np.array([1.0]), protos, (0, 0, 160, 160), lb)

    def weight(pix: np.ndarray) -> np.ndarray:
        p = np.clip((pix + 0.5) / 4 - 0.5, 0, 39)
        return np.clip(np.minimum(p - 9, 20 - p), 0, 1)

    w = weight(np.arange(160.0))
    np.testing.assert_array_equal(mask, np.outer(w, w) > 0.5)
    assert mask[40:80, 40:80][[0, 0, -1, -1], [0, -1, 0, -1]].tolist() == [False] * 4
    assert mask[41:79, 40:80].all() and mask[40:80, 41:79].all() and mask.sum() < 1600


def test_decode_mask_empty_box() -> None:
    lb = Letterbox.fit(480, 640, 640, 640)
    mask = decode_mask(np.ones(2), np.zeros((2, 160, 160)), (10.2, 5, 10.4, 50), lb)
    assert mask.shape == (480, 640) and not mask.any()
