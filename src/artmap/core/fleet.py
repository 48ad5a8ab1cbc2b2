"""Fleet merge: N maps of one environment (sessions, robots) merged into one in one pass.

The association rules are the ones of a run's final merge (:mod:`artmap.core.merge`):

* same-class artifacts overlap when their XY distance is below ``distance_factor`` times
  the sum of their radii; greedy rounds, the closest overlapping pairs first, each cluster
  at most once per round, until nothing merges (a row of touching objects does not chain);
* co-visibility: two artifacts of one source map are two objects (the run that made the map
  kept them apart), so two clusters that hold artifacts of a common map never merge;
* tombstones: an artifact overlapping a same-class tombstone of *another* input map is
  dropped before the merge (an operator deleted it there; the map's own tombstones are
  already its operator's decision about what the map holds).

A merged artifact is the observation-weighted mean of its members (position, radius,
variance; view angle as a weighted circular mean), observations and sensor counts summed,
first / last seen the extremes and the provenance lists joined. Every sum is taken in one
canonical order (``math.fsum``), and ids are given in a canonical order (class, then x, y,
z), so the result does not depend on the order of the input maps. Pure: no I/O.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from artmap.core.artifact_map import (
    ArtifactMap,
    Provenance,
    Tombstone,
    combine_provenance,
    merged_environment,
    provenance_of,
    utc_stamp,
)
from artmap.core.tracks import circular_mean_weighted
from artmap.core.types import Artifact
from artmap.errors import MapFormatError


@dataclass(frozen=True, slots=True)
class FleetReport:
    """What :func:`merge_fleet` did.

    Attributes:
        artifacts_in: artifacts over all input maps.
        suppressed: (input index, artifact id) of those dropped by another map's tombstone.
        merges: pairwise merges done (``artifacts_in - len(suppressed) - merges`` remain).
        warnings: maps of unknown environment, a forced merge of different environments.
    """

    artifacts_in: int
    suppressed: tuple[tuple[int, int], ...]
    merges: int
    warnings: tuple[str, ...]


@dataclass(slots=True)
class _Cluster:
    """Input artifacts merged so far: their weighted XY centre, radius, weight, sources."""

    members: list[tuple[int, Artifact]]
    x: float
    y: float
    radius: float
    weight: int
    sources: int  # bit k: holds an artifact of input map k


def merge_fleet(
    maps: Sequence[ArtifactMap],
    *,
    names: Sequence[str] | None = None,
    distance_factor: float = 1.0,
    force: bool = False,
    generator: str = "artmap merge",
) -> tuple[ArtifactMap, FleetReport]:
    """Merge ``maps`` (at least one) into one fleet map (the rules: module docstring).

    Args:
        names: one per map, for messages (default ``map 1``, ``map 2``, ...).
        force: merge maps of different environments anyway (a warning instead of an error).

    Returns:
        The merged map (ids 1..n in canonical order, then the union of the tombstones,
        renumbered above them; the first known environment; the inputs' config when they
        all share one, else None) and a :class:`FleetReport`.

    Raises:
        MapFormatError: no map, different frames, or different environments (not forced).
    """
    if not maps:
        raise MapFormatError("merge: no map given")
    labels = list(names) if names is not None else [f"map {k + 1}" for k in range(len(maps))]
    frames = sorted({m.frame_id for m in maps})
    if len(frames) > 1:
        raise MapFormatError(f"cannot merge maps in different frames: {frames}")
    environment, warnings = merged_environment(list(zip(labels, maps, strict=True)), force=force)
    entries = [(k, a) for k, m in enumerate(maps) for a in m.artifacts]
    keep, suppressed = _not_suppressed(maps, entries, distance_factor)
    clusters, merges = _merge_clusters([entries[i] for i in keep], distance_factor)
    with_provenance = any(m.provenance for m in maps)
    fused = sorted((_fuse(c, maps, with_provenance) for c in clusters), key=_canonical)
    artifacts = [_with_id(a, i + 1) for i, (a, _) in enumerate(fused)]
    provenance = {i + 1: p for i, (_, p) in enumerate(fused) if p}
    stones = _tombstones(maps, first_id=len(artifacts) + 1)
    configs = [m.config for m in maps]
    merged = ArtifactMap(
        artifacts=tuple(artifacts),
        frame_id=frames[0],
        created=utc_stamp(),
        generator=generator,
        config=configs[0] if all(c == configs[0] for c in configs) else None,
        tombstones=stones,
        environment=environment,
        provenance=provenance,
    )
    report = FleetReport(len(entries), tuple(suppressed), merges, tuple(warnings))
    return merged, report


def _not_suppressed(
    maps: Sequence[ArtifactMap], entries: list[tuple[int, Artifact]], factor: float
) -> tuple[list[int], list[tuple[int, int]]]:
    """Indices into ``entries`` that no other map's same-class tombstone overlaps, and the
    (map index, id) of those it does."""
    if not entries:
        return [], []
    xy = np.array([np.asarray(a.position, dtype=np.float64)[:2] for _, a in entries])
    radius = np.array([a.radius for _, a in entries])
    source = np.array([k for k, _ in entries])
    classes = np.array([a.class_name for _, a in entries], dtype=object)
    gone = np.zeros(len(entries), dtype=bool)
    for k, m in enumerate(maps):
        for t in m.tombstones:
            d = np.hypot(xy[:, 0] - t.position[0], xy[:, 1] - t.position[1])
            gone |= (classes == t.class_name) & (source != k) & (d < factor * (radius + t.radius))
    keep = np.flatnonzero(~gone).tolist()
    dropped = [(entries[i][0], entries[i][1].id) for i in np.flatnonzero(gone).tolist()]
    return keep, dropped


def _entry_key(entry: tuple[int, Artifact]) -> tuple:
    """A canonical order of input artifacts that does not depend on the maps' order."""
    k, a = entry
    x, y, z = (float(v) for v in np.asarray(a.position).reshape(3))
    return (a.class_name, x, y, z, a.radius, a.observations, a.first_seen, a.id, k)


