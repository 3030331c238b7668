"""Episode rules of the paper's Section III.B, as plain functions of the pose.

Everything here is in the map frame: positions in metres, angles in radians.

- Start pose P(R, phi, alpha): the robot stands on the circle of radius R around the
  target at polar angle alpha, turned away from the direction to the target by the
  heading error phi (to a random side). Only alpha (and the side) is random; alpha is
  resampled until the pose is admissible, a bounded number of times.
- Success: distance error <= 1.1 m and angle error <= 13 degrees.
- Reward: -0.2 per step with no subtask met, -0.1 with only the distance met, +2 on
  success, -5 on time-out or collision.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from sgbench.sim.geometry import FloorPlan

REWARD_NOTHING = -0.2
REWARD_DISTANCE_ONLY = -0.1
REWARD_SUCCESS = 2.0
REWARD_FAILURE = -5.0

DISTANCE_LEVELS = (1.0, 1.5, 2.0, 2.4, 2.7, 3.0)
"""Start distances R (m) of the protocol's episode sets (the paper reports 2.0, 2.4 and 3.0 m)."""

START_MARGIN = 0.05
"""Extra clearance (metres) between the robot's footprint and anything at the start."""


class StartPoseError(RuntimeError):
    """No admissible start pose exists for the requested (R, phi)."""


@dataclass(frozen=True)
class StartPose:
    """A start pose and the (R, phi, alpha) it was drawn with."""

    x: float
    y: float
    yaw: float
    distance: float
    heading_error: float
    alpha: float
    tries: int


def wrap_angle(a):
    """Wrap radians to [-pi, pi)."""
    return (np.asarray(a) + np.pi) % (2 * np.pi) - np.pi


def errors(x: float, y: float, yaw: float, target_xy) -> tuple[float, float]:
    """(distance error in metres, angle error in radians) of a pose to the target.

    The angle error is the angle between the robot's heading and the direction from the
    robot to the target, in [0, pi].
    """
    dx, dy = target_xy[0] - x, target_xy[1] - y
    dist = math.hypot(dx, dy)
    angle = abs(float(wrap_angle(math.atan2(dy, dx) - yaw)))
    return dist, angle


_START_CHUNK = 64
"""Candidate start positions tested at a time (all ``max_tries`` are drawn up front, so the
random stream does not depend on it)."""


def sample_start_pose(
    plan: FloorPlan,
    target_xy,
    distance: float,
    heading_error: float,
    rng: np.random.RandomState,
    robot_radius: float,
    max_tries: int = 2000,
) -> StartPose:
    """Draw P(R, phi, alpha): alpha ~ U[0, 2 pi) until the footprint is free.

    :param plan: the floor plan the robot must not touch.
    :param target_xy: target (x, y), metres.
    :param distance: R, metres.
    :param heading_error: phi in [0, pi], radians.
    :param rng: the episode's random state.
    :param robot_radius: footprint radius, metres.
    :param max_tries: bound on the number of alphas drawn.
    :raises StartPoseError: when none of ``max_tries`` alphas is admissible.
    """
    if distance < 0 or not 0 <= heading_error <= math.pi + 1e-9:
        raise ValueError(f"need R >= 0 and phi in [0, pi]; got R={distance}, phi={heading_error}")
    alphas = rng.uniform(0.0, 2 * math.pi, size=max_tries)
    sides = rng.choice([-1.0, 1.0], size=max_tries)
    xy = np.asarray(target_xy, dtype=np.float64)[:2] + distance * np.stack([np.cos(alphas), np.sin(alphas)], -1)
    i = None
    for lo in range(0, max_tries, _START_CHUNK):  # the first admissible alpha, usually in the first chunk
        free = plan.is_free(xy[lo:lo + _START_CHUNK], robot_radius + START_MARGIN)
        if free.any():
            i = lo + int(np.argmax(free))
            break
    if i is None:
        raise StartPoseError(
            f"no admissible start pose at R={distance:.2f} m, phi={heading_error:.2f} rad around target "
            f"({target_xy[0]:.2f}, {target_xy[1]:.2f}) after {max_tries} tries: the circle of radius R "
            f"lies inside walls or obstacles (robot radius {robot_radius} m)"
        )
    x, y = xy[i]
    to_target = math.atan2(target_xy[1] - y, target_xy[0] - x)
    yaw = float(wrap_angle(to_target + sides[i] * heading_error))
    return StartPose(float(x), float(y), yaw, distance, heading_error, float(alphas[i]), i + 1)


def is_success(distance_error: float, angle_error: float, max_distance: float, max_angle: float) -> bool:
    return distance_error <= max_distance and angle_error <= max_angle


def step_reward(distance_error: float, angle_error: float, max_distance: float, max_angle: float,
                failed: bool) -> float:
    """The paper's sparse reward for one step; ``failed`` = collision or time-out."""
    if failed:
        return REWARD_FAILURE
    if distance_error <= max_distance:
        return REWARD_SUCCESS if angle_error <= max_angle else REWARD_DISTANCE_ONLY
    return REWARD_NOTHING
