"""Distance-based camera-lidar fusion, Eq. (4)-(5), applied to the centroid and the radius.

With ``d = dist_C`` (distance of the camera centroid from the camera; the lidar
centroid's distance when there is no camera estimate):

====================  ===============================  ==============================
branch                both estimates                   only one estimate
====================  ===============================  ==============================
d < min_C             X_L (camera cannot see there)    X_L; camera-only -> dropped
min_C <= d <= acc_C   X_C                              the one there is
acc_C < d <= max_C    xi X_C + (1 - xi) X_L            the one there is
d > max_C             X_L                              X_L; camera-only -> dropped
====================  ===============================  ==============================

That is ``fusion.mode: paper``. The default ``information`` mode (:func:`fuse_information`)
weights the two centroids by their covariances instead of by the distance bands.

The paper's first branch writes ``X = 0``: the camera gives nothing below
min_C. We read "0" as "no camera contribution" and fall back to the lidar,
which is valid there. Likewise beyond max_C the camera is out of its range, so
a camera estimate alone is dropped. The radius rho is fused with the same
branch and the same xi. The single-sensor setups use their own sensor at every
distance it returns (as the paper's camera-only and lidar-only experiments).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import NamedTuple

import numpy as np

from artmap.core.estimation import CentroidEstimate
from artmap.core.params import FusionParams
from artmap.core.types import FloatArray, Sensor, SensorSetup
from artmap.core.uncertainty import (
    Sym6,
    Vec3,
    information_fusion,
    information_fusion6,
    mahalanobis2,
    quadratic,
    sym3,
    sym_add,
    sym_inverse,
    upper,
)


@dataclass(frozen=True, slots=True)
class FusedEstimate:
    """Fused centroid (camera frame), radius, the distance used and the sensors used.

    ``cross_radius`` (the half width seen from the camera [m]) is fused with the same xi
    as the radius; the surface correction uses it.
    """

    centroid: FloatArray
    radius: float
    distance: float
    sensors: frozenset[Sensor]
    weight: float  # xi actually applied to the camera estimate (1 camera only, 0 lidar only)
    cross_radius: float = 0.0
    covariance: FloatArray | None = None  # (3, 3) of the centroid, camera frame [m^2]


def fusion_weight(distance: float, params: FusionParams) -> float:
    """xi of Eq. (5): 1 at acc_C falling linearly to 0 at max_C, clamped to [0, 1].

    ``xi = -(d - acc_C) / (max_C - acc_C) + 1``.
    """
    xi = 1.0 - (distance - params.acc_c) / (params.max_c - params.acc_c)
    return min(1.0, max(0.0, xi))


_CAMERA = frozenset({Sensor.CAMERA})
_LIDAR = frozenset({Sensor.LIDAR})
_BOTH = frozenset({Sensor.CAMERA, Sensor.LIDAR})


def fuse(
    camera: CentroidEstimate | None,
    lidar: CentroidEstimate | None,
    setup: SensorSetup,
    params: FusionParams,
) -> FusedEstimate | None:
    """Eq. (4) with the rules of the module docstring; None when nothing valid remains."""
    if setup is SensorSetup.CAMERA:
        return _single(camera, _CAMERA, 1.0)
    if setup is SensorSetup.LIDAR:
        return _single(lidar, _LIDAR, 0.0)
    if camera is None:
        return _single(lidar, _LIDAR, 0.0)
    d = camera.distance
    if d < params.min_c or d > params.max_c:
        return _single(lidar, _LIDAR, 0.0)
    if lidar is None or d <= params.acc_c:
        return _single(camera, _CAMERA, 1.0)
    xi = fusion_weight(d, params)
    centroid = xi * camera.centroid + (1.0 - xi) * lidar.centroid
    radius = xi * camera.radius + (1.0 - xi) * lidar.radius
    cross = xi * camera.cross_radius + (1.0 - xi) * lidar.cross_radius
    return FusedEstimate(centroid, radius, d, _BOTH, xi, cross)


def fuse_information(
    camera: CentroidEstimate | None,
    lidar: CentroidEstimate | None,
    cov_camera: FloatArray | None,
    cov_lidar: FloatArray | None,
    setup: SensorSetup,
    params: FusionParams,
) -> FusedEstimate | None:
    """Fusion by information (``fusion.mode: information``).

    The camera counts from ``min_c`` on, also beyond ``max_c`` (its depth uncertainty
    ``k z^2`` is then large, so the lidar dominates along the ray where it has the object,
    while the camera still pins the bearing, and a camera-only view is kept rather than
    lost). With both: when their Mahalanobis distance squared against ``S_C + S_L``
    exceeds ``consistency_chi2``, one of them took in something else (the wall behind the
    object, through mask bleed or the extrinsic error): the camera is kept alone up to
    ``max_c``, beyond it the nearer of the two; else ``X = P (S_C^-1 X_C + S_L^-1 X_L)``,
    ``P = (S_C^-1 + S_L^-1)^-1``. The radius and the cross-range radius are fused with the
    scalar weight ``w = tr S_L / (tr S_C + tr S_L)`` on the camera's (``FusedEstimate.weight``).
    The Euclidean ``consistency_gate`` is checked before (:func:`consistent`).
    """
    fused = fuse_information6(
        camera,
        lidar,
        None if cov_camera is None else upper(cov_camera),
        None if cov_lidar is None else upper(cov_lidar),
        setup,
        params,
    )
    if fused is None or fused.sensors is _BOTH:
        return fused
    return replace(fused, covariance=cov_camera if fused.sensors is _CAMERA else cov_lidar)


def _norm(v: Vec3) -> float:
    """``np.linalg.norm`` of a 3-vector, bit for bit (the same sequential sum)."""
    return math.sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2])


def _xyz(v: FloatArray) -> Vec3:
    x, y, z = v.tolist()
    return x, y, z


class Fused6(NamedTuple):
    """:class:`FusedEstimate` on Python floats: the centroid as ``(x, y, z)`` and the
    covariance as its upper triangle ``(xx, xy, xz, yy, yz, zz)`` (None: unknown); what
    :meth:`ArtifactsMapper.process <artmap.core.pipeline.ArtifactsMapper.process>` uses per
    detection (no numpy call, no frozen dataclass)."""

    centroid: Vec3
    radius: float
    distance: float
    sensors: frozenset[Sensor]
    weight: float
    cross_radius: float
    covariance: Sym6 | None


def fuse_information6(
    camera: CentroidEstimate | None,
    lidar: CentroidEstimate | None,
    cov_camera: Sym6 | None,
    cov_lidar: Sym6 | None,
    setup: SensorSetup,
    params: FusionParams,
) -> FusedEstimate | None:
    """:func:`fuse_information` with the covariances as upper triangles ``(xx, xy, xz,
    yy, yz, zz)``; :func:`fuse_information_floats` as a :class:`FusedEstimate`."""
    x_c = None if camera is None else _xyz(camera.centroid)
    x_l = None if lidar is None else _xyz(lidar.centroid)
    f = fuse_information_floats(camera, lidar, x_c, x_l, cov_camera, cov_lidar, setup, params)
    if f is None:
        return None
    if f.sensors is _BOTH:
        centroid = np.array(f.centroid)
    else:  # one estimate alone: its own centroid array, as before
        centroid = (camera if f.sensors is _CAMERA else lidar).centroid  # type: ignore[union-attr]
    return FusedEstimate(
        centroid,
        f.radius,
        f.distance,
        f.sensors,
        f.weight,
        f.cross_radius,
        None if f.covariance is None else sym3(f.covariance),
    )


def fuse_information_floats(
    camera: CentroidEstimate | None,
    lidar: CentroidEstimate | None,
    x_c: Vec3 | None,
    x_l: Vec3 | None,
    cov_camera: Sym6 | None,
    cov_lidar: Sym6 | None,
    setup: SensorSetup,
    params: FusionParams,
) -> Fused6 | None:
    """:func:`fuse_information` on Python floats: ``x_c`` / ``x_l`` the centroids of
    ``camera`` / ``lidar`` as floats (None with their estimate), the covariances as upper
    triangles; the result as a :class:`Fused6`."""
    if setup is SensorSetup.CAMERA:
        return _single6(camera, x_c, _CAMERA, 1.0, cov_camera)
    if setup is SensorSetup.LIDAR:
        return _single6(lidar, x_l, _LIDAR, 0.0, cov_lidar)
    d_c = 0.0 if x_c is None else _norm(x_c)
    if camera is not None and d_c < params.min_c:
        camera = None
    if camera is None or cov_camera is None:
        return _single6(lidar, x_l, _LIDAR, 0.0, cov_lidar)
    assert x_c is not None
    if lidar is None or cov_lidar is None:
        return _single6(camera, x_c, _CAMERA, 1.0, cov_camera, d_c)
    assert x_l is not None
    dx, dy, dz = x_c[0] - x_l[0], x_c[1] - x_l[1], x_c[2] - x_l[2]
    M = sym_inverse(*sym_add(cov_camera, cov_lidar))  # None: not positive definite
    if M is None:
        m2 = mahalanobis2(np.array((dx, dy, dz)), sym3(sym_add(cov_camera, cov_lidar)))
    else:
        m2 = quadratic(M, dx, dy, dz)
    if m2 > params.consistency_chi2:
        # one of them took in something else: within its range the camera (dense depth,
        # its own nearest cluster; the lidar's few points in a mask are the ones that
        # fall on the wall behind), beyond it the nearer of the two
        if d_c <= params.max_c or d_c <= _norm(x_l):
            return _single6(camera, x_c, _CAMERA, 1.0, cov_camera, d_c)
        return _single6(lidar, x_l, _LIDAR, 0.0, cov_lidar)
    if M is None:
        xa, Pa = information_fusion(
            camera.centroid, sym3(cov_camera), lidar.centroid, sym3(cov_lidar)
        )
        x, P = _xyz(xa), upper(Pa)
    else:
        x, P = information_fusion6(x_c, cov_camera, x_l, cov_lidar, M)
    tc = cov_camera[0] + cov_camera[3] + cov_camera[5]
    tl = cov_lidar[0] + cov_lidar[3] + cov_lidar[5]
    w = tl / (tc + tl) if tc + tl > 0 else 0.5
    radius = w * camera.radius + (1.0 - w) * lidar.radius
    cross = w * camera.cross_radius + (1.0 - w) * lidar.cross_radius
    return Fused6(x, radius, d_c, _BOTH, w, cross, P)


def _single6(
    est: CentroidEstimate | None,
    x: Vec3 | None,
    sensors: frozenset[Sensor],
    weight: float,
    covariance: Sym6 | None = None,
    distance: float | None = None,
) -> Fused6 | None:
    """``est`` alone (``x``: its centroid as floats); ``distance``: its norm when known."""
    if est is None or x is None:
        return None
    d = _norm(x) if distance is None else distance
    return Fused6(x, est.radius, d, sensors, weight, est.cross_radius, covariance)


def consistent3(
    x_c: Vec3, x_l: Vec3, radius_c: float, radius_l: float, params: FusionParams
) -> bool:
    """:func:`consistent` of two centroids given as floats (with their radii)."""
    if params.consistency_gate is None:
        return True
    d = _norm((x_c[0] - x_l[0], x_c[1] - x_l[1], x_c[2] - x_l[2]))
    return d <= params.consistency_gate + max(radius_c, radius_l)


def surface_shift(estimate: FusedEstimate | Fused6, params: FusionParams) -> float:
    """How far the surface correction moves ``estimate`` away from the camera [m]:
    ``min(surface_offset * cross_radius, surface_offset_max)`` (``FusionParams``)."""
    return min(params.surface_offset * estimate.cross_radius, params.surface_offset_max)


def consistent(
    camera: CentroidEstimate | None, lidar: CentroidEstimate | None, params: FusionParams
) -> bool:
    """Whether the camera and lidar centroids agree (``FusionParams.consistency_gate``).

    True when either is missing or the gate is off; otherwise whether
    ``|X_C - X_L| <= consistency_gate + max(rho_C, rho_L)`` (camera frame, metres).
    """
    if camera is None or lidar is None:
        return True
    return consistent3(
        _xyz(camera.centroid), _xyz(lidar.centroid), camera.radius, lidar.radius, params
    )


def _single(
    est: CentroidEstimate | None,
    sensors: frozenset[Sensor],
    weight: float,
    covariance: Sym6 | None = None,
    distance: float | None = None,
) -> FusedEstimate | None:
    """``est`` alone; ``distance``: its centroid's norm when already known."""
    if est is None:
        return None
    return FusedEstimate(
        est.centroid,
        est.radius,
        _norm(_xyz(est.centroid)) if distance is None else distance,
        sensors,
        weight,
        est.cross_radius,
        None if covariance is None else sym3(covariance),
    )
