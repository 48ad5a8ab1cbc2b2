"""Ground-truth files: the objects of a scene (class, centroid, real radius) and, optionally,
the walls and the robot path for pictures.

Schema (YAML, ``docs/evaluation.md``)::

    artmap_ground_truth: 1        # optional
    frame_id: map
    objects:
      - {id: 1, class: couch, position: [x, y, z], radius: 1.1,
         size: [0.9, 2.0, 0.85], yaw: 0.3,           # optional
         detections: 12, detected_range: [2.1, 9.8],  # optional, from the simulator
         detections_far: 4,                           # optional: detections at 15-25 m
         path: [[x, y], ...]}                         # optional: a moving object's walk
    walls: [{from: [x, y], to: [x, y], thickness: 0.1}]   # optional
    floor: {min: [x, y], max: [x, y]}                     # optional
    trajectory: [[x, y], ...]                             # optional

``artmap example`` output (id / class / position / radius) is a valid file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator

from artmap.errors import validated
from artmap.eval.errors import EvaluationError
from artmap.io.atomic import atomic_write_text

#: the band of camera-to-centroid distances [m] counted in ``detections_far`` (ends included)
FAR_RANGE: tuple[float, float] = (15.0, 25.0)


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", populate_by_name=True)


class _Obj(_Strict):
    id: int | None = Field(None, ge=0)
    class_: str = Field(alias="class", min_length=1)
    position: tuple[float, float, float]
    radius: float = Field(gt=0)
    size: tuple[float, float, float] | None = None
    yaw: float = 0.0
    detections: int | None = Field(None, ge=0)
    detected_range: tuple[float, float] | None = None
    detections_far: int | None = Field(None, ge=0)
    path: list[tuple[float, float]] | None = Field(None, min_length=2)

    @field_validator("position")
    @classmethod
    def _finite(cls, v: tuple[float, float, float]) -> tuple[float, float, float]:
        if not all(math.isfinite(x) for x in v):
            raise ValueError("must be finite")
        return v


class _Wall(_Strict):
    from_: tuple[float, float] = Field(alias="from")
    to: tuple[float, float]
    thickness: float = Field(0.1, ge=0)


class _Floor(_Strict):
    min: tuple[float, float]
    max: tuple[float, float]


class _File(_Strict):
    artmap_ground_truth: int | None = None
    frame_id: str = "map"
    world: str | None = None
    seed: int | None = None
    objects: list[_Obj]
    walls: list[_Wall] = Field(default_factory=list)
    obstacles: list[dict[str, Any]] = Field(default_factory=list)
    floor: _Floor | None = None
    trajectory: list[tuple[float, float]] = Field(default_factory=list)


@dataclass(frozen=True, slots=True)
class GroundTruthObject:
    """One real object: id, class, centroid (3,) [m], real radius [m] and extras.

    The simulator's extras: ``detections`` (frames where the detector reported the object),
    ``detected_range`` (min / max camera-to-centroid distance over those frames [m]) and
    ``detections_far`` (how many of those frames were at a distance within
    :data:`FAR_RANGE`, 15-25 m). None: not recorded (files from before, or not simulated).

    ``path``: a moving object's walk, the (x, y) corners of one cycle [m, map frame]
    (``position`` is where it starts); None: it stands still. The evaluation counts a moving
    object neither as found nor as missed, and an artifact within its radius of the path
    as neither correct nor false (:func:`artmap.eval.metrics.evaluate`).
    """

    id: int
    class_name: str
    position: tuple[float, float, float]
    radius: float
    size: tuple[float, float, float] | None = None
    yaw: float = 0.0
    detections: int | None = None
    detected_range: tuple[float, float] | None = None
    detections_far: int | None = None
    path: tuple[tuple[float, float], ...] | None = None

    @property
    def moving(self) -> bool:
        return self.path is not None


@dataclass(frozen=True)
class GroundTruth:
    """The objects of a scene, plus optional walls / floor / trajectory for pictures."""

    objects: tuple[GroundTruthObject, ...]
    frame_id: str = "map"
    world: str | None = None
    seed: int | None = None
    walls: tuple[tuple[tuple[float, float], tuple[float, float], float], ...] = ()
    obstacles: tuple[dict[str, Any], ...] = ()
    floor: tuple[tuple[float, float], tuple[float, float]] | None = None
    trajectory: np.ndarray = field(default_factory=lambda: np.empty((0, 2)))

    def to_dict(self) -> dict[str, Any]:
        objs = []
        for o in self.objects:
            d: dict[str, Any] = {
                "id": o.id,
                "class": o.class_name,
                "position": [round(float(x), 4) for x in o.position],
                "radius": round(float(o.radius), 4),
            }
            if o.size is not None:
                d["size"] = [round(float(x), 4) for x in o.size]
                d["yaw"] = round(float(o.yaw), 4)
            if o.detections is not None:
                d["detections"] = int(o.detections)
            if o.detected_range is not None:
                d["detected_range"] = [round(float(x), 3) for x in o.detected_range]
            if o.detections_far is not None:
                d["detections_far"] = int(o.detections_far)
            if o.path is not None:
                d["path"] = [[round(float(x), 4), round(float(y), 4)] for x, y in o.path]
            objs.append(d)
        out: dict[str, Any] = {"artmap_ground_truth": 1, "frame_id": self.frame_id}
        if self.world is not None:
            out["world"] = self.world
        if self.seed is not None:
            out["seed"] = self.seed
        out["objects"] = objs
        if self.walls:
            out["walls"] = [
                {"from": list(a), "to": list(b), "thickness": t} for a, b, t in self.walls
            ]
        if self.obstacles:
            out["obstacles"] = list(self.obstacles)
        if self.floor is not None:
            out["floor"] = {"min": list(self.floor[0]), "max": list(self.floor[1])}
        if len(self.trajectory):
            out["trajectory"] = [
                [round(float(x), 3), round(float(y), 3)] for x, y in self.trajectory
            ]
        return out


def ground_truth_from_dict(data: Any, source: str = "<data>") -> GroundTruth:
    """Validate plain data; raises :class:`EvaluationError` naming the bad field."""
    if not isinstance(data, dict):
        raise EvaluationError(f"{source}: the top level must be a mapping with 'objects'")
    f = validated(_File, data, EvaluationError, f"{source}: invalid ground truth: ")
    objects = tuple(
        GroundTruthObject(
            id=o.id if o.id is not None else i + 1,
            class_name=o.class_,
            position=o.position,
            radius=o.radius,
            size=o.size,
            yaw=o.yaw,
            detections=o.detections,
            detected_range=o.detected_range,
            detections_far=o.detections_far,
            path=None if o.path is None else tuple(o.path),
        )
        for i, o in enumerate(f.objects)
    )
    return GroundTruth(
        objects=objects,
        frame_id=f.frame_id,
        world=f.world,
        seed=f.seed,
        walls=tuple((w.from_, w.to, w.thickness) for w in f.walls),
        obstacles=tuple(f.obstacles),
        floor=None if f.floor is None else (f.floor.min, f.floor.max),
        trajectory=np.asarray(f.trajectory, dtype=np.float64).reshape(-1, 2),
    )


def load_ground_truth(path: str | Path) -> GroundTruth:
    """Read a ground-truth YAML file."""
    from artmap.io.yamlfile import read_yaml_file

    return ground_truth_from_dict(read_yaml_file(path, EvaluationError, "ground truth"), str(path))


def check_same_frame(
    map_frame: str, gt: GroundTruth, *, map_source: str = "the map", gt_source: str = "it"
) -> None:
    """Refuse to compare positions given in two different frames.

    Raises:
        EvaluationError: naming both frames (``odom`` vs ``map`` would compare
            positions that differ by the odometry drift and the start pose).
    """
    if map_frame != gt.frame_id:
        raise EvaluationError(
            f"{map_source} is in frame {map_frame!r} but the ground truth {gt_source} is in "
            f"{gt.frame_id!r}: positions in different frames are not comparable (transform "
            "one into the other's frame, or pass --allow-frame-mismatch if they coincide)"
        )


def save_ground_truth(gt: GroundTruth, path: str | Path) -> Path:
    """Write a ground-truth file atomically."""
    text = "# artmap ground truth; schema: docs/evaluation.md\n" + yaml.safe_dump(
        gt.to_dict(), sort_keys=False, default_flow_style=None
    )
    return atomic_write_text(path, text)
