"""Route coverage: add a short detour towards each object the planned route barely sees.

A random tour through rooms and corridors passes some objects only at the edge of
the camera's view, behind other objects or far away; an operator mapping a building
would drive up to them. With ``path.coverage.enabled`` the planner does that
(after the objects are placed, so the same seed places the same objects):

1. The route is sampled every ``step`` metres (about one camera frame at the
   world's speed). A sample *views* an object when the object's centre is within
   ``view_range`` of it, within ``fov_deg / 2`` of the heading (any bearing at a
   waypoint where the robot turns a full circle), and the line of sight is clear of
   walls, obstacles and other objects (a ray from the camera to 70 % of the
   object's height, over a 5 cm grid of what stands where and how tall).
2. An object viewed from fewer than ``min_views`` samples gets a detour: from the
   route sample with a clear line of sight (the nearest at least ``min_approach``
   metres beyond the stop point, else the nearest) the robot turns towards the
   object, drives straight at it until ``stop_distance`` (at least the object's
   radius + ``robot_radius`` + 0.3 m) from its centre, turns a full circle there
   if the approach was shorter than ``min_approach``, and comes back the same way.
   The drive must keep ``robot_radius`` clear of walls, obstacles and objects.
3. Objects no such drive reaches stay as they are (counted in the log).

Open obstacles (racks, tables) block the line of sight up to their height as if solid
(a conservative count), and moving objects get no detour (:func:`artmap.sim.world.instantiate`
leaves them out). This changes only the route. Everything it adds is the robot looking straight at
an object it would otherwise have missed, which is what the paper's teleoperated
runs did.
"""

from __future__ import annotations

import logging
import math
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from artmap.sim.rects import PathPlan, Rect, obstacle_rect, rects_overlap, segment_rect, wall_rect

if TYPE_CHECKING:
    from artmap.sim.world import SimObject
    from artmap.sim.world_spec import Coverage, WorldSpec

log = logging.getLogger(__name__)

_WALL = -1  # grid value of walls and obstacles; objects store their id, free is 0
_CELL = 0.05  # [m]


class _Grid:
    """A 2-D grid over the floor: per cell the id (walls and obstacles -1) and height of what
    stands there, for line-of-sight tests in the vertical plane of each ray."""

    def __init__(self, spec: WorldSpec, objects: Sequence[SimObject]) -> None:
        (x0, y0), (x1, y1) = spec.floor.min, spec.floor.max
        self.origin = np.array([x0 - 1.0, y0 - 1.0])
        self.shape = (int((x1 - x0 + 2.0) / _CELL) + 1, int((y1 - y0 + 2.0) / _CELL) + 1)
        self.ids = np.zeros(self.shape, dtype=np.int32)
        self.heights = np.zeros(self.shape, dtype=np.float32)
        for w in spec.walls:
            self._fill(wall_rect(w), _WALL, w.height)
        for o in spec.obstacles:
            self._fill(obstacle_rect(o), _WALL, o.size[2])
        for obj in objects:
            self._fill(obj.rect(), obj.id, obj.top)

    def _fill(self, r: Rect, value: int, height: float) -> None:
        corners = r.corners()
        top = np.array(self.shape) - 1
        lo = np.clip(np.floor((corners.min(axis=0) - self.origin) / _CELL).astype(int), 0, top)
        hi = np.clip(np.ceil((corners.max(axis=0) - self.origin) / _CELL).astype(int), 0, top)
        ix, iy = np.meshgrid(
            np.arange(lo[0], hi[0] + 1), np.arange(lo[1], hi[1] + 1), indexing="ij"
        )
        p = self.origin + (np.stack([ix, iy], axis=-1) + 0.5) * _CELL - np.array([r.cx, r.cy])
        ax = r.axes()
        half = 0.5 * _CELL
        inside = (np.abs(p @ ax[0]) <= r.hx + half) & (np.abs(p @ ax[1]) <= r.hy + half)
        self.ids[ix[inside], iy[inside]] = value
        self.heights[ix[inside], iy[inside]] = height

    def line_clear(
        self, p: np.ndarray, q: np.ndarray, target: np.ndarray, h0: float, h1: np.ndarray
    ) -> np.ndarray:
        """Whether the rays from p[i] at height h0 to q[i] at height h1[i] ((M, 2), [m]) pass
        over or beside everything but ``target[i]``'s cells."""
        span = np.max(np.linalg.norm(q - p, axis=1), initial=0.0)
        n = max(int(np.ceil(span / (0.5 * _CELL))), 1)
        s = np.linspace(0.0, 1.0, n + 1)[None, :]
        pts = p[:, None, :] + s[..., None] * (q - p)[:, None, :]  # (M, n + 1, 2)
        idx = np.floor((pts - self.origin) / _CELL).astype(int)
        idx[..., 0] = np.clip(idx[..., 0], 0, self.shape[0] - 1)
        idx[..., 1] = np.clip(idx[..., 1], 0, self.shape[1] - 1)
        v = self.ids[idx[..., 0], idx[..., 1]]
        h = self.heights[idx[..., 0], idx[..., 1]]
        ray = h0 + s * (h1[:, None] - h0)
        return np.all((v == 0) | (v == target[:, None]) | (h < ray), axis=1)


