"""World files: the YAML description of a world (walls, objects, path) and its loading.

A world file (schema in ``docs/simulator.md``) gives the floor bounds, walls
(segments with thickness and height), static obstacles (background boxes, racking,
tables), the world's own object classes (a size or a mesh file), fixed objects (on the
floor, on an obstacle's level, or walking along a path), random object counts per class
(placed per seed on free floor, without overlaps and clear of the robot path), the
robot path (fixed waypoints or a random tour over a graph of named nodes) and the
sensor mounts.

:func:`load_world` validates a file (errors name the field and the reason): the
pydantic models here check each field, :func:`artmap.sim.layout.check_layout` the
layout across fields. :func:`artmap.sim.world.instantiate` turns a world and a seed
into a scene.

Limits (a building, not a city): coordinates within +-``MAX_COORD`` m, a floor of at
most ``MAX_FLOOR_SIDE`` m a side, at most ``MAX_ITEMS`` walls / obstacles / fixed objects
and ``MAX_RANDOM_OBJECTS`` random objects, every number finite. Beyond them a run
would allocate terabytes (the 5 cm grids over the floor) or place objects for hours.
"""

from __future__ import annotations

import importlib.resources
import itertools
import math
from collections.abc import Mapping
from contextvars import ContextVar
from pathlib import Path
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field, PrivateAttr, field_validator, model_validator

from artmap.errors import ArtmapError, validated
from artmap.io.yamlfile import parse_yaml_text, read_text_file
from artmap.sim.errors import WorldError
from artmap.sim.layout import check_layout
from artmap.sim.materials import check_material
from artmap.sim.motion import MotionMode, ObjectMotion
from artmap.sim.shapes import TEMPLATES, ShapeTemplate, known_classes, user_template

#: coordinates and sizes beyond this many metres are refused
MAX_COORD = 10_000.0
#: the floor's longest side [m]: the 5 cm coverage grid is then <= 4000 x 4000 cells
MAX_FLOOR_SIDE = 200.0
#: walls, obstacles and fixed objects (each list; their overlap checks are pairwise)
MAX_ITEMS = 1000
#: random objects in all (each is placed by rejection against all the others)
MAX_RANDOM_OBJECTS = 500

_Coord = Annotated[float, Field(ge=-MAX_COORD, le=MAX_COORD)]
Vec2 = tuple[_Coord, _Coord]
Vec3 = tuple[_Coord, _Coord, _Coord]


class _Model(BaseModel):
    model_config = ConfigDict(
        extra="forbid", frozen=True, populate_by_name=True, allow_inf_nan=False
    )


class Bounds(_Model):
    """An axis-aligned rectangle: ``min`` and ``max`` corners [m]."""

    min: Vec2
    max: Vec2

    @model_validator(mode="after")
    def _ordered(self) -> Bounds:
        if not (self.min[0] < self.max[0] and self.min[1] < self.max[1]):
            raise ValueError(f"min {list(self.min)} must be below max {list(self.max)}")
        return self

    def contains(self, x: float, y: float, margin: float = 0.0) -> bool:
        return (
            self.min[0] + margin <= x <= self.max[0] - margin
            and self.min[1] + margin <= y <= self.max[1] - margin
        )


class Wall(_Model):
    """A wall segment from ``start`` to ``end`` [m] with ``thickness`` and ``height`` [m]."""

    start: Vec2 = Field(alias="from")
    end: Vec2 = Field(alias="to")
    thickness: float = Field(0.1, gt=0.0, le=2.0)
    height: float = Field(2.5, gt=0.0, le=20.0)
    material: str | None = None

    _material = field_validator("material")(check_material)

    @model_validator(mode="after")
    def _not_degenerate(self) -> Wall:
        if math.dist(self.start, self.end) < 1e-6:
            raise ValueError("a wall needs two distinct end points")
        return self


def _positive_size(v: Vec3 | None) -> Vec3 | None:
    """Validator of a ``size``: every extent > 0 (None: the default size)."""
    if v is not None and min(v) <= 0:
        raise ValueError("every size must be > 0")
    return v


