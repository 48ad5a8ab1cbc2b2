"""The ONNX backend end to end on constant-output models with hand-computed results."""

from __future__ import annotations

import numpy as np
import pytest

from artmap.core.class_filter import ClassFilter
from artmap.errors import ConfigError, InputError
from artmap.perception import OnnxSegmenter, PerceptionError, build_segmenter, postprocess
from artmap.perception.letterbox import Letterbox

NAMES_META = {"names": "{0: 'person', 1: 'chair', 2: 'tv'}"}
NM = 4  # mask coefficients (prototype channels) of the test models


def _image(h: int, w: int) -> np.ndarray:
    return np.full((h, w, 3), 50, dtype=np.uint8)


def _expected_mask(h: int, w: int, rows: slice, cols: slice) -> np.ndarray:
    mask = np.zeros((h, w), dtype=bool)
    mask[rows, cols] = True
    return mask


def test_standard_layout_640x480_into_640x640(yolo) -> None:
    # 640x480 image -> 640x640 input: scale 1, 80 px padding on top.
    # Box in input px x [48, 100), y [100, 220) -> image (48, 20, 100, 140).
    # Prototype channel 0 is +8 on proto rows [30, 50) (stride 4): input rows [120, 200)
    # -> image rows [40, 120) (bilinear: the pixel centre must be nearer the + cells);
    # the columns are those of the box, [48, 100).
    det = yolo.standard([((48, 100, 100, 220), (0.1, 0.9, 0.05), (1, 0, 0, 0))], 3, NM)
    protos = yolo.protos(NM, (160, 160), {0: (30, 50, 0, 160)})
    seg = OnnxSegmenter(yolo.model([det, protos], metadata=NAMES_META))
    assert seg.input_size == (640, 640)
    assert seg.model_names == ("person", "chair", "tv")
    assert seg.class_names == ("person", "chair", "monitor")  # default alias tv -> monitor

    (d,) = seg.segment(_image(480, 640))
    assert d.class_name == "chair"
    assert d.score == pytest.approx(0.9)
    assert d.box == pytest.approx((48.0, 20.0, 100.0, 140.0))
    assert d.mask.shape == (480, 640)
    np.testing.assert_array_equal(d.mask, _expected_mask(480, 640, slice(40, 120), slice(48, 100)))
    assert seg.last_timings is not None and seg.last_timings.decoded == 1


def test_non_square_input_1280x720_into_480x640(yolo) -> None:
    # 1280x720 -> 480x640 (H x W) input: scale 0.5, resized 640x360, 60 px padding on top.
    # Box input x [100, 300), y [100, 260) -> image (200, 80, 600, 400).
    # Prototypes are 120x160; channel 1 is +8 on cols [30, 60): input cols [120, 240)
    # -> image cols [240, 480); the rows are those of the box, [80, 400).
    det = yolo.standard([((100, 100, 300, 260), (0.8, 0.1, 0.1), (0, 1, 0, 0))], 3, NM)
    protos = yolo.protos(NM, (120, 160), {1: (0, 120, 30, 60)})
    path = yolo.model([det, protos], input_shape=(1, 3, 480, 640), metadata=NAMES_META)
    seg = OnnxSegmenter(path)
    assert seg.input_size == (480, 640)
    (d,) = seg.segment(_image(720, 1280))
    assert d.class_name == "person"
    assert d.box == pytest.approx((200.0, 80.0, 600.0, 400.0))
    np.testing.assert_array_equal(
        d.mask, _expected_mask(720, 1280, slice(80, 400), slice(240, 480))
    )


@pytest.mark.parametrize(("h", "w"), [(480, 640), (480, 848), (720, 1280), (640, 480)])
def test_boxes_map_back_exactly_for_any_image_size(yolo, h: int, w: int) -> None:
    lb = Letterbox.fit(h, w, 640, 640)
    box_img = np.array([0.1 * w, 0.2 * h, 0.7 * w, 0.9 * h])
    box_in = tuple(lb.boxes_to_input(box_img)[0])
    det = yolo.standard([(box_in, (0.0, 0.9, 0.0), (1, 0, 0, 0))], 3, NM)
    protos = yolo.protos(NM, (160, 160), {0: (0, 160, 0, 160)})  # mask = the whole box
    seg = OnnxSegmenter(yolo.model([det, protos], metadata=NAMES_META))
    (d,) = seg.segment(_image(h, w))
    assert d.box == pytest.approx(tuple(box_img), abs=1e-3)
    u = np.arange(w) + 0.5
    v = np.arange(h) + 0.5
    inside = ((v >= box_img[1]) & (v < box_img[3]))[:, None] & (
        (u >= box_img[0]) & (u < box_img[2])
    )[None, :]
    np.testing.assert_array_equal(d.mask, inside)


