"""Compiled kernels (numba) for the steps numpy cannot vectorize well.

* the radius-neighbour count (a uniform grid with an early exit per point,
  which numpy would express as an O(N^2) distance matrix or a Python loop);
* the voxel-grid filter (numpy would need a sort or several scattered bincounts);
* the nearest-dominant-cluster selection (a histogram walk);
* the fused per-mask camera path (:func:`camera_cloud_stats`): mask and depth
  images in, centroid statistics out, without full-image index arrays or
  per-step copies;
* the one-pass scan projection (:func:`project_scan`) and the per-mask lidar
  selection (:func:`lidar_mask_select`, :func:`radius_filter_stats`).

Large temporaries of the camera path live in caller-provided work buffers
(see ``artmap.core.estimation``): allocating and freeing a few megabytes per
call makes the C allocator hand the pages back to the OS and fault them in
again on the next call, which costs more than the computation itself.

All kernels are single threaded, release the GIL and are compiled with
``cache=True`` so the JIT cost is paid once per installation, not per run.
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

# --------------------------------------------------------------------------- radius neighbours


# Grid sizes and cell keys are computed in float first: with huge finite coordinates
# (or a tiny cell) ``floor((p - origin) / cell)`` does not fit an int64, the float ->
# int conversion of such a value is undefined, and a key computed from it can index
# anywhere. A dense table is used only when its cell count (a float product) is
# small; int64 keys only when every axis has at most ``_AXIS_CELLS`` cells. Beyond
# that the radius search uses coarser cells (exact: the distance test decides) and
# the voxel grid sorts the voxel coordinates as floats (exact voxels).
_AXIS_CELLS = 2.0**20  # per-axis cells of a keyed grid: (2^20 + 4)^3 < 2^63


@njit(cache=True, nogil=True)
def _bounds(points: np.ndarray) -> tuple[np.ndarray, np.ndarray, bool]:
    """Per-axis min and max of the finite coordinates of (N, 3) points, and whether all are finite.

    An axis without a finite coordinate gets ``[0, 0]`` (a loop: faster than strided
    column reductions).
    """
    lo = np.full(3, np.inf)
    hi = np.full(3, -np.inf)
    finite = True
    for i in range(points.shape[0]):
        for k in range(3):
            p = points[i, k]
            if not math.isfinite(p):
                finite = False
                continue
            if p < lo[k]:
                lo[k] = p
            if p > hi[k]:
                hi[k] = p
    for k in range(3):
        if lo[k] > hi[k]:
            lo[k] = 0.0
            hi[k] = 0.0
    return lo, hi, finite


@njit(cache=True, nogil=True)
def _grid_cell(v: float, lo: float, inv2: float, limit: float) -> int:
    """``floor((v - lo) * inv2 / 2)`` clamped to ``[0, limit]`` (NaN -> 0), without overflow.

    Computed as ``(v / 2 - lo / 2) * inv2``: the halves cannot overflow, and for
    normal floats the result is bit-identical to ``floor((v - lo) * (inv2 / 2))``.
    """
    t = np.floor((0.5 * v - 0.5 * lo) * inv2)
    if not t >= 0.0:
        return np.int64(0)
    if t > limit:
        return np.int64(limit)
    return np.int64(t)


@njit(cache=True, nogil=True)
def _radius_counts_sorted(points: np.ndarray, radius: float, cap: int, counts: np.ndarray) -> None:
    """:func:`radius_neighbor_counts` for sparse clouds: sorted cell keys + binary searches.

    Cells of side ``radius`` (a point's neighbours are within one cell on each
    axis); an axis spanning more than 2^20 radii gets cells of its extent / 2^20
    so that the keys fit an int64 (more candidates, the same counts: every
    candidate is distance-tested). A non-finite coordinate gets a clamped cell; it
    is never within the radius of anything (its distances are inf or NaN).
    """
    n = points.shape[0]
    r2 = radius * radius
    mins, maxs, _ = _bounds(points)
    inv2 = np.empty(3)
    for k in range(3):
        half = 0.5 * maxs[k] - 0.5 * mins[k]  # half the extent: cannot overflow
        inv2[k] = 2.0 / max(radius, half * (2.0 / _AXIS_CELLS))
    dim = np.int64(_AXIS_CELLS) + 4
    dims = np.full(3, dim, dtype=np.int64)
    cells = np.empty((n, 3), dtype=np.int64)
    for i in range(n):
        for k in range(3):  # +1: room for -1
            cells[i, k] = _grid_cell(points[i, k], mins[k], inv2[k], _AXIS_CELLS) + 1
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


@njit(cache=True, nogil=True)
def _cell_ranges(dy: int, dz: int, reach: int, own: bool) -> np.ndarray:
    """(R, 2) key ranges ``[lo, hi)`` (relative to a cell's key) covering the cells within
    ``reach`` cells of a cell in a (., dy, dz) row-major grid: each column along z is one
    range of contiguous keys (the cells of a column are contiguous in key space, and so are
    their points after the counting sort). The own column comes first (one range with the
    cell itself when ``own``, else two ranges without it), then the other columns nearest
    first."""
    side = 2 * reach + 1
    n = side * side - 1 + (1 if own else 2)
    out = np.empty((n, 2), dtype=np.int64)
    near = np.empty(side * side - 1, dtype=np.int64)
    cols = np.empty(side * side - 1, dtype=np.int64)
    j = 0
    if own:  # one range: fewer, longer loops cost less than a cap check after the cell alone
        out[0, 0], out[0, 1] = -reach, reach + 1
        j = 1
    else:
        out[0, 0], out[0, 1] = -reach, 0
        out[1, 0], out[1, 1] = 1, reach + 1
        j = 2
    m = 0
    for a in range(-reach, reach + 1):
        for b in range(-reach, reach + 1):
            if a != 0 or b != 0:
                cols[m] = (a * dy + b) * dz
                # the smallest possible squared distance between the columns, faces first
                near[m] = 4 * (max(abs(a) - 1, 0) ** 2 + max(abs(b) - 1, 0) ** 2)
                near[m] += abs(a) + abs(b)
                m += 1
    order = np.argsort(near, kind="mergesort")
    for t in range(m):
        c = cols[order[t]]
        out[j + t, 0], out[j + t, 1] = c - reach, c + reach + 1
    return out


@njit(cache=True, nogil=True)
def _grid_cells(mins: np.ndarray, maxs: np.ndarray, inv: float, pad: float) -> float:
    """Cell count (in float: an int64 product could wrap) of the grid over the bounds."""
    n_cells = 1.0
    for k in range(3):  # floor is monotonic: the max cell is the cell of the max
        n_cells *= np.floor((maxs[k] - mins[k]) * inv) + pad
    return n_cells


# Radius grids: "fine" cells of side radius / sqrt(3) (a hair less): two points of one cell
# are always within the radius, so a cell holding more than ``cap`` points needs no search
# at all, the others search the 124 cells within 2 cells; used while the grid has at most
# 16 N + 4096 cells (a compact cloud: one object). Else "coarse" cells of side radius (a
# hair more): every point searches the 27 cells around it, own column first; up to
# 16 N + 4096 cells (a mask bleeding onto a wall metres behind: 5x fewer cells).
_FINE = 1.0 / math.sqrt(3.0) * (1.0 - 1e-9)
_COARSE = 1.0 + 1e-6


@njit(cache=True, nogil=True)
def _radius_grid(
    n: int, radius: float, mins: np.ndarray, maxs: np.ndarray, room: float
) -> tuple[float, float]:
    """``(inv cell side, cells)`` of the radius grid for N points in the bounds, at most
    ``room`` cells; 0 cells: none fits."""
    inv = 1.0 / (radius * _FINE)
    cells = _grid_cells(mins, maxs, inv, 5.0)
    if cells <= min(16 * n + 4096, room):
        return inv, cells
    inv = 1.0 / (radius * _COARSE)
    cells = _grid_cells(mins, maxs, inv, 3.0)
    if cells <= min(16 * n + 4096, room):
        return inv, cells
    return inv, 0.0


@njit(cache=True, nogil=True)
def _radius_counts(
    points: np.ndarray,
    radius: float,
    cap: int,
    counts: np.ndarray,
    start: np.ndarray,
    key: np.ndarray,
    order: np.ndarray,
    sp: np.ndarray,
    exact: bool = True,
) -> None:
    """:func:`radius_neighbor_counts` into ``counts`` (N,), with work buffers.

    ``exact=False``: only ``counts >= cap`` is exact (a point whose neighbourhood holds
    fewer points than the cap gets an upper bound below the cap, without distance tests).

    ``key`` and ``order`` hold >= N int64, ``sp`` >= 3N float64; ``start`` is the
    cell-offset table: when no grid fits it (or the grid limits above), sorted keys
    are used instead.

    It is over 80 lines because it is a numba kernel whose grid build and neighbour scan
    share their loop state and work buffers in one compiled loop nest (split, each part
    would pass those arrays back and forth on every call).
    """
    n = points.shape[0]
    if n == 0:
        return
    if cap <= 0:
        counts[:n] = 0
        return
    r2 = radius * radius
    mins, maxs, finite = _bounds(points)
    inv, n_cells_f = _radius_grid(n, radius, mins, maxs, start.shape[0] - 1.0)
    if not (finite and n_cells_f > 0.0 and n_cells_f + 1 <= start.shape[0]):
        _radius_counts_sorted(points, radius, cap, counts)
        return
    fine = inv * radius > 1.5  # cells of radius / sqrt(3)
    pad = 2 if fine else 1
    dims = np.empty(3, dtype=np.int64)
    for k in range(3):
        dims[k] = np.int64(np.floor((maxs[k] - mins[k]) * inv)) + 2 * pad + 1
    n_cells = dims[0] * dims[1] * dims[2]
    dy, dz = dims[1], dims[2]
    start[: n_cells + 1] = 0
    for i in range(n):
        # p - min >= 0 (finite): truncation is the floor
        cx = np.int64((points[i, 0] - mins[0]) * inv) + pad
        cy = np.int64((points[i, 1] - mins[1]) * inv) + pad
        cz = np.int64((points[i, 2] - mins[2]) * inv) + pad
        kk = (cx * dy + cy) * dz + cz
        key[i] = kk
        start[kk + 1] += 1
    for j in range(n_cells):
        start[j + 1] += start[j]
    # counting sort (``start`` used as the fill pointer, then shifted back)
    for i in range(n):
        kk = key[i]
        j = start[kk]
        start[kk] += 1
        order[j] = i
        sp[3 * j] = points[i, 0]
        sp[3 * j + 1] = points[i, 1]
        sp[3 * j + 2] = points[i, 2]
    for j in range(n_cells, 0, -1):
        start[j] = start[j - 1]
    start[0] = 0
    ranges = _cell_ranges(dy, dz, pad, not fine)
    n_rng = ranges.shape[0]
    j = 0
    while j < n:  # cell by cell, in cell order: the neighbour cells stay in cache
        kk = key[order[j]]
        a, b = start[kk], start[kk + 1]
        # fine cells: the other points of the cell are all within the radius
        own = b - a - 1 if fine else -1  # coarse: the point finds itself in its own cell
        if own >= cap:
            for i in range(a, b):
                counts[order[i]] = cap
            j = b
            continue
        if not exact:  # fewer points around than the cap: none can pass
            total = own if fine else -1
            for o in range(n_rng):
                total += start[kk + ranges[o, 1]] - start[kk + ranges[o, 0]]
            if total < cap:
                for i in range(a, b):
                    counts[order[i]] = total
                j = b
                continue
        for i in range(a, b):
            px, py, pz = sp[3 * i], sp[3 * i + 1], sp[3 * i + 2]
            count = own
            for o in range(n_rng):
                # a column of cells without a branch per point (an unpredictable branch
                # costs more than the few extra tests), the cap checked after each column
                q0 = np.uint64(3 * start[kk + ranges[o, 0]])
                q1 = np.uint64(3 * start[kk + ranges[o, 1]])
                for q in range(q0, q1, 3):  # unsigned: no wraparound checks
                    ddx = sp[q] - px
                    ddy = sp[q + np.uint64(1)] - py
                    ddz = sp[q + np.uint64(2)] - pz
                    count += np.int64(ddx * ddx + ddy * ddy + ddz * ddz <= r2)
                if count >= cap:
                    break
            counts[order[i]] = min(count, cap)
        j = b


@njit(cache=True, nogil=True)
def radius_neighbor_counts(points: np.ndarray, radius: float, cap: int) -> np.ndarray:
    """Count, for each point, the *other* points within ``radius`` (capped at ``cap``).

    A uniform grid is built with a counting sort (cell start offsets, points copied
    in cell order). Cells of side ``radius / sqrt(3)`` when the grid is small compared
    to the cloud: two points of one cell are always within the radius, so every point
    of a cell holding more than ``cap`` points is done without a distance test, the
    others test the 124 cells within two cells. Else (a sparse cloud, or one spanning
    metres of depth) cells of side ``radius``: each point tests the 27 cells around it.
    Nearest cells first, and the count stops at ``cap``: O(N + cells) plus O(cap) tests
    per point on a surface. Clouds whose grid would be much larger than the point
    count still use sorted cell keys (:func:`_radius_counts_sorted`: any finite coordinates; a
    non-finite point has no neighbours and is nobody's neighbour).

    Args:
        points: (N, 3) float64 [m].
        radius: search radius [m], finite and > 0 (inclusive: distance <= radius counts).
        cap: stop counting at this many neighbours.

    Returns:
        (N,) int64 neighbour counts, each <= cap.
    """
    return _neighbor_counts(points, radius, cap, True)


@njit(cache=True, nogil=True)
def _neighbor_counts(points: np.ndarray, radius: float, cap: int, exact: bool) -> np.ndarray:
    """:func:`radius_neighbor_counts`; ``exact=False``: see :func:`_radius_counts`."""
    n = points.shape[0]
    counts = np.zeros(n, dtype=np.int64)
    if n == 0 or cap <= 0:
        return counts
    if not (radius > 0.0 and radius < np.inf):
        raise ValueError("radius must be finite and > 0")
    lo, hi, _ = _bounds(points)
    n_cells_f = _radius_grid(n, radius, lo, hi, np.inf)[1]  # the grid _radius_counts uses
    _radius_counts(
        points,
        radius,
        cap,
        counts,
        np.empty(np.int64(n_cells_f) + 1, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(n, dtype=np.int64),
        np.empty(3 * n),
        exact,
    )
    return counts


# --------------------------------------------------------------------------- voxel grid


@njit(cache=True, nogil=True)
def _voxel_sorted(pts: np.ndarray, origin: np.ndarray, inv: float, out: np.ndarray) -> int:
    """Voxel centroids of (M, 3) points by sorting their voxels: writes ``out[:nvox]``, returns nvox.

    Voxel ``floor((p - origin) * inv)`` per axis, computed in float (halves first,
    so it cannot overflow). When every axis has at most 2^20 voxels the voxels are
    int64 keys (stable sort: each centroid sums its points in input order, as the
    dense table does). Otherwise (huge finite coordinates, a tiny voxel, non-finite
    points) the float voxel coordinates are sorted lexicographically, which is the
    same order, and each centroid is accumulated relative to the voxel's first
    point so that it cannot overflow either. ``out`` has >= M rows.
    """
    m = pts.shape[0]
    if m == 0:
        return 0
    cell = np.empty((m, 3))
    keyed = True
    inv2 = 2.0 * inv
    for j in range(m):
        for k in range(3):
            c = np.floor((0.5 * pts[j, k] - 0.5 * origin[k]) * inv2)
            cell[j, k] = c
            if not (c >= 0.0 and c <= _AXIS_CELLS):
                keyed = False
    if keyed:
        dim = np.int64(_AXIS_CELLS) + 1
        keys = np.empty(m, dtype=np.int64)
        for j in range(m):
            keys[j] = (np.int64(cell[j, 0]) * dim + np.int64(cell[j, 1])) * dim + np.int64(
                cell[j, 2]
            )
        order = np.argsort(keys, kind="mergesort")
    else:  # lexicographic (x, y, z): stable sorts by z, then y, then x
        order = np.argsort(cell[:, 2], kind="mergesort")
        order = order[np.argsort(cell[order, 1], kind="mergesort")]
        order = order[np.argsort(cell[order, 0], kind="mergesort")]
    base = np.zeros(3)
    nvox = 0
    cnt = 0
    prev = -1
    for t in range(m):
        j = order[t]
        if prev < 0 or (
            cell[j, 0] != cell[prev, 0]
            or cell[j, 1] != cell[prev, 1]
            or cell[j, 2] != cell[prev, 2]
        ):
            if nvox > 0:
                for k in range(3):
                    out[nvox - 1, k] = base[k] + out[nvox - 1, k] / cnt
            for k in range(3):
                base[k] = 0.0 if keyed else pts[j, k]
                out[nvox, k] = 0.0
            nvox += 1
            cnt = 0
        cnt += 1
        for k in range(3):
            out[nvox - 1, k] += pts[j, k] - base[k]
        prev = j
    for k in range(3):
        out[nvox - 1, k] = base[k] + out[nvox - 1, k] / cnt
    return nvox


@njit(cache=True, nogil=True)
def voxel_centroids(points: np.ndarray, voxel_size: float) -> np.ndarray:
    """Voxel-grid filter: the mean of the points in each occupied voxel.

    Grid origin ``min(points) - voxel_size / 2`` (as PCL / Open3D). A dense
    accumulator is used when the grid is small compared to the cloud, else the
    voxels are sorted (:func:`_voxel_sorted`: exact for any finite coordinates,
    also when the voxel indices do not fit an int64).

    Args:
        points: (N, 3) float64 [m], N >= 1; voxel_size: leaf size [m], finite and > 0.

    Returns:
        (M, 3) voxel centroids in increasing voxel-key order (lexicographic in x, y, z).
    """
    n = points.shape[0]
    if not (voxel_size > 0.0 and voxel_size < np.inf):
        raise ValueError("voxel_size must be finite and > 0")
    inv = 1.0 / voxel_size
    origin, hi, finite = _bounds(points)
    n_cells_f = 1.0
    for k in range(3):
        origin[k] -= 0.5 * voxel_size
        n_cells_f *= np.floor((hi[k] - origin[k]) * inv) + 1.0
    if not (finite and n_cells_f <= 8 * n + 4096):  # in float: an int64 product could wrap
        out = np.empty((n, 3))
        return out[: _voxel_sorted(points, origin, inv, out)].copy()
    dims = np.ones(3, dtype=np.int64)
    for k in range(3):
        dims[k] = np.int64(np.floor((hi[k] - origin[k]) * inv)) + 1
    n_cells = dims[0] * dims[1] * dims[2]
    sums = np.zeros((n_cells, 3))
    counts = np.zeros(n_cells, dtype=np.int64)
    for i in range(n):
        key = (
            np.int64(np.floor((points[i, 0] - origin[0]) * inv)) * dims[1]
            + np.int64(np.floor((points[i, 1] - origin[1]) * inv))
        ) * dims[2] + np.int64(np.floor((points[i, 2] - origin[2]) * inv))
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


# --------------------------------------------------------------------------- depth clusters

_BIN_LIMIT = 2.0**40
_HIST_BINS = 2**24  # cluster_select: bins further than this beyond the nearest are pooled


@njit(cache=True, nogil=True)
def exact_bin(z: float, k: float, g: float, inv_w: float) -> int:
    """Depth-cluster bin of ``z``: ``floor(log1p(z * k) / g)`` (``floor(z * inv_w)`` when g == 0).

    Clamped to ``+-2^40`` (NaN to the low end), far beyond any real depth's bin.
    """
    t = np.floor(math.log1p(z * k) / g) if g > 0.0 else np.floor(z * inv_w)
    if not t >= -_BIN_LIMIT:  # NaN too: clamped, never converted out of the int64 range
        return np.int64(-_BIN_LIMIT)
    return np.int64(min(t, _BIN_LIMIT))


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
    """Boolean selection of the nearest dominant depth cluster of (N >= 1,) positive depths.

    Depths more than 2^24 bins beyond the nearest share the last histogram bin.
    """
    n = depth.shape[0]
    bins = np.empty(n, dtype=np.int64)
    bmin = np.int64(2**62)
    bmax = -bmin
    for i in range(n):
        b = exact_bin(depth[i], k, g, inv_w)
        bins[i] = b
        bmin = min(bmin, b)
        bmax = max(bmax, b)
    span = min(bmax - bmin, _HIST_BINS - 1)  # far bins pooled: a bounded histogram
    hist = np.zeros(span + 1, dtype=np.int64)
    for i in range(n):
        bins[i] = min(bins[i] - bmin, span)
        hist[bins[i]] += 1
    lo, hi = cluster_range(hist, valley_fraction, max_gap_bins, dominance)
    out = np.empty(n, dtype=np.bool_)
    for i in range(n):
        out[i] = lo <= bins[i] <= hi
    return out


# --------------------------------------------------------------------------- statistics


#: length of the statistics record :func:`_stats` fills
N_STATS = 17


@njit(cache=True, nogil=True)
def _stats(
    points: np.ndarray, counts: np.ndarray, cap: int, out: np.ndarray, level: np.ndarray
) -> None:
    """Over the points with ``counts >= cap``: out[1] = how many, out[2:5] sum, [5:8] min,
    [8:11] max (camera frame), [11:14] min and [14:17] max of ``level @ p`` (the camera
    frame turned level, :func:`artmap.core.geometry.level_rotation`)."""
    m = 0
    for k in range(3):
        out[2 + k] = 0.0
        out[5 + k] = np.inf
        out[8 + k] = -np.inf
        out[11 + k] = np.inf
        out[14 + k] = -np.inf
    for i in range(points.shape[0]):
        if counts[i] >= cap:
            m += 1
            for k in range(3):
                p = points[i, k]
                out[2 + k] += p
                if p < out[5 + k]:
                    out[5 + k] = p
                if p > out[8 + k]:
                    out[8 + k] = p
            for k in range(3):
                q = (
                    level[k, 0] * points[i, 0]
                    + level[k, 1] * points[i, 1]
                    + level[k, 2] * points[i, 2]
                )
                if q < out[11 + k]:
                    out[11 + k] = q
                if q > out[14 + k]:
                    out[14 + k] = q
    out[1] = m


# --------------------------------------------------------------------------- camera centroid


# The camera kernel's parameters, one float64 record (integers and flags stored exactly):
# built once per parameter set by ``artmap.core.estimation`` and cached there.
P_WIDTH = 0
P_FX = 1
P_FY = 2
P_CX = 3
P_CY = 4
P_Z_MIN = 5  # valid depth range, already rounded to the depth image's dtype
P_Z_MAX = 6
P_MIN_POINTS = 7
P_CLUSTER = 8  # 1.0: the depth-cluster step is on
P_LUT_INV_STEP = 9
P_N_BINS = 10
P_BIN_K = 11
P_BIN_G = 12
P_BIN_INV_W = 13
P_VALLEY = 14
P_MAX_GAP = 15
P_DOMINANCE = 16
P_VOXEL = 17
P_RADIUS = 18
P_CAP = 19
N_PARAMS = 20

# The voxel hash packs a voxel's key and id into one int64 (``key << _VID_BITS | id``, -1:
# empty): one load per probe. Grids with more cells than ``_KEY_LIMIT`` (or more voxels
# than ids) take the sorted path.
_VID_BITS = 23
_KEY_LIMIT = 2.0 ** (63 - _VID_BITS)


@njit(cache=True, nogil=True)
def count_set(mask: np.ndarray, words: np.ndarray) -> tuple[int, int, int]:
    """``(n, lo, hi)``: the number of nonzero bytes of the flat uint8 ``mask`` and a span
    ``[lo, hi)`` holding all of them (``lo`` a multiple of 8; ``(0, 0)`` when empty).

    ``words``: the mask's first ``8 * (len // 8)`` bytes as uint64, read in blocks of 64
    words: an empty block is one OR reduction (vectorized), the words of a non-empty one
    are counted with a bit fold, without a branch per word (faster than
    ``np.count_nonzero`` on a mostly empty image).
    """
    lo8 = np.uint64(0x0101010101010101)
    total = 0
    first = -1
    last = -1
    nw = words.shape[0]
    for b in range(0, nw, 64):  # blocks of 64 words OR-ed (vectorized): empty ones skipped
        e = min(b + 64, nw)
        acc = np.uint64(0)
        for w in range(b, e):
            acc |= words[w]
        if acc == 0:
            continue
        s = np.uint64(0)
        for w in range(b, e):  # bit 0 of each byte: the OR of its 8 bits, then a byte sum
            x = words[w]
            x |= x >> np.uint64(4)
            x |= x >> np.uint64(2)
            x |= x >> np.uint64(1)
            s += ((x & lo8) * lo8) >> np.uint64(56)
        total += np.int64(s)
        if first < 0:
            first = b
            while words[first] == 0:
                first += 1
        last = e - 1
        while words[last] == 0:
            last -= 1
    lo = 8 * first if first >= 0 else -1
    hi = 8 * (last + 1)
    for i in range(8 * nw, mask.shape[0]):  # the bytes past the last word
        if mask[i] != 0:
            total += 1
            if lo < 0:
                lo = 8 * nw
            hi = mask.shape[0]
    if lo < 0:
        return 0, 0, 0
    return total, lo, hi


def camera_work_sizes(n: int, n_bins: int) -> tuple[int, int, int]:
    """Work-buffer lengths (hash table int64, int64, float64) :func:`camera_cloud_stats`
    needs for ``n`` mask pixels and ``n_bins`` depth-cluster bins.

    ``T`` is the power of two >= n (at least 2048) and ``V = T / 2`` the most voxels the
    buffers hold (a cloud with more, i.e. under 2 points a voxel: a far, noisy one, takes
    the sorted path with buffers of its own). The table holds the voxel hash (``T``: packed
    keys and ids, all -1 between calls); the float64 buffer the back-projected
    points (3n, later the radius search's sorted copy) then the voxel sums / centroids
    (3V); the int64 buffer the voxel counts, slots and keys (3V, reused by the radius
    search), the neighbour counts (V), then the radius grid's cell table (4n + 65537, at
    least ``n_bins``: the depth histogram before it). 90-130 bytes a pixel in all.
    """
    t = 1 << max(11, int(n - 1).bit_length())
    v = t // 2
    return t, 4 * v + 4 * n + max(65537, n_bins), 3 * n + 3 * v


@njit(cache=True, nogil=True)
def camera_cloud_stats(
    mask: np.ndarray,
    words: np.ndarray,
    depth: np.ndarray,
    prm: np.ndarray,
    lut: np.ndarray,
    n_set: int,
    px_lo: int,
    px_hi: int,
    table: np.ndarray,
    ws64: np.ndarray,
    wsf: np.ndarray,
    out: np.ndarray,
    level: np.ndarray,
) -> None:
    """The whole camera path of one mask, straight from the mask and depth images.

    mask -> valid depth (``z_min <= z <= z_max``) back-projected (Eq. 1) -> nearest
    dominant depth cluster (bins through ``lut``, exact where a bin edge falls in the
    LUT cell) -> voxel grid (origin ``min - voxel / 2``) -> radius outlier removal
    (``>= cap`` other voxel centroids within ``radius``) -> statistics of the
    survivors. Pass 1 reads each mask pixel once (8 at a time where the mask is
    empty) and keeps the back-projected points; the voxel grid is a hash table of
    the occupied voxels (work proportional to the points and the voxels, not to the
    bounding box: a mask bleeding onto a wall metres behind costs no more per point);
    the radius search runs on a grid of the voxel centroids.

    Args:
        mask: (H*W,) uint8 view of the boolean mask; ``words``: its first
            ``8 * (H*W // 8)`` bytes as uint64, to skip empty stretches 8 pixels at a time.
        depth: (H*W,) depth [m] (float32 or float64).
        prm: (N_PARAMS,) float64 parameter record (the ``P_*`` indices).
        lut: the depth-cluster bin lookup table.
        n_set: number of nonzero mask pixels; ``px_lo``, ``px_hi``: a span of pixels
            holding all of them, ``px_lo`` a multiple of 8 (:func:`count_set`).
        table, ws64, wsf: work buffers of :func:`camera_work_sizes` (n_set) elements or
            more; ``table`` must be all -1 (it is left that way).
        out: (N_STATS,) float64, filled with ``[n_valid, n_kept, sum xyz, min xyz, max xyz,
            level min xyz, level max xyz]`` (:func:`_stats`); ``n_kept`` is 0 when fewer
            than ``min_points`` depths are valid.
        level: (3, 3) the rotation that turns the camera frame level (the extents' frame).

    It is over 80 lines because the whole path is one numba kernel on purpose: one call
    per mask, the points never leave the work buffers between the steps, and the passes
    share the hash table and the cached voxel (split, they would return arrays per step).
    """
    for k in range(N_STATS):
        out[k] = 0.0
    width = np.int64(prm[P_WIDTH])
    fx, fy, cx, cy = prm[P_FX], prm[P_FY], prm[P_CX], prm[P_CY]
    z_min, z_max = prm[P_Z_MIN], prm[P_Z_MAX]
    cluster = prm[P_CLUSTER] != 0.0
    n_bins = np.int64(prm[P_N_BINS])
    inv_step, bin_k, bin_g, bin_inv_w = (
        prm[P_LUT_INV_STEP],
        prm[P_BIN_K],
        prm[P_BIN_G],
        prm[P_BIN_INV_W],
    )
    n_lut = lut.shape[0]
    npx = mask.shape[0]
    nw = words.shape[0]
    n = n_set
    pts = wsf[: 3 * n]
    # the power of two >= n (at least 2048), as camera_work_sizes sizes the table: from the
    # mask, not from the buffer's length, so neither a mask's path nor its sums depend on
    # the larger masks this thread saw before (buffers are kept and only ever grow)
    t_max = 2048
    while t_max < n:
        t_max *= 2
    while t_max > table.shape[0] and t_max > 2048:  # a caller's smaller buffer
        t_max //= 2
    v_max = t_max // 2  # the most voxels the buffers hold
    hist = ws64[4 * v_max : 4 * v_max + n_bins]  # later the radius grid's cell table
    if cluster:
        hist[:] = 0
    # pass 1: the valid depths; without the cluster step back-projected (Eq. 1) and
    # bounded at once, with it binned, and only their pixels kept (``(row << 32) | col``,
    # exact in a float64, in the last third of the points' buffer: pass 2 fills the
    # points from the front and never overtakes the pixels it has yet to read)
    mnx = mny = mnz = np.inf
    mxx = mxy = mxz = -np.inf
    nv = 0
    tail = 8 * nw
    px_lo = max(px_lo - px_lo % 8, 0)  # word aligned
    px_hi = min(px_hi, npx)
    row = px_lo // width
    row_start = row * width
    i = px_lo
    while i < px_hi:
        if i < tail and (i & 7) == 0 and words[i >> 3] == 0:
            i += 8
            continue
        if mask[i] != 0:
            zf = np.float64(depth[i])  # exact: z_min / z_max are in the depth's dtype
            if zf >= z_min and zf <= z_max:
                while i >= row_start + width:
                    row += 1
                    row_start += width
                if cluster:  # the bin through the LUT, exact where ambiguous; clamped
                    # (written out, here and in pass 2: a call costs 4x the lookup)
                    pts[2 * n + nv] = np.float64((np.int64(row) << 32) | np.int64(i - row_start))
                    q = np.int64(zf * inv_step) if zf >= 0.0 else -1
                    bb = lut[q] if 0 <= q < n_lut else -1
                    if bb < 0:
                        bb = exact_bin(zf, bin_k, bin_g, bin_inv_w)
                    hist[min(max(bb, 0), n_bins - 1)] += 1
                else:
                    x = (np.float64(i - row_start) - cx) * zf / fx
                    y = (np.float64(row) - cy) * zf / fy
                    pts[3 * nv] = x
                    pts[3 * nv + 1] = y
                    pts[3 * nv + 2] = zf
                    mnx = min(mnx, x)
                    mxx = max(mxx, x)
                    mny = min(mny, y)
                    mxy = max(mxy, y)
                    mnz = min(mnz, zf)
                    mxz = max(mxz, zf)
                nv += 1
        i += 1
    out[0] = nv
    if nv < np.int64(prm[P_MIN_POINTS]) or nv == 0:
        return
    m = nv
    if cluster:  # pass 2: keep the cluster, back-project it (Eq. 1), bounds
        lo, hi = cluster_range(hist, prm[P_VALLEY], np.int64(prm[P_MAX_GAP]), prm[P_DOMINANCE])
        m = 0
        for j in range(nv):
            p = np.int64(pts[2 * n + j])
            r = p >> 32
            c = p & 0xFFFFFFFF
            zf = np.float64(depth[r * width + c])
            q = np.int64(zf * inv_step) if zf >= 0.0 else -1
            bb = lut[q] if 0 <= q < n_lut else -1
            if bb < 0:
                bb = exact_bin(zf, bin_k, bin_g, bin_inv_w)
            bb = min(max(bb, 0), n_bins - 1)
            if bb < lo or bb > hi:
                continue
            x = (np.float64(c) - cx) * zf / fx
            y = (np.float64(r) - cy) * zf / fy
            mnx = min(mnx, x)
            mxx = max(mxx, x)
            mny = min(mny, y)
            mxy = max(mxy, y)
            mnz = min(mnz, zf)
            mxz = max(mxz, zf)
            pts[3 * m] = x
            pts[3 * m + 1] = y
            pts[3 * m + 2] = zf
            m += 1
    # pass 3: voxel grid
    voxel = prm[P_VOXEL]
    inv = 1.0 / voxel
    ox, oy, oz = mnx - 0.5 * voxel, mny - 0.5 * voxel, mnz - 0.5 * voxel
    cent_all = wsf[3 * n : 3 * n + 3 * v_max]
    finite = (
        math.isfinite(mnx)
        and math.isfinite(mny)
        and math.isfinite(mnz)
        and math.isfinite(mxx)
        and math.isfinite(mxy)
        and math.isfinite(mxz)
    )
    # voxel keys: the cell's index in the row-major grid over the bounds (computed in float
    # first: the grid's cell count must fit an int64 exactly)
    d0 = np.floor((mxx - ox) * inv) + 1.0
    d1 = np.floor((mxy - oy) * inv) + 1.0
    d2 = np.floor((mxz - oz) * inv) + 1.0
    keyed = finite and d0 * d1 * d2 < _KEY_LIMIT and v_max < (1 << _VID_BITS)
    nvox = 0
    if keyed:
        # slots in [0, t_max), each -1 or ``key << _VID_BITS | id`` (one load a probe); the
        # used slots are reset to -1 below, so the table is all -1 between calls
        tkey = table[:t_max]
        vcnt = ws64[:v_max]
        vslot = ws64[v_max : 2 * v_max]
        n1, n2 = np.int64(d1), np.int64(d2)
        # open addressing on the key modulo the table size: a grid that fits the table is
        # indexed directly, a larger one (a mask bleeding onto a wall metres behind) wraps;
        # neighbouring pixels stay in neighbouring slots (no scattering hash), and the
        # table (>= the points) is at most half full: nvox <= v_max
        tmask = np.uint64(t_max - 1)
        for j in range(m):
            x, y, zf = pts[3 * j], pts[3 * j + 1], pts[3 * j + 2]
            # x >= the min > ox, so x - ox >= 0: truncation is the floor
            key = (np.int64((x - ox) * inv) * n1 + np.int64((y - oy) * inv)) * n2 + np.int64(
                (zf - oz) * inv
            )
            s = np.uint64(key) & tmask  # unsigned: no negative-index wraparound check
            e = tkey[s]
            while e >= 0 and (e >> _VID_BITS) != key:
                s = (s + np.uint64(1)) & tmask
                e = tkey[s]
            if e >= 0:
                vid = e & ((1 << _VID_BITS) - 1)
            else:  # a new voxel
                if nvox == v_max:  # more voxels than the buffers hold: sorted, below
                    keyed = False
                    break
                vid = nvox
                nvox += 1
                tkey[s] = (key << _VID_BITS) | vid
                vslot[vid] = np.int64(s)
                vcnt[vid] = 0
                cent_all[3 * vid] = 0.0
                cent_all[3 * vid + 1] = 0.0
                cent_all[3 * vid + 2] = 0.0
            vcnt[vid] += 1  # the sums in input order, as one pass over the points
            cent_all[3 * vid] += x
            cent_all[3 * vid + 1] += y
            cent_all[3 * vid + 2] += zf
        for v in range(nvox):  # centroids; resets the table
            if keyed:
                cv = vcnt[v]
                for k in range(3):
                    cent_all[3 * v + k] = cent_all[3 * v + k] / cv
            tkey[vslot[v]] = -1
    cap = np.int64(prm[P_CAP])
    if keyed:
        cent = cent_all[: 3 * nvox].reshape((nvox, 3))
        # radius outlier removal on the voxel centroids (the points' buffer is free now)
        counts = ws64[3 * v_max : 4 * v_max]
        if cap > 0:
            _radius_counts(
                cent,
                prm[P_RADIUS],
                cap,
                counts,
                ws64[4 * v_max :],
                ws64[:v_max],
                ws64[v_max : 2 * v_max],
                wsf[: 3 * n],
                False,  # only counts >= cap matter here
            )
        else:
            counts[:nvox] = 0
    else:  # a huge grid, non-finite points or more voxels than the buffers hold: sorted
        origin = np.empty(3)
        origin[0], origin[1], origin[2] = ox, oy, oz
        sorted_cent = np.empty((m, 3))
        nvox = _voxel_sorted(pts[: 3 * m].reshape((m, 3)), origin, inv, sorted_cent)
        cent = sorted_cent[:nvox]
        counts = np.zeros(nvox, dtype=np.int64)
        if cap > 0:
            counts = _neighbor_counts(cent, prm[P_RADIUS], cap, False)
    _stats(cent, counts[:nvox], cap, out, level)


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

    A point in front of the camera whose column is more than a pixel left or right of the
    image (``fx x < -(cx + 1.5) z`` or ``fx x > (width - cx + 0.5) z``: most of a 360-degree
    scan's front half) is dropped before the divisions. Rounding cannot move a column by a
    pixel, and a comparison with NaN or an overflowed bound fails (the point then takes the
    exact test), so the same points are kept as by the exact test alone.
    """
    n = points.shape[0]
    out = np.empty((n, 3))
    pix = np.empty(n, dtype=np.int64)
    m = 0
    quick = fx > 0.0 and min_z >= 0.0  # the bounds below assume z > 0 and fx > 0
    c_lo, c_hi = -(cx + 1.5), width - cx + 0.5
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        r2 = x * x + y * y + z * z
        if not (r2 >= min_r2 and r2 <= max_r2):
            continue
        zc = x * R[2, 0] + y * R[2, 1] + z * R[2, 2] + t[2]
        if not zc > min_z:
            continue
        xc = x * R[0, 0] + y * R[0, 1] + z * R[0, 2] + t[0]
        if quick:
            a = fx * xc
            if a < c_lo * zc or a > c_hi * zc:
                continue
        yc = x * R[1, 0] + y * R[1, 1] + z * R[1, 2] + t[1]
        col = np.floor(fx * xc / zc + cx + 0.5)
        row = np.floor(fy * yc / zc + cy + 0.5)
        if col >= 0 and col < width and row >= 0 and row < height:
            out[m, 0] = xc
            out[m, 1] = yc
            out[m, 2] = zc
            pix[m] = np.int64(row) * width + np.int64(col)
            m += 1
    return out[:m].copy(), pix[:m].copy()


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
    n_px = mask.shape[0]
    for i in range(n):
        p = pixels[i]
        if 0 <= p < n_px and mask[p] != 0:  # a pixel outside the image is in no mask
            sel[m] = i
            m += 1
    if m < min_points or m == 0:
        return m, np.empty((0, 3))
    keep = np.ones(m, dtype=np.bool_)
    kept = m
    if cluster:
        rng = np.empty(m)
        for j in range(m):
            i = sel[j]
            x, y, z = points[i, 0], points[i, 1], points[i, 2]
            rng[j] = np.sqrt(x * x + y * y + z * z)
        keep = cluster_select(
            rng, bin_k, bin_g, bin_inv_w, valley_fraction, max_gap_bins, dominance
        )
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
def median_range(points: np.ndarray) -> float:
    """The median distance of (N >= 1, 3) points from the origin (``np.median`` of the norms)."""
    n = points.shape[0]
    if n == 0:
        return np.nan
    r = np.empty(n)
    for i in range(n):
        x, y, z = points[i, 0], points[i, 1], points[i, 2]
        r[i] = np.sqrt(x * x + y * y + z * z)
    r = np.partition(r, n // 2)  # a selection, not a sort: the same order statistics
    if n % 2:
        return r[n // 2]
    return (r[: n // 2].max() + r[n // 2]) / 2.0


@njit(cache=True, nogil=True)
def radius_filter_stats(
    points: np.ndarray, radius: float, cap: int, level: np.ndarray
) -> np.ndarray:
    """Radius outlier removal (keep points with >= ``cap`` others within ``radius``), then stats.

    Returns (N_STATS,) float64 as :func:`_stats` (``out[1]`` survivors); ``cap <= 0`` keeps
    all; ``level``: (3, 3) the level rotation of the extents.
    """
    out = np.zeros(N_STATS)
    n = points.shape[0]
    out[0] = n
    counts = np.zeros(n, dtype=np.int64)
    if cap > 0 and n > 0:
        counts = radius_neighbor_counts(points, radius, cap)
    _stats(points, counts, max(cap, 0), out, level)
    return out


@njit(cache=True, nogil=True, inline="always")
def _order(a: float, b: float) -> tuple[float, float]:
    """(min, max): one compare-exchange of a sorting network."""
    return min(a, b), max(a, b)


@njit(cache=True, nogil=True)
def median3x3(image: np.ndarray) -> np.ndarray:
    """The 3 x 3 median filter of a (H, W) float32 image, borders by the nearest pixel
    (``scipy.ndimage.median_filter(image, size=3, mode="nearest")``, exactly: the median
    of nine values is one of them).

    Devillard's median-of-9 network per pixel (N. Devillard, "Fast median search", 1998:
    19 compare-exchanges, the median lands in p4) instead of scipy's generic rank filter
    (31 ms against ~1.2 ms on 640 x 360: the extrinsic refinement filters each kept
    frame, ``extrinsic_check.depth_edges``). NaN-free input (depth_edges zeroes invalid
    depth first).
    """
    h, w = image.shape
    out = np.empty((h, w), dtype=image.dtype)
    for r in range(h):
        r0 = r - 1 if r > 0 else 0
        r2 = r + 1 if r < h - 1 else h - 1
        for c in range(w):
            c0 = c - 1 if c > 0 else 0
            c2 = c + 1 if c < w - 1 else w - 1
            p0, p1, p2 = image[r0, c0], image[r0, c], image[r0, c2]
            p3, p4, p5 = image[r, c0], image[r, c], image[r, c2]
            p6, p7, p8 = image[r2, c0], image[r2, c], image[r2, c2]
            p1, p2 = _order(p1, p2)
            p4, p5 = _order(p4, p5)
            p7, p8 = _order(p7, p8)
            p0, p1 = _order(p0, p1)
            p3, p4 = _order(p3, p4)
            p6, p7 = _order(p6, p7)
            p1, p2 = _order(p1, p2)
            p4, p5 = _order(p4, p5)
            p7, p8 = _order(p7, p8)
            p0, p3 = _order(p0, p3)
            p5, p8 = _order(p5, p8)
            p4, p7 = _order(p4, p7)
            p3, p6 = _order(p3, p6)
            p1, p4 = _order(p1, p4)
            p2, p5 = _order(p2, p5)
            p4, p7 = _order(p4, p7)
            p4, p2 = _order(p4, p2)
            p6, p4 = _order(p6, p4)
            p4, p2 = _order(p4, p2)
            out[r, c] = p4
    return out
