"""The Go To goal (paper Section III-C): hand-computed poses."""

from __future__ import annotations

import math

import numpy as np
import pytest

from artmap.core.goal import GoalPose, goal_pose, yaw_to_quaternion
from artmap.errors import InputError


def test_seen_along_x_goal_is_behind_on_x() -> None:
    # seen while looking along +x: the robot was at smaller x; d = 0.5 + 1.0 = 1.5
    assert goal_pose((4.0, 2.0, 0.3), 0.5, 0.0, 1.0) == GoalPose(2.5, 2.0, 0.0)


def test_seen_along_minus_y() -> None:
    # φ = -π/2: looking toward -y, so the robot stood at larger y; d = 0.25 + 0.75 = 1.0
    g = goal_pose([1.0, 1.0], 0.25, -math.pi / 2, 0.75)
    assert g.x == pytest.approx(1.0, abs=1e-12)
    assert g.y == pytest.approx(2.0, abs=1e-12)
    assert g.yaw == pytest.approx(-math.pi / 2)


def test_diagonal_by_hand() -> None:
    # φ = 3π/4: cos = -√2/2, sin = √2/2; d = 2√2 -> offset (-2, 2); goal = (3 + 2, 1 - 2)
    g = goal_pose(np.array([3.0, 1.0, 0.0]), math.sqrt(2), 3 * math.pi / 4, math.sqrt(2))
    assert g.x == pytest.approx(5.0)
    assert g.y == pytest.approx(-1.0)
    assert g.yaw == pytest.approx(3 * math.pi / 4)


def test_goal_is_outside_radius_plus_standoff_and_faces_the_artifact() -> None:
    p, r, s = (-2.0, 5.0), 0.4, 0.6
    for phi in np.linspace(-3 * math.pi, 3 * math.pi, 13):
        g = goal_pose(p, r, float(phi), s)
        assert math.hypot(p[0] - g.x, p[1] - g.y) == pytest.approx(r + s)
        heading = math.atan2(p[1] - g.y, p[0] - g.x)
        assert math.cos(heading - g.yaw) == pytest.approx(1.0)
        assert -math.pi < g.yaw <= math.pi


def test_yaw_wraps_and_quaternion() -> None:
    assert goal_pose((0, 0), 0.0, 2 * math.pi + 0.5, 1.0).yaw == pytest.approx(0.5)
    assert goal_pose((0, 0), 0.0, -math.pi, 1.0).yaw == pytest.approx(math.pi)
    assert yaw_to_quaternion(math.pi / 2) == pytest.approx((0, 0, math.sqrt(0.5), math.sqrt(0.5)))


@pytest.mark.parametrize(
    ("args", "match"),
    [
        (((0, 0), -0.1, 0.0, 1.0), "radius"),
        (((0, 0), 0.1, 0.0, -1.0), "standoff"),
        (((0, 0), 0.1, math.nan, 1.0), "view_angle"),
        (((0, math.inf), 0.1, 0.0, 1.0), r"position\.y"),
        (((1.0,), 0.1, 0.0, 1.0), "x and y"),
        ((None, 0.1, 0.0, 1.0), "sequence"),
    ],
)
def test_bad_input(args: tuple, match: str) -> None:
    with pytest.raises(InputError, match=match):
        goal_pose(*args)
