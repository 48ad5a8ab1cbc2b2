"""A tour that drives every corridor (``path.tour.every_edge``, issue 13)."""

from __future__ import annotations

import copy
import itertools

import pytest

from artmap.sim.errors import WorldError
from artmap.sim.world import instantiate
from artmap.sim.world_spec import world_from_dict

#: a floor plan of two parallel corridors (y = 1 and y = 7) joined by three cross
#: corridors (x = 1, 6, 11) and a dead end off the middle one: 8 corridors, 7 nodes
PLAN = {
    "name": "ladder",
    "floor": {"min": [0, 0], "max": [12, 10]},
    "walls": [{"from": [2.0, 2.0], "to": [5.0, 2.0]}, {"from": [7.0, 6.0], "to": [10.0, 6.0]}],
    "path": {"tour": {
        "nodes": {"a1": [1, 1], "a2": [6, 1], "a3": [11, 1], "b1": [1, 7], "b2": [6, 7],
                  "b3": [11, 7], "end": [6, 9]},
        "edges": [["a1", "a2"], ["a2", "a3"], ["b1", "b2"], ["b2", "b3"], ["a1", "b1"],
                  ["a2", "b2"], ["a3", "b3"], ["b2", "end"]],
    }},
}  # fmt: skip
EDGES = {frozenset(e) for e in PLAN["path"]["tour"]["edges"]}  # type: ignore[index]


def _driven(data: dict, seed: int) -> set[frozenset]:
    nodes = {tuple(map(float, p)): n for n, p in data["path"]["tour"]["nodes"].items()}
    w = instantiate(world_from_dict(data, "ladder.yaml"), seed).plan.waypoints
    names = [nodes[tuple(p)] for p in w]
    return {frozenset(e) for e in itertools.pairwise(names)}


def test_every_edge_drives_every_corridor() -> None:
    every = copy.deepcopy(PLAN)
    every["path"]["tour"]["every_edge"] = True
    for seed in range(8):
        assert _driven(every, seed) == EDGES, seed
    # the default tour visits every node, but not every corridor on some seeds
    missed = [seed for seed in range(8) if _driven(PLAN, seed) != EDGES]
    assert missed


def test_every_edge_from_a_given_start_on_a_hand_checked_route() -> None:
    data = copy.deepcopy(PLAN)
    tour = data["path"]["tour"]
    # a path a - b - c with two spurs c - d, c - e: from a the nearest edge not driven is
    # always at hand (a-b, then b-c), at c both spurs are (a tie, drawn at random); after
    # one spur the robot comes back to c (1 hop) and drives the other
    data["walls"] = []
    tour.update(
        nodes={"a": [1, 1], "b": [1, 4], "c": [4, 4], "d": [4, 1], "e": [8, 4]},
        edges=[["a", "b"], ["b", "c"], ["c", "d"], ["c", "e"]], start="a", every_edge=True,
    )  # fmt: skip
    names = {tuple(map(float, p)): n for n, p in tour["nodes"].items()}
    routes = set()
    for seed in range(6):
        w = instantiate(world_from_dict(data, "t.yaml"), seed).plan.waypoints
        routes.add(tuple(names[tuple(p)] for p in w))
    assert routes == {("a", "b", "c", "d", "c", "e"), ("a", "b", "c", "e", "c", "d")}


@pytest.mark.parametrize(
    ("edit", "needle"),
    [
        (lambda t: t.update(every_edge=True, visits=3), r"every_edge drives every edge"),
        (lambda t: t.update(edges=[*t["edges"], ["a1", "b3"]], every_edge=True),
         r"path.tour.edges\[8\] \(a1-b3\): the path runs into walls\[0\]"),  # through a wall
    ],
)  # fmt: skip
def test_bad_tours_name_the_field(edit, needle: str) -> None:  # type: ignore[no-untyped-def]
    data = copy.deepcopy(PLAN)
    edit(data["path"]["tour"])
    with pytest.raises(WorldError, match=needle):
        world_from_dict(data, "ladder.yaml")
