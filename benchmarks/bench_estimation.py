"""Per-frame 3D estimation cost (Section III-A): artmap vs. the same steps written with Open3D.

What is timed, per frame (640x480 float32 depth + one 16 x 1800 lidar scan):
one ``LidarProjection.from_scan`` and, for every mask, ``camera_centroid`` +
``lidar_centroid`` + ``fuse`` (default parameters, depth-cluster step enabled).
The Open3D version does the same work the way a typical user would: numpy
back-projection of the masked valid depth, the same depth-cluster selection
written in numpy, ``voxel_down_sample``, ``remove_radius_outlier`` and a mean
for the camera; numpy projection, in-mask selection, the numpy range-cluster
selection, ``remove_radius_outlier`` with the same count-scaled parameters and a
mean for the lidar. Both run on the same inputs in the same process, pinned to
one core, and must agree within 1 cm (the surviving point counts are printed too).

The scene is a room (walls, floor, ceiling) with two cabinets, a backpack and a
helmet in front of the far wall. Depth noise is sigma = 0.005 z^2 with 2 %
dropouts, 0.5 % NaN and 0.5 % speckle outliers 0.25-0.6 m off the surface; the
lidar has 1.5 cm range noise, 1 % no-returns (NaN) and 0.5 % early (dust)
returns. Masks are blobs of an exact pixel count placed inside one object's
visible silhouette, away from any pixel where a lidar point of another surface
lands (camera-lidar parallax), so there is no mask bleed: the cluster steps only
remove the speckle and dust outliers, and do so identically in both versions.

A second table has the masks users have: boxes 3 m in front of a wall, each mask a
box's silhouette dilated by 3 or 10 px (the rim lies on the wall); 2 % x 1, 10 % x 5
and 30 % x 10 masks; 640x480 and 1280x720 depth; 16-, 32- and 64-ring scans. There
both sides get the same parameters (voxel 3 cm, camera radius filter 0.10 m / 8,
lidar 0.20 m / 5, no depth-cluster step) so their outputs are comparable; artmap's
default parameters are timed beside them, and the memory-traffic floor (one compiled
pass reading each mask with its depths and the scan) shows how close it is. Frames
are interleaved (artmap, artmap default, floor, Open3D) and CPU-time medians reported.

Run: ``python benchmarks/bench_estimation.py`` (``--quick`` for a smoke run,
``--skip-no-bleed`` / ``--skip-bleed`` for one table; ``--against SRC``: this artmap
against another tree's, given its ``src/`` folder, frames interleaved in one process;
``--stages``: the camera kernel's stages on the 5 x 10 % bleeding workload).
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass

# One core, single-threaded kernels: must be set before numba / Open3D load.
os.environ.setdefault("NUMBA_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np

H, W = 480, 640
FX = FY = 615.0
CX, CY = 319.5, 239.5
FRACTIONS = (0.02, 0.10, 0.30)
COUNTS = (1, 5, 10)
TOLERANCE_M = 0.01


# --------------------------------------------------------------------------- scene


@dataclass
class Box:
    """An oriented box: centre (3,), half extents (3,), yaw about the camera y axis [rad]."""

    center: np.ndarray
    half: np.ndarray
    yaw: float

    def rotation(self) -> np.ndarray:
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        """Ray parameter of the first hit (inf when missed); o (3,), d (N, 3)."""
        R = self.rotation()
        ol = R.T @ (o - self.center)
        dl = d @ R
        with np.errstate(divide="ignore", invalid="ignore"):
            t1 = (-self.half - ol) / dl
            t2 = (self.half - ol) / dl
        tmin = np.nanmax(np.minimum(t1, t2), axis=1)
        tmax = np.nanmin(np.maximum(t1, t2), axis=1)
        hit = (tmax >= tmin) & (tmin > 0)
        return np.where(hit, tmin, np.inf)


@dataclass
class Sphere:
    center: np.ndarray
    radius: float

    def intersect(self, o: np.ndarray, d: np.ndarray) -> np.ndarray:
        oc = o - self.center
        a = np.einsum("ij,ij->i", d, d)
        b = 2.0 * d @ oc
        c = oc @ oc - self.radius**2
        disc = b * b - 4 * a * c
        with np.errstate(invalid="ignore"):
            t = (-b - np.sqrt(disc)) / (2 * a)
        return np.where((disc >= 0) & (t > 0), t, np.inf)


# Room (camera optical frame: x right, y down, z forward; floor 0.9 m below the camera).
ROOM_MIN = np.array([-3.5, -1.8, -4.0])
ROOM_MAX = np.array([3.5, 0.9, 7.0])
OBJECTS = {
    "cabinet_left": Box(np.array([-0.85, 0.0, 2.6]), np.array([0.9, 0.9, 0.3]), np.radians(20)),
    "cabinet_right": Box(np.array([1.0, 0.0, 3.0]), np.array([0.85, 0.9, 0.4]), np.radians(-15)),
    "backpack": Box(np.array([-0.5, 0.625, 1.7]), np.array([0.22, 0.275, 0.15]), np.radians(30)),
    "helmet": Sphere(np.array([0.45, 0.55, 2.0]), 0.2),
}


def raycast(o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ray parameter and label (-1 room, else object index) of the first hit of each ray."""
    with np.errstate(divide="ignore"):
        t_room = np.min(np.maximum((ROOM_MIN - o) / d, (ROOM_MAX - o) / d), axis=1)
    t, label = t_room, np.full(len(d), -1)
    for i, obj in enumerate(OBJECTS.values()):
        ti = obj.intersect(o, d)
        closer = ti < t
        t, label = np.where(closer, ti, t), np.where(closer, i, label)
    return t, label


