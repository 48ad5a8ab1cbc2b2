"""The camera's occlusion step between overlapping masks (estimation.exclusive_camera_masks)."""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from artmap.core.estimation import camera_centroid, exclusive_camera_masks
from artmap.core.params import CameraCentroidParams
from artmap.core.types import CameraIntrinsics

ON = replace(CameraCentroidParams(), exclusive_masks=True)
K = CameraIntrinsics(fx=100.0, fy=100.0, cx=19.5, cy=14.5, width=40, height=30)


def _person_and_plant() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A person at 3 m (columns 0-19) in front of a plant at 6 m (columns 20-29); the plant's
    mask is its visible part plus a 6-px bleed onto the person (columns 14-29)."""
    depth = np.full((30, 40), 9.0, np.float32)  # a wall behind
    depth[5:25, 0:20] = 3.0
    depth[10:25, 20:30] = 6.0
    person = np.zeros((30, 40), bool)
    person[5:25, 0:20] = True
    plant = np.zeros((30, 40), bool)
    plant[10:25, 14:30] = True
    return depth, person, plant


def test_the_overlap_goes_to_the_occluder_and_the_hidden_object_keeps_its_own_pixels() -> None:
    depth, person, plant = _person_and_plant()
    out_person, out_plant = exclusive_camera_masks([person, plant], depth, ON)
    # the overlap (rows 10-24, columns 14-19) has depth 3 m: the person's own pixels (3 m)
    # match it, the plant's own (6 m) do not: the plant loses those 15 x 6 = 90 pixels
    assert out_person is person
    expected = plant.copy()
    expected[10:25, 14:20] = False
    assert np.array_equal(out_plant, expected)
    assert int(out_plant.sum()) == 15 * 16 - 90


def test_the_hidden_objects_camera_centroid_moves_from_the_occluder_to_the_object() -> None:
    depth, person, plant = _person_and_plant()
    params = replace(ON, depth_cluster=replace(ON.depth_cluster, enabled=True))
    before = camera_centroid(plant, depth, K, 0.3, params)
    after = camera_centroid(exclusive_camera_masks([person, plant], depth, params)[1], depth, K,
                            0.3, params)  # fmt: skip
    assert before is not None and after is not None
    # the bleed is 90 of 240 pixels, but it is the nearest dominant depth cluster: 3 m
    assert abs(before.centroid[2] - 3.0) < 0.05
    assert abs(after.centroid[2] - 6.0) < 0.05


def test_duplicates_disjoint_masks_and_the_default_leave_masks_alone() -> None:
    depth, person, plant = _person_and_plant()
    twice = person.copy()
    twice[5:25, 2:20] = True
    twice[:, 0:2] = False  # IoU 18 / 20 = 0.9: one object detected twice
    out = exclusive_camera_masks([person, twice], depth, ON)
    assert out[0] is person and out[1] is twice
    apart = np.zeros_like(plant)
    apart[26:29, 30:39] = True
    out = exclusive_camera_masks([person, apart], depth, ON)
    assert out[0] is person and out[1] is apart
    out = exclusive_camera_masks([person, plant], depth, CameraCentroidParams())  # off
    assert out[0] is person and out[1] is plant


def test_a_mask_that_would_keep_too_few_pixels_keeps_them_all() -> None:
    depth, person, _ = _person_and_plant()
    sliver = np.zeros_like(person)
    sliver[10:25, 16:21] = True  # 15 x 4 on the person, 15 x 1 of its own at 6 m
    params = replace(ON, min_points=20)
    out = exclusive_camera_masks([person, sliver], depth, params)
    assert out[1] is sliver  # 15 own pixels < 20
