"""The artifacts map as YAML: a documented, versioned schema (``docs/map_format.md``).

Saves are atomic (temp file + fsync + rename); loading uses safe YAML and
validates every field, rejecting a bad file with a message naming the field
(``artifacts[3].radius: ...``). Saving runs the same validation on the data it
is about to write, so a map that could not be loaded back is refused before
anything is written. Floats are written with Python's shortest round-trip repr,
so ``load_map(save_map(m)) == m`` exactly. The C (libyaml) loader and dumper are
used when PyYAML has them.
"""

from __future__ import annotations

from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, field_validator

from artmap.core.artifact_map import (
    READ_VERSIONS,
    SCHEMA_VERSION,
    ArtifactMap,
    Environment,
    Provenance,
    Tombstone,
    text_problem,
)
from artmap.core.types import Artifact, Sensor
from artmap.errors import MapFormatError, validated
from artmap.io.atomic import atomic_write_text
from artmap.io.map_text import dump_entries, parse_map_text
from artmap.io.yamlfile import SAFE_LOADER, parse_yaml_text, read_text_file, yaml_problem

_SENSORS = {s.value for s in Sensor}


def _clean(v: Any) -> Any:
    """A text field's value, checked before pydantic's type check (which refuses surrogates vaguely)."""
    problem = text_problem(v) if isinstance(v, str) else None
    if problem:
        raise ValueError(problem)
    return v


class _Strict(BaseModel):
    """Unknown keys are errors and floats must be finite (text fields: :func:`text_problem`)."""

    model_config = ConfigDict(extra="forbid", strict=False, allow_inf_nan=False)


class _ArtifactEntry(_Strict):
    id: int = Field(ge=0)
    class_: str = Field(alias="class", min_length=1)
    position: tuple[float, float, float]
    radius: float = Field(ge=0)
    view_angle: float
    variance: float = Field(ge=0)
    observations: int = Field(ge=1)
    first_seen: int
    last_seen: int
    sensors: dict[str, Annotated[int, Field(ge=0)]] = Field(default_factory=dict)
    #: schema 2: [source index, observations] pairs (indices into the file's ``sources``)
    provenance: list[tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]]] = Field(
        default_factory=list
    )

    @field_validator("class_", mode="before")
    @classmethod
    def _text(cls, v: Any) -> Any:
        return _clean(v)

    @field_validator("sensors")
    @classmethod
    def _known_sensors(cls, v: dict[str, int]) -> dict[str, int]:
        unknown = v.keys() - _SENSORS
        if unknown:
            raise ValueError(f"unknown sensor(s) {sorted(unknown)}; expected {sorted(_SENSORS)}")
        return v


class _TombstoneEntry(_Strict):
    id: int = Field(ge=0)
    class_: str = Field(alias="class", min_length=1)
    position: tuple[float, float, float]
    radius: float = Field(ge=0)
    deleted_at: str
    deleted_by: str = ""
    reason: str = ""

    @field_validator("class_", "deleted_at", "deleted_by", "reason", mode="before")
    @classmethod
    def _text(cls, v: Any) -> Any:
        return _clean(v)


class _EnvironmentEntry(_Strict):
    name: str = Field(min_length=1)
    map_sha256: str = Field("", pattern="^([0-9a-f]{64})?$")

    @field_validator("name", mode="before")
    @classmethod
    def _text(cls, v: Any) -> Any:
        return _clean(v)


class _SourceEntry(_Strict):
    robot: str
    session: str

    @field_validator("robot", "session", mode="before")
    @classmethod
    def _text(cls, v: Any) -> Any:
        return _clean(v)


class _MapFile(_Strict):
    artmap_map: Literal[1, 2] = Field(description="schema version")
    frame_id: str = Field(min_length=1)
    environment: _EnvironmentEntry | None = None
    created: str = ""
    generator: str = ""
    config: dict[str, Any] | None = None
    sources: list[_SourceEntry] = Field(default_factory=list)
    artifacts: list[_ArtifactEntry] = Field(default_factory=list)
    tombstones: list[_TombstoneEntry] = Field(default_factory=list)

    @field_validator("frame_id", "created", "generator", mode="before")
    @classmethod
    def _text(cls, v: Any) -> Any:
        return _clean(v)


# ---------------------------------------------------------------------------- to / from data