def _merge_clusters(
    entries: list[tuple[int, Artifact]], factor: float
) -> tuple[list[_Cluster], int]:
    """Greedy merge rounds per class (closest pairs first, never two clusters that share a
    source map); returns the clusters and the number of merges."""
    by_class: dict[str, list[_Cluster]] = {}
    for k, a in sorted(entries, key=_entry_key):
        x, y = (float(v) for v in np.asarray(a.position).reshape(3)[:2])
        cluster = _Cluster([(k, a)], x, y, float(a.radius), int(a.observations), 1 << k)
        by_class.setdefault(a.class_name, []).append(cluster)
    out: list[_Cluster] = []
    merges = 0
    for group in by_class.values():
        while len(group) > 1:
            n = _merge_round(group, factor)
            if n == 0:
                break
            merges += n
            group = [c for c in group if c.weight > 0]
        out.extend(group)
    return out, merges


def _merge_round(group: list[_Cluster], factor: float) -> int:
    """One greedy round over ``group`` in place (an absorbed cluster gets weight 0)."""
    from scipy.spatial import cKDTree  # scipy is a core dependency; imported where used

    xy = np.array([(c.x, c.y) for c in group])
    radii = np.array([c.radius for c in group])
    pairs = cKDTree(xy).query_pairs(r=factor * 2.0 * float(radii.max()), output_type="ndarray")
    if len(pairs) == 0:
        return 0
    i, j = pairs[:, 0], pairs[:, 1]
    d = np.hypot(xy[i, 0] - xy[j, 0], xy[i, 1] - xy[j, 1])
    close = d < factor * (radii[i] + radii[j])
    i, j, d = i[close], j[close], d[close]
    order = np.lexsort((np.maximum(i, j), np.minimum(i, j), d))  # by distance, then indices
    used: set[int] = set()
    merged = 0
    for a, b in zip(i[order].tolist(), j[order].tolist(), strict=True):
        ca, cb = group[a], group[b]
        if a in used or b in used or ca.sources & cb.sources:
            continue  # once per round; a common source map: two objects
        used.update((a, b))
        keep, gone = (ca, cb) if (ca.weight, -a) >= (cb.weight, -b) else (cb, ca)
        w = keep.weight + gone.weight
        keep.x = (keep.weight * keep.x + gone.weight * gone.x) / w
        keep.y = (keep.weight * keep.y + gone.weight * gone.y) / w
        keep.radius = (keep.weight * keep.radius + gone.weight * gone.radius) / w
        keep.weight, keep.sources = w, keep.sources | gone.sources
        keep.members.extend(gone.members)
        gone.weight = 0
        merged += 1
    return merged


def _fuse(
    cluster: _Cluster, maps: Sequence[ArtifactMap], with_provenance: bool
) -> tuple[Artifact, tuple[Provenance, ...]]:
    """The merged artifact of a cluster (id 0) and its provenance, sums in canonical order."""
    members = sorted(cluster.members, key=_entry_key)
    arts = [a for _, a in members]
    w = [float(a.observations) for a in arts]
    total = math.fsum(w)
    pos = np.array([np.asarray(a.position, dtype=np.float64).reshape(3) for a in arts])
    counts: dict[str, int] = {}
    for a in arts:
        for key, v in a.sensor_counts.items():
            counts[key] = counts.get(key, 0) + v
    fused = Artifact(
        id=0,
        class_name=arts[0].class_name,
        position=np.array(
            [
                math.fsum(wi * p for wi, p in zip(w, pos[:, c], strict=True)) / total
                for c in range(3)
            ]
        ),
        radius=math.fsum(wi * a.radius for wi, a in zip(w, arts, strict=True)) / total,
        view_angle=circular_mean_weighted(tuple(a.view_angle for a in arts), tuple(w)),
        variance=math.fsum(wi * a.variance for wi, a in zip(w, arts, strict=True)) / total,
        observations=sum(a.observations for a in arts),
        first_seen=min(a.first_seen for a in arts),
        last_seen=max(a.last_seen for a in arts),
        stable=True,
        sensor_counts=dict(sorted(counts.items())),
    )
    if not with_provenance:
        return fused, ()
    return fused, combine_provenance(*(provenance_of(a, maps[k].provenance) for k, a in members))


def _canonical(item: tuple[Artifact, tuple[Provenance, ...]]) -> tuple:
    a = item[0]
    return (a.class_name, *(float(v) for v in a.position), a.radius, a.observations)


def _with_id(a: Artifact, new_id: int) -> Artifact:
    from dataclasses import replace

    return replace(a, id=new_id)


def _tombstones(maps: Sequence[ArtifactMap], first_id: int) -> tuple[Tombstone, ...]:
    """The union of the maps' tombstones (duplicates once), renumbered from ``first_id``."""
    seen = {
        (t.class_name, t.position, t.radius, t.deleted_at, t.deleted_by, t.reason)
        for m in maps
        for t in m.tombstones
    }
    return tuple(Tombstone(first_id + i, *key) for i, key in enumerate(sorted(seen)))


__all__ = ["FleetReport", "merge_fleet"]