def T_camera_lidar() -> np.ndarray:
    """Lidar 12 cm above and 6 cm behind the camera, x forward / z up, ~1.5 deg misaligned."""
    axes = np.array([[0.0, -1.0, 0.0], [0.0, 0.0, -1.0], [1.0, 0.0, 0.0]])  # lidar -> optical
    a, b, c = np.radians([1.2, -0.8, 1.5])
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    T = np.eye(4)
    T[:3, :3] = Rz @ Ry @ Rx @ axes
    T[:3, 3] = (0.03, -0.12, -0.06)
    return T


@dataclass
class Scene:
    depth: np.ndarray  # (H, W) float32 [m], 0 / NaN = no depth
    labels: np.ndarray  # (H, W) int, object index or -1
    points_lidar: np.ndarray  # (16 * 1800, 3) float64, NaN = no return
    lidar_labels: np.ndarray
    T_camera_lidar: np.ndarray
    clean: dict[int, np.ndarray]  # object -> pixels where a mask may go (no bleed)


def make_scene(seed: int = 0) -> Scene:
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    v, u = np.mgrid[0:H, 0:W]
    d = np.stack([(u.ravel() - CX) / FX, (v.ravel() - CY) / FY, np.ones(H * W)], axis=1)
    z, labels = raycast(np.zeros(3), d)  # d_z = 1: the ray parameter is the depth
    z = z + rng.normal(0.0, 1.0, z.shape) * 0.005 * z**2  # sigma = 0.005 z^2
    speckle = rng.random(z.shape) < 0.005  # isolated outliers 0.25-0.6 m off the surface
    z[speckle] += rng.uniform(0.25, 0.6, speckle.sum()) * rng.choice([-1.0, 1.0], speckle.sum())
    depth = z.astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = 0.0  # dropouts
    depth[rng.random(depth.shape) < 0.005] = np.nan
    depth, labels = depth.reshape(H, W), labels.reshape(H, W)

    T = T_camera_lidar()
    elev = np.radians(np.linspace(-15.0, 15.0, 16))
    azim = np.radians(np.arange(1800) * 0.2)
    e, a = np.meshgrid(elev, azim, indexing="ij")
    d_l = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    t_l, lidar_labels = raycast(T[:3, 3], d_l @ T[:3, :3].T)
    rng_m = t_l + rng.normal(0.0, 0.015, t_l.shape)
    dust = rng.random(t_l.shape) < 0.005  # early returns (dust) in front of the target
    rng_m[dust] *= rng.uniform(0.3, 0.9, dust.sum())
    pts = d_l * rng_m[:, None]
    pts[rng.random(len(pts)) < 0.01] = np.nan  # no-return columns of an organised cloud

    # pixels where a lidar point of another surface lands: masks stay clear of them
    pc = pts @ T[:3, :3].T + T[:3, 3]
    with np.errstate(invalid="ignore", divide="ignore"):
        front = pc[:, 2] > 0.05
        col = np.floor(FX * pc[:, 0] / pc[:, 2] + CX + 0.5)
        row = np.floor(FY * pc[:, 1] / pc[:, 2] + CY + 0.5)
    inside = front & (col >= 0) & (col < W) & (row >= 0) & (row < H)
    col, row, ll = col[inside].astype(int), row[inside].astype(int), lidar_labels[inside]
    bad = np.zeros((H, W), bool)
    foreign = ll != labels[row, col]
    bad[row[foreign], col[foreign]] = True
    bad = ndimage.binary_dilation(bad, iterations=2)
    clean = {}
    for i in range(len(OBJECTS)):
        region = ndimage.binary_erosion(labels == i, iterations=2) & ~bad
        clean[i] = np.flatnonzero(region)
    return Scene(depth, labels, pts, lidar_labels, T, clean)


def make_masks(scene: Scene, n: int, fraction: float, seed: int = 1) -> list[np.ndarray]:
    """``n`` masks of exactly ``fraction * H * W`` pixels, each inside one object (no bleed)."""
    rng = np.random.default_rng(seed)
    area = round(fraction * H * W)
    hosts = [i for i, px in scene.clean.items() if len(px) >= 1.15 * area]
    hosts.sort(key=lambda i: len(scene.clean[i]))  # small objects first for small masks
    masks = []
    for k in range(n):
        obj = hosts[k % len(hosts)]
        px = scene.clean[obj]
        r, c = px // W, px % W
        jitter = rng.normal(0.0, 0.15, 2) * np.sqrt(area)
        r0, c0 = r.mean() + jitter[0], c.mean() + jitter[1]
        aspect = rng.uniform(0.7, 1.4)
        dist = ((r - r0) * aspect) ** 2 + ((c - c0) / aspect) ** 2
        pick = px[np.argpartition(dist, area - 1)[:area]]
        mask = np.zeros(H * W, bool)
        mask[pick] = True
        masks.append(mask.reshape(H, W))
    return masks


# --------------------------------------------------------------------------- bleeding masks

# The workloads users have: instance masks that bleed onto the background. Boxes whose
# silhouettes fill the mask area stand 3 m in front of a wall; each mask is a box's
# silhouette dilated by 3 or 10 px, so its rim lies on the wall. Same noise as above.
RESOLUTIONS = ((640, 480), (1280, 720))
RINGS = (16, 32, 64)
BLEEDS = (3, 10)
WORKLOADS = ((0.02, 1), (0.10, 5), (0.30, 10))  # (mask area, masks per frame)
# Parameters given to both sides for the equal-output comparison (the issue's): voxel
# 3 cm, camera radius filter 0.10 m / 8 neighbours, lidar 0.20 m / 5, no cluster step.
EQ_VOXEL, EQ_RADIUS, EQ_NEIGHBOURS, EQ_LIDAR_RADIUS, EQ_LIDAR_NEIGHBOURS = 0.03, 0.10, 8, 0.20, 5


@dataclass
class BleedScene:
    depth: np.ndarray  # (H, W) float32 [m]
    masks: list[np.ndarray]  # (H, W) bool, bleeding onto the wall
    points_lidar: np.ndarray  # (rings * 1800, 3)
    T_camera_lidar: np.ndarray
    K: tuple[float, float, float, float, int, int]  # fx, fy, cx, cy, width, height


