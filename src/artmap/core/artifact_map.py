"""The artifact map model: what a mapping run produces and the operator edits.

Pure data (and the rule for its text fields, :func:`text_problem`): reading and writing it as
YAML is :mod:`artmap.io.map_yaml`.
"""

from __future__ import annotations

import datetime as _dt
import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
from typing import Any

from artmap.core.types import Artifact
from artmap.errors import MapFormatError

#: the map file schema version written (``docs/map_format.md``); :data:`READ_VERSIONS` are read
SCHEMA_VERSION = 2
#: 1: no environment, no provenance (they load as unknown / empty); 2: both
READ_VERSIONS = (1, 2)

# C0 controls, DEL, C1 controls (NEL included), lone surrogates, line / paragraph separators
_BAD_TEXT = re.compile("[\x00-\x1f\x7f-\x9f\ud800-\udfff\u2028\u2029]")


def utc_stamp() -> str:
    """The current UTC time, ISO 8601 with a ``Z``, second resolution."""
    return _dt.datetime.now(_dt.UTC).replace(microsecond=0).isoformat().replace("+00:00", "Z")


def text_problem(text: str) -> str | None:
    """Why ``text`` cannot be a text field of a map (None when it can).

    Refused: control characters (C0, DEL, C1 including NEL U+0085), lone
    surrogates (not Unicode: UTF-8 cannot encode them) and the line / paragraph
    separators U+2028 / U+2029. YAML would silently turn the line breaks into
    spaces on the next load and refuse the surrogates.
    """
    bad = _BAD_TEXT.search(text)
    if bad is None:
        return None
    c = bad.group()
    kind = "a lone surrogate" if "\ud800" <= c <= "\udfff" else "a control character"
    return f"{kind} (U+{ord(c):04X}) at position {bad.start()} is not allowed"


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
class Environment:
    """The identity of the place a map belongs to.

    Attributes:
        name: the environment's name (``"lab"``; config ``identity.environment``).
        map_sha256: hex SHA-256 of the map_server occupancy map the run used (image bytes and
            geometry metadata, :func:`artmap.io.occupancy_map.occupancy_sha256`); "" when the
            run had none.
    """

    name: str
    map_sha256: str = ""

    @property
    def id(self) -> str:
        """``name`` or ``name@sha256:<first 12 hex digits>``: how messages name it."""
        return f"{self.name}@sha256:{self.map_sha256[:12]}" if self.map_sha256 else self.name

    def same_as(self, other: Environment) -> bool:
        """Same name, and the same occupancy map hash where both have one."""
        if self.name != other.name:
            return False
        return not (self.map_sha256 and other.map_sha256) or self.map_sha256 == other.map_sha256


@dataclass(frozen=True, slots=True, order=True)
class Provenance:
    """Who contributed to an artifact: ``observations`` of it came from ``robot``'s ``session``
    ("" / "": an unknown source, e.g. a schema-1 file merged with a newer one)."""

    robot: str
    session: str
    observations: int


def provenance_of(
    a: Artifact, provenance: Mapping[int, tuple[Provenance, ...]]
) -> tuple[Provenance, ...]:
    """``a``'s provenance in a map, or one unknown-source entry of all its observations."""
    return provenance.get(a.id) or (Provenance("", "", int(a.observations)),)


