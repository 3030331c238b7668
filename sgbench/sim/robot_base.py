"""The robot's ManiSkill parts: its forward-velocity controller and the agent (three root joints),
apart from :mod:`sgbench.sim.robot` so that the robot's limits import no ManiSkill."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from mani_skill.agents.base_agent import BaseAgent
from mani_skill.agents.controllers.pd_base_vel import PDBaseForwardVelController, PDBaseForwardVelControllerConfig
from mani_skill.agents.registration import register_agent

from sgbench.sim.robot import (BASE_JOINTS, CAMERA_LINK, MAX_FORWARD_SPEED, MAX_YAW_RATE, ROBOT_RADIUS,  # noqa: F401
                               action_to_velocity)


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