def test_848x480_letterbox_geometry() -> None:
    lb = Letterbox.fit(480, 848, 640, 640)
    assert (lb.new_h, lb.new_w, lb.top, lb.left) == (362, 640, 139, 0)
    # The inverse uses the actual vertical scale 362/480, not the nominal 640/848.
    assert lb.boxes_to_image([[0, 139, 640, 501]])[0] == pytest.approx([0, 0, 848, 480])


def test_nms_same_class_suppressed_other_class_kept(yolo) -> None:
    anchors = [
        ((100, 180, 200, 280), (0.0, 0.9, 0.0), (1, 0, 0, 0)),  # chair, best
        ((110, 190, 210, 290), (0.0, 0.8, 0.0), (1, 0, 0, 0)),  # chair, IoU 0.68 -> dropped
        ((105, 185, 205, 285), (0.0, 0.0, 0.7), (1, 0, 0, 0)),  # tv overlapping: kept
        ((400, 380, 500, 480), (0.0, 0.6, 0.0), (1, 0, 0, 0)),  # chair far away: kept
    ]
    det = yolo.standard(anchors, 3, NM)
    protos = yolo.protos(NM, (160, 160), {0: (0, 160, 0, 160)})
    seg = OnnxSegmenter(yolo.model([det, protos], metadata=NAMES_META), iou=0.45)
    dets = seg.segment(_image(480, 640))
    assert [(d.class_name, round(d.score, 3)) for d in dets] == [
        ("chair", 0.9),
        ("monitor", 0.7),
        ("chair", 0.6),
    ]
    assert dets[0].box == pytest.approx((100, 100, 200, 200))
    assert seg.last_timings is not None and seg.last_timings.candidates == 4


def _three_class_model(yolo):
    anchors = [
        ((100, 180, 200, 280), (0.0, 0.9, 0.0), (1, 0, 0, 0)),  # chair
        ((300, 180, 400, 280), (0.0, 0.0, 0.8), (1, 0, 0, 0)),  # tv -> monitor
        ((500, 180, 600, 280), (0.7, 0.0, 0.0), (1, 0, 0, 0)),  # person
    ]
    det = yolo.standard(anchors, 3, NM)
    protos = yolo.protos(NM, (160, 160), {0: (0, 160, 0, 160)})
    return yolo.model([det, protos], metadata=NAMES_META)


def test_class_filter_drops_before_mask_decoding(yolo, monkeypatch) -> None:
    decoded: list[int] = []
    real = postprocess.decode_mask

    def spy(*args, **kwargs):
        decoded.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(postprocess, "decode_mask", spy)
    seg = OnnxSegmenter(_three_class_model(yolo), classes=["chair"])
    dets = seg.segment(_image(480, 640))
    assert [d.class_name for d in dets] == ["chair"]
    assert len(decoded) == 1  # the other two never reached mask decoding
    assert seg.last_timings is not None
    assert (seg.last_timings.candidates, seg.last_timings.decoded) == (1, 1)


def test_class_filter_is_on_aliased_names_and_changes_at_runtime(yolo) -> None:
    flt = ClassFilter(["tv"])  # the model label: never matches, the class is "monitor"
    seg = build_segmenter("onnx", model=_three_class_model(yolo), classes=flt)
    assert seg.segment(_image(480, 640)) == []
    flt.set(["monitor", "person"])
    assert [d.class_name for d in seg.segment(_image(480, 640))] == ["monitor", "person"]
    flt.set(None)
    assert len(seg.segment(_image(480, 640))) == 3


def test_custom_and_disabled_aliases(yolo) -> None:
    path = _three_class_model(yolo)
    seg = OnnxSegmenter(path, aliases={"chair": "seat"})
    assert seg.class_names == ("person", "seat", "tv")
    assert {d.class_name for d in seg.segment(_image(480, 640))} == {"seat", "tv", "person"}
    assert OnnxSegmenter(path, aliases={}).class_names == ("person", "chair", "tv")