def combine_provenance(*parts: tuple[Provenance, ...]) -> tuple[Provenance, ...]:
    """Entries of one (robot, session) summed, sorted by (robot, session)."""
    total: dict[tuple[str, str], int] = {}
    for part in parts:
        for p in part:
            total[(p.robot, p.session)] = total.get((p.robot, p.session), 0) + p.observations
    return tuple(Provenance(r, s, n) for (r, s), n in sorted(total.items()))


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
        schema_version: the file schema version it was read from (written: always the newest).
        environment: where the map belongs (None: unknown, e.g. a schema-1 file).
        provenance: artifact id -> who contributed its observations (ids without an entry:
            unknown; entries of ids no longer in ``artifacts`` are kept, so an edit that
            restores a deleted artifact gets them back, and are not written).
    """

    artifacts: tuple[Artifact, ...]
    frame_id: str = "map"
    created: str = ""
    generator: str = "artmap"
    config: dict[str, Any] | None = None
    tombstones: tuple[Tombstone, ...] = field(default_factory=tuple)
    schema_version: int = SCHEMA_VERSION
    environment: Environment | None = None
    provenance: Mapping[int, tuple[Provenance, ...]] = field(default_factory=dict)

    @classmethod
    def create(
        cls,
        artifacts: list[Artifact] | tuple[Artifact, ...],
        *,
        frame_id: str = "map",
        config: dict[str, Any] | None = None,
        generator: str = "artmap",
        environment: Environment | None = None,
        source: tuple[str, str] | None = None,
    ) -> ArtifactMap:
        """A new map stamped with the current UTC time.

        ``source``: (robot, session) that produced every artifact: each artifact's provenance
        is that source with all its observations (None: unknown).
        """
        provenance = (
            {}
            if source is None
            else {a.id: (Provenance(source[0], source[1], int(a.observations)),) for a in artifacts}
        )
        return cls(
            artifacts=tuple(sorted(artifacts, key=lambda a: a.id)),
            frame_id=frame_id,
            created=utc_stamp(),
            generator=generator,
            config=config,
            environment=environment,
            provenance=provenance,
        )

    def stamped(self, environment: Environment | None, source: tuple[str, str]) -> ArtifactMap:
        """A copy in ``environment`` whose every artifact came from ``source`` (robot,
        session) with all its observations: a mapping run's own map."""
        robot, session = source
        provenance = {
            a.id: (Provenance(robot, session, int(a.observations)),) for a in self.artifacts
        }
        return replace(self, environment=environment, provenance=provenance)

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


@dataclass(frozen=True, slots=True)
class MergeReport:
    """What :func:`merge_maps` did, by artifact id of the update map."""

    fused: dict[int, int]  # update id -> base id it was fused into
    added: dict[int, int]  # update id -> new id in the merged map
    suppressed: dict[int, int]  # update id -> id of the tombstone that suppressed it
    warnings: tuple[str, ...] = ()  # e.g. a map of unknown environment


def overlap_xy(p: Any, r: float, q: Any, s: float, factor: float) -> bool:
    """Whether two circles on the XY plane overlap: distance < ``factor * (r + s)``."""
    dx, dy = float(p[0]) - float(q[0]), float(p[1]) - float(q[1])
    return (dx * dx + dy * dy) ** 0.5 < factor * (r + s)


def merged_environment(
    maps: list[tuple[str, ArtifactMap]], *, force: bool = False
) -> tuple[Environment | None, list[str]]:
    """The environment of a merge of ``maps`` ((name for messages, map) pairs) and warnings.

    Known environments must be the same (:meth:`Environment.same_as`); a map of unknown
    environment (a schema-1 file, a run without ``identity.environment``) is merged with a
    warning. The result is the first known environment (with the occupancy hash of the
    first that has one), None when none is known.

    Raises:
        MapFormatError: two known environments differ (unless ``force``: then a warning).
    """
    known = [(name, m.environment) for name, m in maps if m.environment is not None]
    warnings = [
        f"{name}: environment unknown (schema-1 file or no identity.environment); merged as "
        "if it were the same place"
        for name, m in maps
        if m.environment is None
    ]
    if not known:
        return None, warnings
    first_name, first = known[0]
    for name, env in known[1:]:
        if not first.same_as(env):
            message = (
                f"maps of different environments: {first_name} is {first.id!r}, "
                f"{name} is {env.id!r}"
            )
            if not force:
                raise MapFormatError(f"cannot merge {message} (--force merges them anyway)")
            warnings.append(f"merging {message} (forced); the merged map is {first.id!r}")
    if not first.map_sha256:
        first = next((e for _, e in known if e.same_as(first) and e.map_sha256), first)
    return first, warnings


