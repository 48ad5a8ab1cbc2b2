"""The float paths of ``Mapper.process`` and the track update against their definitions,
bit for bit (issue 16: the per-observation work without changing any output)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.core.estimation import CentroidEstimate
from artmap.core.fusion import Fused6, fuse_information, fuse_information_floats
from artmap.core.params import FusionParams, UncertaintyParams
from artmap.core.tracks import ArtifactTrack
from artmap.core.types import Observation, Sensor, SensorSetup
from artmap.core.uncertainty import (
    PoseNoise,
    camera_covariance,
    congruence,
    lidar_covariance,
    quadratic,
    sym_inverse,
    upper,
)

U = UncertaintyParams()
BOTH = frozenset({Sensor.CAMERA, Sensor.LIDAR})


def _reference(
    window: list[tuple[float, float, float, float, float]],
    covs: list[tuple[float, ...]] | None,
    up: tuple[float, float, float],
) -> dict[str, object]:
    """The track's statistics as the definitions read, in separate passes (Eq. 7-8, the
    circular mean, the precision-weighted mean with its standard error and consistency):
    ``window`` holds (x, y, z, radius, view angle) oldest first, ``covs`` the upper triangles."""
    n = len(window)
    sx = sy = sz = sr = sc = ss = 0.0
    for x, y, z, r, a in window:
        sx, sy, sz, sr = sx + x, sy + y, sz + z, sr + r
        sc, ss = sc + math.cos(a), ss + math.sin(a)
    mx, my, mz = sx / n, sy / n, sz / n
    var = 0.0
    for x, y, z, _, _ in window:
        var += (x - mx) * (x - mx) + (y - my) * (y - my) + (z - mz) * (z - mz)
    out: dict[str, object] = {
        "mean": (mx, my, mz),
        "variance": var / n,
        "mean_radius": sr / n,
        "radius": sorted(w[3] for w in window)[(3 * (n - 1)) // 4],
        "view_angle": math.atan2(ss, sc),
    }
    if covs is None:
        return out
    ws = [3.0 / max(S[0] + S[3] + S[5], 1e-12) for S in covs]
    wsum = mx = my = mz = 0.0
    P = [0.0] * 6
    for w, S, (x, y, z, _, _) in zip(ws, covs, window, strict=True):
        wsum, mx, my, mz = wsum + w, mx + w * x, my + w * y, mz + w * z
        for k in range(6):
            P[k] += w * w * S[k]
    mx, my, mz = mx / wsum, my / wsum, mz / wsum
    hv = s = 0.0
    for S, (x, y, z, _, _) in zip(covs, window, strict=True):
        rx, ry, rz = x - mx, y - my, z - mz
        along = rx * up[0] + ry * up[1] + rz * up[2]
        hv += rx * rx + ry * ry + rz * rz - along * along
        inv = sym_inverse(*S)
        if inv is None:
            s = math.inf
            continue
        s += quadratic(inv, rx, ry, rz)
    s /= 3.0 * n
    scale = (s if s > 1.0 else 1.0) / (wsum * wsum)
    out.update(
        mean=(mx, my, mz),
        horizontal_variance=hv / n,
        consistency=s,
        cov_mean=tuple(p * scale for p in P),
    )
    return out


def _observation(
    rng: np.random.Generator, stamp: int, covariance: np.ndarray | None
) -> Observation:
    return Observation(
        class_name="chair",
        position=rng.normal(size=3) * 0.1 + (4.0, 1.0, 0.5),
        radius=float(rng.uniform(0.2, 0.6)),
        view_angle=float(rng.uniform(-3.0, 3.0)),
        sensors=BOTH,
        distance=3.0,
        stamp=stamp,
        covariance=covariance,
    )


def _covariance(rng: np.random.Generator, singular: bool = False) -> np.ndarray:
    A = rng.normal(size=(3, 3)) * 0.1
    if singular:  # rank 2: no inverse, the consistency becomes inf
        A[2] = A[0] + A[1]
        return A.T @ A
    return A @ A.T + 1e-4 * np.eye(3)


@pytest.mark.parametrize("seed", range(6))
def test_track_update_is_the_definition_bit_for_bit(seed: int) -> None:
    rng = np.random.default_rng(seed)
    size, up = 5, (0.0, 0.0, 1.0)
    first = _observation(rng, 0, _covariance(rng))
    track = ArtifactTrack(1, first, size, "upper_quartile", information=True, up=up)
    seen = [first]
    for k in range(1, 40):
        cov = None if seed == 5 and k == 30 else _covariance(rng, singular=k % 7 == 3)
        o = _observation(rng, k, cov)
        track.add(o)
        seen.append(o)
        last = seen[-size:]
        window = [(*o.position.tolist(), o.radius, o.view_angle) for o in last]
        mixed = seed == 5 and k >= 30  # one came without a covariance: the moving average
        covs = None if mixed else [upper(o.covariance) for o in last]
        want = _reference(window, covs, up)
        for name, value in want.items():
            assert getattr(track, name) == value, (name, k)
        if mixed:
            assert track.cov_mean is None and track.consistency == math.inf


def _estimate(rng: np.random.Generator, z: float) -> CentroidEstimate:
    c = np.array([rng.normal() * 0.5, rng.normal() * 0.2, z])
    return CentroidEstimate(c, float(rng.uniform(0.1, 0.5)), 50, 0.2, None, rng.uniform(0, 0.5, 3))


def _floats(e: CentroidEstimate | None) -> tuple[float, float, float] | None:
    if e is None:
        return None
    x, y, z = e.centroid.tolist()
    return x, y, z


@pytest.mark.parametrize("setup", list(SensorSetup))
def test_fuse_information_floats_is_fuse_information(setup: SensorSetup) -> None:
    """Every branch (one sensor, below min_c, beyond max_c, inconsistent, fused) gives the
    array API's numbers exactly."""
    rng = np.random.default_rng(7)
    params = [FusionParams(), FusionParams(consistency_chi2=0.5)]
    for _ in range(300):
        cam = _estimate(rng, float(rng.uniform(0.1, 9.0))) if rng.random() > 0.1 else None
        lid = _estimate(rng, float(rng.uniform(0.1, 9.0))) if rng.random() > 0.1 else None
        Sc = None if cam is None else camera_covariance(cam.centroid, cam.extents, 380.0, U)
        Sl = None if lid is None else lidar_covariance(lid.centroid, lid.extents, U)
        p = params[int(rng.integers(0, 2))]
        want = fuse_information(cam, lid, Sc, Sl, setup, p)
        got = fuse_information_floats(
            cam,
            lid,
            _floats(cam),
            _floats(lid),
            None if Sc is None else upper(Sc),
            None if Sl is None else upper(Sl),
            setup,
            p,
        )
        if want is None:
            assert got is None
            continue
        assert isinstance(got, Fused6)
        assert got.centroid == tuple(want.centroid.tolist())
        assert got.covariance == upper(want.covariance)
        assert (got.radius, got.distance, got.weight, got.cross_radius) == (
            want.radius,
            want.distance,
            want.weight,
            want.cross_radius,
        )
        assert got.sensors == want.sensors


def test_pose_noise_base_variances_are_the_parameters() -> None:
    """The cached base-frame variances: ``R diag(radians(rpy)^2) R^T`` and ``R
    diag(xyz^2) R^T`` exactly as computed from the parameters."""
    rng = np.random.default_rng(5)
    for params in (U, UncertaintyParams(pose_rpy_deg=(2.0, 0.5, 3.0), pose_xyz_m=(0.1, 0.2, 0.0))):
        T = np.eye(4)
        T[:3, :3] = np.linalg.qr(rng.normal(size=(3, 3)))[0]
        T[:3, 3] = rng.normal(size=3)
        R = tuple(T[:3, :3].ravel().tolist())
        rx, ry, rz = (math.radians(v) ** 2 for v in params.pose_rpy_deg)
        tx, ty, tz = (v**2 for v in params.pose_xyz_m)
        noise = PoseNoise(T, params)
        assert noise.rotation == congruence(R, (rx, 0.0, 0.0, ry, 0.0, rz))  # type: ignore[arg-type]
        assert noise.translation == congruence(R, (tx, 0.0, 0.0, ty, 0.0, tz))  # type: ignore[arg-type]
        assert noise.t == tuple(T[:3, 3].tolist())
