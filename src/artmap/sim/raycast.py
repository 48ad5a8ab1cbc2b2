"""Ray-casting backends behind one small protocol.

``embree`` (the default) is Intel Embree 4 through the ``embreex`` wheel, which bundles the
engine and its TBB runtime: ``pip install 'artmap[sim]'`` needs no system library.
``open3d`` is Open3D's ``RaycastingScene`` (also Embree inside); it is kept so that results
from before the switch can be reproduced and for ``benchmarks/bench_raycast.py``, which
compares both on the same triangles. Its wheel needs the system's ``libusb-1.0`` at import
time, which is why it is no longer the default.

A backend receives every geometry once as a :class:`~artmap.sim.mesh.TriMesh` and answers
rays with the hit parameter and the index of the geometry hit.
"""

from __future__ import annotations

import itertools
import os
from collections.abc import Callable, Sequence
from concurrent.futures import ThreadPoolExecutor
from typing import Any, Protocol

import numpy as np
import numpy.typing as npt

from artmap.core.types import FloatArray
from artmap.errors import require
from artmap.sim.errors import SimulationError
from artmap.sim.mesh import TriMesh

IntArray = npt.NDArray[np.int32]

#: Embree reports a miss as tfar = 1e37 (its initial value); anything above this is "no hit".
_MISS_T = 1e30


class RayCaster(Protocol):
    """Closest-hit ray casting over a fixed set of meshes."""

    def cast_rays(self, rays: npt.NDArray[np.float32]) -> tuple[FloatArray, IntArray]:
        """Cast (N, 6) float32 rays: origin xyz, direction xyz (need not be unit).

        Returns:
            (t, geometry): (N,) hit parameter (hit point = o + t d; inf: no hit) and (N,)
            index of the mesh hit, in the order given to the constructor (-1: no hit).
        """
        ...


class EmbreeCaster:
    """Embree 4 via ``embreex``.

    embreex traces rays one at a time in a loop that releases the GIL, so large batches are
    split across ``nthreads`` Python threads (0: all cores).
    """

    #: below this many rays per thread, threads cost more than they save
    MIN_CHUNK = 20_000

    def __init__(self, meshes: Sequence[TriMesh], nthreads: int = 0) -> None:
        require("embreex", "sim")
        from embreex import rtcore_scene
        from embreex.mesh_construction import TriangleMesh

        self._scene = rtcore_scene.EmbreeScene()
        # embreex numbers geometries in the order they are added (0, 1, ...)
        self._meshes = [TriangleMesh(self._scene, m.triangle_vertices()) for m in meshes]
        self.nthreads = nthreads if nthreads > 0 else (os.cpu_count() or 1)
        self._pool: ThreadPoolExecutor | None = None
        # the first run() commits the scene (builds the BVH); do it here, once, single-threaded
        self._run(np.zeros((1, 3), np.float32), np.ones((1, 3), np.float32))

    def _run(
        self, origins: npt.NDArray[np.float32], directions: npt.NDArray[np.float32]
    ) -> tuple[FloatArray, IntArray]:
        ans = self._scene.run(origins, directions, output=1)
        t = ans["tfar"].astype(np.float64)
        g = ans["geomID"].astype(np.int32)
        miss = (g < 0) | (t > _MISS_T)
        t[miss] = np.inf
        g[miss] = -1
        return t, g

    def cast_rays(self, rays: npt.NDArray[np.float32]) -> tuple[FloatArray, IntArray]:
        origins = np.ascontiguousarray(rays[:, :3], dtype=np.float32)
        directions = np.ascontiguousarray(rays[:, 3:], dtype=np.float32)
        n = len(rays)
        parts = min(self.nthreads, max(1, n // self.MIN_CHUNK))
        if parts <= 1:
            return self._run(origins, directions)
        if self._pool is None:
            self._pool = ThreadPoolExecutor(self.nthreads, thread_name_prefix="embree")
        bounds = np.linspace(0, n, parts + 1).astype(int)
        results = list(
            self._pool.map(
                lambda ab: self._run(origins[ab[0] : ab[1]], directions[ab[0] : ab[1]]),
                itertools.pairwise(bounds),
            )
        )
        return np.concatenate([r[0] for r in results]), np.concatenate([r[1] for r in results])


class Open3DCaster:
    """Open3D's ``RaycastingScene`` (needs ``open3d`` and, on Linux, the system's libusb)."""

    def __init__(self, meshes: Sequence[TriMesh], nthreads: int = 0) -> None:
        o3d: Any = require("open3d", "bench")
        self._o3d = o3d
        self.nthreads = nthreads
        self._scene = o3d.t.geometry.RaycastingScene()
        for m in meshes:
            self._scene.add_triangles(
                o3d.core.Tensor.from_numpy(np.ascontiguousarray(m.vertices, dtype=np.float32)),
                o3d.core.Tensor.from_numpy(np.ascontiguousarray(m.triangles, dtype=np.uint32)),
            )

    def cast_rays(self, rays: npt.NDArray[np.float32]) -> tuple[FloatArray, IntArray]:
        ans = self._scene.cast_rays(
            self._o3d.core.Tensor.from_numpy(np.ascontiguousarray(rays, dtype=np.float32)),
            nthreads=self.nthreads,
        )
        t = ans["t_hit"].numpy().astype(np.float64)
        g = ans["geometry_ids"].numpy().astype(np.int64)
        hit = np.isfinite(t)
        out = np.full(len(t), -1, dtype=np.int32)
        out[hit] = g[hit]
        return t, out


#: The ray-casting backends by name (``sim.raycaster`` in a profile / ``--raycaster``).
RAYCASTERS: dict[str, Callable[[Sequence[TriMesh], int], RayCaster]] = {
    "embree": EmbreeCaster,
    "open3d": Open3DCaster,
}


def build_raycaster(name: str, meshes: Sequence[TriMesh], nthreads: int = 0) -> RayCaster:
    """The backend registered as ``name``, built over ``meshes``."""
    try:
        factory = RAYCASTERS[name]
    except KeyError:
        raise SimulationError(
            f"unknown ray caster {name!r}; choose one of: {', '.join(sorted(RAYCASTERS))}"
        ) from None
    return factory(meshes, nthreads)
