"""World instances: a world file and a seed drawn into a scene.

:func:`instantiate` turns a :class:`~artmap.sim.world_spec.WorldSpec` and a seed into a
:class:`WorldInstance`: every object with its ground truth (the fixed ones and the random
ones, placed per seed on free floor without overlaps and clear of the robot path), and the
robot's route (the fixed waypoints, or a random tour over the graph of named nodes), with
the coverage detours when the world asks for them. The file format and its loading are in
:mod:`artmap.sim.world_spec`, the layout checks in :mod:`artmap.sim.layout`.
"""

from __future__ import annotations

import dataclasses
import heapq
import itertools
import math
from dataclasses import dataclass, field

import numpy as np

from artmap.sim.errors import SimulationError, WorldError
from artmap.sim.layout import tour_adjacency
from artmap.sim.motion import ObjectMotion
from artmap.sim.rects import PathPlan, Rect, obstacle_rect, rects_overlap, segment_rect, wall_rect
from artmap.sim.shapes import ShapeTemplate, footprint_radius
from artmap.sim.world_spec import Bounds, Tour, Vec2, Vec3, WorldSpec


def _dijkstra(
    adj: dict[str, list[tuple[str, float]]], src: str
) -> tuple[dict[str, float], dict[str, str]]:
    dist = {src: 0.0}
    prev: dict[str, str] = {}
    heap = [(0.0, src)]
    while heap:
        d, n = heapq.heappop(heap)
        if d > dist.get(n, math.inf):
            continue
        for m, w in adj[n]:
            nd = d + w
            if nd < dist.get(m, math.inf):
                dist[m], prev[m] = nd, n
                heapq.heappush(heap, (nd, m))
    return dist, prev


@dataclass(frozen=True, slots=True)
class SimObject:
    """One object of a world instance, with its ground truth.

    Attributes:
        id: instance id (>= 1; 0 is background).
        class_name, position (x, y) [m], yaw [rad], size (x, y, z extents) [m].
        material: the surface material (:mod:`artmap.sim.materials`; None: the class's).
        base_z: the height of its base [m] (0: the floor; an obstacle's top for ``on``).
        template: the shape of a world's own class (None: the built-in class's).
        motion: its walk (None: it stands still; ``position`` / ``yaw``: at t = 0).
    """

    id: int
    class_name: str
    position: Vec2
    yaw: float
    size: Vec3
    material: str | None = None
    base_z: float = 0.0
    template: ShapeTemplate | None = field(default=None, compare=False, repr=False)
    motion: ObjectMotion | None = None

    def at(self, t: float) -> SimObject:
        """The object where it is at time ``t`` [s] (itself when it does not move)."""
        if self.motion is None:
            return self
        x, y, yaw = (float(v) for v in self.motion.pose_at(t))
        return dataclasses.replace(self, position=(x, y), yaw=yaw)

    @property
    def centroid(self) -> Vec3:
        """Centre of the object's bounding box [m, map frame]."""
        return (self.position[0], self.position[1], self.base_z + 0.5 * self.size[2])

    @property
    def top(self) -> float:
        """The height of its top [m]."""
        return self.base_z + self.size[2]

    @property
    def radius(self) -> float:
        """The real radius used by the evaluation [m]."""
        return footprint_radius(self.class_name, self.size, self.template)

    def rect(self) -> Rect:
        return Rect(
            self.position[0], self.position[1], self.size[0] / 2, self.size[1] / 2, self.yaw
        )


@dataclass(frozen=True)
class WorldInstance:
    """A world with everything drawn for one seed."""

    spec: WorldSpec
    seed: int
    objects: tuple[SimObject, ...]
    plan: PathPlan


