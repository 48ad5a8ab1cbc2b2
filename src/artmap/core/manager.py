"""Artifacts manager (Section III-B): temporary buffer, stabilizer, stable buffer, final merge.

* Position filtering: each observation is associated with the nearest
  same-class artifact closer than its association radius, else it creates a
  new artifact in the *temporary buffer*. Each artifact keeps a moving-average
  filter over its last N observations: mean mu (Eq. 7) and variance sigma (Eq. 8)
  (:class:`~artmap.core.tracks.ArtifactTrack`).
* Position stabilization: the *stabilizer* (a thread by default, as in the
  paper) moves an artifact to the *stable buffer* once sigma < rho / 2 and at
  least N/2 of the window is filled. Later observations of a stable artifact
  keep updating it; they never spawn a duplicate because association searches
  both buffers.
* Temporary artifacts unseen for ``temporary_timeout`` seconds of data time
  expire, so memory stays bounded on long runs.
* ``merge_overlapping``: the paper's final association on the stable buffer, merging
  same-class artifacts whose circles overlap on the XY plane, weighted by observation
  count (the rules are in :mod:`artmap.core.merge`).

Association radius (a documented refinement of the paper's "less than its 3D
radius"): ``clip(max(rho_artifact, rho_observation), min_association_radius,
max_association_radius)``; the observation's own radius helps a young artifact
whose first radius estimate came from a partial view. A spatial hash
(:class:`~artmap.core.spatial_hash.SpatialHash`) of cell size
``2 * max_association_radius`` makes association O(1) in the number of
artifacts: the ball of any association radius around a point touches at most
2 x 2 x 2 cells.
"""

from __future__ import annotations

import logging
import math
import threading
from collections import OrderedDict
from collections.abc import Iterable
from dataclasses import dataclass

from artmap.core.merge import merge_class_conflicts, merge_overlapping
from artmap.core.params import ManagerParams
from artmap.core.spatial_hash import SpatialHash
from artmap.core.tracks import ArtifactTrack, _Sym6, _upper, _xyz
from artmap.core.types import Artifact, Observation

log = logging.getLogger(__name__)

_NS = 1_000_000_000


@dataclass
class ManagerStats:
    """Counters of what the manager did."""

    observations: int = 0
    created: int = 0
    associated: int = 0
    stabilized: int = 0
    expired: int = 0
    merged: int = 0
    partial_skipped: int = 0