class Obstacle(_Model):
    """A static background obstacle (desk, shelf, pillar, racking, table): not an object
    to map.

    Attributes:
        kind: ``box`` (solid from the floor to its height), ``rack`` (four uprights and a
            plank under each of ``levels``, open between them) or ``table`` (a top at its
            height on four legs, open under it).
        levels: a rack's shelf heights [m], ascending, the top of each plank (each above
            ``plank``, the last at most its height); only for a rack.
        plank: the thickness of a rack's planks and a table's top [m].
        post: the side of the square uprights / legs at its corners [m].
        name: optional, unique; fixed objects stand on it with ``on: <name>`` (and a rack's
            ``level``).
    """

    position: Vec2
    size: Vec3
    yaw: float = 0.0
    material: str | None = None
    name: str | None = Field(None, min_length=1)
    kind: Literal["box", "rack", "table"] = "box"
    levels: list[float] | None = Field(None, min_length=1, max_length=100)
    plank: float = Field(0.03, gt=0.0, le=1.0)
    post: float = Field(0.05, gt=0.0, le=1.0)

    _material = field_validator("material")(check_material)

    _positive = field_validator("size")(_positive_size)

    @model_validator(mode="after")
    def _open_parts(self) -> Obstacle:
        if (self.levels is not None) != (self.kind == "rack"):
            raise ValueError("a rack needs 'levels' (its shelf heights) and only a rack has them")
        if self.kind != "box" and 2 * self.post >= min(self.size[:2]):
            raise ValueError(f"post {self.post:g} m: two posts do not fit in its size")
        h = self.shelf_levels()
        if self.kind == "table" and self.size[2] <= self.plank:
            raise ValueError(f"a table's height must be above its plank {self.plank:g} m")
        bad = [v for v in h if not self.plank < v <= self.size[2]]
        if bad or any(b - a <= self.plank for a, b in itertools.pairwise(h)):
            raise ValueError(
                f"levels {h}: each above plank {self.plank:g} m, at most the height "
                f"{self.size[2]:g} m, ascending more than a plank apart"
            )
        return self

    def shelf_levels(self) -> list[float]:
        """The heights [m] objects stand on, lowest first: a rack's levels, else its top."""
        return list(self.levels) if self.levels is not None else [self.size[2]]

    def gaps(self) -> list[tuple[float, float]]:
        """The open height bands [m] (bottom, top) between its planks, from the floor up
        (none for a box; the last, above the top plank, runs to infinity)."""
        if self.kind == "box":
            return []
        h = self.shelf_levels()
        return list(zip([0.0, *h], [v - self.plank for v in h] + [math.inf], strict=True))


#: the world's own classes while a world file is validated (:func:`world_from_dict`)
_USER_CLASSES: ContextVar[Mapping[str, ShapeTemplate] | None] = ContextVar(
    "user_classes", default=None
)


def _template(name: str) -> ShapeTemplate:
    """The shape of class ``name``: the world's own class, else the built-in one."""
    return (_USER_CLASSES.get() or {}).get(name) or TEMPLATES[name]


def _check_class(v: str) -> str:
    user = _USER_CLASSES.get() or {}
    if v not in TEMPLATES and v not in user:
        names = ", ".join(sorted({*known_classes(), *user}))
        raise ValueError(
            f"unknown class {v!r}; known classes: {names} (or declare it under 'classes')"
        )
    return v


class UserClass(_Model):
    """A class of the world's own (``classes.<name>``): a box or cylinder of ``size``, or
    the triangles of a ``mesh`` file (OBJ / PLY / STL; needs ``pip install 'artmap[mesh]'``;
    a relative path is from the world file's folder), scaled to ``size`` when given.

    ``round``: the evaluation's radius is a disc's (default: for a cylinder); ``material``:
    its objects' surface when they give none (default ``default``).
    """

    size: Vec3 | None = None
    shape: Literal["box", "cylinder"] = "box"
    mesh: str | None = Field(None, min_length=1)
    round: bool | None = None
    material: str | None = None

    _material = field_validator("material")(check_material)

    _positive = field_validator("size")(_positive_size)

    @model_validator(mode="after")
    def _shape_given(self) -> UserClass:
        if self.size is None and self.mesh is None:
            raise ValueError("give a 'size' [x, y, z] or a 'mesh' file")
        return self


