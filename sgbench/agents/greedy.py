"""A scripted agent with no planning: turn towards the target, drive at it, stop in range."""

from __future__ import annotations

import math

import numpy as np

from sgbench.agents import register_agent
from sgbench.sim.episode import wrap_angle
from sgbench.sim.robot import velocity_to_action


@register_agent("greedy")
class GreedyAgent:
    """Scripted: turns to face the target, drives straight at it, stops 1.0 m short (no obstacle avoidance).

    Reads the target's position from the environment (privileged): a smoke test of a
    task, not a baseline.
    """

    def __init__(self, env, seed: int = 0, stop_distance: float = 1.0, turn_gain: float = 2.0,
                 cruise_speed: float = 0.6):
        self.env = env.unwrapped
        self.stop_distance = stop_distance
        self.turn_gain = turn_gain
        self.cruise_speed = cruise_speed

    def reset(self, obs, info) -> None:
        pass

    def act(self, obs, info) -> np.ndarray:
        x, y, yaw = (float(v) for v in obs["pose"])
        tx, ty = self.env.target_position
        heading_error = float(wrap_angle(math.atan2(ty - y, tx - x) - yaw))
        yaw_rate = self.turn_gain * heading_error
        distance = math.hypot(tx - x, ty - y)
        forward = self.cruise_speed if (abs(heading_error) < 0.3 and distance > self.stop_distance) else 0.0
        return velocity_to_action(forward, yaw_rate)


def run_episode(env, agent, seed: int | None = None, options: dict | None = None, on_step=None) -> dict:
    """Drive one episode; returns the last ``info`` plus ``steps``, ``return`` and ``path`` (x, y)."""
    obs, info = env.reset(seed=seed, options=options)
    agent.reset(obs, info)
    path, total, steps = [tuple(obs["pose"][:2])], 0.0, 0
    while True:
        obs, reward, terminated, truncated, info = env.step(agent.act(obs, info))
        total += reward
        steps += 1
        path.append(tuple(obs["pose"][:2]))
        if on_step is not None:
            on_step(obs, info)
        if terminated or truncated:
            return dict(info, steps=steps, episode_return=total, path=np.asarray(path))