class ArtifactsManager:
    """Temporary and stable buffers behind one lock; the stabilizer can run in a thread.

    Thread safety: every public method takes ``self._lock``; the stabilizer
    thread only holds it for one short pass over the artifacts updated since
    its last pass (not the whole buffer), so ``update`` never waits long.
    """

    def __init__(
        self, params: ManagerParams, up: tuple[float, float, float] = (0.0, 0.0, 1.0)
    ) -> None:
        self.params = params
        #: the map's up axis: the final merge compares positions on the plane across it
        self.up = up
        norm = math.sqrt(sum(float(v) ** 2 for v in up))
        self._unit_up = (float(up[0]) / norm, float(up[1]) / norm, float(up[2]) / norm)
        self._lock = threading.RLock()
        self._index = SpatialHash(2.0 * params.max_association_radius)
        self._temporary: OrderedDict[int, ArtifactTrack] = OrderedDict()  # oldest update first
        self._stable: dict[int, ArtifactTrack] = {}
        self._dirty: set[int] = set()
        self._next_id = 1
        self._now = -(2**62)  # latest data time seen [ns]
        self.stats = ManagerStats()
        self._thread: threading.Thread | None = None
        self._stop = threading.Event()

    # ------------------------------------------------------------------ association
    def _association_radius(self, track: ArtifactTrack, obs: Observation) -> float:
        r = track.mean_radius
        r = max(r, obs.radius) if self.params.use_observation_radius else r
        return min(max(r, self.params.min_association_radius), self.params.max_association_radius)

    def _associate(self, obs: Observation) -> ArtifactTrack | None:
        return self._nearest(obs, *_xyz(obs.position))

    def _nearest(
        self, obs: Observation, px: float, py: float, pz: float, c6: _Sym6 | None = None
    ) -> ArtifactTrack | None:
        """The nearest same-class track within its association radius (the candidates loop
        inlined); ``c6``: the upper triangle of ``obs.covariance`` when already known."""
        grid = self._index.grid(obs.class_name)
        if not grid:
            return None
        inv = self._index._inv
        fx, fy, fz = px * inv, py * inv, pz * inv
        ix, iy, iz = math.floor(fx), math.floor(fy), math.floor(fz)
        jx = ix + 1 if fx - ix >= 0.5 else ix - 1
        jy = iy + 1 if fy - iy >= 0.5 else iy - 1
        jz = iz + 1 if fz - iz >= 0.5 else iz - 1
        get = grid.get
        if obs.covariance is not None and self.params.association == "mahalanobis":
            if c6 is None:
                c6 = _upper(obs.covariance)
            # the 2 x 2 x 2 cells' tracks (SpatialHash.candidates, inlined), in its order
            tracks = [
                track
                for cx in (ix, jx)
                for cy in (iy, jy)
                for cz in (iz, jz)
                for track in get((cx, cy, cz)) or ()
            ]
            return self._nearest_mahalanobis(obs, c6, px, py, pz, tracks)
        params = self.params
        r_min, r_max = params.min_association_radius, params.max_association_radius
        r_obs = obs.radius if params.use_observation_radius else -math.inf
        best: ArtifactTrack | None = None
        best_d2 = math.inf
        for cx in (ix, jx):
            for cy in (iy, jy):
                for cz in (iz, jz):
                    bucket = get((cx, cy, cz))
                    if not bucket:
                        continue
                    for track in bucket:
                        mx, my, mz = track.mean
                        d2 = (mx - px) ** 2 + (my - py) ** 2 + (mz - pz) ** 2
                        r = track.mean_radius
                        if r_obs > r:
                            r = r_obs
                        r = min(max(r, r_min), r_max)
                        if d2 < r * r and d2 < best_d2:
                            best, best_d2 = track, d2
        return best

    def _nearest_mahalanobis(
        self,
        obs: Observation,
        c: _Sym6,
        px: float,
        py: float,
        pz: float,
        tracks: Iterable[ArtifactTrack] | None = None,
    ) -> ArtifactTrack | None:
        """The same-class track of smallest ``d^T (S_obs + P_track)^-1 d`` under the gate
        (among ``tracks``, the candidates; None: the spatial hash's).

        A track is a candidate when the Euclidean distance is at most
        ``min_association_radius``, or at most ``max_association_radius`` with the
        Mahalanobis distance squared at most ``gate_chi2``. A track without covariances
        uses the radius gate's test and its own ``gate_chi2``-equivalent distance.
        """
        params = self.params
        r_min2 = params.min_association_radius**2
        r_max, r_max2 = params.max_association_radius, params.max_association_radius**2
        chi2 = params.gate_chi2
        r_obs = obs.radius if params.use_observation_radius else -math.inf
        best: ArtifactTrack | None = None
        best_m = math.inf
        if tracks is None:
            tracks = self._index.candidates(obs.class_name, (px, py, pz))
        for track in tracks:
            mx, my, mz = track.mean
            dx, dy, dz = px - mx, py - my, pz - mz
            d2 = dx * dx + dy * dy + dz * dz
            if d2 > r_max2:
                continue
            P = track.cov_mean
            if P is None:  # the radius gate, scaled onto the chi-square scale
                r = min(max(max(track.mean_radius, r_obs), params.min_association_radius), r_max)
                m = chi2 * d2 / (r * r)
                if d2 >= r * r:
                    continue
            else:
                m = _quadratic(
                    c[0] + P[0], c[1] + P[1], c[2] + P[2], c[3] + P[3], c[4] + P[4],
                    c[5] + P[5], dx, dy, dz,
                )  # fmt: skip
                if m > chi2 and d2 > r_min2:
                    continue
            if m < best_m:
                best, best_m = track, m
        return best

    def update(self, observations: Iterable[Observation]) -> list[int]:
        """Position filtering: associate or create, then update each artifact's filter.

        Returns:
            The artifact id each observation went to, in order (-1: a partial view
            that matched no artifact, dropped).
        """
        ids: list[int] = []
        stats = self.stats
        window = self.params.window
        information = self.params.track_mean == "information"
        index, temporary, dirty = self._index, self._temporary, self._dirty
        with self._lock:
            for obs in observations:
                stats.observations += 1
                if obs.stamp > self._now:
                    self._now = obs.stamp
                px, py, pz = _xyz(obs.position)
                c6 = None if obs.covariance is None else _upper(obs.covariance)
                track = self._nearest(obs, px, py, pz, c6)
                if track is None and obs.partial:
                    stats.partial_skipped += 1  # a partial view never starts an artifact
                    ids.append(-1)
                    continue
                if track is None:
                    track = ArtifactTrack(
                        self._next_id,
                        obs,
                        window,
                        self.params.radius_statistic,
                        information,
                        self._unit_up,
                        self.params.track_position == "all_views",
                    )
                    self._next_id += 1
                    index.insert(track)
                    temporary[track.id] = track
                    stats.created += 1
                else:
                    track._add(obs, px, py, pz, c6)
                    index.moved(track)
                    stats.associated += 1
                    if not track.stable:
                        temporary.move_to_end(track.id)
                if not track.stable:
                    dirty.add(track.id)
                ids.append(track.id)
        return ids

    # ------------------------------------------------------------------ stabilizer
    def stabilize(self) -> int:
        """One stabilizer pass: promote stable artifacts, expire stale temporary ones.

        Only artifacts updated since the previous pass are checked, so a pass
        costs O(updates), not O(buffer size). Returns how many were promoted.
        """
        promoted = 0
        with self._lock:
            dirty, self._dirty = self._dirty, set()
            for track_id in dirty:
                track = self._temporary.get(track_id)
                if track is not None and track.is_stable(self.params):
                    track.stable = True
                    del self._temporary[track_id]
                    self._stable[track_id] = track
                    promoted += 1
            self.stats.stabilized += promoted
            self._expire()
        return promoted

    def _expire(self) -> None:
        horizon = self._now - int(self.params.temporary_timeout * _NS)
        while self._temporary:
            track_id, track = next(iter(self._temporary.items()))
            if track.last_seen >= horizon:
                break
            del self._temporary[track_id]
            self._index.remove(track)
            self._dirty.discard(track_id)
            self.stats.expired += 1

    def start(self) -> None:
        """Start the asynchronous stabilizer thread (idempotent)."""
        with self._lock:
            if self._thread is not None and self._thread.is_alive():
                return
            self._stop.clear()
            self._thread = threading.Thread(target=self._run, name="artmap-stabilizer", daemon=True)
            self._thread.start()

    def stop(self) -> None:
        """Stop the stabilizer thread and run a last pass so nothing pending is lost."""
        thread = self._thread
        if thread is not None:
            self._stop.set()
            thread.join()
            self._thread = None
        self.stabilize()

    @property
    def running(self) -> bool:
        """Whether the stabilizer thread is alive."""
        return self._thread is not None and self._thread.is_alive()

    def _run(self) -> None:
        period = self.params.stabilizer_period
        while not self._stop.wait(period):
            try:
                self.stabilize()
            except Exception:  # pragma: no cover - a bug must not kill mapping silently
                log.exception("stabilizer pass failed")

    # ------------------------------------------------------------------ views
    def temporary_artifacts(self) -> list[Artifact]:
        """Snapshot of the temporary buffer."""
        with self._lock:
            return [t.snapshot() for t in self._temporary.values()]

    def stable_artifacts(self) -> list[Artifact]:
        """Snapshot of the stable buffer."""
        with self._lock:
            return [t.snapshot() for t in self._stable.values()]

    def max_distances(self) -> dict[int, float]:
        """Stable artifact id -> the farthest sensor distance it was observed from [m]
        (``ArtifactTrack.max_distance``; after the final merge, the larger of the merged)."""
        with self._lock:
            return {i: t.max_distance for i, t in self._stable.items()}

    def __len__(self) -> int:
        with self._lock:
            return len(self._temporary) + len(self._stable)

    # ------------------------------------------------------------------ final association
    def merge_overlapping(self, distance_factor: float = 1.0) -> int:
        """The paper's final data association on the stable buffer; returns merges done."""
        with self._lock:
            merged_tracks, n_merged = merge_overlapping(
                list(self._stable.values()),
                distance_factor,
                self.params.separate_covisible,
                self.up,
            )
            for track in self._stable.values():
                self._index.remove(track)
            if self.params.merge_classes:
                merged_tracks, n_cross = merge_class_conflicts(merged_tracks, self.up)
                n_merged += n_cross
            self._stable = {t.id: t for t in merged_tracks}
            for track in merged_tracks:
                self._index.insert(track)
            self.stats.merged += n_merged
            return n_merged


def _quadratic(
    a: float, b: float, c: float, d: float, e: float, f: float, x: float, y: float, z: float
) -> float:
    """``v^T S^-1 v`` for the symmetric ``S = [[a, b, c], [b, d, e], [c, e, f]]`` and
    ``v = (x, y, z)``, in closed form (the adjugate; inf when ``S`` is singular)."""
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    if not det > 0.0:
        return math.inf
    D, E, F = a * f - c * c, b * c - a * e, a * d - b * b
    return (A * x * x + D * y * y + F * z * z + 2.0 * (B * x * y + C * x * z + E * y * z)) / det


__all__ = ["ArtifactsManager", "ManagerStats"]
