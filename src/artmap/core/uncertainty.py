"""Per-observation uncertainty: sensor, pose and shape covariances, information fusion.

Every observation carries a 3x3 covariance of its position (map frame, m^2), so the
fusion can weight the camera and the lidar by what each really knows at that range, and
the manager can gate and stabilize on Mahalanobis distances that grow with range and pose
noise (docs/uncertainty.md has the model, its parameters and where they come from).

Model (camera optical frame, ``u`` the unit viewing ray of the centroid, ``z`` its depth,
``r`` its range, ``e`` the (3,) extents of the filtered points along the camera axes):

* camera: ``sigma_along = sqrt((k z^2)^2 + floor^2)``, ``sigma_across = sqrt((z
  sigma_px / f)^2 + floor^2)``;
* lidar: ``sigma_along = sqrt((sigma_r + a r)^2 + floor^2)``, ``sigma_across = sqrt((r
  sigma_angle)^2 + floor^2)``;
* both: ``Sigma = sigma_along^2 u u^T + sigma_across^2 (I - u u^T) + diag((c e)^2)``
  (``c = spread_fraction``: a cluster that took in the wall behind is long along the ray);
* pose (map frame, about the base origin ``t``): ``Sigma_pose = Sigma_t + J Sigma_theta
  J^T`` with ``J = -[p - t]_x`` (a small rotation ``dtheta`` moves ``p`` by ``dtheta x (p
  - t)``), ``Sigma_theta`` and ``Sigma_t`` the roll/pitch/yaw and x/y/z variances rotated
  from the base frame into the map frame;
* shape: ``(shape_fraction rho)^2 I`` (where on the object one view's centroid falls),
  added to the observation after the fusion: it is common to both sensors, so it is not
  part of the fusion weights.
"""

from __future__ import annotations

import functools
import math

import numpy as np

from artmap.core.params import UncertaintyParams
from artmap.core.types import FloatArray

_EYE = np.eye(3)

#: a (3,) vector as three Python floats
Vec3 = tuple[float, float, float]
#: the upper triangle (xx, xy, xz, yy, yz, zz) of a symmetric 3 x 3 matrix
Sym6 = tuple[float, float, float, float, float, float]
#: a general 3 x 3 matrix, row-major
Mat9 = tuple[float, float, float, float, float, float, float, float, float]

# The per-observation work is done on Python floats: a frame has a few detections, and
# on 3-vectors and 3 x 3 matrices numpy's per-call overhead (np.linalg.solve ~10 us,
# np.outer, np.eye) is many times the arithmetic. The array functions below are thin
# wrappers around the float ones (benchmarks/bench_pipeline.py, the overhead part).


def sym3(S: Sym6) -> FloatArray:
    """The (3, 3) array of an upper triangle ``(xx, xy, xz, yy, yz, zz)``."""
    a, b, c, d, e, f = S
    return np.array([[a, b, c], [b, d, e], [c, e, f]])


def upper(C: object) -> Sym6:
    """The upper triangle ``(xx, xy, xz, yy, yz, zz)`` of a (3, 3) matrix as Python floats."""
    v = np.asarray(C, dtype=np.float64).ravel().tolist()
    return v[0], v[1], v[2], v[4], v[5], v[8]


def sym_inverse(a: float, b: float, c: float, d: float, e: float, f: float) -> Sym6 | None:
    """The inverse of the symmetric ``[[a, b, c], [b, d, e], [c, e, f]]`` as its upper
    triangle (the adjugate over the determinant); None unless positive definite."""
    A, B, C = d * f - e * e, c * e - b * f, b * e - c * d
    det = a * A + b * B + c * C
    if not (det > 0.0 and a > 0.0 and a * d - b * b > 0.0):
        return None
    return (
        A / det,
        B / det,
        C / det,
        (a * f - c * c) / det,
        (b * c - a * e) / det,
        (a * d - b * b) / det,
    )


