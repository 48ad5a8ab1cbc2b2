"""The "Go To" goal of the operator UI (paper Section III-C): a pose in front of an artifact.

The artifact's centroid lies inside the object, so the robot is sent to a pose
*in front of it*: outside its radius plus a stand-off, on the side it was
observed from, facing it. The view angle φ (Eq. 6) is the direction from the
robot toward the artifact when it was seen (map frame), so the robot stood at
``position - d * (cos φ, sin φ)``; the goal is the point at distance
``d = radius + standoff`` along that line, with yaw φ (looking at the artifact).

Pure and ROS-free: the web UI, the Rviz interactive markers and the goal sinks
all use :func:`goal_pose`.
"""

from __future__ import annotations

import math
from typing import NamedTuple

from artmap.errors import InputError


class GoalPose(NamedTuple):
    """A planar goal in the map frame: ``x``, ``y`` [m] and ``yaw`` [rad] in (-π, π]."""

    x: float
    y: float
    yaw: float


def _wrap(angle: float) -> float:
    """``angle`` wrapped to (-π, π]."""
    a = math.remainder(angle, 2.0 * math.pi)
    return math.pi if a == -math.pi else a


def goal_pose(
    position: tuple[float, ...] | list[float] | object,
    radius: float,
    view_angle: float,
    standoff: float,
) -> GoalPose:
    """The pose in front of an artifact, facing it, on the side it was observed from.

    Args:
        position: the artifact centroid ``(x, y[, z])`` [m], map frame (z is ignored).
        radius: the artifact radius ρ [m], >= 0.
        view_angle: φ of Eq. (6) [rad], map frame: the direction robot -> artifact.
        standoff: extra clearance beyond the radius [m], >= 0.

    Returns:
        ``GoalPose(x, y, yaw)`` with ``(x, y) = position[:2] - (radius + standoff) *
        (cos φ, sin φ)`` and ``yaw = φ`` wrapped to (-π, π].

    Raises:
        InputError: for a non-finite value, a negative radius or stand-off, or a
            position with fewer than two coordinates.
    """
    try:
        coords = [float(v) for v in position]  # type: ignore[union-attr]
    except (TypeError, ValueError):
        raise InputError(
            f"goal_pose: position must be a sequence of numbers, got {position!r}"
        ) from None
    if len(coords) < 2:
        raise InputError(f"goal_pose: position needs x and y, got {coords}")
    values = {"position.x": coords[0], "position.y": coords[1], "radius": radius,
              "view_angle": view_angle, "standoff": standoff}  # fmt: skip
    for name, v in values.items():
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise InputError(f"goal_pose: {name} must be a finite number, got {v!r}")
    if radius < 0:
        raise InputError(f"goal_pose: radius must be >= 0, got {radius}")
    if standoff < 0:
        raise InputError(f"goal_pose: standoff must be >= 0, got {standoff}")
    d = float(radius) + float(standoff)
    phi = float(view_angle)
    return GoalPose(coords[0] - d * math.cos(phi), coords[1] - d * math.sin(phi), _wrap(phi))


def yaw_to_quaternion(yaw: float) -> tuple[float, float, float, float]:
    """The rotation about z by ``yaw`` as a quaternion ``(x, y, z, w)`` (ROS order)."""
    return (0.0, 0.0, math.sin(0.5 * yaw), math.cos(0.5 * yaw))
