"""Training-only reward shaping: progress towards the goal, as in habitat-lab's PointNav reward.

The benchmark's reward is the paper's (:mod:`sgbench.sim.episode`) and the protocol only
counts successes; what a learner is trained on is part of its method. ``dagger`` adds
(``sac-cirl`` only with ``--shaping``; its standard is the paper's reward),
during training only, the potential-based term

    F = distance_weight * (d(s) - d(s')) + angle_weight * (theta(s) - theta(s'))

where ``d`` is the geodesic distance (metres) from the robot to the target's goal region
(the disc 1.0 m around it) on the planner's 0.1 m grid with obstacles grown by the robot's
radius only, and ``theta`` the angle error (radians) to the target. Summed over an
episode F telescopes to ``distance_weight * (d_0 - d_T) + angle_weight * (theta_0 -
theta_T)``: it rewards progress, not any particular path, and leaves the paper's
ordering of outcomes (success +2, collision or time-out -5, -0.2 per step) in place.
The geodesic distance comes from the same privileged map as the control module's
demonstrations; it never enters the observation.
"""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np

from sgbench.sim.episode import errors


class ProgressShaping(gym.Wrapper):
    """Adds the progress term to the reward; ``info["task_reward"]`` keeps the paper's reward.

    :param env: a :class:`sgbench.sim.gym_env.NavigationGymEnv` (possibly wrapped) whose
        observations carry ``pose`` and whose ``info`` carries ``target_index`` and
        ``chair_config``.
    :param distance_weight: reward per metre of geodesic progress.
    :param angle_weight: reward per radian the angle error shrinks.
    """

    def __init__(self, env: gym.Env, distance_weight: float = 2.0, angle_weight: float = 0.5):
        super().__init__(env)
        if distance_weight < 0 or angle_weight < 0:
            raise ValueError(f"shaping weights must be >= 0, got {distance_weight}, {angle_weight}")
        self.distance_weight = float(distance_weight)
        self.angle_weight = float(angle_weight)
        self._planner = None
        self._target = 0
        self._potential = 0.0

    def _potential_of(self, obs) -> float:
        x, y, yaw = (float(v) for v in obs["pose"][:3])
        target_xy = self.env.unwrapped.target_position
        _, angle = errors(x, y, yaw, target_xy)
        d = self._planner.distance_to_goal((x, y), self._target)
        if not math.isfinite(d):  # no reachable cell nearby (inside an obstacle's footprint): straight line
            d = max(0.0, float(np.hypot(target_xy[0] - x, target_xy[1] - y)) - self._planner.goal_regions[self._target].radius)
        return -(self.distance_weight * d + self.angle_weight * angle)

    def reset(self, **kwargs):
        from sgbench.planning import planner_for

        obs, info = self.env.reset(**kwargs)
        self._planner = planner_for(self.env.unwrapped.scene_spec, info.get("chair_config"), inflation=0.0,
                                    wall_rings=0)
        self._target = int(info["target_index"])
        self._potential = self._potential_of(obs)
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        potential = self._potential_of(obs)
        shaped = float(reward) + potential - self._potential
        self._potential = potential
        return obs, shaped, terminated, truncated, dict(info, task_reward=float(reward))