def congruence(M: Mat9, S: Sym6) -> Sym6:
    """``M S M^T`` for a general (3, 3) ``M`` and a symmetric ``S`` (upper triangles)."""
    m0, m1, m2, m3, m4, m5, m6, m7, m8 = M
    a, b, c, d, e, f = S
    # rows of M S
    r0, r1, r2 = m0 * a + m1 * b + m2 * c, m0 * b + m1 * d + m2 * e, m0 * c + m1 * e + m2 * f
    s0, s1, s2 = m3 * a + m4 * b + m5 * c, m3 * b + m4 * d + m5 * e, m3 * c + m4 * e + m5 * f
    t0, t1, t2 = m6 * a + m7 * b + m8 * c, m6 * b + m7 * d + m8 * e, m6 * c + m7 * e + m8 * f
    return (
        r0 * m0 + r1 * m1 + r2 * m2,
        r0 * m3 + r1 * m4 + r2 * m5,
        r0 * m6 + r1 * m7 + r2 * m8,
        s0 * m3 + s1 * m4 + s2 * m5,
        s0 * m6 + s1 * m7 + s2 * m8,
        t0 * m6 + t1 * m7 + t2 * m8,
    )


def sym_add(*terms: Sym6) -> Sym6:
    """The sum of symmetric matrices (upper triangles)."""
    a = b = c = d = e = f = 0.0
    for t in terms:
        a += t[0]
        b += t[1]
        c += t[2]
        d += t[3]
        e += t[4]
        f += t[5]
    return a, b, c, d, e, f


def quadratic(S_inv: Sym6, x: float, y: float, z: float) -> float:
    """``v^T S_inv v`` for ``v = (x, y, z)`` and a symmetric ``S_inv`` (upper triangle)."""
    a, b, c, d, e, f = S_inv
    return a * x * x + d * y * y + f * z * z + 2.0 * (b * x * y + c * x * z + e * y * z)


def ray_covariance6(v: Vec3, sigma_along: float, sigma_across: float) -> Sym6:
    """:func:`ray_covariance` as an upper triangle (``v``: the ray, any length)."""
    x, y, z = v
    a2 = sigma_along**2
    n = math.sqrt(x * x + y * y + z * z)  # np.linalg.norm's value, bit for bit
    if n < 1e-12:
        return a2, 0.0, 0.0, a2, 0.0, a2
    b2 = sigma_across**2
    ux, uy, uz = x / n, y / n, z / n
    xy, xz, yz = ux * uy, ux * uz, uy * uz
    xx, yy, zz = ux * ux, uy * uy, uz * uz
    return (
        a2 * xx + b2 * (1.0 - xx),
        a2 * xy + b2 * (0.0 - xy),
        a2 * xz + b2 * (0.0 - xz),
        a2 * yy + b2 * (1.0 - yy),
        a2 * yz + b2 * (0.0 - yz),
        a2 * zz + b2 * (1.0 - zz),
    )


def ray_covariance(direction: FloatArray, sigma_along: float, sigma_across: float) -> FloatArray:
    """``sigma_along^2 u u^T + sigma_across^2 (I - u u^T)`` for the ray through ``direction``.

    Args:
        direction: (3,) any non-zero vector along the ray (normalised here).
        sigma_along, sigma_across: standard deviations [m].

    Returns:
        (3, 3) [m^2]. A zero direction gives the isotropic ``sigma_along^2 I``.
    """
    v = np.asarray(direction, dtype=np.float64).tolist()
    return sym3(ray_covariance6((v[0], v[1], v[2]), sigma_along, sigma_across))


def _spread6(S: Sym6, extents: Vec3 | None, params: UncertaintyParams) -> Sym6:
    if extents is None or params.spread_fraction == 0:
        return S
    k = params.spread_fraction
    a, b, c, d, e, f = S
    return (
        a + (k * extents[0]) ** 2,
        b,
        c,
        d + (k * extents[1]) ** 2,
        e,
        f + (k * extents[2]) ** 2,
    )


