"""The artifact map model: what a mapping run produces and the operator edits.

Pure data: reading and writing it as YAML is :mod:`artmap.io.map_yaml`.
"""

from __future__ import annotations

import datetime as _dt
from dataclasses import dataclass, field, replace
from typing import Any

from artmap.core.types import Artifact

SCHEMA_VERSION = 1


@dataclass(frozen=True, slots=True)
class Tombstone:
    """A deleted artifact, kept so a later run merged into the map does not bring it back.

    Attributes:
        id, class_name, position (3,) [m, map frame], radius [m]: the deleted artifact.
        deleted_at: ISO-8601 UTC time of the deletion; deleted_by: who deleted it.
        reason: free text.
    """

    id: int
    class_name: str
    position: tuple[float, float, float]
    radius: float
    deleted_at: str
    deleted_by: str = ""
    reason: str = ""


@dataclass(frozen=True, slots=True)
class ArtifactMap:
    """A saved artifact map.

    Attributes:
        artifacts: the stable artifacts, sorted by id.
        frame_id: the map frame the positions are in.
        created: ISO-8601 UTC creation time.
        generator: what produced it (``"artmap 0.1.0"``).
        config: the effective configuration that produced it (plain data), if known.
        tombstones: deleted artifacts.
        schema_version: the file schema version.
    """

    artifacts: tuple[Artifact, ...]
    frame_id: str = "map"
    created: str = ""
    generator: str = "artmap"
    config: dict[str, Any] | None = None
    tombstones: tuple[Tombstone, ...] = field(default_factory=tuple)
    schema_version: int = SCHEMA_VERSION

    @classmethod
    def create(
        cls,
        artifacts: list[Artifact] | tuple[Artifact, ...],
        *,
        frame_id: str = "map",
        config: dict[str, Any] | None = None,
        generator: str = "artmap",
    ) -> ArtifactMap:
        """A new map stamped with the current UTC time."""
        now = _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")
        return cls(
            artifacts=tuple(sorted(artifacts, key=lambda a: a.id)),
            frame_id=frame_id,
            created=now,
            generator=generator,
            config=config,
        )

    def get(self, artifact_id: int) -> Artifact | None:
        """The artifact with ``artifact_id``, or None."""
        return next((a for a in self.artifacts if a.id == artifact_id), None)

    def by_class(self) -> dict[str, int]:
        """Artifact count per class."""
        counts: dict[str, int] = {}
        for a in self.artifacts:
            counts[a.class_name] = counts.get(a.class_name, 0) + 1
        return dict(sorted(counts.items()))

    def with_artifacts(self, artifacts: list[Artifact] | tuple[Artifact, ...]) -> ArtifactMap:
        """A copy with other artifacts."""
        return replace(self, artifacts=tuple(sorted(artifacts, key=lambda a: a.id)))