def map_to_dict(m: ArtifactMap) -> dict[str, Any]:
    """Plain data of a map in the file schema (Python floats / ints / str only).

    Provenance is written as a ``sources`` table (each distinct robot and session once) and
    per artifact ``provenance: [[source index, observations], ...]``; only for the
    artifacts in the map.
    """
    live = [m.provenance.get(a.id, ()) for a in m.artifacts]
    keys = sorted({(p.robot, p.session) for entries in live for p in entries})
    index = {k: i for i, k in enumerate(keys)}
    artifacts = [artifact_to_dict(a) for a in m.artifacts]
    for entry, entries in zip(artifacts, live, strict=True):
        if entries:
            entry["provenance"] = [[index[(p.robot, p.session)], p.observations] for p in entries]
    env = m.environment
    return {
        "artmap_map": SCHEMA_VERSION,
        "frame_id": m.frame_id,
        "environment": None if env is None else {"name": env.name, "map_sha256": env.map_sha256},
        "created": m.created,
        "generator": m.generator,
        "config": m.config,
        "sources": [{"robot": r, "session": s} for r, s in keys],
        "artifacts": artifacts,
        "tombstones": [tombstone_to_dict(t) for t in m.tombstones],
    }


def artifact_to_dict(a: Artifact) -> dict[str, Any]:
    """An artifact as plain data with the map file's field names (docs/map_format.md)."""
    return {
        "id": int(a.id),
        "class": a.class_name,
        "position": [float(x) for x in np.asarray(a.position).reshape(3)],
        "radius": float(a.radius),
        "view_angle": float(a.view_angle),
        "variance": float(a.variance),
        "observations": int(a.observations),
        "first_seen": int(a.first_seen),
        "last_seen": int(a.last_seen),
        "sensors": {str(k): int(v) for k, v in sorted(a.sensor_counts.items())},
    }


def tombstone_to_dict(t: Tombstone) -> dict[str, Any]:
    """A tombstone as plain data with the map file's field names."""
    return {
        "id": int(t.id),
        "class": t.class_name,
        "position": [float(x) for x in t.position],
        "radius": float(t.radius),
        "deleted_at": t.deleted_at,
        "deleted_by": t.deleted_by,
        "reason": t.reason,
    }


def map_from_dict(data: Any, source: str = "<data>") -> ArtifactMap:
    """Validate file-schema data into an :class:`ArtifactMap`; raises :class:`MapFormatError`."""
    f = _validated(data, source)
    positions = np.array([a.position for a in f.artifacts], dtype=np.float64).reshape(-1, 3)
    artifacts = tuple(
        Artifact(
            id=a.id,
            class_name=a.class_,
            position=positions[i],  # rows of one array: one allocation for the whole map
            radius=a.radius,
            view_angle=a.view_angle,
            variance=a.variance,
            observations=a.observations,
            first_seen=a.first_seen,
            last_seen=a.last_seen,
            stable=True,
            sensor_counts=dict(a.sensors),
        )
        for i, a in enumerate(f.artifacts)
    )
    tombstones = tuple(
        Tombstone(t.id, t.class_, t.position, t.radius, t.deleted_at, t.deleted_by, t.reason)
        for t in f.tombstones
    )
    sources = [(e.robot, e.session) for e in f.sources]
    provenance = {
        a.id: tuple(Provenance(*sources[i], n) for i, n in a.provenance)
        for a in f.artifacts
        if a.provenance
    }
    env = f.environment
    return ArtifactMap(
        artifacts=artifacts,
        frame_id=f.frame_id,
        created=f.created,
        generator=f.generator,
        config=f.config,
        tombstones=tombstones,
        schema_version=f.artmap_map,
        environment=None if env is None else Environment(env.name, env.map_sha256),
        provenance=provenance,
    )