def make_bleed_scene(
    width: int, height: int, fraction: float, n_masks: int, bleed: int, rings: int, seed: int = 0
) -> BleedScene:
    """Boxes of ``fraction`` of the image at 2 m, a wall 3 m behind them, masks bled by ``bleed`` px.

    At most 5 boxes (2 of 30 %): with more masks than boxes the masks repeat on the
    boxes, each shifted by a pixel more (overlapping masks, as a detector gives).
    """
    from scipy import ndimage

    rng = np.random.default_rng(seed)
    fx = FX * width / 640.0
    cx, cy = (width - 1) / 2.0, (height - 1) / 2.0
    n_obj = min(n_masks, 5, int(0.65 / fraction))
    cols = int(np.ceil(np.sqrt(n_obj * width / height)))
    rows = int(np.ceil(n_obj / cols))
    cw, ch = width / cols, height / rows
    perimeter = 2 * (cw + ch) * 0.8
    area = max(fraction * width * height - bleed * perimeter, 0.2 * fraction * width * height)
    h_px = min(np.sqrt(area * ch / cw), 0.85 * ch)
    w_px = min(area / h_px, 0.85 * cw)
    z_front, half_d = 2.0, 0.2
    boxes = []
    for k in range(n_obj):
        r, c = divmod(k, cols)
        uc, vc = (c + 0.5) * cw - 0.5, (r + 0.5) * ch - 0.5
        center = np.array([(uc - cx) * z_front / fx, (vc - cy) * z_front / fx, z_front + half_d])
        half = np.array([0.5 * w_px * z_front / fx, 0.5 * h_px * z_front / fx, half_d])
        boxes.append(Box(center, half, np.radians(8.0 if k % 2 else -8.0)))
    lo, hi = np.array([-15.0, -8.0, -10.0]), np.array([15.0, 3.0, z_front + 3.0])

    def cast(o: np.ndarray, d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        with np.errstate(divide="ignore"):
            t = np.min(np.maximum((lo - o) / d, (hi - o) / d), axis=1)
        label = np.full(len(d), -1)
        for i, box in enumerate(boxes):
            ti = box.intersect(o, d)
            closer = ti < t
            t, label = np.where(closer, ti, t), np.where(closer, i, label)
        return t, label

    v, u = np.mgrid[0:height, 0:width]
    d = np.stack([(u.ravel() - cx) / fx, (v.ravel() - cy) / fx, np.ones(u.size)], axis=1)
    z, labels = cast(np.zeros(3), d)
    z = z + rng.normal(0.0, 1.0, z.shape) * 0.005 * z**2
    speckle = rng.random(z.shape) < 0.005
    z[speckle] += rng.uniform(0.25, 0.6, speckle.sum()) * rng.choice([-1.0, 1.0], speckle.sum())
    depth = z.astype(np.float32)
    depth[rng.random(depth.shape) < 0.02] = 0.0
    depth[rng.random(depth.shape) < 0.005] = np.nan
    labels = labels.reshape(height, width)
    masks = []
    for j in range(n_masks):
        m = ndimage.binary_dilation(labels == j % n_obj, iterations=bleed)
        masks.append(np.roll(m, j // n_obj, axis=1))
    T = T_camera_lidar()
    elev = np.radians(np.linspace(-15.0, 15.0, rings))
    azim = np.radians(np.arange(1800) * 0.2)
    e, a = np.meshgrid(elev, azim, indexing="ij")
    d_l = np.stack([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)], -1).reshape(-1, 3)
    t_l, _ = cast(T[:3, 3], d_l @ T[:3, :3].T)
    rng_m = t_l + rng.normal(0.0, 0.015, t_l.shape)
    dust = rng.random(t_l.shape) < 0.005
    rng_m[dust] *= rng.uniform(0.3, 0.9, dust.sum())
    pts = d_l * rng_m[:, None]
    pts[rng.random(len(pts)) < 0.01] = np.nan
    return BleedScene(depth.reshape(height, width), masks, pts, T, (fx, fx, cx, cy, width, height))


def equal_params(pkg: str = "artmap"):
    """artmap parameters equal to the Open3D way's: the issue's filters, no cluster step
    (``pkg``: the package whose parameter classes to use, see :func:`load_renamed`)."""
    import importlib
    from dataclasses import replace

    params = importlib.import_module(pkg + ".core.params")
    DepthClusterParams, GroundParams = params.DepthClusterParams, params.GroundParams
    MapperParams = params.MapperParams

    base = MapperParams()
    off = DepthClusterParams(enabled=False)
    cam = replace(
        base.camera,
        voxel_size=EQ_VOXEL,
        outlier_radius=EQ_RADIUS,
        outlier_min_neighbors=EQ_NEIGHBOURS,
        depth_cluster=off,
    )
    lid = replace(
        base.lidar,
        outlier_radius_min=EQ_LIDAR_RADIUS,
        outlier_radius_max=EQ_LIDAR_RADIUS,
        outlier_radius_per_metre=0.0,
        outlier_neighbor_fraction=1.0,
        outlier_neighbors_max=EQ_LIDAR_NEIGHBOURS,
        resolution_deg=None,
        filter_max_removed=1.0,
        depth_cluster=off,
        ground=GroundParams(enabled=False),
    )
    return replace(base, camera=cam, lidar=lid)


# --------------------------------------------------------------------------- pipelines


def make_artmap(scene, params=None, intrinsics=(FX, FY, CX, CY, W, H)):
    """artmap's per-frame work (``params``: MapperParams, default: the defaults)."""
    from artmap.core.estimation import LidarProjection, camera_centroid, lidar_centroid
    from artmap.core.fusion import fuse
    from artmap.core.params import MapperParams
    from artmap.core.types import CameraIntrinsics, SensorSetup

    params = params or MapperParams()
    K = CameraIntrinsics(*intrinsics)
    cam, lid, fus, min_c = params.camera, params.lidar, params.fusion, params.fusion.min_c
    T = scene.T_camera_lidar

    def run(depth, points, masks):
        projection = LidarProjection.from_scan(points, T, K, lid)
        out = []
        for mask in masks:
            xc = camera_centroid(mask, depth, K, min_c, cam)
            xl = lidar_centroid(projection, mask, lid)
            fuse(xc, xl, SensorSetup.FUSION, fus)
            out.append((xc, xl))
        return out

    return run, params


def numpy_cluster(depth: np.ndarray, p) -> np.ndarray:
    """The nearest-dominant-cluster selection (DepthClusterParams ``p``) written with numpy."""
    n = len(depth)
    if n == 0 or not p.enabled:
        return np.ones(n, dtype=bool)
    g = p.bin_growth
    t = np.log1p(depth * (g / p.bin_width)) / g if g > 0 else depth / p.bin_width
    bins = np.floor(t).astype(np.int64)
    bins -= bins.min()
    hist = np.bincount(bins)
    occupied = np.flatnonzero(hist >= max(1.0, p.valley_fraction * float(hist.max())))
    split = np.flatnonzero(np.diff(occupied) > p.max_gap_bins + 1)
    starts = occupied[np.r_[0, split + 1]]
    ends = occupied[np.r_[split, len(occupied) - 1]]
    csum = np.r_[0, np.cumsum(hist)]
    mass = csum[ends + 1] - csum[starts]
    chosen = int(np.argmax(mass >= p.dominance * mass.max()))  # first = nearest
    lo, hi = int(starts[chosen]), int(ends[chosen])

    def slope_run(h: np.ndarray) -> int:  # bins past h[0] while non-increasing and non-empty
        ok = (h[1:] <= h[:-1]) & (h[1:] > 0)
        stop = np.flatnonzero(~ok)
        return int(stop[0]) if len(stop) else len(h) - 1

    lo -= slope_run(hist[: lo + 1][::-1])
    hi += slope_run(hist[hi:])
    return (bins >= lo) & (bins <= hi)


def make_open3d(scene, params, intrinsics=(FX, FY, CX, CY, W, H)):
    """The same steps written with numpy + Open3D, given the same MapperParams."""
    import open3d as o3d

    from artmap.core.estimation import lidar_outlier_parameters

    cam, lid, min_c = params.camera, params.lidar, params.fusion.min_c
    T = scene.T_camera_lidar
    R, t = T[:3, :3], T[:3, 3]
    fx, fy, cx, cy, width, height = intrinsics
    # Open3D keeps a point when its radius search (which returns the point itself) finds
    # more than nb_points points, i.e. >= nb_points *other* points: nb_points = min_neighbors.
    nb_cam = cam.outlier_min_neighbors
    vec = o3d.utility.Vector3dVector

    def camera(depth, mask):
        rows, cols = np.nonzero(mask)
        z = depth[rows, cols]
        ok = (z >= min_c) & (z <= cam.max_range)
        z = z[ok].astype(np.float64)
        if len(z) < cam.min_points:
            return None
        u, v = cols[ok], rows[ok]
        keep = numpy_cluster(z, cam.depth_cluster)  # the same cluster step as artmap
        z, u, v = z[keep], u[keep], v[keep]
        xyz = np.stack([(u - cx) * z / fx, (v - cy) * z / fy, z], axis=1)
        cloud = o3d.geometry.PointCloud(vec(xyz)).voxel_down_sample(cam.voxel_size)
        cloud, _ = cloud.remove_radius_outlier(nb_points=nb_cam, radius=cam.outlier_radius)
        p = np.asarray(cloud.points)
        return (p.mean(axis=0), len(p)) if len(p) >= cam.min_points else None

    def lidar(pc, pix, mask):
        sel = pc[mask.ravel()[pix]]
        if len(sel) < lid.min_points:
            return None
        sel = sel[numpy_cluster(np.linalg.norm(sel, axis=1), lid.depth_cluster)]
        radius, k = lidar_outlier_parameters(len(sel), lid)
        if k > 0:
            cloud = o3d.geometry.PointCloud(vec(sel))
            cloud, _ = cloud.remove_radius_outlier(nb_points=k, radius=radius)
            sel = np.asarray(cloud.points)
        return (sel.mean(axis=0), len(sel)) if len(sel) >= lid.min_points else None

    def run(depth, points, masks):
        # lidar projection, once per frame (Eq. 2)
        r2 = np.einsum("ij,ij->i", points, points)
        pts = points[(r2 >= lid.min_range**2) & (r2 <= lid.max_range**2)]
        pc = pts @ R.T + t
        pc = pc[pc[:, 2] > lid.min_z]
        col = np.floor(fx * pc[:, 0] / pc[:, 2] + cx + 0.5)
        row = np.floor(fy * pc[:, 1] / pc[:, 2] + cy + 0.5)
        inside = (col >= 0) & (col < width) & (row >= 0) & (row < height)
        pc = pc[inside]
        pix = row[inside].astype(np.int64) * width + col[inside].astype(np.int64)
        return [(camera(depth, mask), lidar(pc, pix, mask)) for mask in masks]

    return run


def one_pass(depth, points, masks):
    """Reference: touch every input once (masked depth sum per mask + lidar sum)."""
    s = float(np.nansum(points))
    for mask in masks:
        s += float(depth[mask].sum())
    return s


def make_floor():
    """The memory-traffic floor: one compiled pass reading each mask with its depths, and the scan."""
    from numba import njit

    @njit(cache=True, nogil=True)
    def masked_sum(mask: np.ndarray, depth: np.ndarray) -> float:
        s = 0.0
        for i in range(mask.shape[0]):
            if mask[i]:
                s += depth[i]
        return s

    @njit(cache=True, nogil=True)
    def scan_sum(points: np.ndarray) -> float:
        s = 0.0
        for i in range(points.shape[0]):
            s += points[i, 0] + points[i, 1] + points[i, 2]
        return s

    def run(depth, points, masks):
        d = depth.reshape(-1)
        s = scan_sum(points)
        for mask in masks:
            s += masked_sum(mask.reshape(-1).view(np.uint8), d)
        return s

    return run


# --------------------------------------------------------------------------- timing


def time_it(fn: Callable[[], object], repeats: int, warmup: int) -> tuple[float, float]:
    """Median wall and CPU time of ``fn()`` in ms after ``warmup`` untimed calls.

    CPU time (``process_time``, all threads) is not inflated when other processes
    share the core; wall time is what a caller waits.
    """
    for _ in range(warmup):
        fn()
    wall, cpu = [], []
    for _ in range(repeats):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return 1e3 * statistics.median(wall), 1e3 * statistics.median(cpu)


def compare(ours, theirs) -> tuple[float, float, int]:
    """Max camera / lidar centroid differences [m] (inf when only one side has an estimate)
    and the largest difference in surviving point counts."""
    dc = dl = 0.0
    dn = 0
    for (xc, xl), (oc, ol) in zip(ours, theirs, strict=True):
        for mine, other, which in ((xc, oc, "c"), (xl, ol, "l")):
            if (mine is None) != (other is None):
                d = np.inf
            elif mine is None:
                d = 0.0
            else:
                d = float(np.linalg.norm(mine.centroid - other[0]))
                dn = max(dn, abs(mine.n_points - other[1]))
            if which == "c":
                dc = max(dc, d)
            else:
                dl = max(dl, d)
    return dc, dl, dn


def cluster_kept(scene: Scene, masks, params) -> float:
    """Smallest fraction of a mask's valid camera / lidar points kept by the depth-cluster step."""
    from artmap.core.estimation import LidarProjection, nearest_dominant_cluster
    from artmap.core.types import CameraIntrinsics

    K = CameraIntrinsics(FX, FY, CX, CY, W, H)
    proj = LidarProjection.from_scan(scene.points_lidar, scene.T_camera_lidar, K, params.lidar)
    worst = 1.0
    for mask in masks:
        z = scene.depth[mask].astype(np.float64)
        z = z[(z >= params.fusion.min_c) & (z <= params.camera.max_range)]
        worst = min(worst, nearest_dominant_cluster(z, params.camera.depth_cluster).mean())
        pts = proj.points_in_mask(mask)
        if len(pts):
            rng = np.linalg.norm(pts, axis=1)
            worst = min(worst, nearest_dominant_cluster(rng, params.lidar.depth_cluster).mean())
    return worst


def cold_start() -> dict[str, tuple[float, float, float]]:
    """Fresh processes: (import [ms], first 5 x 10% frame [ms], second frame [ms]).

    ``"compile"``: an empty numba cache (every kernel is JIT-compiled on first use);
    ``"cached"``: the same cache directory again (the kernels are loaded from disk).
    """
    import tempfile

    here = os.path.dirname(os.path.abspath(__file__))
    code = (
        "import time, sys; t0 = time.perf_counter();"
        f"sys.path.insert(0, {here!r}); import bench_estimation as b;"
        "from artmap.core import estimation; t1 = time.perf_counter();"
        "s = b.make_scene(); m = b.make_masks(s, 5, 0.10); run, _ = b.make_artmap(s);"
        "t2 = time.perf_counter(); run(s.depth, s.points_lidar, m); t3 = time.perf_counter();"
        "run(s.depth, s.points_lidar, m); t4 = time.perf_counter();"
        "print(1e3 * (t1 - t0), 1e3 * (t3 - t2), 1e3 * (t4 - t3))"
    )
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "NUMBA_CACHE_DIR": cache}
        for name in ("compile", "cached"):
            res = subprocess.run(
                [sys.executable, "-c", code], check=True, capture_output=True, text=True, env=env
            )
            imp, first, second = (float(x) for x in res.stdout.split())
            out[name] = (imp, first, second)
    return out


def interleaved(fns: dict[str, tuple[Callable[[], object], int]], warmup: int) -> dict[str, float]:
    """Median CPU time [ms] of each ``fn`` over its ``repeats``, the functions interleaved
    round by round (a load change on the shared machine hits them all alike)."""
    for fn, _ in fns.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for r in range(max(reps for _, reps in fns.values())):
        for name, (fn, reps) in fns.items():
            if r < reps:
                c0 = time.process_time()
                fn()
                times[name].append(time.process_time() - c0)
    return {name: 1e3 * statistics.median(t) for name, t in times.items()}


def bleed_workloads(quick: bool) -> list[tuple[tuple[int, int], int, int, float, int]]:
    """(resolution, rings, bleed px, mask area, masks): every resolution x bleed x workload on
    the 16-ring scan, then the 32- and 64-ring scans on 5 masks of 10 % with a 3-px bleed."""
    if quick:
        return [((640, 480), 16, 3, f, n) for f, n in WORKLOADS]
    out = [((w, h), 16, b, f, n) for (w, h) in RESOLUTIONS for b in BLEEDS for f, n in WORKLOADS]
    out += [(res, r, 3, 0.10, 5) for res in RESOLUTIONS for r in RINGS[1:]]
    return out


def bleed_table(console, args, reps: int, o3d_reps: int, warm: int) -> list[str]:
    """The bleeding-mask workloads: artmap (equal parameters; and its defaults) vs Open3D."""
    from rich import box
    from rich.table import Table

    from artmap.core.params import MapperParams

    eq, default = equal_params(), MapperParams()
    floor = make_floor()
    table = Table(
        title="bleeding masks, one core, CPU ms per frame (medians of interleaved frames)",
        box=box.MARKDOWN,
    )
    cols = ("depth", "rings", "bleed", "masks", "mask px", "artmap", "Open3D", "speed-up")
    cols += ("artmap default", "Open3D / default", "floor", "artmap / floor")
    for col in (*cols, "max |dX_C|", "max |dX_L|", "d points"):
        table.add_column(col, justify="right")
    failures, ratios, target = [], [], None
    for (w, h), rings, bleed, fraction, n in bleed_workloads(args.quick):
        sc = make_bleed_scene(w, h, fraction, n, bleed, rings)
        run_eq, _ = make_artmap(sc, eq, sc.K)
        run_def, _ = make_artmap(sc, default, sc.K)
        args_ = (sc.depth, sc.points_lidar, sc.masks)
        fns = {
            "eq": (lambda a=args_, f=run_eq: f(*a), reps),
            "default": (lambda a=args_, f=run_def: f(*a), reps),
            "floor": (lambda a=args_: floor(*a), reps),
        }
        dc = dl = dn = None
        if not args.no_open3d:
            run_o3d = make_open3d(sc, eq, sc.K)
            dc, dl, dn = compare(run_eq(*args_), run_o3d(*args_))
            if not max(dc, dl) <= TOLERANCE_M:
                failures.append(f"{w}x{h} {rings}-ring {bleed} px {n} x {fraction:.0%}: {dc}, {dl}")
            fns["o3d"] = (lambda a=args_, f=run_o3d: f(*a), o3d_reps)
        t = interleaved(fns, warm)
        px = int(np.mean([m.sum() for m in sc.masks]))
        row = [f"{w}x{h}", str(rings), f"{bleed} px", f"{n} x {fraction:.0%}", str(px)]
        row += [f"{t['eq']:.2f}"]
        if "o3d" in t:
            ratio = t["o3d"] / t["eq"]
            ratios.append(ratio)
            row += [f"{t['o3d']:.1f}", f"{ratio:.0f}x", f"{t['default']:.2f}"]
            row += [f"{t['o3d'] / t['default']:.0f}x"]
        else:
            row += ["-", "-", f"{t['default']:.2f}", "-"]
        row += [f"{t['floor']:.3f}", f"{t['eq'] / t['floor']:.1f}"]
        if dc is not None:
            row += [f"{dc:.1e} m", f"{dl:.1e} m", str(dn)]
        else:
            row += ["-", "-", "-"]
        table.add_row(*row)
        if (w, rings, bleed, fraction, n) == (640, 16, 3, 0.10, 5):
            target = (t["eq"], t.get("o3d"))
    console.print(table)
    console.print(
        "Boxes at 2 m, a wall 3 m behind them; each mask is a box's silhouette dilated by the "
        "bleed (more masks than boxes: repeated, shifted by a pixel). 'artmap' and 'Open3D' get "
        f"the same parameters: voxel {EQ_VOXEL} m, camera radius filter {EQ_RADIUS} m / "
        f"{EQ_NEIGHBOURS} neighbours, lidar {EQ_LIDAR_RADIUS} m / {EQ_LIDAR_NEIGHBOURS}, no "
        "depth-cluster step, so their outputs are comparable ('max |dX|', 'd points'); 'artmap "
        "default': MapperParams() (cluster step on: it trims the wall). 'floor': one compiled pass "
        "reading every mask with its depths and the scan once.",
        markup=False,
    )
    if target is not None and target[1] is not None:
        ms, o3d = target
        ok = "met" if o3d / ms >= 60 and ms <= 5.0 else "NOT met"
        console.print(
            f"target (640x480, 16-ring, 5 x 10 %, 3 px): {ms:.2f} ms, {o3d / ms:.0f}x Open3D "
            f"(>= 60x and <= 5 ms: {ok}); slowest ratio over all rows {min(ratios):.0f}x "
            f"(>= 30x: {'met' if min(ratios) >= 30 else 'NOT met'})"
        )
    return failures


# --------------------------------------------------------------------------- before / after


def load_renamed(src: str, name: str):
    """Another tree's ``artmap`` package (``src``: its ``src/`` folder) imported as ``name``,
    beside this one: copied to a temporary folder with its imports rewritten."""
    import importlib
    import re
    import shutil
    import tempfile

    root = tempfile.mkdtemp(prefix="artmap_before_")
    shutil.copytree(
        os.path.join(src, "artmap"),
        os.path.join(root, name),
        ignore=shutil.ignore_patterns("__pycache__"),
    )
    pattern = re.compile(r"\bartmap(?=[. ]|$)", re.M)
    for folder, _, files in os.walk(os.path.join(root, name)):
        for f in files:
            if f.endswith(".py"):
                path = os.path.join(folder, f)
                with open(path) as fh:
                    text = fh.read()
                text = re.sub(r"(from|import) artmap\b", rf"\1 {name}", text)
                text = pattern.sub(name, text)
                with open(path, "w") as fh:
                    fh.write(text)
    sys.path.insert(0, root)
    return importlib.import_module(name)


def frame_runner(pkg: str, sc: BleedScene, equal: bool):
    """One bleeding-mask frame (projection, per mask camera + lidar + fuse) with package ``pkg``."""
    import importlib

    est = importlib.import_module(pkg + ".core.estimation")
    fusion = importlib.import_module(pkg + ".core.fusion")
    types = importlib.import_module(pkg + ".core.types")
    p = equal_params(pkg) if equal else importlib.import_module(pkg + ".core.params").MapperParams()
    K = types.CameraIntrinsics(*sc.K)

    def run():
        proj = est.LidarProjection.from_scan(sc.points_lidar, sc.T_camera_lidar, K, p.lidar)
        out = []
        for m in sc.masks:
            xc = est.camera_centroid(m, sc.depth, K, p.fusion.min_c, p.camera)
            xl = est.lidar_centroid(proj, m, p.lidar)
            fusion.fuse(xc, xl, types.SensorSetup.FUSION, p.fusion)
            out.append(tuple(None if x is None else (*x.centroid, x.n_points) for x in (xc, xl)))
        return out

    return run


def estimate_difference(a: list, b: list) -> tuple[float, float]:
    """Largest centroid difference [m] (inf where only one side has an estimate) and largest
    relative difference in surviving points between two runs of :func:`frame_runner`."""
    d_x = d_n = 0.0
    for pair_a, pair_b in zip(a, b, strict=True):
        for ea, eb in zip(pair_a, pair_b, strict=True):
            if (ea is None) != (eb is None):
                d_x = np.inf
            elif ea is not None:
                d_x = max(d_x, float(np.linalg.norm(np.subtract(ea[:3], eb[:3]))))
                d_n = max(d_n, abs(ea[3] - eb[3]) / max(ea[3], 1))
    return d_x, d_n


def against(console, src: str, rounds: int) -> int:
    """artmap of another tree (``src``) against this one, frames interleaved in one process:
    the minimum CPU ms per frame of each; exit status 1 if any estimate differs (printed with
    the largest centroid and point-count differences)."""
    load_renamed(src, "artmap_before")
    cases = (((640, 480), 16, 0.02, 1), ((640, 480), 16, 0.10, 5), ((640, 480), 16, 0.30, 10))
    cases += (((1280, 720), 16, 0.02, 1), ((1280, 720), 16, 0.10, 5), ((640, 480), 64, 0.10, 5))
    differ = 0
    for (w, h), rings, fraction, n in cases:
        sc = make_bleed_scene(w, h, fraction, n, 3, rings)
        row = []
        for equal in (True, False):
            fns = {pkg: frame_runner(pkg, sc, equal) for pkg in ("artmap_before", "artmap")}
            old_out, new_out = fns["artmap_before"](), fns["artmap"]()
            same = old_out == new_out
            differ += not same
            d_x, d_n = estimate_difference(old_out, new_out)
            times: dict[str, list[float]] = {k: [] for k in fns}
            for _ in range(rounds):
                for k, fn in fns.items():
                    c0 = time.process_time()
                    fn()
                    times[k].append(time.process_time() - c0)
            before, after = (1e3 * min(times[k]) for k in ("artmap_before", "artmap"))
            row.append(
                f"{'equal' if equal else 'default'} {before:.3f} -> {after:.3f} ms "
                f"({100 * (after / before - 1):+.0f} %)"
                + ("" if same else f" DIFFERENT OUTPUT: max |dX| {d_x:.1e} m, d points {d_n:.2%}")
            )
        console.print(f"{w}x{h} {rings}-ring {n} x {fraction:.0%}, 3 px: " + "; ".join(row))
    return 1 if differ else 0


def stages(console, rounds: int) -> int:
    """The camera kernel's stages on 5 x 10 %, 3 px, 640x480, equal parameters, by difference:
    the whole kernel, without the radius filter, and without it with one voxel (so the scan
    row also holds a one-voxel pass). CPU ms per frame (5 masks), minima of interleaved runs."""
    from artmap.core import _kernels, estimation
    from artmap.core.types import CameraIntrinsics

    sc = make_bleed_scene(640, 480, 0.10, 5, 3, 16)
    p = equal_params()
    depth = sc.depth.reshape(-1)
    prm, lut = estimation._camera_record(
        p.camera, CameraIntrinsics(*sc.K), p.fusion.min_c, depth.dtype.char
    )
    no_filter = prm.copy()
    no_filter[_kernels.P_CAP] = 0
    one_voxel = no_filter.copy()
    one_voxel[_kernels.P_VOXEL] = 100.0
    masks = [estimation._flat_mask(m) for m in sc.masks]

    def kernel(record):
        def run():
            for flat, words in masks:
                n, lo, hi = _kernels.count_set(flat, words)
                bufs = estimation._WORK.get(n, int(record[_kernels.P_N_BINS]))
                _kernels.camera_cloud_stats(
                    flat,
                    words,
                    depth,
                    record,
                    lut,
                    n,
                    lo,
                    hi,
                    *bufs,
                    estimation._WORK.out,
                    np.eye(3),
                )

        return run

    fns = {"all": kernel(prm), "no filter": kernel(no_filter), "one voxel": kernel(one_voxel)}
    times: dict[str, list[float]] = {k: [] for k in fns}
    for fn in fns.values():
        fn()
    for _ in range(rounds):
        for k, fn in fns.items():
            c0 = time.process_time()
            fn()
            times[k].append(time.process_time() - c0)
    t = {k: 1e3 * min(v) for k, v in times.items()}
    console.print(
        f"camera kernel, 5 x 10 %, 3 px, 640x480, equal parameters, CPU ms per frame: "
        f"mask scan + back-projection {t['one voxel']:.2f}, voxel grid "
        f"{t['no filter'] - t['one voxel']:.2f}, radius filter {t['all'] - t['no filter']:.2f}, "
        f"total {t['all']:.2f}"
    )
    return 0


# --------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="few repeats, no cold start: CI smoke run")
    ap.add_argument("--repeats", type=int, default=None, help="timed frames per case (artmap)")
    ap.add_argument("--cpu", type=int, default=None, help="core to pin to (default: first)")
    ap.add_argument("--no-open3d", action="store_true", help="time artmap only")
    ap.add_argument("--no-cold", action="store_true", help="skip the fresh-process timing")
    ap.add_argument("--skip-no-bleed", action="store_true", help="skip the no-bleed table")
    ap.add_argument("--skip-bleed", action="store_true", help="skip the bleeding-mask table")
    ap.add_argument(
        "--against",
        metavar="SRC",
        default=None,
        help="instead: time this artmap against another tree's (its src/ folder) in one process",
    )
    ap.add_argument("--stages", action="store_true", help="instead: the camera kernel's stages")
    args = ap.parse_args(argv)

    if hasattr(os, "sched_setaffinity"):
        cpu = args.cpu if args.cpu is not None else min(os.sched_getaffinity(0))
        os.sched_setaffinity(0, {cpu})
    else:  # pragma: no cover - not Linux
        cpu = None
    if not args.no_open3d:
        try:
            import open3d  # noqa: F401
        except ImportError as exc:
            print(
                "Open3D is needed for the comparison (a benchmark-only dependency):\n"
                "    pip install 'open3d>=0.18'   (or: pip install -e '.[bench]')\n"
                "On a bare Linux it also needs libusb: apt-get install libusb-1.0-0.\n"
                f"Import failed with: {exc}\nRerun with --no-open3d to time artmap only.",
                file=sys.stderr,
            )
            return 2
    import numba
    from rich import box
    from rich.console import Console
    from rich.table import Table

    console = Console(width=160)
    if args.against:
        return against(console, args.against, args.repeats or (5 if args.quick else 40))
    if args.stages:
        return stages(console, args.repeats or (5 if args.quick else 40))
    reps = args.repeats or (3 if args.quick else 40)
    o3d_reps, warm = (1, 0) if args.quick else (5, 2)
    console.print(
        f"pinned to cpu {cpu}, NUMBA_NUM_THREADS={numba.config.NUMBA_NUM_THREADS}, "
        f"numpy {np.__version__}, numba {numba.__version__}"
    )
    failures: list[str] = []
    if not args.skip_no_bleed:
        t0 = time.perf_counter()
        scene = make_scene()
        run_ours, params = make_artmap(scene)
        run_o3d = None if args.no_open3d else make_open3d(scene, params)
        console.print(
            f"scene built in {time.perf_counter() - t0:.1f} s: 640x480 float32 depth "
            f"({np.mean(scene.depth > 0):.1%} valid), {len(scene.points_lidar)} lidar points"
        )
        table = Table(
            title="per-frame 3D estimation, one core, ms/frame (median; wall and CPU time)",
            box=box.MARKDOWN,
        )
        cols = ("masks", "mask area", "artmap", "CPU", "per mask", "Open3D", "CPU", "speed-up")
        for col in (*cols, "one pass", "max |dX_C|", "max |dX_L|", "d points", "cluster kept"):
            table.add_column(col, justify="right")
        for fraction in FRACTIONS:
            for n in COUNTS:
                masks = make_masks(scene, n, fraction)
                depth, pts = scene.depth, scene.points_lidar
                ours = run_ours(depth, pts, masks)
                w_ours, c_ours = time_it(lambda: run_ours(depth, pts, masks), reps, max(warm, 1))  # noqa: B023
                t_ref, _ = time_it(lambda: one_pass(depth, pts, masks), reps, 1)  # noqa: B023
                kept = cluster_kept(scene, masks, params)
                row = [
                    str(n),
                    f"{fraction:.0%}",
                    f"{w_ours:.2f}",
                    f"{c_ours:.2f}",
                    f"{w_ours / n:.2f}",
                ]
                if run_o3d is not None:
                    theirs = run_o3d(depth, pts, masks)
                    w_o3d, c_o3d = time_it(lambda: run_o3d(depth, pts, masks), o3d_reps, warm)  # noqa: B023
                    dc, dl, dn = compare(ours, theirs)
                    if not max(dc, dl) <= TOLERANCE_M:
                        failures.append(f"{n} x {fraction:.0%}: dX_C {dc:.4f} m, dX_L {dl:.4f} m")
                    row += [
                        f"{w_o3d:.1f}",
                        f"{c_o3d:.1f}",
                        f"{c_o3d / c_ours:.0f}x",
                        f"{t_ref:.3f}",
                    ]
                    row += [f"{dc:.1e} m", f"{dl:.1e} m", str(dn)]
                else:
                    row += ["-", "-", "-", f"{t_ref:.3f}", "-", "-", "-"]
                row.append(f"{kept:.2%}")
                table.add_row(*row)
        console.print(table)
        console.print(
            "artmap: LidarProjection.from_scan + per mask camera_centroid + lidar_centroid + fuse "
            "(default parameters, depth-cluster step enabled).\n"
            "Open3D: per mask numpy back-projection, the same cluster selection in numpy, "
            "voxel_down_sample, remove_radius_outlier(nb_points=min_neighbors: Open3D keeps a point "
            "whose search finds MORE than nb_points points, itself included), mean; lidar: numpy "
            "projection, in-mask selection, numpy range cluster, remove_radius_outlier with the same "
            "count-scaled parameters, mean.\n"
            "No mask bleed in the scene; both versions apply the same cluster selection, which only "
            "drops speckle / dust outliers ('cluster kept': the smallest fraction of a mask's valid "
            "camera or lidar points kept by it). 'd points': the largest difference in surviving "
            "point counts between the two versions.\n"
            "'speed-up': Open3D CPU time / artmap CPU time. 'one pass' (wall): depth[mask].sum() for "
            "every mask + one sum over the lidar points. "
            f"Centroids must agree within {TOLERANCE_M * 100:.0f} cm.",
            markup=False,
        )
    if not args.skip_bleed:
        o3d_b = (1, 0) if args.quick else (3, 1)
        failures += bleed_table(console, args, max(reps // 2, 3), *o3d_b)
    if not (args.no_cold or args.quick):
        cold = cold_start()
        for name, what in (("compile", "empty numba cache"), ("cached", "numba cache filled")):
            imp, first, second = cold[name]
            console.print(
                f"cold start, fresh process, {what}: import {imp:.0f} ms, first 5 x 10% frame "
                f"{first:.1f} ms, second frame {second:.2f} ms"
            )
    if failures:
        console.print("[bold red]FAIL: artmap and Open3D centroids differ by more than 1 cm:")
        for f in failures:
            console.print(f"  {f}")
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
