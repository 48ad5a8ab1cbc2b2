"""The final merge on the stable buffer (Section III-B, final step).

The paper's final data association merges same-class artifacts whose circles overlap on
the floor plan (the plane across the map's up axis), weighted by observation count
(:func:`merge_overlapping`); artmap refines it with co-visibility (two artifacts seen in one
frame are two objects) and a cross-class majority vote for one object the segmenter
labelled two ways (:func:`merge_class_conflicts`). Both run greedy rounds, closest pairs
first, so a row of touching objects does not chain into one.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import TYPE_CHECKING

import numpy as np

from artmap.core.ground import horizontal_basis
from artmap.core.tracks import circular_mean_weighted

if TYPE_CHECKING:
    from artmap.core.tracks import ArtifactTrack


def merge_overlapping(
    tracks: list[ArtifactTrack],
    distance_factor: float = 1.0,
    respect_covisibility: bool = False,
    up: tuple[float, float, float] = (0.0, 0.0, 1.0),
) -> tuple[list[ArtifactTrack], int]:
    """Merge same-class artifacts overlapping on the XY plane (Section III-B, final step).

    Two artifacts overlap when their XY distance is below ``distance_factor *
    (rho_a + rho_b)``. Greedy rounds: the closest overlapping pairs merge first
    (each artifact at most once per round), positions, radii and angles
    weighted by observation count; rounds repeat until nothing overlaps. This
    avoids chaining a row of touching objects into one through transitivity.
    ``respect_covisibility``: a pair observed in a common frame never merges. ``up``: the
    map's up axis; "XY" is the plane across it (the map's x-y plane for the default +z).

    Returns:
        (the surviving tracks, the number of merges).
    """
    by_class: dict[str, list[ArtifactTrack]] = {}
    for t in tracks:
        by_class.setdefault(t.class_name, []).append(t)
    out: list[ArtifactTrack] = []
    merges = 0
    for group in by_class.values():
        kept, n = _merge_rounds(
            group,
            lambda ri, rj: distance_factor * (ri + rj),
            (lambda a, b: a.stamps.isdisjoint(b.stamps)) if respect_covisibility else None,
            up,
        )
        out.extend(kept)
        merges += n
    return out, merges


def merge_class_conflicts(
    tracks: list[ArtifactTrack], up: tuple[float, float, float] = (0.0, 0.0, 1.0)
) -> tuple[list[ArtifactTrack], int]:
    """Merge artifacts of different classes that are one object the segmenter labelled two ways.

    A pair is one object when one's XY centre lies inside the other's radius and the two
    were never observed in the same frame (the segmenter would have returned two masks
    for two objects side by side). The artifact with more observations keeps its class:
    a majority vote over the views. Closest pairs first, each artifact once per round.

    Returns:
        (the surviving tracks, the number of merges).
    """
    return _merge_rounds(
        list(tracks),
        np.maximum,
        lambda a, b: a.class_name != b.class_name and a.stamps.isdisjoint(b.stamps),
        up,
    )


def _merge_rounds(
    group: list[ArtifactTrack],
    reach: Callable[[np.ndarray, np.ndarray], np.ndarray],
    allowed: Callable[[ArtifactTrack, ArtifactTrack], bool] | None,
    up: tuple[float, float, float] = (0.0, 0.0, 1.0),
) -> tuple[list[ArtifactTrack], int]:
    """Greedy merge rounds: pairs closer on the XY plane than ``reach(rho_i, rho_j)`` and
    ``allowed`` merge, closest first, each artifact once per round, into the one with more
    observations; until a round merges nothing."""
    from scipy.spatial import cKDTree  # scipy is a core dependency; imported where used

    merges = 0
    while len(group) > 1:
        xy = plane_coordinates(np.array([t.position for t in group]), up)
        radii = np.array([t.radius for t in group])
        r_max = float(reach(radii.max(keepdims=True), radii.max(keepdims=True))[0])
        pairs = cKDTree(xy).query_pairs(r=r_max, output_type="ndarray")
        if len(pairs) == 0:
            break
        d = np.linalg.norm(xy[pairs[:, 0]] - xy[pairs[:, 1]], axis=1)
        close = d < reach(radii[pairs[:, 0]], radii[pairs[:, 1]])
        pairs, d = pairs[close], d[close]
        used: set[int] = set()
        absorbed: set[int] = set()
        for i, j in pairs[np.argsort(d, kind="stable")].tolist():
            if i in used or j in used:
                continue
            if allowed is not None and not allowed(group[i], group[j]):
                continue  # e.g. seen as two instances in one frame: two objects
            used.update((i, j))
            keep, gone = (i, j) if group[i].n_obs >= group[j].n_obs else (j, i)
            _absorb(group[keep], group[gone])
            absorbed.add(gone)
            merges += 1
        if not absorbed:
            break  # what still overlaps may not merge
        group = [t for k, t in enumerate(group) if k not in absorbed]
    return group, merges


def plane_coordinates(points: np.ndarray, up: tuple[float, float, float]) -> np.ndarray:
    """(N, 2) coordinates of (N, 3) map points on the plane across ``up``.

    For the default +z these are the map's x and y themselves (exactly, so z-up maps merge
    as they always did); otherwise an orthonormal basis of the plane across ``up``.
    """
    if tuple(float(v) for v in up) == (0.0, 0.0, 1.0):
        return points[:, :2]
    e1, e2, _ = horizontal_basis(np.asarray(up, dtype=np.float64))
    return points @ np.stack([e1, e2]).T


def _absorb(keep: ArtifactTrack, gone: ArtifactTrack) -> None:
    """Fold ``gone`` into ``keep``, weighted by their observation counts."""
    wa, wb = keep.n_obs, gone.n_obs
    w = wa + wb
    keep.mean = tuple((wa * a + wb * b) / w for a, b in zip(keep.mean, gone.mean, strict=True))  # type: ignore[assignment]
    if keep.cumulative is not None and gone.cumulative is not None:
        # every view of both: their precision-weighted mean
        cum = [a + b for a, b in zip(keep.cumulative, gone.cumulative, strict=True)]
        keep.cumulative = cum
        keep.position = (cum[1] / cum[0], cum[2] / cum[0], cum[3] / cum[0])
    else:
        keep.cumulative = None
        keep.position = tuple(  # type: ignore[assignment]
            (wa * a + wb * b) / w for a, b in zip(keep.position, gone.position, strict=True)
        )
    if keep.radius_stat != "mean":  # a bound on the extent: the larger one
        keep.radius = max(keep.radius, gone.radius)
    else:
        keep.radius = (wa * keep.radius + wb * gone.radius) / w
    keep.mean_radius = (wa * keep.mean_radius + wb * gone.mean_radius) / w
    keep.variance = (wa * keep.variance + wb * gone.variance) / w
    keep.view_angle = circular_mean_weighted((keep.view_angle, gone.view_angle), (wa, wb))
    keep.n_obs = w
    keep.first_seen = min(keep.first_seen, gone.first_seen)
    keep.last_seen = max(keep.last_seen, gone.last_seen)
    keep.max_distance = max(keep.max_distance, gone.max_distance)
    keep.min_distance = min(keep.min_distance, gone.min_distance)
    keep.stamps |= gone.stamps
    keep._cap_stamps()
    for k, v in gone.sensor_counts.items():
        keep.sensor_counts[k] = keep.sensor_counts.get(k, 0) + v


__all__ = ["merge_class_conflicts", "merge_overlapping", "plane_coordinates"]
