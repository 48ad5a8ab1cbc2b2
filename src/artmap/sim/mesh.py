"""Triangle meshes as plain numpy arrays, and the primitives the world is built from.

The simulator needs only a handful of shapes (boxes, cylinders, cones, ellipsoids) and a ray
caster; building them here keeps the meshes independent of any ray-casting library. Each
builder reproduces the vertex layout of Open3D's ``TriangleMesh.create_*`` with the same
arguments, vertex for vertex, so worlds ray-cast by either backend give the same hits
(checked in ``benchmarks/bench_raycast.py``, which compares the two).
"""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from artmap.core.types import FloatArray

IndexArray = npt.NDArray[np.int32]


@dataclass(frozen=True)
class TriMesh:
    """A triangle mesh.

    Attributes:
        vertices: (V, 3) float64 vertex positions [m].
        triangles: (T, 3) int32 vertex indices of each triangle.
    """

    vertices: FloatArray
    triangles: IndexArray

    def transformed(self, R: FloatArray, t: Iterable[float]) -> TriMesh:
        """The mesh with every vertex moved to ``R v + t`` (R (3, 3), t (3,))."""
        return TriMesh(self.vertices @ np.asarray(R).T + np.asarray(t, dtype=float), self.triangles)

    def scaled(self, scale: Iterable[float]) -> TriMesh:
        """The mesh with every vertex scaled per axis by ``scale`` (3,)."""
        return TriMesh(self.vertices * np.asarray(scale, dtype=float), self.triangles)

    def translated(self, t: Iterable[float]) -> TriMesh:
        return TriMesh(self.vertices + np.asarray(t, dtype=float), self.triangles)

    def triangle_vertices(self) -> npt.NDArray[np.float32]:
        """(T, 3, 3) float32 corner positions of every triangle (the ray casters' input)."""
        return np.ascontiguousarray(self.vertices[self.triangles], dtype=np.float32)


def concatenate(meshes: Iterable[TriMesh]) -> TriMesh:
    """One mesh holding all the given meshes (indices offset accordingly)."""
    verts: list[FloatArray] = []
    tris: list[IndexArray] = []
    offset = 0
    for m in meshes:
        verts.append(m.vertices)
        tris.append(m.triangles + offset)
        offset += len(m.vertices)
    if not verts:
        return TriMesh(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int32))
    return TriMesh(np.concatenate(verts), np.concatenate(tris).astype(np.int32))


def _ring(n: int, radius: float, z: float) -> FloatArray:
    """n points on a circle of ``radius`` at height z, starting on +x, counter-clockwise."""
    phi = 2.0 * np.pi * np.arange(n) / n
    return np.column_stack([radius * np.cos(phi), radius * np.sin(phi), np.full(n, z)])


def _cap_and_side(n: int, top: int, bottom: int, ring_top: int, ring_bottom: int) -> IndexArray:
    """Triangles of a fan at each end plus the side quads between two rings of n vertices."""
    j = np.arange(n)
    k = (j + 1) % n
    top_fan = np.column_stack([np.full(n, top), ring_top + j, ring_top + k])
    bottom_fan = np.column_stack([np.full(n, bottom), ring_bottom + k, ring_bottom + j])
    fans = np.stack([top_fan, bottom_fan], axis=1).reshape(-1, 3)  # interleaved, as Open3D
    side_a = np.column_stack([ring_bottom + j, ring_top + k, ring_top + j])
    side_b = np.column_stack([ring_bottom + j, ring_bottom + k, ring_top + k])
    side = np.stack([side_a, side_b], axis=1).reshape(-1, 3)
    return np.concatenate([fans, side]).astype(np.int32)


def box(size: Iterable[float]) -> TriMesh:
    """An axis-aligned box from the origin to ``size`` = (lx, ly, lz) [m] (Open3D's create_box)."""
    lx, ly, lz = (float(s) for s in size)
    v = np.array(
        [
            [0, 0, 0],
            [lx, 0, 0],
            [0, 0, lz],
            [lx, 0, lz],
            [0, ly, 0],
            [lx, ly, 0],
            [0, ly, lz],
            [lx, ly, lz],
        ],
        dtype=float,
    )
    t = np.array(
        [
            [4, 7, 5],
            [4, 6, 7],
            [0, 2, 4],
            [2, 6, 4],
            [0, 1, 2],
            [1, 3, 2],
            [1, 5, 7],
            [1, 7, 3],
            [2, 3, 7],
            [2, 7, 6],
            [0, 4, 1],
            [1, 4, 5],
        ],
        dtype=np.int32,
    )
    return TriMesh(v, t)