class _Classes(_Model):
    """The ``classes`` section alone, validated before the rest (it names the classes)."""

    model_config = ConfigDict(extra="ignore")
    classes: dict[str, UserClass] = Field(default_factory=dict, max_length=MAX_ITEMS)

    @field_validator("classes")
    @classmethod
    def _new_names(cls, v: dict[str, UserClass]) -> dict[str, UserClass]:
        for name in v:
            if name in TEMPLATES or not name.strip():
                raise ValueError(f"{name!r}: a built-in class (or empty); pick another name")
        return v


class Motion(_Model):
    """A fixed object that walks (``moves``): from its ``position`` through ``through``
    [m] at ``speed`` [m/s], then back the same way (``back_and_forth``) or straight to its
    start (``loop``), for ever (:mod:`artmap.sim.motion`)."""

    through: list[Vec2] = Field(min_length=1, max_length=MAX_ITEMS)
    speed: float = Field(1.0, gt=0.0, le=5.0)
    mode: MotionMode = "back_and_forth"


class FixedObject(_Model):
    """An object at a fixed place. ``size`` defaults to the class's (x, y, z extents) [m].

    ``on``: the name of the obstacle it stands on (its base at the obstacle's top, or a
    rack's ``level``: 0 the lowest, default the top one; its footprint must lie on it and
    it must fit under the level above); ``z``: its base height [m] instead (default: the
    floor, 0). At most one of them. ``moves``: it walks along a path (on the floor).
    """

    class_name: str = Field(alias="class")
    position: Vec2
    yaw: float = 0.0
    size: Vec3 | None = None
    material: str | None = None
    on: str | None = Field(None, min_length=1)
    level: int | None = Field(None, ge=0)
    z: float | None = Field(None, ge=0.0, le=100.0)
    moves: Motion | None = None

    _class = field_validator("class_name")(_check_class)
    _material = field_validator("material")(check_material)

    _positive = field_validator("size")(_positive_size)

    @model_validator(mode="after")
    def _one_base(self) -> FixedObject:
        if self.on is not None and self.z is not None:
            raise ValueError("give at most one of 'on' (an obstacle's name) or 'z'")
        if self.level is not None and self.on is None:
            raise ValueError("'level' needs 'on' (the rack's name)")
        if self.moves is not None and (self.on is not None or self.z is not None):
            raise ValueError("a moving object walks on the floor: no 'on' or 'z'")
        return self

    def motion(self) -> ObjectMotion | None:
        """Its walk (None: it stands still)."""
        if self.moves is None:
            return None
        pts = (self.position, *self.moves.through)
        return ObjectMotion(tuple((p[0], p[1]) for p in pts), self.moves.speed, self.moves.mode)


