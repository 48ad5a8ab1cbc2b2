"""A world's own object classes (issue 13): a box / cylinder by size, or a mesh file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import yaml

from artmap.core.types import Artifact
from artmap.eval.metrics import evaluate
from artmap.sim.detector import SimulatedDetector
from artmap.sim.errors import WorldError
from artmap.sim.profile import profile_from_dict
from artmap.sim.run import SimulatorSource
from artmap.sim.sensors import Scene
from artmap.sim.world import instantiate
from artmap.sim.world_spec import load_world, world_from_dict

from .conftest import small_profile

#: a pyramid 0.8 x 0.6 x 0.5 m in the file's own frame, off the origin and below z = 0
PYRAMID_OBJ = """# a test pyramid
v 10.0 20.0 -1.0
v 10.8 20.0 -1.0
v 10.8 20.6 -1.0
v 10.0 20.6 -1.0
v 10.4 20.3 -0.5
f 1 3 2
f 1 4 3
f 1 2 5
f 2 3 5
f 3 4 5
f 4 1 5
"""


def _with_classes(data: dict, classes: dict, *objects: dict) -> dict:
    data["classes"] = classes
    data["objects"].extend(objects)
    return data


def test_a_class_by_size_is_rendered_detected_and_evaluated(tiny_world_data: dict) -> None:
    classes = {"pallet": {"size": [1.2, 0.8, 0.15], "material": "wood"},
               "drum": {"size": [0.6, 0.6, 0.9], "shape": "cylinder", "material": "metal"}}  # fmt: skip
    data = _with_classes(
        tiny_world_data, classes,
        {"class": "pallet", "position": [5.0, 1.5]}, {"class": "drum", "position": [6.5, 1.5]},
    )  # fmt: skip
    data["random_objects"]["counts"]["drum"] = 1
    spec = world_from_dict(data, "t.yaml")
    inst = instantiate(spec, 0)
    pallet, drum = inst.objects[4], inst.objects[5]
    assert pallet.class_name == "pallet" and pallet.size == (1.2, 0.8, 0.15)
    assert pallet.radius == pytest.approx(0.5 * np.hypot(1.2, 0.8))  # a box: half diagonal
    assert drum.radius == pytest.approx(0.3) and drum.material == "metal"  # a disc
    assert sum(o.class_name == "drum" for o in inst.objects) == 2  # one placed at random
    scene = Scene(inst, nthreads=1)
    # straight down onto the pallet (top 0.15 m) and the drum (top 0.9 m) from 2 m
    t, ids = scene.cast(np.array([[5.5, 1.8, 2.0], [6.5, 1.5, 2.0]]), np.tile([0, 0, -1.0], (2, 1)))
    assert ids.tolist() == [pallet.id, drum.id]
    assert t == pytest.approx([2.0 - 0.15, 2.0 - 0.9], abs=1e-4)
    # the pallet's material is the world's (wood), looked up per geometry hit
    _, _, g = scene.cast_rays_geometry(np.array([[5.5, 1.8, 2.0, 0, 0, -1.0]], np.float32))
    assert scene.material_table[g[0]].tolist() == pytest.approx([0.45, 0.6, 0.05])

    # the simulated detector labels them with their own class, the evaluation counts them
    det = SimulatedDetector(profile_from_dict(small_profile("ideal")).detector,
                            {pallet.id: "pallet"}, np.random.default_rng(0))  # fmt: skip
    ids_img = np.zeros((60, 80), np.int32)
    ids_img[10:50, 10:70] = pallet.id
    labels = {d.detection.class_name for d in det.detect(ids_img) if d.object_id}
    assert labels == {"pallet"}
    gt = SimulatorSource(inst, profile_from_dict(small_profile("ideal")), max_frames=1,
                         nthreads=1).ground_truth()  # fmt: skip
    assert [o.class_name for o in gt.objects][4:6] == ["pallet", "drum"]
    art = Artifact(1, "pallet", np.array([5.1, 1.6, 0.1]), 0.5, 0.0, 0.001, 10, 0, 1, True)
    ev = evaluate([art], gt)
    assert ev.objects_by_class["pallet"] == 1 and ev.found_by_class["pallet"] == 1


def test_a_class_from_an_obj_file(tiny_world_data: dict, tmp_path: Path) -> None:
    pytest.importorskip("trimesh")
    (tmp_path / "meshes").mkdir()
    (tmp_path / "meshes" / "pyramid.obj").write_text(PYRAMID_OBJ)
    data = _with_classes(
        tiny_world_data,
        {"pyramid": {"mesh": "meshes/pyramid.obj"},
         "big_pyramid": {"mesh": "meshes/pyramid.obj", "size": [1.6, 1.2, 1.0]}},
        {"class": "pyramid", "position": [5.0, 1.5]},
        {"class": "big_pyramid", "position": [7.0, 1.5]},
    )  # fmt: skip
    path = tmp_path / "w.yaml"
    path.write_text(yaml.safe_dump(data))
    inst = instantiate(load_world(path), 0)  # the mesh is found beside the world file
    small, big = inst.objects[4], inst.objects[5]
    # its own extents, centred on its footprint, standing on the floor
    assert small.size == pytest.approx((0.8, 0.6, 0.5)) and big.size == (1.6, 1.2, 1.0)
    scene = Scene(inst, nthreads=1)
    # down the apex (the centre, 0.5 m / 1.0 m up) and half-way to a side
    o = np.array([[5.0, 1.5, 2.0], [7.0, 1.5, 2.0], [5.2, 1.5, 2.0]])
    t, ids = scene.cast(o, np.tile([0, 0, -1.0], (3, 1)))
    assert ids.tolist() == [small.id, big.id, small.id]
    # 0.2 m from the apex towards the x face (0.4 m away): half the height, 0.25 m
    assert t == pytest.approx([1.5, 1.0, 1.75], abs=1e-4)


@pytest.mark.parametrize(
    ("classes", "needle"),
    [
        (
            {"box": {"mesh": "missing.obj"}},
            r"classes\.box\.mesh: .*missing\.obj: no such mesh file",
        ),
        ({"box": {"mesh": "w.txt"}}, r"classes\.box\.mesh: .*not a mesh file"),
        ({"box": {"shape": "cylinder"}}, r"classes\.box: .*give a 'size'"),
        ({"person": {"size": [1, 1, 1]}}, r"classes: .*'person': a built-in class"),
        ({"box": {"size": [1, 0, 1]}}, r"classes\.box\.size: .*every size must be > 0"),
    ],
)
def test_bad_classes_name_the_field(tiny_world_data: dict, classes: dict, needle: str) -> None:
    with pytest.raises(WorldError, match=needle):
        world_from_dict(_with_classes(tiny_world_data, classes), "t.yaml")


def test_a_class_not_declared_is_refused(tiny_world_data: dict) -> None:
    data = _with_classes(tiny_world_data, {"pallet": {"size": [1, 1, 0.2]}},
                         {"class": "crate", "position": [5.0, 1.5]})  # fmt: skip
    with pytest.raises(WorldError, match=r"objects\[4\]\.class: unknown class 'crate'.*pallet"):
        world_from_dict(data, "t.yaml")


def test_a_mesh_class_without_trimesh_names_the_extra(
    tiny_world_data: dict, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    import sys

    (tmp_path / "p.obj").write_text(PYRAMID_OBJ)
    monkeypatch.setitem(sys.modules, "trimesh", None)  # import trimesh now fails
    data = _with_classes(tiny_world_data, {"pyramid": {"mesh": str(tmp_path / "p.obj")}})
    with pytest.raises(
        WorldError, match=r"classes\.pyramid\.mesh: 'trimesh' is not installed.*artmap\[mesh\]"
    ):
        world_from_dict(data, "t.yaml")
