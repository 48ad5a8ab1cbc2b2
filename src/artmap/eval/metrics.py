"""The paper's evaluation protocol (Section IV) on one map, and aggregated over runs.

An object is *found* when an artifact of its class lies within the object's
real radius. Each artifact gets one outcome:

* ``correct``: matched one-to-one to a found object (the assignment maximises
  the number of matches, then minimises the total distance);
* ``duplicate``: within the radius of an object of its class that another
  artifact already matched;
* ``wrong_classification``: within the radius of an object, but of another class;
* ``wrong_localization``: within no object's radius (including false positives
  in empty space).

*Distances from the sensor*: ``nearest`` / ``farthest`` are the extreme camera-to-object
distances any detection of a found object was made from (the simulator's
``detected_range``, whether or not that detection fed the correct artifact);
``farthest_correct`` is the farthest *correctly mapped object*: the largest
sensor-to-object distance (``Observation.distance``) of the observations associated to
an artifact counted ``correct`` (``max_distances``: artifact id -> that distance, which
the simulator records per track; None without it).

*Far objects* (simulator ground truth only): the objects the detector reported at least
``FAR_MIN_DETECTIONS`` (10) times from 15-25 m (``detections_far``,
:data:`artmap.eval.groundtruth.FAR_RANGE`); ``far_found`` of them were found.

*Moving objects* (a ground-truth object with a ``path``, e.g. a person walking): it has no
one place to be mapped at, so it is left out of the objects (neither found nor missed),
and an artifact within its radius of its path (in the floor plane) and within no standing
object's radius is left out of the artifacts (neither correct nor a false positive): the
manager may keep, move or drop it. They are counted in ``moving_objects`` and
``moving_artifacts``.

Distances are measured in the floor plane (``metric="xy"``, default: maps are
2-dmat plans and the paper's final merge is on the XY plane) or in 3-dmat (``"xyz"``).
"""

from __future__ import annotations

import enum
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from scipy.optimize import linear_sum_assignment

from artmap.core.types import Artifact
from artmap.eval.errors import EvaluationError
from artmap.eval.groundtruth import GroundTruth

Metric = Literal["xy", "xyz"]

#: an object with at least this many detections at 15-25 m counts as a far object
FAR_MIN_DETECTIONS = 10


class Outcome(enum.StrEnum):
    """What an artifact is, by the paper's categories (Table I)."""

    CORRECT = "correct"
    DUPLICATE = "duplicate"
    WRONG_LOCALIZATION = "wrong_localization"
    WRONG_CLASSIFICATION = "wrong_classification"


@dataclass(frozen=True, slots=True)
class ArtifactOutcome:
    """One artifact's outcome; ``object_id`` is its matched / nearest object (None: none)."""

    artifact_id: int
    class_name: str
    position: tuple[float, float, float]
    outcome: Outcome
    object_id: int | None
    distance: float  # to object_id [m] (inf when None)


def _percent(num: int, den: int) -> float:
    return 100.0 * num / den if den else math.nan