def merge_maps(
    base: ArtifactMap,
    update: ArtifactMap,
    *,
    distance_factor: float = 1.0,
    force: bool = False,
    names: tuple[str, str] = ("base", "update"),
) -> tuple[ArtifactMap, MergeReport]:
    """Merge a later mapping run (``update``) into an existing, operator-edited map (``base``).

    Same-class artifacts overlap when their XY distance is below ``distance_factor`` times
    the sum of their radii (the rule of the final merge, Section III-B). For each update
    artifact, in id order:

    * overlapping a same-class **tombstone** of ``base``: dropped (the operator deleted it;
      a later run must not bring it back);
    * overlapping a same-class artifact of ``base``: fused into the nearest one, position,
      radius, variance and view angle weighted by observation count; the base id is kept;
      provenance lists joined (:func:`combine_provenance`);
    * else: added with a new id above every id used in ``base`` (artifacts and tombstones).

    Base artifacts and tombstones are kept; the merged map keeps ``base``'s frame, config
    and creation time. Both maps must be in the same frame and of the same environment
    (:func:`merged_environment`; ``names`` name them in its messages).

    Raises:
        MapFormatError: (a ``ValueError``) when the frame ids or environments differ.
    """
    if base.frame_id != update.frame_id:
        raise MapFormatError(
            f"cannot merge maps in different frames: {base.frame_id!r} and {update.frame_id!r}"
        )
    environment, warnings = merged_environment([(names[0], base), (names[1], update)], force=force)
    merged = {a.id: a for a in base.artifacts}
    prov = dict(base.provenance)
    next_id = max([a.id for a in base.artifacts] + [t.id for t in base.tombstones] + [0]) + 1
    fused: dict[int, int] = {}
    added: dict[int, int] = {}
    suppressed: dict[int, int] = {}
    for a in sorted(update.artifacts, key=lambda x: x.id):
        tomb = next(
            (
                t
                for t in base.tombstones
                if t.class_name == a.class_name
                and overlap_xy(a.position, a.radius, t.position, t.radius, distance_factor)
            ),
            None,
        )
        if tomb is not None:
            suppressed[a.id] = tomb.id
            continue
        same = [
            b
            for b in merged.values()
            if b.class_name == a.class_name
            and overlap_xy(a.position, a.radius, b.position, b.radius, distance_factor)
        ]
        if not same:
            merged[next_id] = replace(a, id=next_id, stable=True)
            if a.id in update.provenance:
                prov[next_id] = update.provenance[a.id]
            added[a.id] = next_id
            next_id += 1
            continue
        b = min(same, key=lambda b: math.dist(b.position[:2], a.position[:2]))
        merged[b.id] = fuse_artifacts(b, a)
        if b.id in prov or a.id in update.provenance:
            prov[b.id] = combine_provenance(
                provenance_of(b, prov), provenance_of(a, update.provenance)
            )
        fused[a.id] = b.id
    out = replace(
        base.with_artifacts(list(merged.values())), environment=environment, provenance=prov
    )
    return out, MergeReport(fused, added, suppressed, tuple(warnings))


def fuse_artifacts(b: Artifact, a: Artifact) -> Artifact:
    """``a`` fused into ``b`` (``b``'s id): position, radius, variance and view angle weighted
    by observation count, counts summed, first / last seen the extremes."""
    from artmap.core.tracks import circular_mean_weighted

    wa, wb = a.observations, b.observations
    w = wa + wb
    counts = dict(b.sensor_counts)
    for k, v in a.sensor_counts.items():
        counts[k] = counts.get(k, 0) + v
    return replace(
        b,
        position=(wb * b.position + wa * a.position) / w,
        radius=(wb * b.radius + wa * a.radius) / w,
        variance=(wb * b.variance + wa * a.variance) / w,
        view_angle=circular_mean_weighted((b.view_angle, a.view_angle), (wb, wa)),
        observations=w,
        first_seen=min(a.first_seen, b.first_seen),
        last_seen=max(a.last_seen, b.last_seen),
        sensor_counts=counts,
    )