def _vec3(v: object) -> Vec3:
    x, y, z = np.asarray(v, dtype=np.float64).tolist()
    return x, y, z


def camera_covariance6(
    centroid: Vec3, extents: Vec3 | None, fx: float, params: UncertaintyParams
) -> Sym6:
    """:func:`camera_covariance` on Python floats, as an upper triangle."""
    z = abs(centroid[2])
    floor2 = params.camera_floor**2
    along = math.sqrt((params.camera_depth_k * z * z) ** 2 + floor2)
    across = math.sqrt((z * params.camera_pixel_sigma / max(fx, 1e-9)) ** 2 + floor2)
    return _spread6(ray_covariance6(centroid, along, across), extents, params)


def camera_covariance(
    centroid: FloatArray, extents: FloatArray | None, fx: float, params: UncertaintyParams
) -> FloatArray:
    """Covariance of a camera centroid X_C (camera frame) [m^2], see the module docstring.

    Args:
        centroid: (3,) X_C [m]; ``z = centroid[2]`` is its depth.
        extents: (3,) extents of its points along x, y, z [m] (None: no spread term).
        fx: focal length [px].
    """
    e = None if extents is None else _vec3(extents)
    return sym3(camera_covariance6(_vec3(centroid), e, float(fx), params))


def lidar_covariance6(centroid: Vec3, extents: Vec3 | None, params: UncertaintyParams) -> Sym6:
    """:func:`lidar_covariance` on Python floats, as an upper triangle."""
    x, y, z = centroid
    r = math.sqrt(x * x + y * y + z * z)
    floor2 = params.lidar_floor**2
    along = math.sqrt((params.lidar_range_sigma + params.lidar_along_per_metre * r) ** 2 + floor2)
    across = math.sqrt((r * math.radians(params.lidar_angle_sigma_deg)) ** 2 + floor2)
    return _spread6(ray_covariance6(centroid, along, across), extents, params)


def lidar_covariance(
    centroid: FloatArray, extents: FloatArray | None, params: UncertaintyParams
) -> FloatArray:
    """Covariance of a lidar centroid X_L (camera frame) [m^2], see the module docstring.

    The ray is taken from the camera centre (the lidar sits a few cm from it; the
    difference is far below the model's own precision).
    """
    e = None if extents is None else _vec3(extents)
    return sym3(lidar_covariance6(_vec3(centroid), e, params))


def skew(v: FloatArray) -> FloatArray:
    """The (3, 3) cross-product matrix ``[v]_x`` (``[v]_x w = v x w``)."""
    x, y, z = (float(c) for c in v)
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


@functools.lru_cache(maxsize=16)
def _base_variances(rpy_deg: tuple[float, ...], xyz_m: tuple[float, ...]) -> tuple[Sym6, Sym6]:
    """The base frame's diagonal rotation [rad^2] and translation [m^2] variances of
    ``UncertaintyParams.pose_rpy_deg`` / ``pose_xyz_m`` (upper triangles; once per value)."""
    rx, ry, rz = (math.radians(float(v)) ** 2 for v in rpy_deg)
    tx, ty, tz = (float(v) ** 2 for v in xyz_m)
    return (rx, 0.0, 0.0, ry, 0.0, rz), (tx, 0.0, 0.0, ty, 0.0, tz)