@dataclass(frozen=True)
class RunEvaluation:
    """The evaluation of one map (or an aggregate of several: ``runs > 1``)."""

    name: str
    objects: int
    artifacts: int
    counts: dict[str, int]
    found: int
    objects_by_class: dict[str, int]
    found_by_class: dict[str, int]
    localization_errors: tuple[float, ...]
    nearest: float | None = None
    farthest: float | None = None
    farthest_correct: float | None = None
    seen_objects: int | None = None
    metric: str = "xy"
    runs: int = 1
    far_objects: int | None = None
    far_found: int | None = None
    outcomes: tuple[ArtifactOutcome, ...] = ()
    object_found: dict[int, bool] = field(default_factory=dict)
    moving_objects: int = 0
    moving_artifacts: int = 0

    @property
    def found_pct(self) -> float:
        """Found objects over all objects [%]."""
        return _percent(self.found, self.objects)

    @property
    def correct_pct(self) -> float:
        """Correct artifacts over all artifacts (detections) [%]."""
        return _percent(self.counts[Outcome.CORRECT], self.artifacts)

    @property
    def far_found_pct(self) -> float:
        """Found far objects over far objects [%] (nan: none, or not recorded)."""
        if self.far_objects is None or self.far_found is None:
            return math.nan
        return _percent(self.far_found, self.far_objects)

    @property
    def median_error(self) -> float:
        e = self.localization_errors
        return float(np.median(e)) if e else math.nan

    @property
    def p90_error(self) -> float:
        e = self.localization_errors
        return float(np.percentile(e, 90)) if e else math.nan

    def to_dict(self, *, details: bool = True) -> dict[str, Any]:
        """Plain JSON-able data."""

        def num(x: float | None) -> float | None:
            return None if x is None or not math.isfinite(x) else round(float(x), 4)

        d: dict[str, Any] = {
            "name": self.name,
            "runs": self.runs,
            "metric": self.metric,
            "objects": self.objects,
            "artifacts": self.artifacts,
            "found": self.found,
            "found_pct": num(self.found_pct),
            "correct_pct": num(self.correct_pct),
            "counts": dict(self.counts),
            "objects_by_class": dict(self.objects_by_class),
            "found_by_class": dict(self.found_by_class),
            "seen_objects": self.seen_objects,
            "localization_error_median": num(self.median_error),
            "localization_error_p90": num(self.p90_error),
            "nearest_correct_distance": num(self.nearest),
            "farthest_correct_distance": num(self.farthest),
            "farthest_correct_observation": num(self.farthest_correct),
            "far_objects": self.far_objects,
            "far_found": self.far_found,
            "far_found_pct": num(self.far_found_pct),
            "moving_objects": self.moving_objects,
            "moving_artifacts": self.moving_artifacts,
        }
        if details:
            d["artifacts_detail"] = [
                {
                    "id": o.artifact_id,
                    "class": o.class_name,
                    "position": [round(float(x), 4) for x in o.position],
                    "outcome": o.outcome.value,
                    "object": o.object_id,
                    "distance": num(o.distance),
                }
                for o in self.outcomes
            ]
            d["objects_found"] = {str(k): v for k, v in self.object_found.items()}
        return d


def _distances(art_pos: np.ndarray, obj_pos: np.ndarray, metric: Metric) -> np.ndarray:
    k = 2 if metric == "xy" else 3
    diff = art_pos[:, None, :k] - obj_pos[None, :, :k]
    return np.sqrt((diff**2).sum(axis=-1))


def _match(dmat: np.ndarray, valid: np.ndarray) -> dict[int, int]:
    """The one-to-one assignment of artifacts to objects (artifact row -> object column).

    Only valid pairs (same class, inside the object's radius) count; among them the
    assignment minimizes the summed distance.
    """
    match_of_art: dict[int, int] = {}
    if valid.any():
        n_a, n_o = valid.shape
        big = 1.0 + float(dmat[valid].sum())  # an invalid pair costs more than all valid ones
        cost = np.where(valid, dmat, big * (n_a + n_o))
        rows, cols = linear_sum_assignment(cost)
        for r, c in zip(rows, cols, strict=True):
            if valid[r, c]:
                match_of_art[int(r)] = int(c)
    return match_of_art


def _classify(
    i: int,
    match_of_art: dict[int, int],
    dmat: np.ndarray,
    inside: np.ndarray,
    same: np.ndarray,
) -> tuple[Outcome, int | None, float]:
    """Artifact ``i``'s outcome, the object it is measured against (or None) and the distance."""
    n_o = dmat.shape[1]
    if i in match_of_art:
        j = match_of_art[i]
        return Outcome.CORRECT, j, float(dmat[i, j])
    valid = inside[i] & same[i]
    if n_o and valid.any():
        j = int(np.argmin(np.where(valid, dmat[i], np.inf)))
        return Outcome.DUPLICATE, j, float(dmat[i, j])
    if n_o and inside[i].any():
        j = int(np.argmin(np.where(inside[i], dmat[i], np.inf)))
        return Outcome.WRONG_CLASSIFICATION, j, float(dmat[i, j])
    if n_o:
        row = np.where(same[i], dmat[i], np.inf) if same[i].any() else dmat[i]
        j = int(np.argmin(row))
        return Outcome.WRONG_LOCALIZATION, j, float(row[j])
    return Outcome.WRONG_LOCALIZATION, None, math.inf


