"""Artifact tracks (Section III-B): one artifact's moving-average filter and its window statistics.

An :class:`ArtifactTrack` is what the *temporary buffer* and the *stable buffer* of
:class:`~artmap.core.manager.ArtifactsManager` hold: the last N observations of one
artifact, their mean mu (Eq. 7) and variance sigma (Eq. 8), the radius statistic, the mean
view angle (a circular mean over the window), the precision-weighted mean and its standard
error when observations carry covariances, and the stamps of the frames it was seen in
(co-visibility, for the final merge). :meth:`ArtifactTrack.is_stable` is the *stabilizer*'s
criterion for moving a track from the temporary to the stable buffer.

Positions are pure-Python floats on purpose: the manager updates a track once per
observation, and on these tiny vectors Python floats are several times faster than numpy
(``benchmarks/bench_manager.py``).
"""

from __future__ import annotations

import math
from typing import Literal

import numpy as np

from artmap.core.params import ManagerParams
from artmap.core.types import Artifact, Observation
from artmap.core.uncertainty import sym_inverse as _sym_inverse
from artmap.core.uncertainty import upper as _upper

#: co-visibility memory: each artifact keeps the stamps of (at least) its most recent
#: ``COVISIBILITY_STAMPS`` observations (at most twice that), so memory stays flat on long
#: runs; two artifacts seen together within those count as co-visible for the final merge.
#: None: keep every stamp (one int per observation, unbounded)
COVISIBILITY_STAMPS: int | None = 512
_SENSOR_KEYS: dict[frozenset, tuple[str, ...]] = {}


def _sensor_keys(sensors: frozenset) -> tuple[str, ...]:
    """The ``sensor_counts`` keys (sensor values) of a set of sensors, cached per set."""
    keys = _SENSOR_KEYS.get(sensors)
    if keys is None:
        keys = tuple(s.value for s in sensors)
        if len(_SENSOR_KEYS) < 64:
            _SENSOR_KEYS[sensors] = keys
    return keys


#: the upper triangle (xx, xy, xz, yy, yz, zz) of a symmetric 3 x 3 matrix
_Sym6 = tuple[float, float, float, float, float, float]
#: one windowed observation's weight ``w = 3 / tr S``, the six entries of ``w^2 S`` (upper
#: triangle, computed once when it came) and ``S^-1`` (None: not positive definite)
_InfoEntry = tuple[float, float, float, float, float, float, float, _Sym6 | None]


def _xyz(p: object) -> tuple[float, float, float]:
    """A (3,) position as three Python floats."""
    if isinstance(p, np.ndarray) and p.dtype == np.float64 and p.shape == (3,):
        x, y, z = p.tolist()
        return x, y, z
    return float(p[0]), float(p[1]), float(p[2])  # type: ignore[index]


