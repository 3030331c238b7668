"""A uniformly random agent: the benchmark's lower bound."""

from __future__ import annotations

import numpy as np

from sgbench.agents import register_agent


@register_agent("random")
class RandomAgent:
    """Uniform random actions in [-1, 1]^2, reproducible per episode (seeded from ``info["episode_seed"]``).

    An action's first component maps to forward speed 0..1.2 m/s, the second to yaw
    rate +-0.4*pi rad/s (:func:`sgbench.sim.robot.action_to_velocity`). The generator is
    re-seeded on every ``reset`` as ``np.random.default_rng([episode_seed, seed])``, so the
    same episode seed gives the same actions; without one it draws fresh entropy.

    :param env: the Gymnasium env (only its action space's shape matters).
    :param seed: the run's seed, mixed into the episode seed to get other action streams.
    """

    def __init__(self, env, seed: int = 0):
        self.env = env
        self.seed_offset = int(seed)
        self.rng = np.random.default_rng()

    def reset(self, obs, info) -> None:
        seed = info.get("episode_seed")
        self.rng = np.random.default_rng(None if seed is None else [int(seed), self.seed_offset])

    def act(self, obs, info) -> np.ndarray:
        return self.rng.uniform(-1.0, 1.0, size=2).astype(np.float32)