def _object_stats(gt: GroundTruth, matched_objects: set[int]) -> dict[str, Any]:
    """The per-object side of a run's evaluation: found per class, ranges, seen and far objects."""
    objs = gt.objects
    by_class: dict[str, int] = {}
    found_by_class: dict[str, int] = {}
    for j, o in enumerate(objs):
        by_class[o.class_name] = by_class.get(o.class_name, 0) + 1
        found_by_class.setdefault(o.class_name, 0)
        if j in matched_objects:
            found_by_class[o.class_name] += 1
    ranges = [r for j in matched_objects if (r := objs[j].detected_range)]
    seen = None
    if objs and all(o.detections is not None for o in objs):
        seen = sum(1 for o in objs if (o.detections or 0) > 0)
    far_objects = far_found = None
    if objs and all(o.detections_far is not None for o in objs):
        far = [j for j, o in enumerate(objs) if (o.detections_far or 0) >= FAR_MIN_DETECTIONS]
        far_objects, far_found = len(far), sum(1 for j in far if j in matched_objects)
    return {
        "objects_by_class": dict(sorted(by_class.items())),
        "found_by_class": dict(sorted(found_by_class.items())),
        "nearest": min(r[0] for r in ranges) if ranges else None,
        "farthest": max(r[1] for r in ranges) if ranges else None,
        "seen_objects": seen,
        "far_objects": far_objects,
        "far_found": far_found,
        "object_found": {o.id: j in matched_objects for j, o in enumerate(objs)},
    }


def _farthest_correct(
    outcomes: Sequence[ArtifactOutcome], max_distances: Mapping[int, float] | None
) -> float | None:
    """The largest observation distance of a correct artifact (None: not recorded)."""
    if max_distances is None:
        return None
    d = [
        max_distances[o.artifact_id]
        for o in outcomes
        if o.outcome is Outcome.CORRECT
        and math.isfinite(max_distances.get(o.artifact_id, math.nan))
    ]
    return max(d) if d else None


def evaluate(
    artifacts: Sequence[Artifact],
    gt: GroundTruth,
    *,
    metric: Metric = "xy",
    name: str = "",
    max_distances: Mapping[int, float] | None = None,
) -> RunEvaluation:
    """Classify every artifact of a map against the ground truth (see the module docstring).

    ``max_distances``: artifact id -> the farthest sensor-to-object distance of its
    observations [m], for ``farthest_correct`` (optional).
    """
    if metric not in ("xy", "xyz"):
        raise EvaluationError(f"metric: expected 'xy' or 'xyz', got {metric!r}")
    if any(o.path is not None for o in gt.objects):
        return _evaluate_with_moving(artifacts, gt, metric, name, max_distances)
    objs = gt.objects
    n_a, n_o = len(artifacts), len(objs)
    a_pos = np.array([np.asarray(a.position, dtype=float) for a in artifacts]).reshape(n_a, 3)
    o_pos = np.array([o.position for o in objs], dtype=float).reshape(n_o, 3)
    radii = np.array([o.radius for o in objs], dtype=float)
    a_cls = np.array([a.class_name for a in artifacts], dtype=object)
    o_cls = np.array([o.class_name for o in objs], dtype=object)
    dmat = _distances(a_pos, o_pos, metric) if n_a and n_o else np.zeros((n_a, n_o))
    inside = dmat < radii[None, :]
    same = a_cls[:, None] == o_cls[None, :] if n_a and n_o else np.zeros((n_a, n_o), bool)
    match_of_art = _match(dmat, inside & same)
    outcomes = []
    counts = {o.value: 0 for o in Outcome}
    errors = []
    for i, a in enumerate(artifacts):
        pos = (float(a_pos[i, 0]), float(a_pos[i, 1]), float(a_pos[i, 2]))
        out, obj, dist = _classify(i, match_of_art, dmat, inside, same)
        if out is Outcome.CORRECT:
            errors.append(dist)
        counts[out.value] += 1
        outcomes.append(
            ArtifactOutcome(
                a.id, a.class_name, pos, out, None if obj is None else objs[obj].id, dist
            )
        )
    matched_objects = set(match_of_art.values())
    return RunEvaluation(
        name=name,
        objects=n_o,
        artifacts=n_a,
        counts=counts,
        found=len(matched_objects),
        localization_errors=tuple(errors),
        metric=metric,
        outcomes=tuple(outcomes),
        farthest_correct=_farthest_correct(outcomes, max_distances),
        **_object_stats(gt, matched_objects),
    )