class RandomObjects(_Model):
    """Objects placed at random per seed on free floor.

    Attributes:
        counts: objects per class.
        regions: rectangles to place them in (default: the whole floor).
        class_regions: per class, rectangles its objects are placed in instead, each
            object's whole footprint inside one of them (default: none, ``regions``).
        clearance: minimum gap between an object and walls / obstacles / other objects [m].
        path_clearance: minimum gap between an object and the robot path [m].
        size_jitter: each size is scaled by a factor in [1 - j, 1 + j].
        max_tries: placement attempts per object before giving up.
    """

    counts: dict[str, int] = Field(default_factory=dict)
    regions: list[Bounds] | None = Field(None, max_length=MAX_ITEMS)
    class_regions: dict[str, list[Bounds]] = Field(default_factory=dict)
    clearance: float = Field(0.2, ge=0.0, le=10.0)
    path_clearance: float = Field(0.6, ge=0.0, le=10.0)
    size_jitter: float = Field(0.1, ge=0.0, lt=0.5)
    max_tries: int = Field(2000, ge=1, le=100_000)

    @field_validator("counts")
    @classmethod
    def _known(cls, v: dict[str, int]) -> dict[str, int]:
        for name, n in v.items():
            _check_class(name)
            if n < 0:
                raise ValueError(f"{name}: count must be >= 0, got {n}")
        if sum(v.values()) > MAX_RANDOM_OBJECTS:
            raise ValueError(
                f"at most {MAX_RANDOM_OBJECTS} random objects in all, got {sum(v.values())}"
            )
        return v

    @model_validator(mode="after")
    def _class_regions_fit(self) -> RandomObjects:
        for cls, regions in self.class_regions.items():
            msg = _regions_misfit(cls, regions, self.counts.get(cls), self)
            if msg:
                raise ValueError(f"class_regions.{cls}: {msg}")
        return self


def _regions_misfit(
    cls: str, regions: list[Bounds], n: int | None, ro: RandomObjects
) -> str | None:
    """Why ``n`` objects of ``cls`` cannot fit in ``regions`` (None: they may)."""
    _check_class(cls)
    if n is None:
        return f"{cls!r} has no count in 'counts'"
    if not regions:
        return "give at least one rectangle"
    sx, sy, _ = _template(cls).size
    f = 1.0 - ro.size_jitter  # the smallest an object is drawn
    short, long_ = sorted((sx * f, sy * f))
    fits = [
        r for r in regions
        if min(r.max[0] - r.min[0], r.max[1] - r.min[1]) >= short
        and max(r.max[0] - r.min[0], r.max[1] - r.min[1]) >= long_
    ]  # fmt: skip
    if not fits:
        return (
            f"no rectangle holds one {cls} ({short:.2f} x {long_:.2f} m at its smallest); "
            "make a region larger"
        )
    area = sum((r.max[0] - r.min[0]) * (r.max[1] - r.min[1]) for r in fits)
    need = n * (short + ro.clearance) * (long_ + ro.clearance)
    if need > area:
        return (
            f"{n} objects of {cls!r} need at least {need:.2f} m^2 with their clearance, "
            f"the regions that hold one have {area:.2f} m^2"
        )
    return None


class Tour(_Model):
    """A random tour per seed over a graph of named nodes.

    The robot starts at ``start`` (random node when omitted), then repeatedly
    goes to the nearest not-yet-visited node (graph distance, ties at random)
    among ``visits`` nodes drawn at random (all when omitted), along shortest
    graph paths; at nodes listed in ``scan`` it turns a full circle.

    ``every_edge``: drive every corridor instead: repeatedly go to the nearest edge not yet
    driven (shortest graph path to its nearer end, ties at random) and drive it, until
    every edge has been driven (off by default: the seeds' tours stay as they were).
    """

    nodes: dict[str, Vec2] = Field(max_length=MAX_ITEMS)
    edges: list[tuple[str, str]] = Field(max_length=10 * MAX_ITEMS)
    start: str | None = None
    visits: int | None = Field(None, ge=1, le=MAX_ITEMS)
    scan: list[str] = Field(default_factory=list)
    every_edge: bool = False

    @model_validator(mode="after")
    def _refs(self) -> Tour:
        if not self.nodes:
            raise ValueError("nodes: the tour has no nodes")
        for i, (a, b) in enumerate(self.edges):
            for n in (a, b):
                if n not in self.nodes:
                    raise ValueError(f"edges[{i}]: unknown node {n!r}")
        for n in [*self.scan, *([self.start] if self.start else [])]:
            if n not in self.nodes:
                raise ValueError(f"unknown node {n!r} in start/scan")
        if self.every_edge and (self.visits is not None or not self.edges):
            raise ValueError("every_edge drives every edge: give edges, and no 'visits'")
        return self


