"""Compiled kernels (numba) for the steps numpy cannot vectorize well.

The voxel-grid filter (numpy would need a sort or several scattered
bincounts) and the radius-neighbour count (a spatial hash with an early exit
per point, which numpy would express as an O(N^2) distance matrix or a Python
loop). Compiled with ``cache=True`` so the JIT cost is paid once
per installation, not per run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit


@njit(cache=True, nogil=True)
def _radius_neighbor_counts_sorted(
    points: np.ndarray, radius: float, cap: int
) -> np.ndarray:
    """:func:`radius_neighbor_counts` for sparse clouds: sorted cell keys + binary searches."""
    n = points.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    if n == 0 or cap <= 0:
        return counts
    inv = 1.0 / radius
    r2 = radius * radius
    mins = np.empty(3)
    for k in range(3):
        mins[k] = points[:, k].min()
    cells = np.empty((n, 3), dtype=np.int64)
    dims = np.zeros(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            c = (
                np.int64(np.floor((points[i, k] - mins[k]) * inv)) + 1
            )  # +1: room for the -1 neighbour
            cells[i, k] = c
            if c + 2 > dims[k]:
                dims[k] = c + 2
    keys = (cells[:, 0] * dims[1] + cells[:, 1]) * dims[2] + cells[:, 2]
    order = np.argsort(keys)
    sorted_keys = keys[order]
    for i in range(n):
        cx, cy, cz = cells[i, 0], cells[i, 1], cells[i, 2]
        px, py, pz = points[i, 0], points[i, 1], points[i, 2]
        count = 0
        for dx in (0, -1, 1):  # own column first: the cap is usually reached there
            for dy in (0, -1, 1):
                # the 3 cells along z are contiguous in key space: one range search
                base = ((cx + dx) * dims[1] + (cy + dy)) * dims[2]
                lo = np.searchsorted(sorted_keys, base + cz - 1)
                hi = np.searchsorted(sorted_keys, base + cz + 2)
                for j in range(lo, hi):
                    q = order[j]
                    if q == i:
                        continue
                    ddx = points[q, 0] - px
                    ddy = points[q, 1] - py
                    ddz = points[q, 2] - pz
                    if ddx * ddx + ddy * ddy + ddz * ddz <= r2:
                        count += 1
                        if count >= cap:
                            break
                if count >= cap:
                    break
            if count >= cap:
                break
        counts[i] = count
    return counts


@njit(cache=True, nogil=True)
def radius_neighbor_counts(points: np.ndarray, radius: float, cap: int) -> np.ndarray:
    """Count, for each point, the *other* points within ``radius`` (capped at ``cap``).

    A uniform grid of cell size ``radius`` is built with a counting sort (cell
    start offsets, points copied in cell order); each point visits its own cell
    first, then the 26 around it, and stops counting at ``cap``, so the cost is
    O(N + cells + N * cap) for the dense clouds we filter. Clouds whose grid
    would be much larger than the point count use sorted cell keys instead.

    Args:
        points: (N, 3) float64 [m].
        radius: search radius [m] (inclusive: distance <= radius counts).
        cap: stop counting at this many neighbours.

    Returns:
        (N,) int64 neighbour counts, each <= cap.
    """
    n = points.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    if n == 0 or cap <= 0:
        return counts
    inv = 1.0 / radius
    r2 = radius * radius
    mins = np.empty(3)
    for k in range(3):
        mins[k] = points[:, k].min()
    cells = np.empty((n, 3), dtype=np.int64)
    dims = np.zeros(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            c = np.int64(np.floor((points[i, k] - mins[k]) * inv)) + 1  # +1: room for -1
            cells[i, k] = c
            if c + 2 > dims[k]:
                dims[k] = c + 2
    n_cells = dims[0] * dims[1] * dims[2]
    if n_cells > 4 * n + 65536:
        return _radius_neighbor_counts_sorted(points, radius, cap)
    dy, dz = dims[1], dims[2]
    start = np.zeros(n_cells + 1, dtype=np.int64)
    key = np.empty(n, dtype=np.int64)
    for i in range(n):
        kk = (cells[i, 0] * dy + cells[i, 1]) * dz + cells[i, 2]
        key[i] = kk
        start[kk + 1] += 1
    for j in range(n_cells):
        start[j + 1] += start[j]
    fill = start[:-1].copy()
    order = np.empty(n, dtype=np.int64)
    sp = np.empty((n, 3))
    for i in range(n):
        j = fill[key[i]]
        fill[key[i]] += 1
        order[j] = i
        for k in range(3):
            sp[j, k] = points[i, k]
    offsets = _cell_offsets(dy, dz)
    for kk in range(n_cells):
        a, b = start[kk], start[kk + 1]
        for i in range(a, b):
            px, py, pz = sp[i, 0], sp[i, 1], sp[i, 2]
            count = 0
            for q in range(a, b):  # own cell first: the cap is usually reached there
                if q != i:
                    ddx = sp[q, 0] - px
                    ddy = sp[q, 1] - py
                    ddz = sp[q, 2] - pz
                    if ddx * ddx + ddy * ddy + ddz * ddz <= r2:
                        count += 1
                        if count >= cap:
                            break
            if count < cap:
                for o in range(26):
                    nk = kk + offsets[o]
                    for q in range(start[nk], start[nk + 1]):
                        ddx = sp[q, 0] - px
                        ddy = sp[q, 1] - py
                        ddz = sp[q, 2] - pz
                        if ddx * ddx + ddy * ddy + ddz * ddz <= r2:
                            count += 1
                            if count >= cap:
                                break
                    if count >= cap:
                        break
            counts[order[i]] = count
    return counts


@njit(cache=True, nogil=True)
def voxel_centroids(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Voxel-grid filter: the mean of the points in each occupied voxel.

    Grid origin ``min(points) - voxel_size / 2`` (as PCL / Open3D). A dense
    accumulator is used when the grid is small compared to the cloud, else the
    keys are sorted.

    Args:
        points: (N, 3) float64 [m], N >= 1.

    Returns:
        (M, 3) voxel centroids in increasing voxel-key order.
    """
    n = points.shape[0]
    inv = 1.0 / voxel_size
    origin = np.empty(3)
    for k in range(3):
        origin[k] = points[:, k].min() - 0.5 * voxel_size
    idx = np.empty((n, 3), dtype=np.int64)
    dims = np.ones(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            c = np.int64(np.floor((points[i, k] - origin[k]) * inv))
            idx[i, k] = c
            if c + 1 > dims[k]:
                dims[k] = c + 1
    keys = (idx[:, 0] * dims[1] + idx[:, 1]) * dims[2] + idx[:, 2]
    n_cells = dims[0] * dims[1] * dims[2]
    if n_cells <= 8 * n + 4096:
        sums = np.zeros((n_cells, 3))
        counts = np.zeros(n_cells, dtype=np.int64)
        for i in range(n):
            key = keys[i]
            counts[key] += 1
            for k in range(3):
                sums[key, k] += points[i, k]
        m = 0
        for c in range(n_cells):
            if counts[c] > 0:
                m += 1
        out = np.empty((m, 3))
        j = 0
        for c in range(n_cells):
            if counts[c] > 0:
                for k in range(3):
                    out[j, k] = sums[c, k] / counts[c]
                j += 1
        return out
    order = np.argsort(keys)
    m = 1
    for i in range(1, n):
        if keys[order[i]] != keys[order[i - 1]]:
            m += 1
    out = np.zeros((m, 3))
    j = 0
    cnt = 0
    for i in range(n):
        q = order[i]
        if i > 0 and keys[q] != keys[order[i - 1]]:
            for k in range(3):
                out[j, k] /= cnt
            j += 1
            cnt = 0
        for k in range(3):
            out[j, k] += points[q, k]
        cnt += 1
    for k in range(3):
        out[j, k] /= cnt
    return out


# --------------------------------------------------------------------------- depth clusters


@njit(cache=True, nogil=True)
def exact_bin(z: float, k: float, g: float, inv_w: float) -> int:
    """Depth-cluster bin of ``z``: ``floor(log1p(z * k) / g)`` (``floor(z * inv_w)`` when g == 0)."""
    if g > 0.0:
        return np.int64(math.floor(math.log1p(z * k) / g))
    return np.int64(math.floor(z * inv_w))


@njit(cache=True, nogil=True)
def cluster_range(
    hist: np.ndarray, valley_fraction: float, max_gap_bins: int, dominance: float
) -> tuple[int, int]:
    """Bin range ``[lo, hi]`` of the nearest dominant cluster of a depth histogram.

    Runs of bins holding at least ``valley_fraction`` of the peak (gaps of up to
    ``max_gap_bins`` thinner bins) are clusters; the first (nearest) one whose mass
    is at least ``dominance`` times the largest is grown down its slopes on both
    sides (while the next bin is non-empty and not higher). See
    :func:`artmap.core.estimation.nearest_dominant_cluster`.
    """
    nb = hist.shape[0]
    hmax = 0
    for b in range(nb):
        if hist[b] > hmax:
            hmax = hist[b]
    thr = max(1.0, valley_fraction * float(hmax))
    starts = np.empty(nb, dtype=np.int64)
    ends = np.empty(nb, dtype=np.int64)
    mass = np.zeros(nb, dtype=np.int64)
    n_runs = 0
    last = -(10**9)
    run_mass = 0
    for b in range(nb):
        if hist[b] >= thr:
            if b - last > max_gap_bins + 1:
                if n_runs > 0:
                    mass[n_runs - 1] = run_mass
                starts[n_runs] = b
                n_runs += 1
                run_mass = hist[b]
            else:
                for j in range(last + 1, b + 1):
                    run_mass += hist[j]
            ends[n_runs - 1] = b
            last = b
    if n_runs == 0:
        return 0, nb - 1
    mass[n_runs - 1] = run_mass
    mmax = 0
    for r in range(n_runs):
        if mass[r] > mmax:
            mmax = mass[r]
    chosen = 0
    for r in range(n_runs):
        if mass[r] >= dominance * mmax:
            chosen = r
            break
    lo, hi = starts[chosen], ends[chosen]
    while lo > 0 and hist[lo - 1] <= hist[lo] and hist[lo - 1] > 0:
        lo -= 1
    while hi < nb - 1 and hist[hi + 1] <= hist[hi] and hist[hi + 1] > 0:
        hi += 1
    return lo, hi


@njit(cache=True, nogil=True)
def cluster_select(
    depth: np.ndarray,
    k: float,
    g: float,
    inv_w: float,
    valley_fraction: float,
    max_gap_bins: int,
    dominance: float,
) -> np.ndarray:
    """Boolean selection of the nearest dominant depth cluster of (N,) positive depths."""
    n = depth.shape[0]
    bins = np.empty(n, dtype=np.int64)
    bmin = np.int64(2**62)
    bmax = -bmin
    for i in range(n):
        b = exact_bin(depth[i], k, g, inv_w)
        bins[i] = b
        bmin = min(bmin, b)
        bmax = max(bmax, b)
    hist = np.zeros(bmax - bmin + 1, dtype=np.int64)
    for i in range(n):
        hist[bins[i] - bmin] += 1
    lo, hi = cluster_range(hist, valley_fraction, max_gap_bins, dominance)
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        b = bins[i] - bmin
        out[i] = lo <= b <= hi
    return out


# --------------------------------------------------------------------------- camera centroid


@njit(cache=True, nogil=True)
def _cell_offsets(dy: int, dz: int) -> np.ndarray:
    """Key offsets of the 26 neighbours of a cell in a (., dy, dz) row-major grid."""
    out = np.empty(26, dtype=np.int64)
    j = 0
    for a in (-1, 0, 1):
        for b in (-1, 0, 1):
            for c in (-1, 0, 1):
                if a != 0 or b != 0 or c != 0:
                    out[j] = (a * dy + b) * dz + c
                    j += 1
    return out


@njit(cache=True, nogil=True)
def _stats(points: np.ndarray, keep: np.ndarray, out: np.ndarray) -> None:
    """out[1] = kept count, out[2:5] = sum, out[5:8] = min, out[8:11] = max of kept points."""
    m = 0
    for k in range(3):
        out[2 + k] = 0.0
        out[5 + k] = np.inf
        out[8 + k] = -np.inf
    for i in range(points.shape[0]):
        if keep[i]:
            m += 1
            for k in range(3):
                p = points[i, k]
                out[2 + k] += p
                if p < out[5 + k]:
                    out[5 + k] = p
                if p > out[8 + k]:
                    out[8 + k] = p
    out[1] = m


@njit(cache=True, nogil=True)
def voxel_radius_stats(
    points: np.ndarray, voxel_size: float, radius: float, cap: int, out: np.ndarray
) -> None:
    """Voxel-grid filter, then radius outlier removal, then statistics of the survivors.

    Same result as ``voxel_centroids`` followed by keeping the centroids with
    ``radius_neighbor_counts(..., cap) >= cap`` (everything when ``cap <= 0``),
    without materialising the sorted voxel list: the points are counting-sorted
    into coarse cells of ``c = ceil(radius / voxel)`` voxels (so a cell is at least
    ``radius`` wide and holds whole voxels), each cell's voxels are reduced with a
    small local accumulator, and each voxel centroid then searches its own cell
    and the 26 around it through precomputed cell offsets, stopping at ``cap``.
    Falls back to the two general kernels when the coarse grid would be huge.

    Args:
        points: (N, 3) float64, N >= 1.
        out: (11,) float64 written as in :func:`_stats` (``out[1]`` survivors).
    """
    n = points.shape[0]
    inv = 1.0 / voxel_size
    origin = np.empty(3)
    for k in range(3):
        origin[k] = points[:, k].min() - 0.5 * voxel_size
    c = np.int64(np.ceil(radius * inv)) if cap > 0 else 1
    if c < 1:
        c = 1
    while c * voxel_size < radius:
        c += 1
    vidx = np.empty((n, 3), dtype=np.int64)
    vmax = np.zeros(3, dtype=np.int64)
    for i in range(n):
        for k in range(3):
            v = np.int64(np.floor((points[i, k] - origin[k]) * inv))
            vidx[i, k] = v
            if v > vmax[k]:
                vmax[k] = v
    dx = vmax[0] // c + 3  # one empty cell of padding on each side
    dy = vmax[1] // c + 3
    dz = vmax[2] // c + 3
    n_cells = dx * dy * dz
    if c > 16 or n_cells > 4 * n + 65536:
        cent = voxel_centroids(points, voxel_size)
        if cap > 0:
            keep = radius_neighbor_counts(cent, radius, cap) >= cap
        else:
            keep = np.ones(cent.shape[0], dtype=np.bool_)
        _stats(cent, keep, out)
        return
    # counting sort of the points by coarse cell (stable: voxel sums keep point order)
    cell = np.empty(n, dtype=np.int64)
    start = np.zeros(n_cells + 1, dtype=np.int64)
    for i in range(n):
        key = ((vidx[i, 0] // c + 1) * dy + (vidx[i, 1] // c + 1)) * dz + (vidx[i, 2] // c + 1)
        cell[i] = key
        start[key + 1] += 1
    for j in range(n_cells):
        start[j + 1] += start[j]
    order = np.empty(n, dtype=np.int64)
    fill = start[:-1].copy()
    for i in range(n):
        key = cell[i]
        order[fill[key]] = i
        fill[key] += 1
    # voxel centroids, grouped by coarse cell
    c3 = c * c * c
    lcount = np.zeros(c3, dtype=np.int64)
    lsum = np.zeros((c3, 3))
    touched = np.empty(c3, dtype=np.int64)
    cent = np.empty((n, 3))
    cstart = np.zeros(n_cells + 1, dtype=np.int64)
    m = 0
    for key in range(n_cells):
        cstart[key] = m
        a, b = start[key], start[key + 1]
        if a == b:
            continue
        nt = 0
        for j in range(a, b):
            i = order[j]
            s = ((vidx[i, 0] % c) * c + (vidx[i, 1] % c)) * c + (vidx[i, 2] % c)
            if lcount[s] == 0:
                touched[nt] = s
                nt += 1
            lcount[s] += 1
            for k in range(3):
                lsum[s, k] += points[i, k]
        for t in range(nt):
            s = touched[t]
            for k in range(3):
                cent[m, k] = lsum[s, k] / lcount[s]
                lsum[s, k] = 0.0
            lcount[s] = 0
            m += 1
    cstart[n_cells] = m
    keep = np.ones(m, dtype=np.bool_)
    if cap > 0:
        r2 = radius * radius
        offsets = _cell_offsets(dy, dz)
        for key in range(n_cells):
            a, b = cstart[key], cstart[key + 1]
            for i in range(a, b):
                px, py, pz = cent[i, 0], cent[i, 1], cent[i, 2]
                count = 0
                for q in range(a, b):  # own cell first: the cap is usually reached there
                    if q != i:
                        ddx = cent[q, 0] - px
                        ddy = cent[q, 1] - py
                        ddz = cent[q, 2] - pz
                        if ddx * ddx + ddy * ddy + ddz * ddz <= r2:
                            count += 1
                            if count >= cap:
                                break
                if count < cap:
                    for o in range(26):
                        nk = key + offsets[o]
                        for q in range(cstart[nk], cstart[nk + 1]):
                            ddx = cent[q, 0] - px
                            ddy = cent[q, 1] - py
                            ddz = cent[q, 2] - pz
                            if ddx * ddx + ddy * ddy + ddz * ddz <= r2:
                                count += 1
                                if count >= cap:
                                    break
                        if count >= cap:
                            break
                keep[i] = count >= cap
    _stats(cent[:m], keep, out)


@njit(cache=True, nogil=True)
def camera_cloud_stats(
    mask: np.ndarray,
    words: np.ndarray,
    depth: np.ndarray,
    width: int,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    z_min: float,
    z_max: float,
    min_points: int,
    cluster: bool,
    lut: np.ndarray,
    lut_inv_step: float,
    n_bins: int,
    bin_k: float,
    bin_g: float,
    bin_inv_w: float,
    valley_fraction: float,
    max_gap_bins: int,
    dominance: float,
    voxel_size: float,
    radius: float,
    cap: int,
) -> np.ndarray:
    """The whole camera path of one mask, straight from the mask and depth images.

    mask -> valid depth (``z_min <= z <= z_max``, compared in the depth dtype)
    -> nearest dominant depth cluster (bins through ``lut``, exact where a bin
    edge falls in the LUT cell) -> back-projection (Eq. 1) -> voxel grid ->
    radius outlier removal -> statistics.

    Args:
        mask: (H*W,) uint8 view of the boolean mask; ``words``: its first
            ``8 * (H*W // 8)`` bytes as uint64, to skip empty stretches 8 pixels at a time.
        depth: (H*W,) depth [m] (float32 or float64).

    Returns:
        (11,) float64: ``[n_valid, n_kept, sum xyz, min xyz, max xyz]``;
        ``n_kept`` is 0 when fewer than ``min_points`` depths are valid.
    """
    out = np.zeros(11)
    npx = mask.shape[0]
    nw = words.shape[0]
    # pass 0: how many mask pixels, and where the first / last ones are
    n_set = 0
    w_first = nw
    w_last = -1
    for w in range(nw):
        if words[w] != 0:
            if w_first == nw:
                w_first = w
            w_last = w
            for i in range(8 * w, 8 * w + 8):
                if mask[i] != 0:
                    n_set += 1
    for i in range(8 * nw, npx):
        if mask[i] != 0:
            n_set += 1
    # pass 1: gather the valid depths, bin them
    pix = np.empty(n_set, dtype=np.int64)
    zs = np.empty(n_set)
    bins = np.empty(n_set, dtype=np.int64)
    hist = np.zeros(n_bins, dtype=np.int64)
    n_lut = lut.shape[0]
    n = 0
    tail = 8 * nw
    i = 8 * w_first if w_first < nw else tail
    while i < npx:
        if i < tail and (i & 7) == 0:
            w = i >> 3
            if w > w_last:
                i = tail
                continue
            if words[w] == 0:
                i += 8
                continue
        if mask[i] != 0:
            z = depth[i]
            if z >= z_min and z <= z_max:
                zf = np.float64(z)
                pix[n] = i
                zs[n] = zf
                if cluster:
                    q = np.int64(zf * lut_inv_step)
                    b = lut[q] if q < n_lut else -1
                    if b < 0:
                        b = exact_bin(zf, bin_k, bin_g, bin_inv_w)
                    if b >= n_bins:
                        b = n_bins - 1
                    bins[n] = b
                    hist[b] += 1
                n += 1
        i += 1
    out[0] = n
    if n < min_points or n == 0:
        return out
    lo, hi = 0, n_bins
    if cluster:
        lo, hi = cluster_range(hist, valley_fraction, max_gap_bins, dominance)
    # pass 2: back-project the selected depths (Eq. 1)
    pts = np.empty((n, 3))
    m = 0
    for j in range(n):
        if cluster and (bins[j] < lo or bins[j] > hi):
            continue
        i = pix[j]
        z = zs[j]
        pts[m, 0] = (np.float64(i % width) - cx) * z / fx
        pts[m, 1] = (np.float64(i // width) - cy) * z / fy
        pts[m, 2] = z
        m += 1
    voxel_radius_stats(pts[:m], voxel_size, radius, cap, out)
    return out


# --------------------------------------------------------------------------- lidar


@njit(cache=True, nogil=True)
def project_scan(
    points: np.ndarray,
    R: np.ndarray,
    t: np.ndarray,
    fx: float,
    fy: float,
    cx: float,
    cy: float,
    width: int,
    height: int,
    min_r2: float,
    max_r2: float,
    min_z: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Eq. (2) for a whole scan in one pass: keep, transform and project (N, 3) lidar points.

    A point is kept when ``min_r2 <= |p|^2 <= max_r2`` (NaN fails), its camera-frame
    ``z > min_z`` and its rounded pixel ``floor(u + 0.5), floor(v + 0.5)`` is inside
    the image. Returns the (M, 3) camera-frame points and their (M,) linear pixel index.
    """
    n = points.shape[0]
    out = np.empty((n, 3))
    pix = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        r2 = x * x + y * y + z * z
        if not (r2 >= min_r2 and r2 <= max_r2):
            continue
        zc = x * R[2, 0] + y * R[2, 1] + z * R[2, 2] + t[2]
        if not zc > min_z:
            continue
        xc = x * R[0, 0] + y * R[0, 1] + z * R[0, 2] + t[0]
        yc = x * R[1, 0] + y * R[1, 1] + z * R[1, 2] + t[1]
        col = np.floor(fx * xc / zc + cx + 0.5)
        row = np.floor(fy * yc / zc + cy + 0.5)
        if col >= 0 and col < width and row >= 0 and row < height:
            out[m, 0] = xc
            out[m, 1] = yc
            out[m, 2] = zc
            pix[m] = np.int64(row) * width + np.int64(col)
            m += 1
    return out[:m], pix[:m]


@njit(cache=True, nogil=True)
def lidar_mask_select(
    points: np.ndarray,
    pixels: np.ndarray,
    mask: np.ndarray,
    min_points: int,
    cluster: bool,
    bin_k: float,
    bin_g: float,
    bin_inv_w: float,
    valley_fraction: float,
    max_gap_bins: int,
    dominance: float,
) -> tuple[int, np.ndarray]:
    """The projected points whose pixel is in ``mask`` (flat uint8), then the range cluster.

    Returns ``(points in the mask, selected (K, 3) points)``; the cluster step is
    skipped (and nothing selected) when fewer than ``min_points`` are in the mask.
    """
    n = pixels.shape[0]
    sel = np.empty(n, dtype=np.int64)
    m = 0
    for i in range(n):
        if mask[pixels[i]] != 0:
            sel[m] = i
            m += 1
    if m < min_points or m == 0:
        return m, np.empty((0, 3))
    if not cluster:
        out = np.empty((m, 3))
        for j in range(m):
            for k in range(3):
                out[j, k] = points[sel[j], k]
        return m, out
    rng = np.empty(m)
    for j in range(m):
        i = sel[j]
        rng[j] = np.sqrt(
            points[i, 0] * points[i, 0] + points[i, 1] * points[i, 1] + points[i, 2] * points[i, 2]
        )
    keep = cluster_select(rng, bin_k, bin_g, bin_inv_w, valley_fraction, max_gap_bins, dominance)
    kept = 0
    for j in range(m):
        if keep[j]:
            kept += 1
    out = np.empty((kept, 3))
    q = 0
    for j in range(m):
        if keep[j]:
            for k in range(3):
                out[q, k] = points[sel[j], k]
            q += 1
    return m, out


@njit(cache=True, nogil=True)
def radius_filter_stats(points: np.ndarray, radius: float, cap: int) -> np.ndarray:
    """Radius outlier removal (keep points with >= ``cap`` others within ``radius``), then stats.

    Returns (11,) float64 as :func:`_stats` (``out[1]`` survivors); ``cap <= 0`` keeps all.
    """
    out = np.zeros(11)
    out[0] = points.shape[0]
    if cap > 0:
        keep = radius_neighbor_counts(points, radius, cap) >= cap
    else:
        keep = np.ones(points.shape[0], dtype=np.bool_)
    _stats(points, keep, out)
    return out