def _validated(data: Any, source: str) -> _MapFile:
    """File-schema data checked field by field (the one validation of loads and saves)."""
    if not isinstance(data, dict):
        raise MapFormatError(
            f"{source}: the top level must be a mapping, got {type(data).__name__}"
        )
    version = data.get("artmap_map")
    if version is None:
        raise MapFormatError(
            f"{source}: missing 'artmap_map' (the schema version); not an artmap map file?"
        )
    if isinstance(version, bool) or version not in READ_VERSIONS:
        raise MapFormatError(
            f"{source}: artmap_map: unsupported schema version {version!r} (this artmap reads "
            f"{', '.join(map(str, READ_VERSIONS))})"
        )
    if version == 1:
        newer = [k for k in ("environment", "sources") if k in data]
        newer += [
            f"artifacts[{i}].provenance"
            for i, a in enumerate(data.get("artifacts") or [])
            if isinstance(a, dict) and "provenance" in a
        ][:1]
        if newer:
            raise MapFormatError(f"{source}: {newer[0]}: not in schema version 1 (artmap_map: 2)")
    f = validated(_MapFile, data, MapFormatError, f"{source}: ")
    ids = [a.id for a in f.artifacts]
    if len(ids) != len(set(ids)):
        dup = sorted({i for i in ids if ids.count(i) > 1})
        raise MapFormatError(f"{source}: artifacts: duplicate id(s) {dup}")
    for k, a in enumerate(f.artifacts):
        bad = next((i for i, _ in a.provenance if i >= len(f.sources)), None)
        if bad is not None:
            raise MapFormatError(
                f"{source}: artifacts[{k}].provenance: source {bad} is not in sources "
                f"({len(f.sources)} given)"
            )
    return f


# ---------------------------------------------------------------------------- files


_SafeDumper: type = getattr(yaml, "CSafeDumper", yaml.SafeDumper)


class _Dumper(_SafeDumper):  # type: ignore[misc, valid-type]
    """Safe dumper (C when available) that writes lists of scalars inline (``position: [1.0, 2.0, 0.5]``)."""


def _int_pair(x: Any) -> bool:
    return isinstance(x, list) and len(x) == 2 and all(type(v) is int for v in x)


def _represent_list(dumper: yaml.SafeDumper, data: list[Any]) -> yaml.Node:
    flow = (all(isinstance(x, (int, float, str)) for x in data) and len(data) <= 4) or (
        bool(data) and all(_int_pair(x) for x in data)  # provenance: [[0, 21], [1, 4]]
    )
    return dumper.represent_sequence("tag:yaml.org,2002:seq", data, flow_style=flow)


_Dumper.add_representer(list, _represent_list)

_HEADER = "# artmap artifacts map; schema: docs/map_format.md\n"


def _yaml(data: dict[str, Any]) -> str:
    return yaml.dump(data, Dumper=_Dumper, sort_keys=False, allow_unicode=True)


def _dump(data: dict[str, Any]) -> str:
    """The file text: PyYAML for the header, :mod:`artmap.io.map_text` for the entry lists."""
    lists = ("artifacts", "tombstones")
    parts = [_HEADER, _yaml({k: v for k, v in data.items() if k not in lists})]
    for key in lists:
        if key in data:
            text = dump_entries(key, data[key], _Dumper)
            if text is None:  # not the plain schema data: PyYAML writes it all
                return _HEADER + _yaml(data)
            parts.append(text)
    return "".join(parts)


def dumps_map(m: ArtifactMap, source: str = "map") -> str:
    """The YAML text of a map, validated as :func:`load_map` validates a file.

    Raises:
        MapFormatError: the text would not load back (``source`` names it in the message).
    """
    data = map_to_dict(m)
    _validated(data, source)
    return _dump(data)


def loads_map(text: str, source: str = "<string>") -> ArtifactMap:
    """Parse YAML text (safe loader) into a map; raises :class:`MapFormatError`."""
    data = parse_map_text(text, SAFE_LOADER)
    if data is None:
        try:
            data = yaml.load(text, Loader=SAFE_LOADER)
        except yaml.YAMLError as exc:
            raise MapFormatError(f"{source}: not valid YAML: {yaml_problem(exc)}") from None
    return map_from_dict(data, source)


def save_map(m: ArtifactMap, path: str | Path, *, backup: bool = False) -> Path:
    """Validate ``m`` as :func:`load_map` would, then write it atomically (temp file + fsync + rename).

    Raises:
        MapFormatError: the map would not load back (a non-finite value, a text
            field with a control character, ...): nothing is written and the
            previous file is kept.
    """
    return atomic_write_text(path, dumps_map(m, f"refusing to save {path}"), backup=backup)


def load_map(path: str | Path) -> ArtifactMap:
    """Read and validate a map file; raises :class:`MapFormatError` naming the bad field."""
    text = read_text_file(path, MapFormatError, "map")
    data = parse_map_text(text, SAFE_LOADER)
    if data is None:  # not the layout artmap writes (e.g. edited by hand): the YAML loader
        data = parse_yaml_text(text, MapFormatError, f"map {Path(path)}")
    return map_from_dict(data, str(path))