def cylinder(radius: float, height: float, resolution: int = 24) -> TriMesh:
    """A closed cylinder along z, centred on the origin (Open3D's create_cylinder, split=1)."""
    h = 0.5 * height
    v = np.concatenate(
        [
            [[0.0, 0.0, h], [0.0, 0.0, -h]],
            _ring(resolution, radius, h),
            _ring(resolution, radius, -h),
        ]
    )
    return TriMesh(v, _cap_and_side(resolution, 0, 1, 2, 2 + resolution))


def cone(radius: float, height: float, resolution: int = 24) -> TriMesh:
    """A closed cone along z, base disc at z = 0, apex at z = height (Open3D's create_cone)."""
    v = np.concatenate([[[0.0, 0.0, 0.0], [0.0, 0.0, height]], _ring(resolution, radius, 0.0)])
    j = np.arange(resolution)
    k = (j + 1) % resolution
    base = np.column_stack([np.zeros(resolution, int), 2 + k, 2 + j])
    side = np.column_stack([np.ones(resolution, int), 2 + j, 2 + k])
    return TriMesh(v, np.stack([base, side], axis=1).reshape(-1, 3).astype(np.int32))


def sphere(resolution: int = 12) -> TriMesh:
    """A unit UV sphere: poles, ``resolution - 1`` rings of ``2 resolution`` vertices
    (Open3D's create_sphere(1.0, resolution))."""
    n = 2 * resolution
    rings = [
        _ring(n, math.sin(math.pi * i / resolution), math.cos(math.pi * i / resolution))
        for i in range(1, resolution)
    ]
    v = np.concatenate([[[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]], *rings])
    j = np.arange(n)
    k = (j + 1) % n
    last = 2 + (resolution - 2) * n
    top = np.column_stack([np.zeros(n, int), 2 + j, 2 + k])
    bottom = np.column_stack([np.ones(n, int), last + k, last + j])
    tris = [np.stack([top, bottom], axis=1).reshape(-1, 3)]
    for i in range(resolution - 2):
        a, b = 2 + i * n, 2 + (i + 1) * n
        qa = np.column_stack([b + j, a + k, a + j])
        qb = np.column_stack([b + j, b + k, a + k])
        tris.append(np.stack([qa, qb], axis=1).reshape(-1, 3))
    return TriMesh(v, np.concatenate(tris).astype(np.int32))


#: the mesh file formats a world's own class may use (read with ``trimesh``)
MESH_SUFFIXES = (".obj", ".ply", ".stl")


def load_mesh_file(path: Path) -> TriMesh:
    """The triangles of an OBJ / PLY / STL file [m, the file's own frame], all its parts
    in one mesh. ``trimesh`` (the ``mesh`` extra) is imported only here.

    Raises:
        SimulationError: a missing or unreadable file, another format, no triangles;
        DependencyError: ``trimesh`` is not installed.
    """
    from artmap.errors import require
    from artmap.sim.errors import SimulationError

    if path.suffix.lower() not in MESH_SUFFIXES:
        raise SimulationError(
            f"{path}: not a mesh file this reads (use {', '.join(MESH_SUFFIXES)})"
        )
    if not path.is_file():
        raise SimulationError(f"{path}: no such mesh file")
    trimesh: Any = require("trimesh", "mesh")
    try:
        loaded = trimesh.load(str(path), force="mesh", process=False)
    except Exception as exc:  # trimesh raises many kinds for a bad file
        raise SimulationError(f"{path}: cannot read the mesh: {exc}") from None
    v = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))), dtype=np.float64)
    f = np.asarray(getattr(loaded, "faces", np.zeros((0, 3))), dtype=np.int64)
    if len(f) == 0 or not np.isfinite(v).all():
        raise SimulationError(f"{path}: the mesh has no triangles (or non-finite vertices)")
    return TriMesh(v.reshape(-1, 3), f.reshape(-1, 3).astype(np.int32))
