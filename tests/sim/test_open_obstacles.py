"""Open obstacles (issue 13): racking with see-through levels, tables with space under them."""

from __future__ import annotations

import numpy as np
import pytest

from artmap.core.occupancy import OCCUPIED
from artmap.sim.errors import WorldError
from artmap.sim.floorplan import world_occupancy
from artmap.sim.profile import profile_from_dict
from artmap.sim.sensors import Camera, Scene, make_transform
from artmap.sim.world import instantiate
from artmap.sim.world_spec import world_from_dict

from .conftest import small_profile

#: a rack against the bottom wall (x 4.0-6.0, y 0.3-0.9): uprights 0.05 m, planks 0.03 m
#: thick with their tops at 0.4, 1.0 and 1.6 m; the tiny world's path runs along y = 3
RACK = {
    "name": "rack", "kind": "rack", "position": [5.0, 0.6], "size": [2.0, 0.6, 1.8],
    "levels": [0.4, 1.0, 1.6],
}  # fmt: skip
#: a table (x 1.5-2.7, y 4.6-5.4), its top 0.03 m thick at 0.75 m
TABLE = {"name": "table", "kind": "table", "position": [2.1, 5.0], "size": [1.2, 0.8, 0.75]}


def _world(data: dict, *objects: dict) -> dict:
    data["obstacles"] = [dict(RACK), dict(TABLE)]
    data["objects"][3]["position"] = [2.0, 2.2]  # the person at (2, 1.2) would be in the way
    data["objects"].extend(objects)
    data["random_objects"] = {"counts": {}}
    return data


def test_a_vase_on_a_rack_level_casts_its_depth(tiny_world_data: dict) -> None:
    vase = {"class": "vase", "position": [5.0, 0.6], "on": "rack", "level": 1}
    inst = instantiate(world_from_dict(_world(tiny_world_data, vase), "t.yaml"), 0)
    obj = inst.objects[-1]
    assert obj.base_z == 1.0 and obj.centroid == pytest.approx((5.0, 0.6, 1.25))
    scene = Scene(inst, nthreads=1)
    # a camera at (5, 3, 1.1) looking along -y (optical x = +x, y = -z, z = -y) at the
    # vase's body (1.0-1.3 m up): radius 0.15 m, axis at y = 0.6, so 3 - 0.6 - 0.15 = 2.25 m
    R = np.column_stack([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, -1.0, 0.0]])
    cam = Camera(profile_from_dict(small_profile("ideal")).camera)
    img = cam.render(scene, make_transform(R, (5.0, 3.0, 1.1)), np.random.default_rng(0))
    K = cam.intrinsics
    v, u = round(K.cy), round(K.cx)
    assert img.ids[v, u] == obj.id
    assert img.true_depth[v, u] == pytest.approx(2.25, abs=2e-3)  # 24-gon: cos(7.5 deg) at most
    # 0.5 m to the side of it, at the same height: through the gap between the planks of
    # levels 1 (top 1.0) and 2 (underside 1.57) to the wall behind (inner face y = 0.05)
    t, ids = scene.cast(np.array([[5.5, 3.0, 1.1]]), np.array([[0.0, -1.0, 0.0]]))
    assert ids[0] == 0 and t[0] == pytest.approx(3.0 - 0.05, abs=1e-4)
    # at the height of a plank (0.99 m: inside level 1's plank, 0.97-1.0): the plank's edge
    t, _ = scene.cast(np.array([[5.5, 3.0, 0.985]]), np.array([[0.0, -1.0, 0.0]]))
    assert t[0] == pytest.approx(3.0 - 0.9, abs=1e-4)
    # straight down onto level 1 beside the vase: the plank's top at 1.0 m
    t, _ = scene.cast(np.array([[5.6, 0.6, 1.5]]), np.array([[0.0, 0.0, -1.0]]))
    assert t[0] == pytest.approx(0.5, abs=1e-4)
    # the same height at x = 4.02: the front upright (x 4.0-4.05, y 0.85-0.9)
    t, _ = scene.cast(np.array([[4.02, 3.0, 1.1]]), np.array([[0.0, -1.0, 0.0]]))
    assert t[0] == pytest.approx(3.0 - 0.9, abs=1e-4)