class Coverage(_Model):
    """Detours towards objects the route barely sees (:mod:`artmap.sim.coverage`).

    Attributes:
        enabled: plan the detours (off: the route as drawn).
        min_views: an object viewed from fewer route samples than this gets a detour.
        view_range: a sample views an object within this distance [m].
        fov_deg: ... and within this field of view around the heading [deg].
        step: route sampling step [m].
        stop_distance: the detour stops this far from the object's centre (at least its
            radius + robot_radius + 0.3 m) [m].
        robot_radius: clearance the detour keeps from walls, obstacles and objects [m].
        min_approach: a shorter drive towards the object ends with a full turn [m].
        max_detours: at most this many detours per run.
    """

    enabled: bool = False
    min_views: int = Field(15, ge=1, le=100_000)
    view_range: float = Field(6.0, gt=0.0, le=100.0)
    fov_deg: float = Field(80.0, gt=0.0, le=360.0)
    step: float = Field(0.15, ge=0.01, le=10.0)
    stop_distance: float = Field(1.5, gt=0.0, le=100.0)
    robot_radius: float = Field(0.35, ge=0.0, le=5.0)
    min_approach: float = Field(2.0, ge=0.0, le=100.0)
    max_detours: int = Field(30, ge=0, le=MAX_ITEMS)


class PathSpec(_Model):
    """The robot path: ``waypoints`` (fixed) or ``tour`` (random per seed).

    Attributes:
        speed: forward speed [m/s]; turn_rate: in-place turning speed [rad/s].
        scan_at_start: turn a full circle at the first waypoint.
        coverage: detours towards objects the route barely sees (off by default).
    """

    waypoints: list[Vec2] | None = Field(None, max_length=100 * MAX_ITEMS)
    tour: Tour | None = None
    speed: float = Field(0.5, gt=0.0, le=5.0)
    turn_rate: float = Field(0.8, gt=0.0, le=10.0)
    scan_at_start: bool = False
    coverage: Coverage = Field(default_factory=Coverage)

    @model_validator(mode="after")
    def _one(self) -> PathSpec:
        if (self.waypoints is None) == (self.tour is None):
            raise ValueError("give exactly one of 'waypoints' or 'tour'")
        if self.waypoints is not None and len(self.waypoints) < 2:
            raise ValueError(
                f"waypoints: the path is empty; need at least 2 waypoints, got {len(self.waypoints)}"
            )
        return self


class Mount(_Model):
    """A sensor mount on the robot base: position [m] and roll/pitch/yaw [deg] (x forward, z up)."""

    xyz: Vec3
    rpy_deg: Vec3 = (0.0, 0.0, 0.0)


class RigSpec(_Model):
    """Where the camera and the lidar sit on the robot base."""

    camera: Mount = Mount(xyz=(0.25, 0.0, 0.45))
    lidar: Mount = Mount(xyz=(0.05, 0.0, 0.62))


class WorldSpec(_Model):
    """A world file. See ``docs/simulator.md`` for the schema."""

    name: str = Field(min_length=1)
    floor: Bounds
    classes: dict[str, UserClass] = Field(default_factory=dict, max_length=MAX_ITEMS)
    walls: list[Wall] = Field(default_factory=list, max_length=MAX_ITEMS)
    obstacles: list[Obstacle] = Field(default_factory=list, max_length=MAX_ITEMS)
    objects: list[FixedObject] = Field(default_factory=list, max_length=MAX_ITEMS)
    random_objects: RandomObjects = Field(default_factory=RandomObjects)
    path: PathSpec
    rig: RigSpec = Field(default_factory=RigSpec)
    #: the shapes of ``classes`` (set by :func:`world_from_dict`, which reads the meshes)
    _templates: dict[str, ShapeTemplate] = PrivateAttr(default_factory=dict)

    def template(self, class_name: str) -> ShapeTemplate:
        """The shape of a class: the world's own (``classes``), else the built-in one."""
        return self._templates.get(class_name) or TEMPLATES[class_name]

    def base_height(self, obj: FixedObject) -> float:
        """The height of a fixed object's base [m]: its obstacle's top or rack level
        (``on`` / ``level``), its ``z``, or the floor (0)."""
        if obj.on is not None:
            support = next(o for o in self.obstacles if o.name == obj.on)
            levels = support.shelf_levels()
            return levels[-1 if obj.level is None else obj.level]
        return obj.z if obj.z is not None else 0.0

    @field_validator("floor")
    @classmethod
    def _floor_size(cls, v: Bounds) -> Bounds:
        sides = (v.max[0] - v.min[0], v.max[1] - v.min[1])
        if max(sides) > MAX_FLOOR_SIDE:
            raise ValueError(
                f"at most {MAX_FLOOR_SIDE:g} m a side, got {sides[0]:g} x {sides[1]:g} m"
            )
        return v


