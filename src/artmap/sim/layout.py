"""Layout checks of a world file: the geometry across fields that no single field shows.

Walls that cross or run along each other, fixed objects outside the floor or overlapping
walls / obstacles / each other (an object may stand in an open obstacle's gap: under a
table, between a rack's levels, clear of its posts), objects on a rack level that does not
exist or is too low for them, moving objects whose path runs into a wall, an obstacle or
another fixed object, path points outside the floor, path segments that run into
a wall, an obstacle (open ones too: the robot cannot drive under a table) or a standing
fixed object's footprint (the robot would drive through it), and
tour nodes that cannot be reached. :func:`check_layout` runs
them all on a validated :class:`~artmap.sim.world_spec.WorldSpec` (``world_from_dict``
calls it) and raises :class:`~artmap.sim.errors.WorldError` naming the field.
:func:`tour_adjacency` is the tour's graph, which the route planner walks too.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from artmap.sim.errors import WorldError
from artmap.sim.rects import Rect, obstacle_rect, rects_overlap, segment_rect, wall_rect

if TYPE_CHECKING:
    from artmap.sim.world_spec import FixedObject, Obstacle, Tour, Vec2, Wall, WorldSpec

#: the robot's half width [m]: a path segment this wide on each side must be clear
ROBOT_HALF_WIDTH = 0.25


def check_layout(spec: WorldSpec, source: str) -> None:
    """Cross-field checks: things inside the floor, path clear of walls, objects placeable."""

    def fail(msg: str) -> None:
        raise WorldError(f"invalid world {source}: {msg}")

    walls = [wall_rect(w) for w in spec.walls]
    for i, a in enumerate(spec.walls):
        for j in range(i):
            if _walls_overlap(a, spec.walls[j]):
                fail(f"walls[{i}]: overlaps walls[{j}] (walls may meet at corners, not cross)")
    obstacles = [obstacle_rect(o) for o in spec.obstacles]
    for i, o in enumerate(spec.obstacles):
        if not spec.floor.contains(*o.position):
            fail(f"obstacles[{i}].position: {list(o.position)} is outside the floor")
    fixed = _check_fixed_objects(spec, walls, obstacles, fail)
    path = spec.path
    if path.waypoints is not None:
        points = {f"path.waypoints[{i}]": p for i, p in enumerate(path.waypoints)}
        segs = [
            (f"path.waypoints[{i}]->[{i + 1}]", path.waypoints[i], path.waypoints[i + 1])
            for i in range(len(path.waypoints) - 1)
        ]
    else:
        assert path.tour is not None
        points = {f"path.tour.nodes.{n}": p for n, p in path.tour.nodes.items()}
        segs = [
            (f"path.tour.edges[{i}] ({a}-{b})", path.tour.nodes[a], path.tour.nodes[b])
            for i, (a, b) in enumerate(path.tour.edges)
        ]
        _check_connected(path.tour, source)
    for name, p in points.items():
        if not spec.floor.contains(*p, margin=0.2):
            fail(f"{name}: {list(p)} is outside the floor (or within 0.2 m of its edge)")
    for name, p, q in segs:
        body = segment_rect(p, q, ROBOT_HALF_WIDTH)
        for j, w in enumerate(walls):
            if rects_overlap(body, w):
                fail(f"{name}: the path runs into walls[{j}]")
        for j, rect in enumerate(obstacles):
            if rects_overlap(body, rect):
                fail(f"{name}: the path runs into obstacles[{j}]")
        for j, rect in enumerate(fixed):
            if spec.objects[j].moves is None and rects_overlap(body, rect):
                fail(_blocked(spec, j, name))
    _check_moving(spec, walls, obstacles, fixed, fail)


def _check_moving(
    spec: WorldSpec,
    walls: list[Rect],
    obstacles: list[Rect],
    fixed: list[Rect],
    fail: Callable[[str], None],
) -> None:
    """A moving object's path stays on the floor, clear of walls, obstacles and the other
    fixed objects (it may cross the robot's route: nothing collides in the simulator)."""
    for i, obj in enumerate(spec.objects):
        motion = obj.motion()
        if motion is None:
            continue
        half = 0.5 * max((obj.size or spec.template(obj.class_name).size)[:2])
        pts = motion.points
        for p in pts:
            if not spec.floor.contains(*p):
                fail(f"objects[{i}].moves: point {list(p)} is outside the floor")
        for k in range(len(pts) - 1 if motion.mode == "back_and_forth" else len(pts)):
            p, q = pts[k], pts[(k + 1) % len(pts)]
            if math.dist(p, q) < 1e-6:
                fail(f"objects[{i}].moves: points {k} and {(k + 1) % len(pts)} coincide")
            body = segment_rect(p, q, half)
            seg = f"objects[{i}].moves: the path {list(p)}->{list(q)}"
            for kind, rects in (("walls", walls), ("obstacles", obstacles), ("objects", fixed)):
                for j, r in enumerate(rects):
                    other = kind == "objects" and (j == i or spec.objects[j].moves is not None)
                    if not other and rects_overlap(body, r):
                        fail(f"{seg} runs into {kind}[{j}]")


def _check_fixed_objects(
    spec: WorldSpec, walls: list[Rect], obstacles: list[Rect], fail: Callable[[str], None]
) -> list[Rect]:
    """Fixed objects inside the floor, clear of walls, obstacles (but the one they stand
    on, whose top must hold them) and each other; returns their footprints, in order."""
    names = [o.name for o in spec.obstacles]
    for i, name in enumerate(names):
        if name is not None and names.index(name) != i:
            fail(f"obstacles[{i}].name: {name!r} is also obstacles[{names.index(name)}]'s")
    fixed: list[Rect] = []
    for i, obj in enumerate(spec.objects):
        if not spec.floor.contains(*obj.position):
            fail(f"objects[{i}].position: {list(obj.position)} is outside the floor")
        size = obj.size or spec.template(obj.class_name).size
        r = Rect(obj.position[0], obj.position[1], size[0] / 2, size[1] / 2, obj.yaw)
        support = None
        if obj.on is not None:
            if obj.on not in names:
                fail(f"objects[{i}].on: no obstacle is named {obj.on!r}")
            support = names.index(obj.on)
            _check_level(i, obj, size[2], support, spec.obstacles[support], fail)
            if not _inside(r, obstacles[support]):
                fail(f"objects[{i}] ({obj.class_name}): its footprint does not fit on the "
                     f"top of obstacles[{support}] ({obj.on!r})")  # fmt: skip
        for j, w in enumerate(walls):
            if rects_overlap(r, w):
                fail(f"objects[{i}] ({obj.class_name}): overlaps walls[{j}]")
        base = spec.base_height(obj)
        for j, rect in enumerate(obstacles):
            if j == support or not rects_overlap(r, rect):
                continue
            if not _in_gap(r, base, base + size[2], spec.obstacles[j], rect):
                fail(f"objects[{i}] ({obj.class_name}): overlaps obstacles[{j}]")
        for j, f in enumerate(fixed):
            if rects_overlap(r, f):
                fail(f"objects[{i}] ({obj.class_name}): overlaps objects[{j}]")
        fixed.append(r)
    return fixed


def _check_level(
    i: int, obj: FixedObject, height: float, j: int, support: Obstacle, fail: Callable[[str], None]
) -> None:
    """Object ``i`` (``height`` [m]) on obstacle ``j``: the level exists, and the object fits
    under the level above it."""
    levels = support.shelf_levels()
    k = len(levels) - 1 if obj.level is None else obj.level
    if k >= len(levels):
        fail(f"objects[{i}].level: obstacles[{j}] ({obj.on!r}) has {len(levels)} level(s) "
             f"(0-{len(levels) - 1}), no level {k}")  # fmt: skip
    if k + 1 < len(levels):
        room = levels[k + 1] - support.plank - levels[k]
        if height > room + 1e-9:
            fail(f"objects[{i}] ({obj.class_name}): {height:g} m high, the gap above "
                 f"level {k} of obstacles[{j}] ({obj.on!r}) is {room:g} m")  # fmt: skip


def _in_gap(r: Rect, bottom: float, top: float, o: Obstacle, rect: Rect) -> bool:
    """A footprint ``r`` spanning heights [bottom, top] fits inside an open obstacle: within
    its posts, inside one of its open height bands."""
    inner = Rect(rect.cx, rect.cy, rect.hx - o.post, rect.hy - o.post, rect.yaw)
    in_band = any(lo - 1e-9 <= bottom and top <= hi + 1e-9 for lo, hi in o.gaps())
    return in_band and _inside(r, inner)


def _inside(r: Rect, outer: Rect) -> bool:
    """Every corner of ``r`` lies within ``outer`` (1 mm tolerance)."""
    c, s = math.cos(outer.yaw), math.sin(outer.yaw)
    d = r.corners() - np.array([outer.cx, outer.cy])
    u, v = d[:, 0] * c + d[:, 1] * s, -d[:, 0] * s + d[:, 1] * c
    return bool((np.abs(u) <= outer.hx + 1e-3).all() and (np.abs(v) <= outer.hy + 1e-3).all())


def _blocked(spec: WorldSpec, j: int, segment: str) -> str:
    """The one-line reason for fixed object ``j`` standing on the route ``segment``."""
    obj = spec.objects[j]
    return (
        f"objects[{j}] ({obj.class_name} at {list(obj.position)}) blocks the route: "
        f"{segment} drives through its footprint (keep it {ROBOT_HALF_WIDTH:g} m "
        "plus half its size off the segment, or move the path)"
    )


def _walls_overlap(a: Wall, b: Wall) -> bool:
    """Walls cross, or run along each other; meeting at a corner or a T is fine."""
    if _segments_cross(a.start, a.end, b.start, b.end):
        return True
    da = np.subtract(a.end, a.start)
    db = np.subtract(b.end, b.start)
    if abs(da[0] * db[1] - da[1] * db[0]) > 1e-6 * np.linalg.norm(da) * np.linalg.norm(db):
        return False  # not parallel
    n = np.array([-da[1], da[0]]) / np.linalg.norm(da)
    if abs(float(np.dot(np.subtract(b.start, a.start), n))) > 0.5 * (a.thickness + b.thickness):
        return False  # parallel but apart
    u = da / np.linalg.norm(da)
    s0, s1 = sorted(
        (
            float(np.dot(np.subtract(b.start, a.start), u)),
            float(np.dot(np.subtract(b.end, a.start), u)),
        )
    )
    overlap = min(s1, float(np.linalg.norm(da))) - max(s0, 0.0)
    return overlap > 1e-3


def _segments_cross(p1: Vec2, p2: Vec2, q1: Vec2, q2: Vec2) -> bool:
    def orient(a: Vec2, b: Vec2, c: Vec2) -> float:
        return (b[0] - a[0]) * (c[1] - a[1]) - (b[1] - a[1]) * (c[0] - a[0])

    d1, d2 = orient(q1, q2, p1), orient(q1, q2, p2)
    d3, d4 = orient(p1, p2, q1), orient(p1, p2, q2)
    return d1 * d2 < 0 and d3 * d4 < 0


def _check_connected(tour: Tour, source: str) -> None:
    adj = tour_adjacency(tour)
    first = next(iter(tour.nodes))
    seen = {first}
    stack = [first]
    while stack:
        n = stack.pop()
        for m, _ in adj[n]:
            if m not in seen:
                seen.add(m)
                stack.append(m)
    missing = sorted(set(tour.nodes) - seen)
    if missing:
        raise WorldError(
            f"invalid world {source}: path.tour.edges: nodes {missing} cannot be reached from {first!r}"
        )


def tour_adjacency(tour: Tour) -> dict[str, list[tuple[str, float]]]:
    adj: dict[str, list[tuple[str, float]]] = {n: [] for n in tour.nodes}
    for a, b in tour.edges:
        d = math.dist(tour.nodes[a], tour.nodes[b])
        adj[a].append((b, d))
        adj[b].append((a, d))
    return adj
