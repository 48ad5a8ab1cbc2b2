"""Ray-cast sensors over triangle meshes (Embree): RGB-D camera and lidar.

:class:`Scene` holds the world's meshes in a ray caster (:mod:`artmap.sim.raycast`);
one cast gives the hit distance and the geometry id of every ray, which maps
to the instance id (0 background, >= 1 objects). :class:`Camera` renders
depth + instance ids (+ optional flat RGB) and applies the profile's depth
model (``legacy``: sigma = k z^2 noise; ``stereo``: :mod:`artmap.sim.stereo`);
:class:`Lidar` renders a scan with the object id of every return, optionally with
per-material reflectivity and beam divergence. Every geometry carries a material
(:mod:`artmap.sim.materials`), used only by the models that ask for it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt
from scipy import ndimage

from artmap.core.types import CameraIntrinsics, FloatArray
from artmap.sim import materials as mat
from artmap.sim.mesh import TriMesh
from artmap.sim.profile import CameraModel, LidarModel
from artmap.sim.raycast import RayCaster, build_raycaster
from artmap.sim.rects import wall_rect
from artmap.sim.shapes import box_mesh, object_mesh, obstacle_mesh
from artmap.sim.stereo import StereoDepth
from artmap.sim.world import SimObject, WorldInstance

IntArray = npt.NDArray[np.int32]

#: camera optical axes in the camera body frame (x forward, y left, z up)
R_BODY_OPTICAL = np.array([[0.0, 0.0, 1.0], [-1.0, 0.0, 0.0], [0.0, -1.0, 0.0]])


def rpy_matrix(roll: float, pitch: float, yaw: float) -> FloatArray:
    """R = Rz(yaw) Ry(pitch) Rx(roll) [rad]."""
    cr, sr = math.cos(roll), math.sin(roll)
    cp, sp = math.cos(pitch), math.sin(pitch)
    cy, sy = math.cos(yaw), math.sin(yaw)
    Rz = np.array([[cy, -sy, 0.0], [sy, cy, 0.0], [0.0, 0.0, 1.0]])
    Ry = np.array([[cp, 0.0, sp], [0.0, 1.0, 0.0], [-sp, 0.0, cp]])
    Rx = np.array([[1.0, 0.0, 0.0], [0.0, cr, -sr], [0.0, sr, cr]])
    return Rz @ Ry @ Rx


def make_transform(R: FloatArray, t: Any) -> FloatArray:
    T = np.eye(4)
    T[:3, :3] = R
    T[:3, 3] = t
    return T


class Scene:
    """The ray-casting scene of a world instance.

    Args:
        world: the instance (walls, obstacles, floor, objects).
        nthreads: ray-casting threads (0: all cores).
        raycaster: the backend (:data:`artmap.sim.raycast.RAYCASTERS`): ``embree`` (default,
            bundled with the ``embreex`` wheel) or ``open3d``.

    Moving objects are the last geometries; they are cast in a second, small scene that
    :meth:`set_time` rebuilds with them where they are at that time (at t = 0 at first).
    """

    def __init__(self, world: WorldInstance, nthreads: int = 0, raycaster: str = "embree") -> None:
        self.nthreads = nthreads
        meshes, ids = scene_meshes(world)
        self._instance_of_geometry = np.asarray(ids, dtype=np.int32)
        names = scene_materials(world)
        #: (geometries + 1, 3) albedo, texture, specular per geometry; the last row: no hit
        self.material_table = np.vstack([mat.material_table(names), np.zeros((1, 3))])
        self._moving = [o for o in world.objects if o.motion is not None]
        self._static = len(meshes) - len(self._moving)
        self._backend = raycaster
        self.caster: RayCaster = build_raycaster(raycaster, meshes[: self._static], nthreads)
        self._dynamic: RayCaster | None = None
        self.set_time(0.0)

    def set_time(self, t: float) -> None:
        """Put the moving objects where they are at time ``t`` [s] for the next casts."""
        if self._moving:
            meshes = [_mesh_of(o.at(t)) for o in self._moving]
            self._dynamic = build_raycaster(self._backend, meshes, 1)

    def cast(self, origins: FloatArray, directions: FloatArray) -> tuple[FloatArray, IntArray]:
        """Cast rays (N, 3) + (N, 3) [map frame]; directions need not be unit.

        Returns:
            (t, ids): (N,) hit parameter (hit point = o + t d; inf: no hit) and
            (N,) instance id (-1: no hit, 0: background, >= 1: object).
        """
        rays = np.empty((len(directions), 6), dtype=np.float32)
        rays[:, :3] = origins
        rays[:, 3:] = directions
        return self.cast_rays(rays)

    def cast_rays(self, rays: npt.NDArray[np.float32]) -> tuple[FloatArray, IntArray]:
        """Like :meth:`cast` for a prepared (N, 6) float32 array of origins and directions."""
        t, ids, _ = self.cast_rays_geometry(rays)
        return t, ids

    def cast_rays_geometry(
        self, rays: npt.NDArray[np.float32]
    ) -> tuple[FloatArray, IntArray, IntArray]:
        """Like :meth:`cast_rays`, also returning the geometry index of every hit (-1: none),
        a row of :attr:`material_table` (use ``material_table[g]``: -1 is the no-hit row)."""
        t, g = self.caster.cast_rays(rays)
        if self._dynamic is not None:
            t2, g2 = self._dynamic.cast_rays(rays)
            nearer = t2 < t
            t[nearer] = t2[nearer]
            g[nearer] = g2[nearer] + self._static
        hit = g >= 0
        ids = np.full(len(t), -1, dtype=np.int32)
        ids[hit] = self._instance_of_geometry[g[hit]]
        return t, ids, g


def scene_meshes(world: WorldInstance) -> tuple[list[TriMesh], list[int]]:
    """The meshes of a world instance [map frame] and the instance id of each (0: background)."""
    spec = world.spec
    f = spec.floor
    meshes = [
        box_mesh(
            (0.5 * (f.min[0] + f.max[0]), 0.5 * (f.min[1] + f.max[1]), -0.05),
            (f.max[0] - f.min[0], f.max[1] - f.min[1], 0.1),
            0.0,
        )
    ]
    ids = [0]
    for w in spec.walls:
        r = wall_rect(w)
        meshes.append(box_mesh((r.cx, r.cy, w.height / 2), (2 * r.hx, 2 * r.hy, w.height), r.yaw))
        ids.append(0)
    for o in spec.obstacles:
        meshes.append(obstacle_mesh(o))
        ids.append(0)
    for obj in _standing_first(world):
        meshes.append(_mesh_of(obj))
        ids.append(obj.id)
    return meshes, ids


def _mesh_of(obj: SimObject) -> TriMesh:
    return object_mesh(obj.class_name, obj.size, obj.position, obj.yaw, obj.base_z, obj.template)


def _standing_first(world: WorldInstance) -> list[SimObject]:
    """The objects, the moving ones last (at t = 0), so the scene can recast only them."""
    return [o for o in world.objects if o.motion is None] + [
        o for o in world.objects if o.motion is not None
    ]


def scene_materials(world: WorldInstance) -> list[str]:
    """The material of every mesh of :func:`scene_meshes`, in the same order."""
    spec = world.spec
    names = [mat.FLOOR_MATERIAL]
    names += [getattr(w, "material", None) or mat.WALL_MATERIAL for w in spec.walls]
    names += [getattr(o, "material", None) or mat.OBSTACLE_MATERIAL for o in spec.obstacles]
    names += [
        getattr(o, "material", None) or mat.class_material(o.class_name)
        for o in _standing_first(world)
    ]
    return names


# ----------------------------------------------------------------------------- camera


#: flat colours per class for the optional RGB image
PALETTE = {
    "background": (170, 170, 160),
    "floor": (120, 110, 100),
    "person": (220, 60, 60),
    "couch": (60, 90, 200),
    "vase": (230, 180, 40),
    "plant": (50, 170, 70),
    "chair": (150, 80, 170),
}


@dataclass
class CameraImage:
    """One rendered camera frame: noisy depth [m, 0 = none], true instance ids, optional RGB."""

    depth: npt.NDArray[np.float32]
    ids: IntArray
    true_depth: npt.NDArray[np.float32]
    rgb: npt.NDArray[np.uint8] | None = None


class Camera:
    """A pinhole RGB-D camera with the profile's depth noise model."""

    def __init__(self, model: CameraModel) -> None:
        self.model = model
        m = model
        self.intrinsics = CameraIntrinsics(
            m.fx, m.fy, (m.width - 1) / 2, (m.height - 1) / 2, m.width, m.height
        )
        K = self.intrinsics
        v, u = np.mgrid[0 : K.height, 0 : K.width].astype(np.float64)
        d = np.stack([(u - K.cx) / K.fx, (v - K.cy) / K.fy, np.ones_like(u)], axis=-1)
        self._dirs = d.reshape(-1, 3).astype(np.float32)  # z = 1: the hit parameter is the depth
        self._rays = np.empty((len(self._dirs), 6), dtype=np.float32)
        self._stereo = StereoDepth(m) if m.depth_model == "stereo" else None

    def render(
        self,
        scene: Scene,
        T_map_camera: FloatArray,
        rng: np.random.Generator,
        class_of: dict[int, str] | None = None,
    ) -> CameraImage:
        """Ray-cast depth and instance ids from the true camera pose, then add noise."""
        m = self.model
        H, W = self.intrinsics.height, self.intrinsics.width
        rays = self._rays
        rays[:, :3] = T_map_camera[:3, 3]
        np.matmul(self._dirs, T_map_camera[:3, :3].T.astype(np.float32), out=rays[:, 3:])
        if self._stereo is None:
            t, ids = scene.cast_rays(rays)
            true = np.where(np.isfinite(t), t, 0.0).reshape(H, W)
            ids = ids.reshape(H, W)
            depth = self._noisy(true, rng)
        else:
            t, ids, g = scene.cast_rays_geometry(rays)
            true = np.where(np.isfinite(t), t, 0.0).reshape(H, W)
            ids = ids.reshape(H, W)
            props = scene.material_table[g].reshape(H, W, 3)
            depth = self._stereo(true, rng, props[..., 0], props[..., 1], props[..., 2])
        rgb = None
        if m.rgb:
            rgb = flat_rgb(ids, true, class_of or {})
        return CameraImage(depth, ids, true.astype(np.float32), rgb)

    def _noisy(self, true: FloatArray, rng: np.random.Generator) -> npt.NDArray[np.float32]:
        m = self.model
        H, W = true.shape
        valid = true > 0
        z = true.astype(np.float32)
        if m.frame_dropout > 0 and rng.random() < m.frame_dropout:
            return np.zeros((H, W), dtype=np.float32)
        if m.flying_pixels > 0:
            big = np.where(valid, z, 1e3)
            hi = ndimage.maximum_filter(big, size=3)
            lo = ndimage.minimum_filter(big, size=3)
            edge = valid & (hi - lo > m.flying_min_jump) & (hi < 1e3)
            edge &= rng.random((H, W), dtype=np.float32) < m.flying_pixels
            a = rng.random(int(edge.sum()))
            z[edge] = lo[edge] + a * (hi[edge] - lo[edge])
        if m.noise_k > 0:
            sigma = np.float32(m.noise_k) * z * z
            c = m.noise_correlated
            noise = np.float32(math.sqrt(1.0 - c)) * rng.standard_normal((H, W), dtype=np.float32)
            if c > 0:
                p = m.noise_correlation_px
                coarse = rng.standard_normal((H // p + 2, W // p + 2), dtype=np.float32)
                smooth = ndimage.zoom(coarse, p, order=1)[:H, :W]
                smooth /= max(float(smooth.std()), 1e-6)
                noise += np.float32(math.sqrt(c)) * smooth
            z = z + sigma * noise
        if m.holes > 0:
            p = m.hole_size_px
            hole_cells = rng.random((H // p + 1, W // p + 1)) < m.holes
            holes = np.kron(hole_cells, np.ones((p, p), dtype=bool))[:H, :W]
            z[holes] = 0.0
        z[(z < m.min_range) | (z > m.max_range) | ~valid] = 0.0
        return z.astype(np.float32)


def flat_rgb(ids: IntArray, depth: FloatArray, class_of: dict[int, str]) -> npt.NDArray[np.uint8]:
    """A flat-shaded image: one colour per class, darker with distance."""
    n = int(max(ids.max(), 0)) + 1
    lut = np.zeros((n + 1, 3), dtype=np.float64)
    lut[0] = PALETTE["background"]
    for i in range(1, n):
        lut[i] = PALETTE.get(class_of.get(i, ""), (200, 200, 200))
    lut[n] = (0, 0, 0)
    img = lut[np.where(ids < 0, n, ids)]
    shade = np.clip(1.0 - 0.03 * depth, 0.35, 1.0)[..., None]
    return (img * shade).astype(np.uint8)


# ----------------------------------------------------------------------------- lidar


def _unit(e: FloatArray, a: FloatArray) -> FloatArray:
    """(n, 3) unit directions at elevations e and azimuths a [rad]."""
    return np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], axis=-1).reshape(
        -1, 3
    )


@dataclass
class LidarScan:
    """One lidar scan in the lidar frame: points (N, 3) [m] and the object id of each (0 background)."""

    points: FloatArray
    ids: IntArray


class Lidar:
    """A spinning multi-ring lidar. Columns sweep the azimuth once per rotation."""

    def __init__(self, model: LidarModel) -> None:
        self.model = model
        m = model
        self.elevations = np.deg2rad(np.linspace(m.fov_deg[0], m.fov_deg[1], m.rings))
        self.n_columns = round(360.0 / m.h_step_deg)
        self.azimuths = np.deg2rad(np.arange(self.n_columns) * m.h_step_deg)
        e, a = np.meshgrid(self.elevations, self.azimuths, indexing="ij")
        self._dirs = _unit(e, a)  # ring-major: index = ring * n_columns + column
        # beam divergence: the centre ray and the edges of the footprint (and their shares)
        half = 0.5e-3 * m.divergence_mrad
        offsets = [(0.0, 0.0), (0.0, -half), (0.0, half), (-half, 0.0), (half, 0.0)]
        k = m.divergence_rays if half > 0 else 1
        self._sub_dirs = [_unit(e + de, a + da / np.cos(e)) for de, da in offsets[:k]]
        self._sub_share = np.array([1.0] if k == 1 else [0.5] + [0.5 / (k - 1)] * (k - 1))

    @property
    def directions(self) -> FloatArray:
        """(rings * columns, 3) unit directions in the lidar frame."""
        return self._dirs

    def render(self, scene: Scene, T_map_lidar: FloatArray, rng: np.random.Generator) -> LidarScan:
        """Cast the scan. ``T_map_lidar``: one (4, 4) pose, or (columns, 4, 4) poses, one
        per column (sweep: each column is measured from where the lidar was at its time)."""
        m = self.model
        if m.reflectivity or len(self._sub_dirs) > 1:
            return self._render_physical(scene, T_map_lidar, rng)
        t, ids = scene.cast_rays(self._rays(self._dirs, T_map_lidar))
        r = t + rng.normal(0.0, m.noise, t.shape) if m.noise > 0 else t
        ok = np.isfinite(r) & (r >= m.min_range) & (r <= m.max_range)
        if m.dropout > 0:
            ok &= rng.random(len(r)) >= m.dropout
        return LidarScan(self._dirs[ok] * r[ok, None], ids[ok])

    def _rays(self, dirs: FloatArray, T_map_lidar: FloatArray) -> npt.NDArray[np.float32]:
        rays = np.empty((len(dirs), 6), dtype=np.float32)
        if T_map_lidar.ndim == 2:
            rays[:, :3] = T_map_lidar[:3, 3]
            rays[:, 3:] = dirs @ T_map_lidar[:3, :3].T
        else:
            nc = self.n_columns
            d = dirs.reshape(-1, nc, 3)  # (rings, columns, 3)
            rot = np.einsum("cij,rcj->rci", T_map_lidar[:, :3, :3], d)
            rays[:, 3:] = rot.reshape(-1, 3)
            rays[:, :3] = np.broadcast_to(T_map_lidar[None, :, :3, 3], (d.shape[0], nc, 3)).reshape(
                -1, 3
            )
        return rays

    def _render_physical(
        self, scene: Scene, T_map_lidar: FloatArray, rng: np.random.Generator
    ) -> LidarScan:
        """Material reflectivity and beam divergence (``reflectivity`` / ``divergence_rays``)."""
        m = self.model
        S, N = len(self._sub_dirs), len(self._dirs)
        t = np.empty((S, N))
        ids = np.empty((S, N), dtype=np.int32)
        g = np.empty((S, N), dtype=np.int64)
        for k, dirs in enumerate(self._sub_dirs):
            t[k], ids[k], g[k] = scene.cast_rays_geometry(self._rays(dirs, T_map_lidar))
        props = scene.material_table[g]  # (S, N, 3); no hit: zeros
        albedo = props[..., 0] if m.reflectivity else np.ones((S, N))
        spec = props[..., 2] if m.reflectivity else np.zeros((S, N))
        hit = np.isfinite(t)
        tt = np.where(hit, t, 1.0)
        # received energy of each echo, relative to the rated target at the rated range
        x = self._sub_share[:, None] * albedo * (1.0 - spec) * (m.rated_range_m / tt) ** 2
        x = np.where(hit, x / m.rated_albedo, 0.0)
        if m.return_mode == "strongest":
            ref = np.argmax(x, axis=0)
        elif m.return_mode == "first":
            ref = np.argmin(np.where(hit, t, np.inf), axis=0)
        else:
            ref = np.argmax(np.where(hit, t, -np.inf), axis=0)
        cols = np.arange(N)
        t_ref = t[ref, cols]
        merged = hit & (np.abs(tt - np.where(np.isfinite(t_ref), t_ref, 0.0)) <= m.merge_distance_m)
        w = np.where(merged, x, 0.0)
        energy = w.sum(axis=0)
        r = np.where(energy > 0, (w * tt).sum(axis=0) / np.maximum(energy, 1e-300), np.inf)
        if not m.reflectivity:  # divergence only: every echo is detected
            r = np.where(np.isfinite(t_ref), r, np.inf)
            energy = np.where(np.isfinite(t_ref), np.inf, 0.0)
        sigma = m.noise * np.maximum(1.0, 1.0 / np.sqrt(np.maximum(energy, 1e-12)))
        ok = np.isfinite(r) & (energy > 0)
        r = r + rng.standard_normal(N) * sigma if m.noise > 0 else r
        if m.reflectivity:  # detection probability 1 - 0.1^x: 90 % at the rated range
            ok &= rng.random(N) < 1.0 - np.power(0.1, np.minimum(energy, 50.0))
        ok &= (r >= m.min_range) & (r <= m.max_range)
        if m.dropout > 0:
            ok &= rng.random(N) >= m.dropout
        return LidarScan(self._dirs[ok] * r[ok, None], ids[ref, cols][ok])

    def column_times(self) -> FloatArray:
        """(columns,) time of each column after the scan start [s] (all 0 without sweep)."""
        if not self.model.sweep:
            return np.zeros(1)
        return np.arange(self.n_columns) / (self.n_columns * self.model.rate_hz)
