"""How a learning agent's own action maps to the task's action (the task's action space stays as it is).

The tasks take the paper's action a in [-1, 1]^2: linear speed v = (a0 + 1) / 2 * v_max
(no reverse) and turn rate w = a1 * w_max (see :mod:`sgbench.sim.robot`). Standing still,
which every turn in place needs, is then a0 = -1 exactly: the edge of the box, where
SAC's tanh-squashed Gaussian can only get with a saturated, near-deterministic output.
With SAC's entropy target the sampled a0 keeps straying above -1, so the robot creeps
forward while it turns, and near the table that is a collision.

An action map gives the agent its own action u in [-1, 1]^2:

- ``"paper"``: u = a (the identity; the shipped checkpoints before this option).
- ``"stop-zone"``: a0 = 2 max(0, u0) - 1, so v = max(0, u0) * v_max: every u0 <= 0 stands
  still (half of the agent's range instead of one point) and u0 in (0, 1] drives at
  u0 * v_max; a1 = u1. The inverse, used to store an executed (expert) action in the
  agent's terms, sends a standstill to u0 = -0.5, the middle of the stop zone.
"""

from __future__ import annotations

import gymnasium as gym
import numpy as np

ACTION_MAPS = ("paper", "stop-zone")
ACTION_MAP_SOURCES = {
    "paper": "the authors' code (the paper names linear and angular velocity, not the map)",
    "stop-zone": "ours, a deviation from the paper and the authors' code: a dead zone on forward speed, "
                 "so that turning in place does not need a saturated a0 = -1",
}
"""Where each action map comes from: every map other than ``"paper"`` is a named, listed deviation."""
STOP_U0 = -0.5
"""The agent's u0 for an executed standstill under ``"stop-zone"``."""


def check_action_map(name: str) -> str:
    if name not in ACTION_MAPS:
        raise ValueError(f"unknown action map {name!r}; valid: {list(ACTION_MAPS)}")
    return name


def to_task(name: str, u) -> np.ndarray:
    """The task's action a for the agent's action u (both in [-1, 1]^2)."""
    u = np.clip(np.asarray(u, dtype=np.float32), -1.0, 1.0)
    if check_action_map(name) == "paper":
        return u
    a = u.copy()
    a[..., 0] = 2.0 * np.maximum(u[..., 0], 0.0) - 1.0
    return a


def to_agent(name: str, a) -> np.ndarray:
    """The agent's action u for an executed task action a (the inverse of :func:`to_task`)."""
    a = np.clip(np.asarray(a, dtype=np.float32), -1.0, 1.0)
    if check_action_map(name) == "paper":
        return a
    u = a.copy()
    speed = (a[..., 0] + 1.0) / 2.0  # v / v_max
    u[..., 0] = np.where(speed > 1e-6, speed, STOP_U0)
    return u


class AgentAction(gym.Wrapper):
    """Steps the task with ``to_task(action)``; a demonstration's ``info["executed_action"]``
    and an expert label ``info["expert_action"]`` come back in the agent's terms
    (``to_agent``), ready for the replay buffer."""

    def __init__(self, env: gym.Env, action_map: str = "paper"):
        super().__init__(env)
        self.action_map = check_action_map(action_map)

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(to_task(self.action_map, action))
        for key in ("executed_action", "expert_action"):
            if info.get(key) is not None:
                info = dict(info, **{key: to_agent(self.action_map, info[key])})
        return obs, reward, terminated, truncated, info