def _samples(
    plan: PathPlan, step: float, turn_step: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Route samples as the robot moves (:class:`artmap.sim.trajectory.Trajectory`): every
    ``step`` metres of driving and every ``turn_step`` radians of turning in place (the same
    time apart); a full circle where the plan scans.

    Returns:
        positions (S, 2), headings (S,), whether the sample is a turn in place (S,), and the
        index of the waypoint the sample follows (S,).
    """
    pos: list[np.ndarray] = []
    head: list[np.ndarray] = []
    turning: list[np.ndarray] = []
    seg: list[np.ndarray] = []

    def turn(k: int, at: np.ndarray, a0: float, da: float) -> None:
        n = int(abs(da) / turn_step)
        if n:
            pos.append(np.repeat(at[None], n, 0))
            head.append(a0 + da * np.arange(1, n + 1) / (n + 1))
            turning.append(np.ones(n, dtype=bool))
            seg.append(np.full(n, k))

    pts = np.asarray(plan.waypoints, dtype=float)
    yaw: float | None = None
    for i in range(len(pts) - 1):
        d = pts[i + 1] - pts[i]
        if plan.scan[i]:
            turn(i, pts[i], yaw or 0.0, 2 * math.pi)
        length = float(np.hypot(*d))
        if length < 1e-9:
            continue
        heading = math.atan2(d[1], d[0])
        if yaw is not None:
            turn(i, pts[i], yaw, (heading - yaw + math.pi) % (2 * math.pi) - math.pi)
        yaw = heading
        n = max(int(length / step), 1)
        pos.append(pts[i] + (np.arange(n) / n)[:, None] * d)
        head.append(np.full(n, heading))
        turning.append(np.zeros(n, dtype=bool))
        seg.append(np.full(n, i))
    if plan.scan[-1]:
        turn(len(pts) - 1, pts[-1], yaw or 0.0, 2 * math.pi)
    pos.append(pts[-1:])
    head.append(np.array([yaw or 0.0]))
    turning.append(np.zeros(1, dtype=bool))
    seg.append(np.array([len(pts) - 1]))
    return np.concatenate(pos), np.concatenate(head), np.concatenate(turning), np.concatenate(seg)


def view_counts(
    spec: WorldSpec,
    plan: PathPlan,
    objects: Sequence[SimObject],
    params: Coverage,
    grid: _Grid | None = None,
) -> np.ndarray:
    """How many route samples view each object (module docstring, step 1); (N,) ints."""
    grid = grid or _Grid(spec, objects)
    pos, head, _, _ = _samples(plan, params.step, _turn_step(spec, params))
    counts = np.zeros(len(objects), dtype=np.int64)
    half = math.radians(params.fov_deg) / 2
    for k, obj in enumerate(objects):
        d = np.asarray(obj.position, dtype=float) - pos
        dist = np.hypot(d[:, 0], d[:, 1])
        bearing = np.abs((np.arctan2(d[:, 1], d[:, 0]) - head + math.pi) % (2 * math.pi) - math.pi)
        cand = np.flatnonzero((dist <= params.view_range) & (bearing <= half))
        if len(cand):
            counts[k] = int(np.count_nonzero(_clear(grid, pos[cand], obj, spec)))
    return counts


def _turn_step(spec: WorldSpec, params: Coverage) -> float:
    """The turn in place [rad] that takes as long as driving ``params.step``."""
    return spec.path.turn_rate * params.step / spec.path.speed


def _clear(grid: _Grid, pos: np.ndarray, obj: SimObject, spec: WorldSpec) -> np.ndarray:
    """Line of sight from the camera at each route sample (M, 2) to the object's upper part."""
    c = np.asarray(obj.position, dtype=float)
    m = len(pos)
    aim = np.full(m, obj.base_z + 0.7 * obj.size[2])
    return grid.line_clear(
        pos, np.repeat(c[None], m, 0), np.full(m, obj.id), spec.rig.camera.xyz[2], aim
    )


def _blockers(spec: WorldSpec, objects: Sequence[SimObject]) -> list[Rect]:
    return (
        [wall_rect(w) for w in spec.walls]
        + [obstacle_rect(o) for o in spec.obstacles]
        + [o.rect() for o in objects]
    )


def plan_detours(
    spec: WorldSpec, plan: PathPlan, objects: Sequence[SimObject], params: Coverage
) -> tuple[PathPlan, list[int]]:
    """The plan with a detour towards each poorly viewed object (module docstring).

    Returns:
        (the new plan, the ids of the objects that got a detour).
    """
    grid = _Grid(spec, objects)
    counts = view_counts(spec, plan, objects, params, grid)
    poor = [o for o, n in zip(objects, counts, strict=True) if n < params.min_views]
    if not poor:
        return plan, []
    blockers = _blockers(spec, objects)
    pos, _, turning, seg = _samples(plan, params.step, _turn_step(spec, params))
    drive = ~turning
    pos, seg = pos[drive], seg[drive]
    inserts: dict[int, list[tuple[float, tuple[float, float], tuple[float, float], bool]]] = {}
    done: list[int] = []
    unreachable = 0
    for obj in poor[: params.max_detours]:
        c = np.asarray(obj.position, dtype=float)
        d = np.hypot(*(c - pos).T)
        stop = max(params.stop_distance, obj.radius + params.robot_radius + 0.3)
        order = np.argsort(d)
        order = order[(d[order] > stop + 0.2) & (d[order] <= params.view_range + 2.0)]
        if len(order) == 0:
            unreachable += 1
            continue
        clear = _clear(grid, pos[order], obj, spec)
        ok = order[clear]
        # prefer an approach long enough to see the object for a while; else look around
        ok = np.concatenate(
            [ok[d[ok] >= stop + params.min_approach], ok[d[ok] < stop + params.min_approach]]
        )
        found = False
        for i in ok[:60]:
            p = pos[i]
            u = (c - p) / d[i]
            vp = c - stop * u
            lane = segment_rect(tuple(p), tuple(vp), params.robot_radius)
            if any(rects_overlap(lane, b) for b in blockers):
                continue
            if not all(spec.floor.contains(*q) for q in lane.corners()):
                continue
            k = int(seg[i])
            t = float(np.hypot(*(p - np.asarray(plan.waypoints[k]))))
            scan = bool(d[i] < stop + params.min_approach)
            inserts.setdefault(k, []).append(
                (t, (float(p[0]), float(p[1])), (float(vp[0]), float(vp[1])), scan)
            )
            done.append(obj.id)
            found = True
            break
        if not found:
            unreachable += 1
    waypoints: list[tuple[float, float]] = []
    flags: list[bool] = []
    for k, w in enumerate(plan.waypoints):
        waypoints.append(w)
        flags.append(plan.scan[k])
        for _, p, vp, scan in sorted(inserts.get(k, [])):
            waypoints.extend([p, vp, p])
            flags.extend([False, scan, False])
    if unreachable:
        log.info("coverage: %d poorly viewed objects have no clear detour", unreachable)
    return PathPlan(tuple(waypoints), tuple(flags)), done
