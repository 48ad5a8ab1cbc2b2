"""The instance-ids segmenter's masks: one per labelled id, dilated on the mask's box only."""

from __future__ import annotations

import numpy as np

from artmap.perception.instance_ids import InstanceIdSegmenter, dilate_in_place


def test_one_pixel_dilated_twice_is_a_diamond_of_13_clipped_at_the_border() -> None:
    m = np.zeros((7, 7), dtype=bool)
    m[3, 3] = True
    dilate_in_place(m, 2)
    rows, cols = np.nonzero(m)
    assert len(rows) == 13 and np.all(np.abs(rows - 3) + np.abs(cols - 3) <= 2)
    corner = np.zeros((7, 7), dtype=bool)
    corner[0, 0] = True
    dilate_in_place(corner, 2)
    assert corner.sum() == 6  # (0,0) (0,1) (0,2) (1,0) (1,1) (2,0): inside the image only


def test_masks_are_the_ids_pixels_grown_by_bleed_px() -> None:
    ids = np.zeros((20, 30), dtype=np.uint16)
    ids[5:8, 10:14] = 3  # 12 pixels
    ids[15, 0] = 9  # one pixel on the border, no label: not reported
    ids[0, 29] = 4  # one pixel in a corner
    seg = InstanceIdSegmenter(names={3: "chair", 4: "box"}, bleed_px=1)
    dets = seg.segment(ids)
    assert [d.class_name for d in dets] == ["chair", "box"]
    assert dets[0].mask.sum() == 12 + 2 * 4 + 2 * 3  # a 3 x 4 box grows by its 14 edge pixels
    assert dets[1].mask.sum() == 3  # the corner pixel and its two neighbours in the image
    assert not InstanceIdSegmenter(names={3: "chair"}, min_pixels=13).segment(ids)
