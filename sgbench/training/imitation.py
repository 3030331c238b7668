"""The control module's share of training: demonstration episodes and expert labels."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np

from sgbench.training.config import EXPERT_LABELS, one_of


class ImitationWrapper(gym.Wrapper):
    """Drives a seeded share of episodes with the control module instead of the policy.

    Whether an episode is a demonstration is drawn from (run seed, episode seed), so a
    resumed run makes the same choices. In a demonstration episode the action given to
    :meth:`step` is ignored; the expert's is executed and returned as
    ``info["executed_action"]``. Every ``info`` carries ``demo``.

    :param share: probability that an episode is a demonstration (0 disables).
    :param expert_options: options of :class:`sgbench.agents.oracle.OracleAgent`.
    :param starts: where demonstrations start: ``"level"`` (the start the outer
        curriculum asked for, the paper's reading) or ``"task"`` (the task's own start
        distribution: the same episode seed, the ``start_distance``/``heading_error``
        options dropped, so demonstrations also show the far starts the curriculum has not
        reached).
    :param labels: which steps carry the expert's action: ``"demos"`` (demonstration
        steps only, as ``executed_action``: the paper) or ``"all"`` (also every step the
        policy drives, as ``info["expert_action"]``: the control module's action at the
        observation the step started from, planned afresh by
        :meth:`sgbench.agents.oracle.OracleAgent.label`, or ``None`` where it has no path;
        DAgger-style labels for the behaviour-cloning term).
    """

    STARTS = ("level", "task")
    LABELS = EXPERT_LABELS

    def __init__(self, env: gym.Env, share: float = 0.3, seed: int = 0, expert_options: dict | None = None,
                 starts: str = "level", labels: str = "demos"):
        super().__init__(env)
        from sgbench.agents.oracle import OracleAgent

        if not 0.0 <= share <= 1.0:
            raise ValueError(f"imitation_share must be in [0, 1], got {share}")
        self.starts = one_of("demonstration starts", starts, self.STARTS)
        self.labels = one_of("expert_labels", labels, self.LABELS)
        self.share = float(share)
        self.seed = int(seed)
        self.expert = OracleAgent(env, **(expert_options or {}))
        self.demo = False
        self._obs = self._info = None
        self._new_episode = False

    def reset(self, *, seed=None, options=None):
        obs, info = self.env.reset(seed=seed, options=options)
        draw = np.random.default_rng([self.seed, int(info.get("episode_seed", 0)), 0x1A1]).random()
        self.demo = self.share > 0 and draw < self.share
        if self.demo and self.starts == "task" and options and ({"start_distance", "heading_error"} & set(options)):
            task_options = {k: v for k, v in options.items() if k not in ("start_distance", "heading_error")}
            obs, info = self.env.reset(seed=seed, options=task_options)
        if self.demo:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)
                self.expert.reset(obs, info)
            if self.expert.path is None:  # no plan: let the policy play this one
                self.demo = False
        self._obs, self._info = obs, info
        self._new_episode = True
        return obs, dict(info, demo=self.demo)

    def step(self, action):
        label = None
        if self.demo:
            action = np.asarray(self.expert.act(self._obs, self._info), dtype=np.float32)
        elif self.labels == "all":
            label = self.expert.label(self._obs, self._info, new_episode=self._new_episode)
        self._new_episode = False
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._obs, self._info = obs, info
        info = dict(info, demo=self.demo)
        if self.demo:
            info["executed_action"] = np.asarray(action, dtype=np.float32).copy()
        elif self.labels == "all":
            info["expert_action"] = None if label is None else np.asarray(label, dtype=np.float32)
        return obs, reward, terminated, truncated, info