# ----------------------------------------------------------------------------- loading


def world_from_dict(
    data: Any, source: str = "<dict>", base_dir: str | Path | None = None
) -> WorldSpec:
    """Validate plain data into a :class:`WorldSpec`; raises :class:`WorldError`.

    ``base_dir``: the folder relative mesh files of ``classes`` are read from (default:
    the working directory; :func:`load_world` passes the world file's folder).
    """
    if not isinstance(data, dict):
        raise WorldError(f"invalid world {source}: the top level must be a mapping")
    prefix = f"invalid world {source}: "
    data = _on_keys(data)
    section = validated(_Classes, data, WorldError, prefix)
    templates = _user_templates(section.classes, Path(base_dir or "."), prefix)
    token = _USER_CLASSES.set(templates)
    try:
        spec = validated(WorldSpec, data, WorldError, prefix)
    finally:
        _USER_CLASSES.reset(token)
    spec._templates = templates
    check_layout(spec, source)
    return spec


def _on_keys(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with YAML 1.1's boolean key ``True`` of a fixed object renamed ``on``: PyYAML
    reads a bare ``on:`` key as ``True`` (like ``yes`` / ``no``), not as the string."""
    objects = data.get("objects")
    if not isinstance(objects, list) or not any(isinstance(o, dict) and True in o for o in objects):
        return data
    fixed = [
        {("on" if k is True else k): v for k, v in o.items()} if isinstance(o, dict) else o
        for o in objects
    ]
    return {**data, "objects": fixed}


def _user_templates(
    classes: dict[str, UserClass], base_dir: Path, prefix: str
) -> dict[str, ShapeTemplate]:
    """The shapes of the world's own classes (mesh files read here)."""
    out: dict[str, ShapeTemplate] = {}
    for name, c in classes.items():
        path = None if c.mesh is None else base_dir / Path(c.mesh).expanduser()
        try:
            out[name] = user_template(c.size, c.shape, path, c.round, c.material)
        except ArtmapError as exc:
            raise WorldError(f"{prefix}classes.{name}.mesh: {exc}") from None
    return out


def builtin_worlds() -> list[str]:
    """Names of the worlds shipped with artmap."""
    files = importlib.resources.files("artmap.sim").joinpath("worlds")
    return sorted(p.name[:-5] for p in files.iterdir() if p.name.endswith(".yaml"))


def load_world(name_or_path: str | Path) -> WorldSpec:
    """Load a world by built-in name (``office``, ``maze``) or from a YAML file path."""
    p = Path(name_or_path)
    if p.suffix in (".yaml", ".yml") or p.exists():
        text = read_text_file(p, WorldError, "world")
        source = str(p)
    else:
        res = importlib.resources.files("artmap.sim").joinpath("worlds", f"{name_or_path}.yaml")
        if not res.is_file():
            raise WorldError(
                f"world: unknown world {str(name_or_path)!r}; built-in worlds: "
                f"{', '.join(builtin_worlds())} (or give a path to a YAML file)"
            )
        text = res.read_text(encoding="utf-8")
        source = f"{name_or_path} (built-in)"
    base = p.parent if p.exists() else None
    return world_from_dict(parse_yaml_text(text, WorldError, f"world {source}"), source, base)