class ArtifactTrack:
    """Mutable state of one artifact: its moving-average filter over the last N observations.

    Positions are kept as Python floats: per-observation updates on tiny vectors
    are several times faster than numpy here, and the window is short.
    """

    __slots__ = (
        "cell",
        "class_name",
        "consistency",
        "cov_mean",
        "cumulative",
        "first_seen",
        "horizontal_variance",
        "id",
        "info_window",
        "last_seen",
        "max_distance",
        "mean",
        "mean_radius",
        "min_distance",
        "n_obs",
        "position",
        "radius",
        "radius_stat",
        "sensor_counts",
        "size",
        "stable",
        "stamps",
        "up",
        "variance",
        "view_angle",
        "window",
    )

    def __init__(
        self,
        track_id: int,
        obs: Observation,
        window: int,
        radius_statistic: Literal["mean", "max", "upper_quartile"] = "mean",
        information: bool = False,
        up: tuple[float, float, float] = (0.0, 0.0, 1.0),
        all_views: bool = False,
    ) -> None:
        self.radius_stat = radius_statistic
        self.up = up  # unit up axis of the map: the plane across it is the floor plan
        self.id = track_id
        self.class_name = obs.class_name
        #: the window's capacity N; the windows are lists capped at N, oldest first (a list
        #: of 10 is ~100 B, a deque ~760 B: a fifth of a track's memory, bench_manager.py)
        self.size = window
        # (x, y, z, radius, view angle, cos angle, sin angle) per observation
        self.window: list[tuple[float, float, float, float, float, float, float]] = []
        self.n_obs = 0
        self.first_seen = obs.stamp
        self.last_seen = obs.stamp
        self.stable = False
        self.stamps: set[int] = set()  # frames it was observed in (co-visibility, final merge)
        self.sensor_counts: dict[str, int] = {}
        self.cell: tuple[str, int, int, int] | None = None
        self.mean = (0.0, 0.0, 0.0)
        #: the reported position: ``mean`` (the window's), or with ``all_views`` the
        #: precision-weighted mean of every view folded in (``cumulative``)
        self.position = (0.0, 0.0, 0.0)
        #: (sum w, sum w x, sum w y, sum w z) over every view, w = 3 / tr S; None: the
        #: window's mean is reported (no ``all_views``, or a view without covariance)
        self.cumulative: list[float] | None = [0.0, 0.0, 0.0, 0.0] if all_views else None
        self.radius = 0.0
        self.mean_radius = 0.0  # the moving average of the radii: the association gate
        self.variance = 0.0
        self.view_angle = 0.0
        #: per windowed observation: its weight w = 3 / tr S, w^2 S and S^-1 (upper
        #: triangles; :data:`_InfoEntry`), or None for all once one came without a
        #: covariance (then the moving average)
        self.info_window: list[_InfoEntry] | None = [] if information else None
        #: the standard error of the mean, upper triangle (xx, xy, xz, yy, yz, zz) [m^2];
        #: None without covariances (the radius gate applies)
        self.cov_mean: _Sym6 | None = None
        #: mean normalised residual squared per axis of the window (1: as predicted)
        self.consistency = math.inf
        #: mean squared distance of the window from its mean across ``up`` [m^2]
        self.horizontal_variance = math.inf
        #: the largest sensor-to-object distance (``Observation.distance``) of the
        #: observations folded in [m] (evaluation: the farthest correctly mapped object)
        self.max_distance = 0.0
        self.min_distance = math.inf
        self._add(obs, *_xyz(obs.position))

    def _cap_stamps(self) -> None:
        """Keep the newest :data:`COVISIBILITY_STAMPS` stamps once twice that many piled up."""
        cap = COVISIBILITY_STAMPS
        if cap is not None and len(self.stamps) > 2 * cap:
            self.stamps = set(sorted(self.stamps)[-cap:])

    def add(self, obs: Observation) -> None:
        """Push one observation and recompute mu (Eq. 7), sigma (Eq. 8), mean radius and angle."""
        self._add(obs, *_xyz(obs.position))

    def _add(
        self, obs: Observation, px: float, py: float, pz: float, S6: _Sym6 | None = None
    ) -> None:
        """:meth:`add` with the position as floats and, when known, the covariance's upper
        triangle ``S6`` (the manager has it from the association)."""
        a = float(obs.view_angle)
        window = self.window
        if len(window) >= self.size:
            del window[0]
        window.append((px, py, pz, float(obs.radius), a, math.cos(a), math.sin(a)))
        self.n_obs += 1
        if obs.distance > self.max_distance:
            self.max_distance = obs.distance
        if obs.distance < self.min_distance:
            self.min_distance = obs.distance
        stamp = obs.stamp
        self.stamps.add(stamp)
        if COVISIBILITY_STAMPS is not None and len(self.stamps) > 2 * COVISIBILITY_STAMPS:
            self._cap_stamps()
        if stamp > self.last_seen:
            self.last_seen = stamp
        if stamp < self.first_seen:
            self.first_seen = stamp
        counts = self.sensor_counts
        for key in _sensor_keys(obs.sensors):
            counts[key] = counts.get(key, 0) + 1
        n = len(window)
        sx = sy = sz = sr = sc = ss = 0.0
        for x, y, z, r, _, c, si in window:
            sx += x
            sy += y
            sz += z
            sr += r
            sc += c
            ss += si
        mx, my, mz = sx / n, sy / n, sz / n
        var = 0.0
        for x, y, z, _, _, _, _ in window:
            dx, dy, dz = x - mx, y - my, z - mz
            var += dx * dx + dy * dy + dz * dz
        self.mean = (mx, my, mz)
        self.mean_radius = sr / n
        if self.radius_stat == "mean":
            self.radius = sr / n
        elif self.radius_stat == "max":
            self.radius = max(w[3] for w in window)
        else:  # upper quartile: the fuller views, robust to one or two noisy ones
            radii = sorted([w[3] for w in window])
            self.radius = radii[(3 * (n - 1)) // 4]
        self.variance = var / n
        self.view_angle = math.atan2(ss, sc)
        if self.info_window is not None:
            self._information_mean(obs, S6)
        else:
            self.cumulative = None
        cum = self.cumulative
        if cum is None:
            self.position = self.mean
        else:
            w = cum[0]
            self.position = (cum[1] / w, cum[2] / w, cum[3] / w)

    def _information_mean(self, obs: Observation, S6: _Sym6 | None = None) -> None:
        """The precision-weighted mean of the window and its standard error.

        ``mu = sum w_i x_i / sum w_i`` with ``w_i = 3 / tr S_i`` (``S_i`` observation i's
        covariance), so a close, precise view outweighs a far one; the standard error is
        ``P = sum w_i^2 S_i / (sum w_i)^2`` (exact for independent views), scaled up by the
        window's consistency ``s = mean_i (x_i - mu)^T S_i^-1 (x_i - mu) / 3`` when
        ``s > 1`` (the views scatter more than their covariances say: correlated errors,
        or two objects in one track). Scalar weights, not the full information matrix:
        the full-matrix mean triangulates from rays a few degrees apart, and with the
        large along-ray variance of a far view it lands metres away from every view.
        """
        info = self.info_window
        assert info is not None
        if obs.covariance is None:
            self.info_window = None  # mixed inputs: the moving average
            self.cumulative = None
            self.cov_mean = None
            self.consistency = math.inf
            return
        # pure Python over the short window: several times faster than numpy's per-call
        # overhead on (10, 3, 3) arrays (benchmarks/bench_manager.py)
        if S6 is None:
            S6 = _upper(obs.covariance)
        if len(info) >= self.size:
            del info[0]
        w = 3.0 / max(S6[0] + S6[3] + S6[5], 1e-12)
        w2 = w * w  # w^2 S once, not at each of the N updates it stays in the window
        a, b, c, d, e, f = S6
        info.append((w, w2 * a, w2 * b, w2 * c, w2 * d, w2 * e, w2 * f, _sym_inverse(*S6)))
        cum = self.cumulative
        if cum is not None:  # every view's weight, for the all-views position
            x_new = self.window[-1]
            cum[0] += w
            cum[1] += w * x_new[0]
            cum[2] += w * x_new[1]
            cum[3] += w * x_new[2]
        wsum = mx = my = mz = 0.0
        p0 = p1 = p2 = p3 = p4 = p5 = 0.0
        for (w, q0, q1, q2, q3, q4, q5, _), x in zip(info, self.window, strict=True):
            wsum += w
            mx += w * x[0]
            my += w * x[1]
            mz += w * x[2]
            p0 += q0
            p1 += q1
            p2 += q2
            p3 += q3
            p4 += q4
            p5 += q5
        mx, my, mz = mx / wsum, my / wsum, mz / wsum
        ux, uy, uz = self.up
        hv = s = 0.0
        for (_, _, _, _, _, _, _, inv), x in zip(info, self.window, strict=True):
            rx, ry, rz = x[0] - mx, x[1] - my, x[2] - mz
            along = rx * ux + ry * uy + rz * uz
            hv += rx * rx + ry * ry + rz * rz - along * along
            if inv is None:
                s = math.inf
                continue
            a, b, c, d, e, f = inv
            s += (
                a * rx * rx
                + d * ry * ry
                + f * rz * rz
                + 2.0 * (b * rx * ry + c * rx * rz + e * ry * rz)
            )
        n = len(info)
        self.horizontal_variance = hv / n
        s /= 3.0 * n
        scale = (s if s > 1.0 else 1.0) / (wsum * wsum)
        self.mean = (mx, my, mz)
        self.cov_mean = (p0 * scale, p1 * scale, p2 * scale, p3 * scale, p4 * scale, p5 * scale)
        self.consistency = s

    @property
    def filled(self) -> int:
        """Observations currently in the window Omega_N."""
        return len(self.window)

    def is_stable(self, params: ManagerParams) -> bool:
        """The paper's criterion: sigma < rho / 2 and at least N/2 of the window filled;
        or, with ``stability: standard_error`` and a track with covariances, the
        standard-error rule of :class:`ManagerParams` (``stable_*``)."""
        if self.filled < params.min_fill:
            return False
        spread = self.variance if params.stability == "paper" else math.sqrt(self.variance)
        if spread < 0.5 * self.radius:
            return True
        if (
            params.stability != "standard_error"
            or self.cov_mean is None
            or self.filled < self._support_needed(params)
        ):
            return False
        # the standard error of the mean on the floor plan, from the window's own scatter:
        # the covariances are a model (pessimistic along the ray far away), the scatter is
        # what happened; the height of a far object's few scan rings is no map error
        standard_error = math.sqrt(max(self.horizontal_variance, 0.0) / self.filled)
        scale = max(self.radius, params.min_association_radius)  # a far sliver's rho is tiny
        return (
            standard_error < params.stable_standard_error * scale
            and self.consistency <= params.stable_consistency
        )

    def _support_needed(self, params: ManagerParams) -> int:
        """Views the standard-error rule needs: fewer for a track never seen from nearer
        than ``far_support_range`` (a far object passed at range gives only a few)."""
        if self.min_distance >= params.far_support_range:
            return params.stable_min_support_far
        return params.stable_min_support

    def snapshot(self) -> Artifact:
        """An immutable copy of the current state."""
        return Artifact(
            id=self.id,
            class_name=self.class_name,
            position=np.array(self.position),
            radius=self.radius,
            view_angle=self.view_angle,
            variance=self.variance,
            observations=self.n_obs,
            first_seen=self.first_seen,
            last_seen=self.last_seen,
            stable=self.stable,
            sensor_counts=dict(self.sensor_counts),
        )


def circular_mean_weighted(angles: tuple[float, ...], weights: tuple[float, ...]) -> float:
    """Weighted mean direction [rad]."""
    s = sum(w * math.sin(a) for a, w in zip(angles, weights, strict=True))
    c = sum(w * math.cos(a) for a, w in zip(angles, weights, strict=True))
    return math.atan2(s, c)


__all__ = ["COVISIBILITY_STAMPS", "ArtifactTrack", "circular_mean_weighted"]
