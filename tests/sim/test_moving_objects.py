"""Moving objects (issue 13): a person walking a path, rendered where it is at each frame,
with its walk as ground truth and the evaluation leaving it out."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.core.types import Artifact
from artmap.eval.groundtruth import ground_truth_from_dict
from artmap.eval.metrics import evaluate
from artmap.sim.errors import WorldError
from artmap.sim.motion import ObjectMotion
from artmap.sim.profile import profile_from_dict
from artmap.sim.run import SimulatorSource
from artmap.sim.sensors import Scene
from artmap.sim.world import instantiate
from artmap.sim.world_spec import world_from_dict

from .conftest import small_profile

#: a person walking from (2, 4.5) to (8, 4.5) and up to (8, 5.5) at 1 m/s (7 m one way)
WALKER = {
    "class": "person", "position": [2.0, 4.5],
    "moves": {"through": [[8.0, 4.5], [8.0, 5.5]], "speed": 1.0},
}  # fmt: skip


def _world(data: dict, walker: dict = WALKER) -> dict:
    data["objects"] = [o for o in data["objects"] if o["class"] != "couch"]  # at (5, 5.2)
    data["objects"][1]["position"] = [6.0, 1.0]  # the plant at (8.5, 5): off the walk
    data["objects"].append(walker)
    return data


def test_the_walk_at_hand_computed_times() -> None:
    m = ObjectMotion(((2.0, 4.5), (8.0, 4.5), (8.0, 5.5)), 1.0, "back_and_forth")
    # back and forth: 7 m out, 7 m back, a 14 s cycle
    t = np.array([0.0, 3.0, 6.5, 7.0, 7.5, 13.0, 14.0, 17.0])
    x, y, yaw = m.pose_at(t)
    assert x == pytest.approx([2.0, 5.0, 8.0, 8.0, 8.0, 3.0, 2.0, 5.0])
    assert y == pytest.approx([4.5, 4.5, 5.0, 5.5, 5.0, 4.5, 4.5, 4.5])
    # it faces the way it walks: +x, +y on the way out, -y, -x on the way back
    assert yaw[[0, 1, 2, 4, 5, 7]] == pytest.approx([0, 0, math.pi / 2, -math.pi / 2, math.pi, 0])
    loop = ObjectMotion(((0.0, 0.0), (3.0, 0.0), (3.0, 4.0)), 2.0, "loop")
    # a 3-4-5 triangle, 12 m at 2 m/s: 6 s; at 4.5 s it is 9 m on, 2 m down the hypotenuse
    x, y, _ = loop.pose_at(np.array([1.0, 2.5, 4.5, 6.0]))
    assert x == pytest.approx([2.0, 3.0, 3.0 - 0.6 * 2, 0.0])
    assert y == pytest.approx([0.0, 2.0, 4.0 - 0.8 * 2, 0.0])
    assert loop.period == pytest.approx(6.0) and m.period == pytest.approx(14.0)


def test_the_person_is_rendered_where_it_is(tiny_world_data: dict) -> None:
    inst = instantiate(world_from_dict(_world(tiny_world_data), "t.yaml"), 0)
    walker = inst.objects[3]
    assert walker.motion is not None and walker.at(3.0).position == pytest.approx((5.0, 4.5))
    scene = Scene(inst, nthreads=1)
    # a ray along +y at 1.1 m through x = 5: walking +x (out, t = 3 s) or -x (back, t = 11 s)
    # the walker stands at x = 5, its arm (radius 0.045 m, 0.25 m beside its axis) across
    # the ray: the ray meets it at y = 4.5 - 0.25 - 0.045; at 0 s and 6 s it is elsewhere
    ray = (np.array([[5.0, 3.0, 1.1]]), np.array([[0.0, 1.0, 0.0]]))
    for t_s, hit in [(0.0, 0), (3.0, walker.id), (6.0, 0), (11.0, walker.id)]:
        scene.set_time(t_s)
        t, ids = scene.cast(*ray)
        assert ids[0] == hit, t_s
        if hit:
            assert t[0] == pytest.approx(4.5 - 0.295 - 3.0, abs=1e-3)
    # the ground truth: its walk, one cycle out and back, starting where it starts
    src = SimulatorSource(inst, profile_from_dict(small_profile("ideal")), max_frames=2,
                          nthreads=1)  # fmt: skip
    list(src)
    gt = src.ground_truth().objects[3]
    assert gt.position[:2] == (2.0, 4.5)
    assert gt.path == ((2.0, 4.5), (8.0, 4.5), (8.0, 5.5), (8.0, 4.5), (2.0, 4.5))


def test_a_moving_object_is_neither_found_nor_missed() -> None:
    gt = ground_truth_from_dict({"objects": [
        {"id": 1, "class": "person", "position": [2, 4.5, 0.9], "radius": 0.33,
         "path": [[2, 4.5], [8, 4.5], [2, 4.5]]},
        {"id": 2, "class": "vase", "position": [5, 1, 0.25], "radius": 0.15},
    ]})  # fmt: skip

    def art(i: int, cls: str, x: float, y: float) -> Artifact:
        return Artifact(i, cls, np.array([x, y, 0.9]), 0.3, 0.0, 0.001, 10, 0, 1, True)

    # on the walk (0.2 m off it): left out; beside it (0.5 m off): a false positive
    ev = evaluate(
        [art(1, "person", 6.0, 4.7), art(2, "person", 6.0, 5.0), art(3, "vase", 5, 1)], gt
    )
    assert (ev.objects, ev.found, ev.artifacts) == (1, 1, 2)
    assert ev.moving_objects == 1 and ev.moving_artifacts == 1
    assert ev.counts["correct"] == 1 and ev.counts["wrong_localization"] == 1
    assert ground_truth_from_dict(gt.to_dict()).objects[0].path == gt.objects[0].path


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda w: w["moves"].update(through=[[8.0, 4.5], [8.0, 6.5]]),
         r"objects\[3\]\.moves: point \[8\.0, 6\.5\] is outside the floor"),
        (lambda w: w["moves"].update(through=[[8.0, 4.5], [8.0, 5.9]]),
         r"objects\[3\]\.moves: the path \[8\.0, 4\.5\]->\[8\.0, 5\.9\] runs into walls\[2\]"),
        (lambda w: w["moves"].update(through=[[8.0, 4.5], [8.0, 4.5]]),
         r"objects\[3\]\.moves: points 1 and 2 coincide"),
        (lambda w: w.update(z=0.5), r"objects\[3\]: .*a moving object walks on the floor"),
        (lambda w: w["moves"].update(mode="random"), r"objects\[3\]\.moves\.mode"),
    ],
)  # fmt: skip
def test_bad_walks_name_the_field(tiny_world_data: dict, edit, needle: str) -> None:  # type: ignore[no-untyped-def]
    walker = {**WALKER, "moves": dict(WALKER["moves"])}
    edit(walker)
    with pytest.raises(WorldError, match=needle):
        world_from_dict(_world(tiny_world_data, walker), "t.yaml")


def test_a_walk_through_an_obstacle_is_refused(tiny_world_data: dict) -> None:
    data = _world(tiny_world_data)
    data["obstacles"] = [{"position": [5.0, 4.6], "size": [0.4, 0.4, 1.0]}]
    with pytest.raises(
        WorldError, match=r"objects\[3\]\.moves: the path .* runs into obstacles\[0\]"
    ):
        world_from_dict(data, "t.yaml")


def test_the_report_names_the_moving_objects() -> None:
    from artmap.eval.report import run_markdown

    gt = ground_truth_from_dict({"objects": [
        {"id": 1, "class": "person", "position": [2, 4.5, 0.9], "radius": 0.33,
         "path": [[2, 4.5], [8, 4.5]]}]})  # fmt: skip
    art = Artifact(1, "person", np.array([5.0, 4.6, 0.9]), 0.3, 0.0, 0.001, 10, 0, 1, True)
    md = run_markdown(evaluate([art], gt))
    assert "| moving objects / artifacts on their paths (not scored) | 1 / 1 |" in md
    assert "| objects | 0 |" in md and "| artifacts (detections) | 0 |" in md