def test_a_table_is_open_under_its_top(tiny_world_data: dict) -> None:
    chair = {"class": "vase", "position": [2.3, 5.0]}  # 0.5 m high, under the 0.72 m underside
    inst = instantiate(world_from_dict(_world(tiny_world_data, chair), "t.yaml"), 0)
    scene = Scene(inst, nthreads=1)
    # a horizontal lidar ray at 0.3 m (under the top) from the path: passes the table's
    # legs and hits the vase under it (radius 0.15 at x = 2.3 -> its face at y = 4.85),
    # and one 0.4 m to the side hits the wall behind the table (inner face y = 5.95)
    o = np.array([[2.3, 3.0, 0.3], [1.9, 3.0, 0.3], [1.9, 3.0, 0.9]])
    t, ids = scene.cast(o, np.tile([0.0, 1.0, 0.0], (3, 1)))
    assert ids.tolist() == [inst.objects[-1].id, 0, 0]
    assert t[0] == pytest.approx(4.85 - 3.0, abs=2e-3)
    assert t[1] == pytest.approx(5.95 - 3.0, abs=1e-4)
    # above the top (0.9 m) the wall too; at 0.74 m the top's edge (y = 4.6)
    t, _ = scene.cast(np.array([[1.9, 3.0, 0.74]]), np.array([[0.0, 1.0, 0.0]]))
    assert t[0] == pytest.approx(4.6 - 3.0, abs=1e-4)
    # the occupancy map marks the table's whole footprint occupied (the robot cannot drive
    # under it) though the lidar sees under it
    occ = world_occupancy(inst.spec)
    for x, y in [(2.1, 5.0), (1.6, 4.7), (4.5, 0.6)]:
        col = int((x - occ.origin[0]) / occ.resolution)
        row = int((y - occ.origin[1]) / occ.resolution)
        assert occ.cells[row, col] == OCCUPIED


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda d: d["objects"].append({"class": "vase", "position": [5.0, 0.6], "on": "rack",
                                        "level": 3}),
         r"objects\[4\]\.level: obstacles\[0\] \('rack'\) has 3 level\(s\) \(0-2\), no level 3"),
        (lambda d: d["objects"].append({"class": "plant", "position": [5.0, 0.6], "on": "rack",
                                        "level": 0}),
         r"objects\[4\] \(plant\): 1.2 m high, the gap above level 0 of obstacles\[0\]"),
        (lambda d: d["objects"].append({"class": "plant", "position": [2.1, 5.0]}),
         r"objects\[4\] \(plant\): overlaps obstacles\[1\]"),  # 1.2 m: no room under the top
        (lambda d: d["objects"].append({"class": "vase", "position": [1.6, 4.7]}),
         r"objects\[4\] \(vase\): overlaps obstacles\[1\]"),  # on a leg
        (lambda d: d["objects"].append({"class": "vase", "position": [5, 0.6], "level": 1}),
         r"objects\[4\]: .*'level' needs 'on'"),
        (lambda d: d["obstacles"][0].pop("levels"), r"obstacles\[0\]: .*a rack needs 'levels'"),
        (lambda d: d["obstacles"][0].update(levels=[0.4, 1.9]), r"obstacles\[0\]: .*levels"),
        (lambda d: d["obstacles"][1].update(levels=[0.4]), r"obstacles\[1\]: .*only a rack"),
        (lambda d: d["obstacles"][1].update(kind="bench"), r"obstacles\[1\]\.kind"),
        (lambda d: d["path"].update(waypoints=[[1.0, 3.0], [2.1, 5.0]]),
         r"path.waypoints\[0\]->\[1\]: the path runs into obstacles\[1\]"),
    ],
)  # fmt: skip
def test_bad_open_obstacles_name_the_field(tiny_world_data: dict, edit, needle: str) -> None:  # type: ignore[no-untyped-def]
    data = _world(tiny_world_data)
    edit(data)
    with pytest.raises(WorldError, match=needle):
        world_from_dict(data, "t.yaml")


def test_lidar_rings_under_a_table_top_reach_the_wall_behind(tiny_world_data: dict) -> None:
    from artmap.sim.sensors import Lidar

    data = _world(tiny_world_data)
    data["objects"] = data["objects"][:3]  # nothing under the table
    inst = instantiate(world_from_dict(data, "t.yaml"), 0)
    model = profile_from_dict(small_profile("ideal")).lidar.model_copy(update={"noise": 0.0})
    lidar = Lidar(model)
    # the lidar 0.4 m up at (2.1, 3.0), facing +y, 16 rings at -15, -13, ..., 15 deg; the
    # table's top spans y 4.6-5.4 at 0.72-0.75 m, the wall's face is at y = 5.95. A ring of
    # elevation e is at z = 0.4 + (y - 3) tan e: the rings 1-7 deg stay under the top to its
    # back edge (7 deg: 0.695 m at y = 5.4) and reach the wall; 9 and 11 deg meet the
    # underside (0.72 m) at y = 3 + 0.32 / tan e = 5.020 and 4.646; 13 and 15 deg pass over
    # the front edge (0.769 and 0.829 m at y = 4.6) and reach the wall too
    T = make_transform(np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]]),
                       (2.1, 3.0, 0.4))  # fmt: skip
    p = lidar.render(Scene(inst, nthreads=1), T, np.random.default_rng(0)).points
    ahead = p[(np.abs(p[:, 1]) < 0.03) & (p[:, 0] > 0)]  # lidar x = map +y, 3 cm of x = 2.1
    elev = np.degrees(np.arctan2(ahead[:, 2], np.hypot(ahead[:, 0], ahead[:, 1])))
    for e, y_hit in [(1, 5.95), (3, 5.95), (5, 5.95), (7, 5.95), (9, 5.020), (11, 4.646),
                     (13, 5.95), (15, 5.95)]:  # fmt: skip
        ring = ahead[np.abs(elev - e) < 0.5]
        assert len(ring) >= 2, e
        assert ring[:, 0] + 3.0 == pytest.approx(y_hit, abs=0.01), e


def test_the_ground_truth_names_open_obstacles(tiny_world_data: dict) -> None:
    from artmap.sim.run import SimulatorSource

    inst = instantiate(world_from_dict(_world(tiny_world_data), "t.yaml"), 0)
    src = SimulatorSource(inst, profile_from_dict(small_profile("ideal")), max_frames=1,
                          nthreads=1)  # fmt: skip
    rack, table = src.ground_truth().obstacles
    assert rack["kind"] == "rack" and rack["levels"] == [0.4, 1.0, 1.6]
    assert table["kind"] == "table" and table["levels"] == [0.75]