def plan_path(spec: WorldSpec, rng: np.random.Generator) -> PathPlan:
    """The waypoint sequence for one seed (fixed waypoints, or a random tour)."""
    p = spec.path
    if p.waypoints is not None:
        scan = [False] * len(p.waypoints)
        scan[0] = p.scan_at_start
        return PathPlan(tuple(p.waypoints), tuple(scan))
    tour = p.tour
    assert tour is not None
    names = list(tour.nodes)
    adj = tour_adjacency(tour)
    start = tour.start or names[int(rng.integers(len(names)))]
    route = _edge_route(tour.edges, adj, start, rng) if tour.every_edge else None
    return _scan_flags(route or _node_route(tour, adj, start, rng), tour, p.scan_at_start)


def _node_route(
    tour: Tour, adj: dict[str, list[tuple[str, float]]], start: str, rng: np.random.Generator
) -> list[str]:
    """The node sequence visiting ``visits`` random nodes, nearest unvisited first."""
    names = list(tour.nodes)
    k = len(names) if tour.visits is None else min(tour.visits, len(names))
    targets = set(rng.permutation(names)[:k].tolist()) - {start}
    route = [start]
    cur = start
    while targets:
        dist, prev = _dijkstra(adj, cur)
        best = min(dist[t] for t in targets)
        ties = sorted(t for t in targets if dist[t] <= best + 1e-9)
        nxt = ties[int(rng.integers(len(ties)))]
        hops = [nxt]
        while hops[-1] != cur:
            hops.append(prev[hops[-1]])
        route.extend(reversed(hops[:-1]))
        targets.discard(nxt)
        targets -= set(hops)  # passing through a node visits it
        cur = nxt
    return route


def _edge_route(
    edges: list[tuple[str, str]],
    adj: dict[str, list[tuple[str, float]]],
    start: str,
    rng: np.random.Generator,
) -> list[str]:
    """The node sequence that drives every edge (``every_edge``): go to the nearer end of
    the nearest edge not yet driven (ties at random), drive it, until none is left."""
    todo = {frozenset(e) for e in edges if e[0] != e[1]}
    route = [start]
    cur = start
    while todo:
        dist, prev = _dijkstra(adj, cur)
        ends = sorted((min(dist[a], dist[b]), tuple(sorted(e))) for e in todo for a, b in [e])
        best = [e for d, e in ends if d <= ends[0][0] + 1e-9]
        a, b = best[int(rng.integers(len(best)))]
        near, far = (a, b) if dist[a] <= dist[b] else (b, a)
        hops = [near]
        while hops[-1] != cur:
            hops.append(prev[hops[-1]])
        path = [*reversed(hops), far]
        todo -= {frozenset(pq) for pq in itertools.pairwise(path)}
        route.extend(path[1:])
        cur = far
    return route


def _scan_flags(route: list[str], tour: Tour, scan_at_start: bool) -> PathPlan:
    """The plan of a node route: where it turns a full circle (first visit of a scan node)."""
    scan_set = set(tour.scan)
    scanned: set[str] = set()
    flags = []
    for i, n in enumerate(route):
        do = (n in scan_set and n not in scanned) or (i == 0 and scan_at_start)
        scanned.add(n) if do else None
        flags.append(do)
    return PathPlan(tuple(tour.nodes[n] for n in route), tuple(flags))


