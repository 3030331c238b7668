"""The robot: a differential-drive base with one forward RGB-D camera.

Footprint and limits follow the paper's Aloha base (``original-implementation-facts.md``):
a disc of radius 0.34 m; forward speed 0 to 1.2 m/s (no reverse); yaw rate within
+-0.4*pi rad/s (about +-1.26). An action ``a`` in [-1, 1]^2 maps linearly onto those
limits: ``v = (a0 + 1) / 2 * 1.2`` m/s and ``w = a1 * 0.4 * pi`` rad/s.

The base is driven through three root joints (x, y in metres, yaw in radians, all in
the map frame) by ManiSkill's ``PDBaseForwardVelController``, which turns (v, w) into
joint velocity targets. ``qpos`` of those joints *is* the pose in the map frame. The ManiSkill
parts (the agent and its controller) are in :mod:`sgbench.sim.robot_base`, so that these limits
import no ManiSkill, torch or SAPIEN.
"""

from __future__ import annotations

import math

import numpy as np

ROBOT_RADIUS = 0.34
"""Footprint radius, metres."""
MAX_FORWARD_SPEED = 1.2
"""Forward speed limit, m/s (no reverse)."""
MAX_YAW_RATE = 0.4 * math.pi
"""Yaw rate limit, rad/s."""
CAMERA_LINK = "camera_link"
BASE_JOINTS = ("root_x_axis_joint", "root_y_axis_joint", "root_z_rotation_joint")


def action_to_velocity(action) -> tuple[float, float]:
    """Map an action in [-1, 1]^2 (clipped) to (forward speed m/s, yaw rate rad/s)."""
    a0, a1 = np.clip(np.asarray(action, dtype=np.float64).reshape(-1)[:2], -1.0, 1.0)
    return (a0 + 1.0) / 2.0 * MAX_FORWARD_SPEED, a1 * MAX_YAW_RATE


def velocity_to_action(forward: float, yaw_rate: float) -> np.ndarray:
    """Inverse of :func:`action_to_velocity` (clipped to the limits): for demonstrations."""
    a0 = 2.0 * np.clip(forward, 0.0, MAX_FORWARD_SPEED) / MAX_FORWARD_SPEED - 1.0
    a1 = np.clip(yaw_rate, -MAX_YAW_RATE, MAX_YAW_RATE) / MAX_YAW_RATE
    return np.array([a0, a1], dtype=np.float32)