def test_names_file_overrides_metadata(yolo, tmp_path) -> None:
    names = tmp_path / "names.txt"
    names.write_text("cat\ndog\n\npotted plant\n")
    seg = OnnxSegmenter(_three_class_model(yolo), names=names)
    assert seg.model_names == ("cat", "dog", "potted plant")
    assert seg.class_names == ("cat", "dog", "plant")


def test_names_without_metadata(yolo) -> None:
    det = yolo.standard([], 3, NM)
    protos = yolo.protos(NM, (160, 160), {})
    assert OnnxSegmenter(yolo.model([det, protos])).class_names == ("class0", "class1", "class2")
    det80 = yolo.standard([], 80, NM)
    seg = OnnxSegmenter(yolo.model([det80, protos]), aliases={})
    assert seg.class_names[0] == "person" and seg.class_names[79] == "toothbrush"


def test_end_to_end_layout(yolo) -> None:
    # Rows: x1, y1, x2, y2 [input px], score, class, 4 coeffs; input 640x640, image 640x480.
    rows = np.zeros((1, 5, 6 + NM), dtype=np.float32)
    rows[0, 0] = (48, 100, 100, 220, 0.6, 1, 1, 0, 0, 0)  # chair
    rows[0, 1] = (300, 180, 400, 280, 0.9, 2, 0, 1, 0, 0)  # tv: best score, listed second
    rows[0, 2] = (10, 100, 20, 110, 0.1, 0, 1, 0, 0, 0)  # below conf
    protos = yolo.protos(NM, (160, 160), {0: (30, 50, 0, 160), 1: (0, 160, 0, 160)})
    seg = OnnxSegmenter(yolo.model([rows, protos], metadata=NAMES_META), conf=0.25)
    tv, chair = seg.segment(_image(480, 640))
    assert (tv.class_name, chair.class_name) == ("monitor", "chair")
    assert tv.score == pytest.approx(0.9) and chair.score == pytest.approx(0.6)
    assert tv.box == pytest.approx((300, 100, 400, 200))
    assert chair.box == pytest.approx((48, 20, 100, 140))
    np.testing.assert_array_equal(
        chair.mask, _expected_mask(480, 640, slice(40, 120), slice(48, 100))
    )
    np.testing.assert_array_equal(
        tv.mask, _expected_mask(480, 640, slice(100, 200), slice(300, 400))
    )
    assert [
        d.class_name for d in OnnxSegmenter(seg.path, classes=["chair"]).segment(_image(480, 640))
    ] == ["chair"]


def test_end_to_end_class_id_out_of_range(yolo) -> None:
    rows = np.zeros((1, 2, 6 + NM), dtype=np.float32)
    rows[0, 0] = (48, 100, 100, 220, 0.6, 7, 1, 0, 0, 0)
    protos = yolo.protos(NM, (160, 160), {})
    path = yolo.model([rows, protos], metadata=NAMES_META)
    with pytest.raises(PerceptionError, match=r"class id 7.*3 class names"):
        OnnxSegmenter(path).segment(_image(480, 640))


def test_boxes_clipped_and_padding_only_boxes_dropped(yolo) -> None:
    anchors = [
        ((-20, 60, 100, 200), (0.0, 0.9, 0.0), (1, 0, 0, 0)),  # crosses left and top edges
        ((100, 10, 200, 70), (0.0, 0.8, 0.0), (1, 0, 0, 0)),  # only in the top padding
    ]
    det = yolo.standard(anchors, 3, NM)
    protos = yolo.protos(NM, (160, 160), {0: (0, 160, 0, 160)})
    (d,) = OnnxSegmenter(yolo.model([det, protos], metadata=NAMES_META)).segment(_image(480, 640))
    assert d.box == pytest.approx((0, 0, 100, 120))
    np.testing.assert_array_equal(d.mask, _expected_mask(480, 640, slice(0, 120), slice(0, 100)))


def test_dynamic_input_uses_imgsz_metadata(yolo) -> None:
    det = yolo.standard([((100, 100, 300, 260), (0.8, 0.1, 0.1), (0, 1, 0, 0))], 3, NM)
    protos = yolo.protos(NM, (120, 160), {1: (40, 60, 30, 60)})
    meta = {**NAMES_META, "imgsz": "[480, 640]", "task": "segment"}
    path = yolo.model([det, protos], input_shape=(1, 3, "height", "width"), metadata=meta)
    seg = OnnxSegmenter(path)
    assert seg.input_size == (480, 640)
    assert OnnxSegmenter(path, imgsz=(480, 640)).input_size == (480, 640)
    (d,) = seg.segment(_image(720, 1280))
    assert d.box == pytest.approx((200.0, 80.0, 600.0, 400.0))