def _to_path(points: np.ndarray, path: np.ndarray) -> np.ndarray:
    """(N,) floor-plane distance of each point (N, >=2) to the polyline ``path`` (K, 2) [m]."""
    a, b = path[:-1], path[1:]
    ab = b - a
    ap = points[:, None, :2] - a[None]
    f = np.clip((ap * ab).sum(-1) / np.maximum((ab * ab).sum(-1), 1e-12), 0.0, 1.0)
    return np.hypot(*(ap - f[..., None] * ab).transpose(2, 0, 1)).min(axis=1)


def _evaluate_with_moving(
    artifacts: Sequence[Artifact],
    gt: GroundTruth,
    metric: Metric,
    name: str,
    max_distances: Mapping[int, float] | None,
) -> RunEvaluation:
    """:func:`evaluate` with the moving objects and the artifacts on their paths left out."""
    import dataclasses

    standing = tuple(o for o in gt.objects if o.path is None)
    moving = [o for o in gt.objects if o.path is not None]
    pos = np.array([np.asarray(a.position, dtype=float) for a in artifacts]).reshape(-1, 3)
    on_path = np.zeros(len(artifacts), dtype=bool)
    for o in moving:
        on_path |= _to_path(pos, np.asarray(o.path, dtype=float)) < o.radius
    if standing and len(artifacts):
        o_pos = np.array([o.position for o in standing], dtype=float)
        radii = np.array([o.radius for o in standing], dtype=float)
        on_path &= ~(_distances(pos, o_pos, metric) < radii[None, :]).any(axis=1)
    kept = [a for a, skip in zip(artifacts, on_path, strict=True) if not skip]
    ev = evaluate(kept, dataclasses.replace(gt, objects=standing), metric=metric, name=name,
                  max_distances=max_distances)  # fmt: skip
    return dataclasses.replace(ev, moving_objects=len(moving), moving_artifacts=int(on_path.sum()))


def aggregate(runs: Sequence[RunEvaluation], name: str = "") -> RunEvaluation:
    """Sum several runs' evaluations (counts, objects, pooled errors, extreme distances)."""
    if not runs:
        raise EvaluationError("aggregate: no runs to aggregate")
    counts = {o.value: sum(r.counts[o.value] for r in runs) for o in Outcome}
    by_class: dict[str, int] = {}
    found_by_class: dict[str, int] = {}
    for r in runs:
        for k, v in r.objects_by_class.items():
            by_class[k] = by_class.get(k, 0) + v
        for k, v in r.found_by_class.items():
            found_by_class[k] = found_by_class.get(k, 0) + v
    near = [r.nearest for r in runs if r.nearest is not None]
    far = [r.farthest for r in runs if r.farthest is not None]
    far_correct = [r.farthest_correct for r in runs if r.farthest_correct is not None]
    seen = [r.seen_objects for r in runs]
    far_recorded = all(r.far_objects is not None for r in runs)
    return RunEvaluation(
        name=name,
        objects=sum(r.objects for r in runs),
        artifacts=sum(r.artifacts for r in runs),
        counts=counts,
        found=sum(r.found for r in runs),
        objects_by_class=dict(sorted(by_class.items())),
        found_by_class=dict(sorted(found_by_class.items())),
        localization_errors=tuple(e for r in runs for e in r.localization_errors),
        nearest=min(near) if near else None,
        farthest=max(far) if far else None,
        farthest_correct=max(far_correct) if far_correct else None,
        seen_objects=None if any(s is None for s in seen) else sum(s or 0 for s in seen),
        metric=runs[0].metric,
        runs=sum(r.runs for r in runs),
        far_objects=sum(r.far_objects or 0 for r in runs) if far_recorded else None,
        far_found=sum(r.far_found or 0 for r in runs) if far_recorded else None,
        moving_objects=sum(r.moving_objects for r in runs),
        moving_artifacts=sum(r.moving_artifacts for r in runs),
    )
