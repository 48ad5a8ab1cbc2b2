"""Object shapes built from a few primitives, and their real radii for evaluation.

Every class has a template at its default size (length x width x height along
the object's x, y, z; origin at the centre of the footprint on the floor). An
object of another size is the template scaled per axis. The meshes are plain
triangle meshes as numpy arrays (:mod:`artmap.sim.mesh`).

Besides the built-in classes (:data:`TEMPLATES`) a world may declare its own
(:func:`user_template`: a box or a cylinder of a size, or a mesh file), and its obstacles
may be open (:func:`obstacle_mesh`: racking and tables, uprights and planks).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Literal

import numpy as np

from artmap.core.types import FloatArray
from artmap.sim import mesh
from artmap.sim.mesh import TriMesh

if TYPE_CHECKING:
    from artmap.sim.world_spec import Obstacle

# (kind, centre xyz, dims): box dims = (lx, ly, lz); cylinder = (radius, height);
# ellipsoid = semi-axes (a, b, c); cone = (radius, height), base at centre z.
Primitive = tuple[str, tuple[float, float, float], tuple[float, ...]]


@dataclass(frozen=True)
class ShapeTemplate:
    """A class's shape at its default size.

    Attributes:
        size: default (length, width, height) [m].
        round: the footprint is a disc (radius = length / 2) rather than a rectangle
            (radius = half the footprint diagonal).
        primitives: the parts, in the object frame at the default size.
    """

    size: tuple[float, float, float]
    round: bool
    primitives: tuple[Primitive, ...]
    #: a mesh file's triangles at the default size (instead of ``primitives``)
    mesh: TriMesh | None = field(default=None, compare=False, repr=False)
    #: the material of its objects without one (None: :func:`artmap.sim.materials.class_material`)
    material: str | None = None


def _person() -> ShapeTemplate:
    parts: list[Primitive] = [
        ("cylinder", (0.0, -0.1, 0.43), (0.075, 0.86)),  # legs
        ("cylinder", (0.0, 0.1, 0.43), (0.075, 0.86)),
        ("box", (0.0, 0.0, 1.16), (0.26, 0.42, 0.62)),  # torso
        ("cylinder", (0.0, -0.25, 1.14), (0.045, 0.58)),  # arms
        ("cylinder", (0.0, 0.25, 1.14), (0.045, 0.58)),
        ("cylinder", (0.0, 0.0, 1.5), (0.05, 0.08)),  # neck
        ("ellipsoid", (0.0, 0.0, 1.63), (0.1, 0.09, 0.12)),  # head, top at 1.75
    ]
    return ShapeTemplate((0.3, 0.59, 1.75), False, tuple(parts))


def _couch() -> ShapeTemplate:
    parts: list[Primitive] = [
        ("box", (0.05, 0.0, 0.22), (0.8, 1.7, 0.44)),  # seat block
        ("box", (-0.35, 0.0, 0.635), (0.2, 2.0, 0.43)),  # backrest
        ("box", (0.0, -0.9, 0.32), (0.9, 0.2, 0.64)),  # arms
        ("box", (0.0, 0.9, 0.32), (0.9, 0.2, 0.64)),
    ]
    return ShapeTemplate((0.9, 2.0, 0.85), False, tuple(parts))


def _vase() -> ShapeTemplate:
    parts: list[Primitive] = [
        ("cylinder", (0.0, 0.0, 0.15), (0.15, 0.3)),  # body
        ("cone", (0.0, 0.0, 0.3), (0.15, 0.16)),  # shoulder
        ("cylinder", (0.0, 0.0, 0.41), (0.065, 0.18)),  # neck, top at 0.5
    ]
    return ShapeTemplate((0.3, 0.3, 0.5), True, tuple(parts))


def _plant() -> ShapeTemplate:
    parts: list[Primitive] = [
        ("cylinder", (0.0, 0.0, 0.15), (0.17, 0.3)),  # pot
        ("cylinder", (0.0, 0.0, 0.4), (0.025, 0.2)),  # stem
        ("ellipsoid", (0.0, 0.0, 0.83), (0.25, 0.25, 0.37)),  # foliage, top at 1.2
    ]
    return ShapeTemplate((0.5, 0.5, 1.2), True, tuple(parts))


def _chair() -> ShapeTemplate:
    parts: list[Primitive] = [
        ("box", (0.0, 0.0, 0.45), (0.5, 0.5, 0.05)),  # seat
        ("box", (-0.225, 0.0, 0.7), (0.05, 0.5, 0.45)),  # back
    ]
    for x in (-0.22, 0.22):
        for y in (-0.22, 0.22):
            parts.append(("box", (x, y, 0.21), (0.04, 0.04, 0.42)))
    return ShapeTemplate((0.5, 0.5, 0.92), False, tuple(parts))


#: The object classes a world may use, with their shapes.
TEMPLATES: dict[str, ShapeTemplate] = {
    "person": _person(),
    "couch": _couch(),
    "vase": _vase(),
    "plant": _plant(),
    "chair": _chair(),
}


def known_classes() -> list[str]:
    """The classes with a shape, sorted."""
    return sorted(TEMPLATES)


def footprint_radius(
    class_name: str, size: tuple[float, float, float], template: ShapeTemplate | None = None
) -> float:
    """The object's real radius [m]: half the footprint diagonal, or the disc radius
    (``template``: a world's own class; default: the built-in class's)."""
    tpl = template or TEMPLATES[class_name]
    if tpl.round:
        return 0.5 * max(size[0], size[1])
    return 0.5 * math.hypot(size[0], size[1])


def _primitive_mesh(kind: str, centre: tuple[float, ...], dims: tuple[float, ...]) -> TriMesh:
    if kind == "box":
        return mesh.box(dims).translated(np.asarray(centre) - 0.5 * np.asarray(dims))
    if kind == "cylinder":
        return mesh.cylinder(dims[0], dims[1], resolution=24).translated(centre)
    if kind == "cone":
        return mesh.cone(dims[0], dims[1], resolution=24).translated(centre)
    if kind == "ellipsoid":
        return mesh.sphere(resolution=12).scaled(dims).translated(centre)
    raise ValueError(f"unknown primitive {kind!r}")  # pragma: no cover - templates are fixed


def _yaw_matrix(yaw: float) -> FloatArray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def object_mesh(
    class_name: str,
    size: tuple[float, float, float],
    position: tuple[float, float],
    yaw: float,
    base_z: float = 0.0,
    template: ShapeTemplate | None = None,
) -> TriMesh:
    """The triangle mesh of one object, in the map frame (its base at height ``base_z``;
    ``template``: a world's own class, default the built-in class's)."""
    tpl = template or TEMPLATES[class_name]
    parts = tpl.mesh or mesh.concatenate(_primitive_mesh(k, c, d) for k, c, d in tpl.primitives)
    scale = np.asarray(size) / np.asarray(tpl.size)
    return parts.scaled(scale).transformed(_yaw_matrix(yaw), (position[0], position[1], base_z))


def box_mesh(
    center: tuple[float, float, float], size: tuple[float, float, float], yaw: float
) -> TriMesh:
    """An oriented box (walls, floor, obstacles) centred on ``center`` [m], rotated by yaw."""
    return mesh.box(size).translated(-0.5 * np.asarray(size)).transformed(_yaw_matrix(yaw), center)


def user_template(
    size: tuple[float, float, float] | None,
    shape: Literal["box", "cylinder"] = "box",
    mesh_file: Path | None = None,
    round_: bool | None = None,
    material: str | None = None,
) -> ShapeTemplate:
    """A world's own class: a box or an upright cylinder (elliptic when ``size`` x != y) of
    ``size`` [m], or the triangles of ``mesh_file`` (OBJ / PLY / STL, read with ``trimesh``:
    moved so its footprint's centre is the origin and its lowest point on the floor, then
    scaled to ``size`` when given, else kept at its own extents [m]).

    ``round_``: the footprint is a disc for the evaluation's radius (default: a cylinder's).

    Raises:
        SimulationError: the mesh file cannot be read or holds no triangles;
        DependencyError: ``trimesh`` is not installed (the ``mesh`` extra).
    """
    if mesh_file is not None:
        m = mesh.load_mesh_file(mesh_file)
        lo, hi = m.vertices.min(axis=0), m.vertices.max(axis=0)
        m = m.translated((-0.5 * (lo[0] + hi[0]), -0.5 * (lo[1] + hi[1]), -lo[2]))
        ext = hi - lo
        if size is not None:
            m = m.scaled(np.asarray(size) / np.maximum(ext, 1e-9))
        dims = tuple(float(v) for v in (size or ext))
        return ShapeTemplate(
            (dims[0], dims[1], dims[2]), bool(round_), (), mesh=m, material=material
        )
    assert size is not None
    sx, sy, sz = size
    if shape == "cylinder":
        # a unit-radius cylinder scaled per axis to the footprint's half extents
        part: Primitive = ("cylinder", (0.0, 0.0, 0.5 * sz), (0.5 * sx, sz))
        return ShapeTemplate(size, True if round_ is None else round_, (part,), material=material)
    part = ("box", (0.0, 0.0, 0.5 * sz), (sx, sy, sz))
    return ShapeTemplate(size, bool(round_), (part,), material=material)


def obstacle_parts(o: Obstacle) -> list[tuple[tuple[float, float, float], tuple[float, ...]]]:
    """The boxes (centre, size) [m] an obstacle is made of, in its own frame (origin at its
    footprint's centre on the floor): a ``box`` is one; a ``rack`` four uprights of
    ``post`` x ``post`` from the floor to its height and a plank of thickness ``plank`` under
    each of its ``levels`` (the plank's top at the level); a ``table`` the same with one
    level, its top at its height, so the uprights are its legs."""
    sx, sy, sz = o.size
    if o.kind == "box":
        return [((0.0, 0.0, 0.5 * sz), (sx, sy, sz))]
    levels = o.shelf_levels()
    px, py = 0.5 * (sx - o.post), 0.5 * (sy - o.post)
    parts: list[tuple[tuple[float, float, float], tuple[float, ...]]] = [
        ((x, y, 0.5 * sz), (o.post, o.post, sz)) for x in (-px, px) for y in (-py, py)
    ]
    parts += [((0.0, 0.0, h - 0.5 * o.plank), (sx, sy, o.plank)) for h in levels]
    return parts


def obstacle_mesh(o: Obstacle) -> TriMesh:
    """The triangle mesh of an obstacle in the map frame (:func:`obstacle_parts`)."""
    x, y = o.position
    if o.kind == "box":  # the vertices of before open obstacles, unchanged
        return box_mesh((x, y, o.size[2] / 2), o.size, o.yaw)
    R = _yaw_matrix(o.yaw)
    return mesh.concatenate(
        mesh.box(d).translated(np.asarray(c) - 0.5 * np.asarray(d)).transformed(R, (x, y, 0.0))
        for c, d in obstacle_parts(o)
    )