def test_conf_threshold_and_options(yolo) -> None:
    path = _three_class_model(yolo)
    seg = OnnxSegmenter(path, conf=0.75)
    assert [d.class_name for d in seg.segment(_image(480, 640))] == ["chair", "monitor"]
    seg.conf = 0.95
    assert seg.segment(_image(480, 640)) == []
    with pytest.raises(ConfigError, match="conf"):
        seg.conf = 1.5
    with pytest.raises(ConfigError, match="iou"):
        OnnxSegmenter(path, iou=-0.1)
    assert len(OnnxSegmenter(path, max_det=2).segment(_image(480, 640))) == 2
    assert OnnxSegmenter(path, providers="cuda").providers[-1] == "CPUExecutionProvider"


# -- errors ------------------------------------------------------------------------------


def test_missing_model_file(tmp_path) -> None:
    path = tmp_path / "nowhere" / "yolo.onnx"
    with pytest.raises(PerceptionError, match=r"nowhere.yolo\.onnx: model file not found"):
        OnnxSegmenter(path)


def test_corrupt_model_file(tmp_path) -> None:
    path = tmp_path / "broken.onnx"
    path.write_bytes(b"\x08\x07this is not a protobuf" * 10)
    with pytest.raises(PerceptionError, match=r"broken\.onnx: not a loadable ONNX model"):
        OnnxSegmenter(path)


def test_one_output_is_not_a_segmentation_model(yolo) -> None:
    path = yolo.model([yolo.standard([], 3, 0)], metadata=NAMES_META)
    with pytest.raises(PerceptionError, match=rf"{path.name}: expected 2 outputs.* got 1"):
        OnnxSegmenter(path)


def test_wrong_output_rank(yolo) -> None:
    det = yolo.standard([], 3, NM)
    path = yolo.model([det, np.zeros((1, NM, 160), np.float32)], metadata=NAMES_META)
    with pytest.raises(PerceptionError, match=rf"{path.name}: expected a rank-3 .* rank-4"):
        OnnxSegmenter(path)


def test_channel_count_inconsistent_with_names(yolo, tmp_path) -> None:
    det = yolo.standard([], 3, NM)
    protos = yolo.protos(NM, (160, 160), {})
    path = yolo.model([det, protos])
    names = tmp_path / "names.yaml"
    names.write_text("names: [a, b, c, d, e]\n")
    with pytest.raises(PerceptionError, match=rf"{path.name}: .*11 channels.*5 class names"):
        OnnxSegmenter(path, names=names)


def test_detect_model_is_rejected_by_task(yolo) -> None:
    det = yolo.standard([], 3, NM)
    protos = yolo.protos(NM, (160, 160), {})
    path = yolo.model([det, protos], metadata={**NAMES_META, "task": "detect"})
    with pytest.raises(PerceptionError, match="'detect' model"):
        OnnxSegmenter(path)


def test_wrong_input_shape(yolo) -> None:
    det = yolo.standard([], 3, NM)
    protos = yolo.protos(NM, (160, 160), {})
    path = yolo.model([det, protos], input_shape=(1, 1, 640, 640), metadata=NAMES_META)
    with pytest.raises(PerceptionError, match=r"expected 1x3xHxW"):
        OnnxSegmenter(path)


@pytest.mark.parametrize(
    "bad",
    [
        np.zeros((480, 640, 3), dtype=np.float32),
        np.zeros((480, 640), dtype=np.uint8),
        np.zeros((480, 640, 4), dtype=np.uint8),
        np.zeros((0, 640, 3), dtype=np.uint8),
        [[[0, 0, 0]]],
    ],
)
def test_bad_image_is_input_error(yolo, bad) -> None:
    seg = OnnxSegmenter(_three_class_model(yolo))
    with pytest.raises(InputError, match="segment"):
        seg.segment(bad)


def test_empty_filter_skips_inference(yolo) -> None:
    seg = OnnxSegmenter(_three_class_model(yolo), classes=[])
    assert seg.segment(_image(480, 640)) == []
    assert seg.last_timings is not None and seg.last_timings.infer_ms == 0.0


def test_imgsz_must_match_a_fixed_input(yolo) -> None:
    with pytest.raises(ConfigError, match="imgsz"):
        OnnxSegmenter(_three_class_model(yolo), imgsz=320)
