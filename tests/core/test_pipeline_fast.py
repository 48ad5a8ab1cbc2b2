"""The per-observation float paths of the pipeline against their numpy definitions."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.core import pipeline
from artmap.core.estimation import LidarProjection
from artmap.core.geometry import level_rotation, surface_corrected, view_angle
from artmap.core.params import UncertaintyParams
from artmap.core.uncertainty import (
    PoseNoise,
    information_fusion,
    information_fusion6,
    skew,
    sym3,
    sym_inverse,
    upper,
)

U = UncertaintyParams()


def _ups() -> list[np.ndarray]:
    rng = np.random.default_rng(3)
    ups = [rng.normal(size=3) for _ in range(300)]
    # level, pitched, and looking straight along the up axis (the degenerate branch)
    return [*ups, np.array([0.0, -1.0, 0.0]), np.array([0.0, 0.0, 1.0]), np.array([0, 0, -2.0])]


@pytest.mark.parametrize("up", _ups())
def test_level_rotation_is_geometrys_bit_for_bit(up: np.ndarray) -> None:
    fast = np.array(pipeline._level_rotation(pipeline._vec3(up))).reshape(3, 3)
    assert np.array_equal(fast, level_rotation(up))


def test_without_ground_gives_the_boolean_masks_arrays() -> None:
    rng = np.random.default_rng(0)
    pts, pix = rng.normal(size=(500, 3)), rng.integers(0, 10_000, 500)
    for ground in (None, np.zeros(500, bool), rng.random(500) < 0.3, np.ones(500, bool)):
        proj = LidarProjection(pts, pix, ground)
        a = proj.without_ground()
        keep = np.ones(500, bool) if ground is None else ~ground  # the definition
        assert np.array_equal(a.points_camera, pts[keep])
        assert np.array_equal(a.pixels, pix[keep])
        assert a.ground is None or not a.ground.any()


def _pose(rng: np.random.Generator) -> np.ndarray:
    q = np.linalg.qr(rng.normal(size=(3, 3)))[0]
    T = np.eye(4)
    T[:3, :3] = q * np.sign(np.linalg.det(q))
    T[:3, 3] = rng.normal(size=3) * 5
    return T


def test_pose_noise_is_the_documented_sum() -> None:
    rng = np.random.default_rng(1)
    for _ in range(50):
        T, p = _pose(rng), rng.normal(size=3) * 10
        R, J = T[:3, :3], -skew(p - T[:3, 3])
        S_th = R @ np.diag(np.radians(U.pose_rpy_deg) ** 2) @ R.T
        S_t = R @ np.diag(np.asarray(U.pose_xyz_m) ** 2) @ R.T
        got = sym3(PoseNoise(T, U).at(pipeline._vec3(p)))
        np.testing.assert_allclose(got, S_t + J @ S_th @ J.T, rtol=1e-12, atol=1e-15)
        A = rng.normal(size=(6, 6))
        C = A @ A.T
        cross = C[:3, 3:] @ J.T
        want = C[:3, :3] + J @ C[3:, 3:] @ J.T + cross + cross.T
        got = sym3(PoseNoise(T, U, C).at(pipeline._vec3(p)))
        np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-12)


def test_information_fusion6_is_the_solve_form() -> None:
    rng = np.random.default_rng(2)
    for _ in range(100):
        A, B = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
        Sa, Sb = A @ A.T + 0.01 * np.eye(3), B @ B.T + 0.01 * np.eye(3)
        xa, xb = rng.normal(size=3), rng.normal(size=3)
        K = np.linalg.solve((Sa + Sb).T, Sa.T).T
        M = sym_inverse(*(upper(Sa + Sb)))
        assert M is not None
        x, P = information_fusion6(tuple(xa), upper(Sa), tuple(xb), upper(Sb), M)
        np.testing.assert_allclose(x, xa + K @ (xb - xa), rtol=1e-9, atol=1e-12)
        np.testing.assert_allclose(sym3(P), Sa - K @ Sa, rtol=1e-9, atol=1e-12)
    # a singular sum falls back to np.linalg.solve, which raises as before
    with pytest.raises(np.linalg.LinAlgError):
        information_fusion(np.zeros(3), np.zeros((3, 3)), np.ones(3), np.zeros((3, 3)))


def test_view_angle_and_surface_correction_match_geometry() -> None:
    rng = np.random.default_rng(4)
    for _ in range(100):
        Tc, Tb = _pose(rng), _pose(rng)
        L = pipeline._level_rotation(pipeline._vec3(rng.normal(size=3)))
        view = pipeline._View(Tc, Tb, L, U, None)
        p = rng.normal(size=3) * 4
        assert math.isclose(view.view_angle(pipeline._vec3(p)), view_angle(Tb, p), abs_tol=1e-12)
        c = rng.normal(size=3)
        level = np.array(L).reshape(3, 3)
        got = pipeline._surface_corrected(pipeline._vec3(c), 0.1, L)
        np.testing.assert_allclose(got, surface_corrected(c, 0.1, level), rtol=1e-12, atol=1e-14)
