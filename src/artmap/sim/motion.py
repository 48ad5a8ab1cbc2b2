"""Objects that move: a person walking along a path at a constant speed.

A moving object (``moves:`` on a fixed object of the world file) starts at its
``position`` and walks through the points of ``through`` at ``speed``, then either
turns back the way it came (``back_and_forth``) or walks straight back to its start
(``loop``), for ever. It faces the way it walks. Each camera frame is rendered with the
object where it is at the frame's time (:meth:`artmap.sim.sensors.Scene.set_time`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from artmap.core.types import FloatArray

MotionMode = Literal["back_and_forth", "loop"]


@dataclass(frozen=True, slots=True)
class ObjectMotion:
    """A walk along a polyline.

    Attributes:
        points: the path's corners [m, map frame], the object's start first (K >= 2).
        speed: walking speed [m/s].
        mode: ``back_and_forth`` (turn at the last point) or ``loop`` (back to the first).
    """

    points: tuple[tuple[float, float], ...]
    speed: float
    mode: MotionMode = "back_and_forth"

    def cycle(self) -> FloatArray:
        """(C, 2) the corners of one full cycle, the start repeated at its end [m]."""
        p = np.asarray(self.points, dtype=float)
        if self.mode == "loop":
            return np.vstack([p, p[:1]])
        return np.vstack([p, p[-2::-1]])

    @property
    def period(self) -> float:
        """The time of one cycle [s]."""
        c = self.cycle()
        return float(np.hypot(*np.diff(c, axis=0).T).sum()) / self.speed

    def pose_at(self, t: FloatArray | float) -> tuple[FloatArray, FloatArray, FloatArray]:
        """(x, y, yaw) at times ``t`` [s] (any shape): position on the path [m] and the
        heading of the segment it walks along [rad]."""
        c = self.cycle()
        seg = np.diff(c, axis=0)
        length = np.hypot(seg[:, 0], seg[:, 1])
        cum = np.concatenate([[0.0], np.cumsum(length)])
        s = np.mod(np.asarray(t, dtype=float) * self.speed, cum[-1])
        k = np.clip(np.searchsorted(cum, s, side="right") - 1, 0, len(seg) - 1)
        f = (s - cum[k]) / length[k]
        x = c[k, 0] + f * seg[k, 0]
        y = c[k, 1] + f * seg[k, 1]
        return x, y, np.arctan2(seg[k, 1], seg[k, 0])

    def initial_yaw(self) -> float:
        """The heading at t = 0 [rad]."""
        (x0, y0), (x1, y1) = self.points[0], self.points[1]
        return math.atan2(y1 - y0, x1 - x0)
