"""The example site docs/worlds/depot.yaml (issue 13): racking, a bench, own classes, a walker."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pytest
import yaml

from artmap.sim.profile import profile_from_dict
from artmap.sim.run import SimulatorSource
from artmap.sim.world import instantiate
from artmap.sim.world_spec import load_world

from .conftest import TINY, small_profile

DEPOT = Path(__file__).resolve().parents[2] / "docs" / "worlds" / "depot.yaml"


def test_a_bare_on_key_in_a_yaml_file_is_the_obstacle_name(tmp_path: Path) -> None:
    # PyYAML reads a bare `on:` key as the boolean True; the loader takes it as `on`
    data = {
        **TINY,
        "obstacles": [{"name": "shelf", "position": [5.0, 1.5], "size": [1.0, 0.4, 1.2]}],
    }
    data["objects"] = []
    text = yaml.safe_dump(data, sort_keys=False).replace(
        "objects: []\n", "objects:\n- {class: vase, position: [5.0, 1.5], on: shelf}\n"
    )
    p = tmp_path / "w.yaml"
    p.write_text(text)
    assert yaml.safe_load(p.read_text())["objects"][0] == {
        "class": "vase", "position": [5.0, 1.5], True: "shelf"}  # fmt: skip
    assert instantiate(load_world(p), 0).objects[0].base_z == 1.2


def test_the_depot_loads_and_runs() -> None:
    spec = load_world(DEPOT)
    inst = instantiate(spec, 0)
    by_pos = {o.position: o for o in inst.objects}
    # boxes on rack_a's level 0 (0.15 m) and rack_b's level 2 (1.55 m); the extinguisher
    # under the bench on the floor; the plant on rack_b's top level
    assert by_pos[(1.8, 9.3)].base_z == 0.15 and by_pos[(5.2, 9.3)].base_z == 1.55
    assert by_pos[(12.6, 9.2)].base_z == 0.0 and by_pos[(6.5, 9.3)].base_z == 1.55
    walker = [o for o in inst.objects if o.motion is not None]
    assert len(walker) == 1 and walker[0].at(5.0).position == pytest.approx((5.5, 7.6))
    # the tour drives every aisle
    edges = spec.path.tour.edges  # type: ignore[union-attr]
    nodes = {tuple(p): n for n, p in spec.path.tour.nodes.items()}  # type: ignore[union-attr]
    names = [nodes[tuple(p)] for p in inst.plan.waypoints]
    assert {frozenset(e) for e in edges} <= {frozenset(e) for e in itertools.pairwise(names)}
    src = SimulatorSource(inst, profile_from_dict(small_profile("realistic")), max_frames=3,
                          nthreads=1)  # fmt: skip
    frames = [item.frame for item in src]
    assert len(frames) == 3 and all(np.isfinite(f.depth).all() for f in frames)
    gt = src.ground_truth()
    assert sum(o.path is not None for o in gt.objects) == 1
    assert {"pallet", "box", "extinguisher"} <= {o.class_name for o in gt.objects}