def _place_objects(
    spec: WorldSpec, rng: np.random.Generator, plan: PathPlan, source: str
) -> list[SimObject]:
    ro = spec.random_objects
    walls = [wall_rect(w) for w in spec.walls]
    blockers = walls + [obstacle_rect(o) for o in spec.obstacles]
    path_rects = [
        segment_rect(plan.waypoints[i], plan.waypoints[i + 1], ro.path_clearance)
        for i in range(len(plan.waypoints) - 1)
    ] + [segment_rect(p, p, ro.path_clearance) for p in plan.waypoints]
    objects = _fixed_objects(spec)
    path_rects += _walk_rects(objects, ro.path_clearance)  # none in a world without walkers
    regions = ro.regions or [spec.floor]
    areas = np.array([(r.max[0] - r.min[0]) * (r.max[1] - r.min[1]) for r in regions])
    # big objects first: they are the hardest to fit
    order = sorted(ro.counts.items(), key=lambda kv: -math.prod(spec.template(kv[0]).size[:2]))
    for cls, n in order:
        tpl = spec.template(cls)
        own_tpl = tpl if cls in spec.classes else None
        base = tpl.size
        own = ro.class_regions.get(cls)  # the class's own regions: the footprint inside one
        regs, p = (regions, areas / areas.sum()) if own is None else _region_weights(own)
        for _ in range(n):
            for _try in range(ro.max_tries):
                f = 1.0 + rng.uniform(-ro.size_jitter, ro.size_jitter)
                size = (base[0] * f, base[1] * f, base[2] * f)
                reg = regs[int(rng.choice(len(regs), p=p))]
                x = rng.uniform(reg.min[0], reg.max[0])
                y = rng.uniform(reg.min[1], reg.max[1])
                yaw = rng.uniform(-math.pi, math.pi)
                r = Rect(x, y, size[0] / 2, size[1] / 2, yaw)
                if not all(spec.floor.contains(*c) for c in r.corners()):
                    continue
                if own is not None and not all(reg.contains(*c) for c in r.corners()):
                    continue
                g = r.grown(ro.clearance)
                if any(rects_overlap(g, b) for b in blockers):
                    continue
                if any(rects_overlap(g, o.rect()) for o in objects):
                    continue
                if any(rects_overlap(r, pr) for pr in path_rects):
                    continue
                objects.append(
                    SimObject(len(objects) + 1, cls, (x, y), yaw, size, tpl.material,
                              template=own_tpl)
                )  # fmt: skip
                break
            else:
                field = "counts" if own is None else "class_regions"
                raise WorldError(
                    f"invalid world {source}: random_objects.{field}.{cls}: cannot place "
                    f"{n} objects of class {cls!r} without overlaps after {ro.max_tries} tries "
                    "each (too many objects for the free floor, or clearances too large)"
                )
    return objects


def _fixed_objects(spec: WorldSpec) -> list[SimObject]:
    """The world file's fixed objects, ids 1, 2, ... in file order."""
    objects: list[SimObject] = []
    for obj in spec.objects:
        tpl = spec.template(obj.class_name)
        motion = obj.motion()
        objects.append(
            SimObject(
                len(objects) + 1,
                obj.class_name,
                obj.position,
                obj.yaw if motion is None else motion.initial_yaw(),
                obj.size or tpl.size,
                obj.material or tpl.material,
                spec.base_height(obj),
                template=tpl if obj.class_name in spec.classes else None,
                motion=motion,
            )
        )
    return objects


def _walk_rects(objects: list[SimObject], clearance: float) -> list[Rect]:
    """The strips the moving objects walk along, grown by ``clearance`` [m]: random objects
    keep clear of them as of the robot's route."""
    out: list[Rect] = []
    for o in objects:
        if o.motion is not None:
            c = o.motion.cycle()
            half = 0.5 * max(o.size[:2]) + clearance
            out += [segment_rect(tuple(c[k]), tuple(c[k + 1]), half) for k in range(len(c) - 1)]
    return out


def _region_weights(regions: list[Bounds]) -> tuple[list[Bounds], np.ndarray]:
    """Rectangles and their area shares (a region is drawn in proportion to its area)."""
    areas = np.array([(r.max[0] - r.min[0]) * (r.max[1] - r.min[1]) for r in regions])
    return regions, areas / areas.sum()


def instantiate(spec: WorldSpec, seed: int) -> WorldInstance:
    """Draw the path and the random objects of ``spec`` for ``seed`` (deterministic)."""
    if seed < 0:
        raise SimulationError(f"seed: must be >= 0, got {seed}")
    rng = np.random.default_rng([seed, 0x5EED])
    plan = plan_path(spec, rng)
    objects = _place_objects(spec, rng, plan, spec.name)
    cov = spec.path.coverage
    if cov.enabled:
        from artmap.sim.coverage import plan_detours

        standing = [o for o in objects if o.motion is None]  # no detour to a walker
        plan, _ = plan_detours(spec, plan, standing, cov)
    return WorldInstance(spec, seed, tuple(objects), plan)
