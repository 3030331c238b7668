"""The robot: a differential-drive base with one forward RGB-D camera.

Footprint and limits follow the paper's Aloha base (``original-implementation-facts.md``):
a disc of radius 0.34 m; forward speed 0 to 1.2 m/s (no reverse); yaw rate within
+-0.4*pi rad/s (about +-1.26). An action ``a`` in [-1, 1]^2 maps linearly onto those
limits: ``v = (a0 + 1) / 2 * 1.2`` m/s and ``w = a1 * 0.4 * pi`` rad/s.

The base is driven through three root joints (x, y in metres, yaw in radians, all in
the map frame) by ManiSkill's ``PDBaseForwardVelController``, which turns (v, w) into
joint velocity targets. ``qpos`` of those joints *is* the pose in the map frame.
"""

from __future__ import annotations

import math
from pathlib import Path

from dataclasses import dataclass

import numpy as np
from mani_skill.agents.base_agent import BaseAgent
from mani_skill.agents.controllers.pd_base_vel import PDBaseForwardVelController, PDBaseForwardVelControllerConfig
from mani_skill.agents.registration import register_agent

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


class DiffDriveVelController(PDBaseForwardVelController):
    """ManiSkill's forward-velocity base controller with a numpy fast path on the CPU.

    The stock controller spends about 0.2 ms per action on small torch operations; on
    one CPU environment this writes the three joint velocity targets directly, with the
    same result (world-frame vx, vy from the heading at the start of the step, and yaw rate).
    """

    _px_joints = None

    def set_action(self, action):
        if self.scene.gpu_sim_enabled or self.scene.num_envs != 1:
            return super().set_action(action)
        if self._px_joints is None:
            self._px_joints = [j._objs[0] for j in self.joints]
            self._px_articulation = self.articulation._objs[0]
        action = np.asarray(action.cpu() if hasattr(action, "cpu") else action, dtype=np.float64).reshape(-1)
        if self.config.normalize_action:
            forward, yaw_rate = action_to_velocity(action)
        else:
            forward, yaw_rate = np.clip(action[:2], self.config.lower, self.config.upper)
        yaw = self._px_articulation.qpos[2]
        targets = (forward * math.cos(yaw), forward * math.sin(yaw), yaw_rate)
        for joint, target in zip(self._px_joints, targets):
            joint.set_drive_velocity_target(float(target))


@dataclass
class DiffDriveVelControllerConfig(PDBaseForwardVelControllerConfig):
    controller_cls = DiffDriveVelController


@register_agent()
class DiffDriveBase(BaseAgent):
    """Aloha-like differential-drive base; control mode ``base_forward_vel``."""

    uid = "sgbench_diff_drive"
    urdf_path = str(Path(__file__).parent / "assets" / "diff_drive_base.urdf")
    fix_root_link = True
    disable_self_collisions = True

    @property
    def _controller_configs(self):
        base = DiffDriveVelControllerConfig(
            list(BASE_JOINTS),
            lower=[0.0, -MAX_YAW_RATE],
            upper=[MAX_FORWARD_SPEED, MAX_YAW_RATE],
            damping=2000,
            force_limit=5000,
            normalize_action=True,
        )
        return dict(base_forward_vel=dict(base=base))

    def _after_init(self):
        self.base_link = self.robot.links_map["base_link"]