class PoseNoise:
    """The robot pose's part of one frame's observations (:func:`pose_covariance`),
    prepared once per frame: the base origin and the map-frame covariance blocks.

    Args:
        T_map_base: (4, 4) the robot base pose the observations were made from.
        pose_covariance_6: optional (6, 6), see :func:`pose_covariance`.
    """

    __slots__ = ("cross", "rotation", "t", "translation")

    def __init__(
        self,
        T_map_base: FloatArray,
        params: UncertaintyParams,
        pose_covariance_6: FloatArray | None = None,
    ) -> None:
        T = np.asarray(T_map_base, dtype=np.float64)
        (r0, r1, r2, x), (r3, r4, r5, y), (r6, r7, r8, z) = T[:3].tolist()
        self.t: Vec3 = (x, y, z)
        #: (3, 3) of translation-rotation (row-major), None without a (6, 6) covariance
        self.cross: Mat9 | None = None
        if pose_covariance_6 is not None:
            C = np.asarray(pose_covariance_6, dtype=np.float64)
            self.translation: Sym6 = upper(C[:3, :3])
            self.rotation: Sym6 = upper(C[3:, 3:])
            c = C[:3, 3:].ravel().tolist()
            self.cross = (c[0], c[1], c[2], c[3], c[4], c[5], c[6], c[7], c[8])
            return
        R: Mat9 = (r0, r1, r2, r3, r4, r5, r6, r7, r8)
        rotation, translation = _base_variances(
            tuple(params.pose_rpy_deg), tuple(params.pose_xyz_m)
        )
        self.rotation = congruence(R, rotation)
        self.translation = congruence(R, translation)

    def at(self, position: Vec3) -> Sym6:
        """What the pose uncertainty adds at a map-frame ``position`` [m^2]."""
        vx, vy, vz = position[0] - self.t[0], position[1] - self.t[1], position[2] - self.t[2]
        J: Mat9 = (0.0, vz, -vy, -vz, 0.0, vx, vy, -vx, 0.0)  # -[p - t]_x
        out = sym_add(self.translation, congruence(J, self.rotation))
        if self.cross is None:
            return out
        c0, c1, c2, c3, c4, c5, c6, c7, c8 = self.cross
        j0, j1, j2, j3, j4, j5, j6, j7, j8 = J
        # X = C_tr J^T: X_ik = sum_j C_ij J_kj; the term is X + X^T
        x00 = c0 * j0 + c1 * j1 + c2 * j2
        x01 = c0 * j3 + c1 * j4 + c2 * j5
        x02 = c0 * j6 + c1 * j7 + c2 * j8
        x10 = c3 * j0 + c4 * j1 + c5 * j2
        x11 = c3 * j3 + c4 * j4 + c5 * j5
        x12 = c3 * j6 + c4 * j7 + c5 * j8
        x20 = c6 * j0 + c7 * j1 + c8 * j2
        x21 = c6 * j3 + c7 * j4 + c8 * j5
        x22 = c6 * j6 + c7 * j7 + c8 * j8
        return sym_add(out, (2 * x00, x01 + x10, x02 + x20, 2 * x11, x12 + x21, 2 * x22))


def pose_covariance(
    position: FloatArray,
    T_map_base: FloatArray,
    params: UncertaintyParams,
    pose_covariance_6: FloatArray | None = None,
) -> FloatArray:
    """What the robot's pose uncertainty adds to a map-frame position [m^2].

    Args:
        position: (3,) the observation in the map frame [m].
        T_map_base: (4, 4) the robot base pose the observation was made from.
        pose_covariance_6: optional (6, 6) covariance of that pose, ROS
            ``PoseWithCovariance`` order (x, y, z, rotation about x, y, z), in the map
            frame [m^2, rad^2]; when given it replaces ``pose_rpy_deg`` / ``pose_xyz_m``.

    Returns:
        (3, 3) ``Sigma_t + J Sigma_theta J^T + Sigma_t,theta J^T + J Sigma_theta,t`` with
        ``J = -[p - t]_x``.
    """
    return sym3(PoseNoise(T_map_base, params, pose_covariance_6).at(_vec3(position)))


def information_fusion6(x_a: Vec3, S_a: Sym6, x_b: Vec3, S_b: Sym6, M: Sym6) -> tuple[Vec3, Sym6]:
    """:func:`information_fusion` on Python floats, given ``M = (S_a + S_b)^-1``."""
    a, b, c, d, e, f = S_a
    m0, m1, m2, m3, m4, m5 = M
    # K = S_a M (row-major)
    k0, k1, k2 = a * m0 + b * m1 + c * m2, a * m1 + b * m3 + c * m4, a * m2 + b * m4 + c * m5
    k3, k4, k5 = b * m0 + d * m1 + e * m2, b * m1 + d * m3 + e * m4, b * m2 + d * m4 + e * m5
    k6, k7, k8 = c * m0 + e * m1 + f * m2, c * m1 + e * m3 + f * m4, c * m2 + e * m4 + f * m5
    dx, dy, dz = x_b[0] - x_a[0], x_b[1] - x_a[1], x_b[2] - x_a[2]
    x = (
        x_a[0] + (k0 * dx + k1 * dy + k2 * dz),
        x_a[1] + (k3 * dx + k4 * dy + k5 * dz),
        x_a[2] + (k6 * dx + k7 * dy + k8 * dz),
    )
    # P = S_a - K S_a, symmetrised
    p00 = a - (k0 * a + k1 * b + k2 * c)
    p01 = b - (k0 * b + k1 * d + k2 * e)
    p02 = c - (k0 * c + k1 * e + k2 * f)
    p10 = b - (k3 * a + k4 * b + k5 * c)
    p11 = d - (k3 * b + k4 * d + k5 * e)
    p12 = e - (k3 * c + k4 * e + k5 * f)
    p20 = c - (k6 * a + k7 * b + k8 * c)
    p21 = e - (k6 * b + k7 * d + k8 * e)
    p22 = f - (k6 * c + k7 * e + k8 * f)
    P = (p00, 0.5 * (p01 + p10), 0.5 * (p02 + p20), p11, 0.5 * (p12 + p21), p22)
    return x, P


def information_fusion(
    x_a: FloatArray, S_a: FloatArray, x_b: FloatArray, S_b: FloatArray
) -> tuple[FloatArray, FloatArray]:
    """The minimum-variance combination of two independent estimates.

    ``P = (S_a^-1 + S_b^-1)^-1``, ``x = P (S_a^-1 x_a + S_b^-1 x_b)``; computed as
    ``x = x_a + S_a (S_a + S_b)^-1 (x_b - x_a)``, ``P = S_a - S_a (S_a + S_b)^-1 S_a``
    (the same, and stable when one covariance is nearly singular).

    Returns:
        (x (3,), P (3, 3)).
    """
    Sa, Sb = np.asarray(S_a, dtype=np.float64), np.asarray(S_b, dtype=np.float64)
    sa, sb = upper(Sa), upper(Sb)
    M = sym_inverse(*sym_add(sa, sb))
    if M is None or not (np.allclose(Sa, Sa.T) and np.allclose(Sb, Sb.T)):
        K = np.linalg.solve((Sa + Sb).T, Sa.T).T  # S_a (S_a + S_b)^-1
        x = x_a + K @ (x_b - x_a)
        P = Sa - K @ Sa
        return x, 0.5 * (P + P.T)
    x6, P6 = information_fusion6(_vec3(x_a), sa, _vec3(x_b), sb, M)
    return np.array(x6), sym3(P6)


def mahalanobis2(delta: FloatArray, S: FloatArray) -> float:
    """``delta^T S^-1 delta`` (inf when ``S`` is singular)."""
    try:
        return float(delta @ np.linalg.solve(S, delta))
    except np.linalg.LinAlgError:
        return math.inf


__all__ = [
    "PoseNoise",
    "Sym6",
    "Vec3",
    "camera_covariance",
    "camera_covariance6",
    "congruence",
    "information_fusion",
    "information_fusion6",
    "lidar_covariance",
    "lidar_covariance6",
    "mahalanobis2",
    "pose_covariance",
    "quadratic",
    "ray_covariance",
    "ray_covariance6",
    "skew",
    "sym3",
    "sym_add",
    "sym_inverse",
    "upper",
]
