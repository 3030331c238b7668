"""``sgbench train``: SGN-CIRL training (SAC + curriculum + imitation) with resumable checkpoints.

The pieces:

- :class:`ImitationWrapper`: a share of episodes (``imitation_share``, 30% in the paper,
  drawn from each episode's seed) is driven by the control module (the oracle: grid
  Dijkstra path + Pure Pursuit); ``info`` carries ``demo`` and the ``executed_action``;
- :class:`SceneGraphReplayBuffer`: SB3's DictReplayBuffer with an ``is_demo`` flag per
  transition and the graph keys stored once per distinct graph (a pool), which keeps the
  buffer small although every observation carries a (max_nodes, 6 + D) graph;
- :class:`CirlSAC`: SAC that stores the executed (expert) action of demonstration steps
  and the control module's labels of the policy's own steps, clones them after each SAC
  update, and (:meth:`CirlSAC.distill`) fits a fresh actor head to all of them after the
  budget's environment steps;
- :func:`run_training`: env stack (the curriculum where ``[train] curriculum`` or
  ``--curriculum`` turns it on), tqdm bar, per-episode CSV, plots, TensorBoard when
  installed, periodic checkpoints (model, replay buffer, curriculum, RNG, counters) and
  resume: running the same command again continues from the last checkpoint.

Output folder (``out_dir/<task>-<builder>-<encoder>-<track>-seed<S>/``): ``model.zip`` +
``model.json`` (the final checkpoint and its sidecar), ``resume/`` (the last periodic
checkpoint), ``episodes.csv``, ``curriculum.png``, ``success.png``, ``sb3/`` (SB3's
progress CSV, and TensorBoard events when tensorboard is installed).
"""

from __future__ import annotations

import csv
import hashlib
import json
import math
import pickle
import random
import time
import warnings
from dataclasses import asdict, dataclass, field
from pathlib import Path

import gymnasium as gym
import numpy as np
from gymnasium import spaces
from stable_baselines3 import SAC
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

from sgbench.curriculum import Curriculum, CurriculumConfig, CurriculumWrapper
from sgbench.sim.spec import tomllib
from sgbench.text import DEFAULT_TEXT_ENCODER

BASELINE_FILE = Path(__file__).resolve().parents[1] / "baselines" / "sac-cirl.toml"
CHECKPOINT_VERSION = 1
POOLED_KEYS = ("graph", "graph_mask", "command")
CSV_COLUMNS = ("episode", "steps", "length", "level_R", "level_phi", "demo", "success", "collision", "time_out",
               "return")


def load_baseline(path: Path | str = BASELINE_FILE) -> dict:
    """The parsed ``baselines/sac-cirl.toml``: ``train``, ``hyper``, ``curriculum`` and ``budgets`` tables."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"sac-cirl baseline file {path} is missing")
    with path.open("rb") as f:
        data = tomllib.load(f)
    for table in ("train", "hyper", "curriculum", "budgets"):
        data.setdefault(table, {})
    unknown = set(data["train"]) - set(TRAIN_DEFAULTS)
    if unknown:
        raise ValueError(f"{path}: unknown [train] keys {sorted(unknown)}; valid: {sorted(TRAIN_DEFAULTS)}")
    return data


TRAIN_DEFAULTS = {"curriculum": True}
"""``[train]`` switches of the baseline file (what ``sgbench train`` does unless told otherwise), and
their value where the file does not set them."""


def standard_switches() -> dict:
    """The standard training switches: :data:`TRAIN_DEFAULTS` with the ``[train]`` table of the baseline file."""
    return dict(TRAIN_DEFAULTS, **load_baseline()["train"])


def _one_of(what: str, value, valid: tuple):
    """``value`` if it is in ``valid``; else a ValueError naming ``what``."""
    if value not in valid:
        raise ValueError(f"{what} must be one of {valid}, got {value!r}")
    return value


HYPER_ADDED = {"bc_q_filter": True, "demo_starts": "level", "action_map": "paper", "expert_labels": "demos",
               "bc_steps": 1, "bc_batch_size": 0, "distill_steps": 0, "distill_batch_size": 256,
               "distill_learning_rate": 1e-3, "distill_fresh": False, "actor_net_arch": [],
               "distill_net_arch": [], "distill_standardize": False, "distill_whiten": False}
"""``[hyper]`` keys added after checkpoints were shipped, with the value those checkpoints were trained under."""


# ---------------------------------------------------------------------------- imitation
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
    LABELS = ("demos", "all")

    def __init__(self, env: gym.Env, share: float = 0.3, seed: int = 0, expert_options: dict | None = None,
                 starts: str = "level", labels: str = "demos"):
        super().__init__(env)
        from sgbench.agents.oracle import OracleAgent

        if not 0.0 <= share <= 1.0:
            raise ValueError(f"imitation_share must be in [0, 1], got {share}")
        self.starts = _one_of("demonstration starts", starts, self.STARTS)
        self.labels = _one_of("expert_labels", labels, self.LABELS)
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


# ---------------------------------------------------------------------------- replay buffer
class SceneGraphReplayBuffer(DictReplayBuffer):
    """DictReplayBuffer with ``is_demo``, expert labels and pooled graph keys (stored once per distinct graph).

    ``expert_actions``/``has_label``: the expert's action at each transition's observation,
    in the buffer's (scaled) action terms: a demonstration's own action, or a policy step's
    ``info["expert_action"]`` (:class:`ImitationWrapper` with ``labels="all"``).
    """

    def __init__(self, buffer_size, observation_space, action_space, device="auto", n_envs=1,
                 optimize_memory_usage=False, handle_timeout_termination=True):
        self.pooled = tuple(k for k in POOLED_KEYS if k in observation_space.spaces)
        small = spaces.Dict({k: s for k, s in observation_space.spaces.items() if k not in self.pooled})
        super().__init__(buffer_size, small, action_space, device=device, n_envs=n_envs,
                         optimize_memory_usage=False, handle_timeout_termination=handle_timeout_termination)
        self.full_observation_space = observation_space
        self.is_demo = np.zeros((self.buffer_size, self.n_envs), dtype=bool)
        self.has_label = np.zeros((self.buffer_size, self.n_envs), dtype=bool)
        self.expert_actions = np.zeros((self.buffer_size, self.n_envs, self.action_dim), dtype=np.float32)
        self.graph_ids = np.zeros((self.buffer_size, self.n_envs), dtype=np.int64)
        self.next_graph_ids = np.zeros((self.buffer_size, self.n_envs), dtype=np.int64)
        self._pool = {k: np.zeros((0, *observation_space[k].shape), dtype=np.float32) for k in self.pooled}
        self._pool_size = 0
        self._pool_index: dict[bytes, int] = {}
        self._last_id = -1
        self.trim_padding = True

    def __setstate__(self, state):
        self.__dict__.update(state)
        if "has_label" not in state:  # pickled before expert labels: each demonstration is its own label
            self.has_label = self.is_demo.copy()
            self.expert_actions = np.where(self.is_demo[..., None], self.actions, 0.0).astype(np.float32)

    # the pool ---------------------------------------------------------
    def _pool_id(self, values: dict[str, np.ndarray]) -> int:
        if not self.pooled:
            return 0
        if self._last_id >= 0 and all(np.array_equal(values[k], self._pool[k][self._last_id]) for k in self.pooled):
            return self._last_id
        digest = hashlib.blake2b(b"".join(np.ascontiguousarray(values[k], dtype=np.float32).tobytes()
                                          for k in self.pooled), digest_size=16).digest()
        gid = self._pool_index.get(digest)
        if gid is None:
            if self._pool_size == len(self._pool[self.pooled[0]]):
                self._grow()
            gid = self._pool_size
            for k in self.pooled:
                self._pool[k][gid] = values[k]
            self._pool_index[digest] = gid
            self._pool_size += 1
        self._last_id = gid
        return gid

    def _grow(self) -> None:
        live = self._pool_size
        n = min(self.size() + 1, self.buffer_size)  # + the slot being written (its first id may be set already)
        used = np.unique(np.concatenate([self.graph_ids[:n].ravel(),
                                         self.next_graph_ids[:n].ravel()])) if live else np.array([], int)
        if live and len(used) < live // 2:  # compact: drop graphs no transition refers to any more
            remap = np.full(live, -1, dtype=np.int64)
            remap[used] = np.arange(len(used))
            for k in self.pooled:
                self._pool[k][: len(used)] = self._pool[k][used]
            self.graph_ids[:n] = remap[self.graph_ids[:n]]
            self.next_graph_ids[:n] = remap[self.next_graph_ids[:n]]
            self._pool_index = {d: int(remap[g]) for d, g in self._pool_index.items() if remap[g] >= 0}
            self._pool_size = len(used)
            self._last_id = -1
            return
        capacity = max(16, 2 * len(self._pool[self.pooled[0]]))
        for k in self.pooled:
            grown = np.zeros((capacity, *self._pool[k].shape[1:]), dtype=np.float32)
            grown[:live] = self._pool[k][:live]
            self._pool[k] = grown

    # SB3 hooks --------------------------------------------------------
    def add(self, obs, next_obs, action, reward, done, infos) -> None:
        pos = self.pos
        for i in range(self.n_envs):
            self.graph_ids[pos, i] = self._pool_id({k: obs[k][i] for k in self.pooled})
            self.next_graph_ids[pos, i] = self._pool_id({k: next_obs[k][i] for k in self.pooled})
            info = infos[i] if i < len(infos) else {}
            self.is_demo[pos, i] = bool(info.get("demo", False))
            label = np.asarray(action[i]) if self.is_demo[pos, i] else info.get("expert_action")
            self.has_label[pos, i] = label is not None
            self.expert_actions[pos, i] = 0.0 if label is None else np.asarray(label, dtype=np.float32).reshape(-1)
        super().add(obs, next_obs, action, reward, done, infos)

    def pooled_observation(self, ids: np.ndarray, n_nodes: int | None = None) -> dict[str, np.ndarray]:
        """The pooled keys of transitions ``ids``; graph rows cut to ``n_nodes`` (padding only)."""
        out = {}
        for k in self.pooled:
            table = self._pool[k]
            if n_nodes is not None and k in ("graph", "graph_mask"):
                table = table[:, :n_nodes]
            out[k] = table[ids]
        return out

    def _batch_nodes(self, *id_sets) -> int | None:
        """Rows that hold a real node in any graph of the batch (at least 1); None without a mask."""
        if "graph_mask" not in self.pooled:
            return None
        masks = self._pool["graph_mask"][np.unique(np.concatenate(id_sets))]
        real = np.flatnonzero(masks.any(axis=0))
        return int(real[-1]) + 1 if len(real) else 1

    def sample_demonstrations(self, batch_size: int, env=None):
        """A batch of demonstration transitions (uniformly, with replacement), or None if there are none."""
        return self._sample_flagged(self.is_demo, batch_size, env)

    def sample_labelled(self, batch_size: int, env=None):
        """A batch of transitions that carry an expert label (demonstrations and labelled policy
        steps, uniformly, with replacement) whose ``actions`` are the expert's; or None if none."""
        return self._sample_flagged(self.has_label, batch_size, env, labels=True)

    def _sample_flagged(self, flags: np.ndarray, batch_size: int, env=None, labels: bool = False):
        rows = np.flatnonzero(flags[: self.size()].any(axis=1))
        if rows.size == 0:
            return None
        batch_inds = rows[np.random.randint(0, rows.size, size=batch_size)]
        env_indices = np.argmax(flags[batch_inds], axis=1)  # the first env whose transition is flagged
        data = self._get_samples(batch_inds, env=env, env_indices=env_indices)
        if labels:
            data = data._replace(actions=self.to_torch(self.expert_actions[batch_inds, env_indices]))
        return data

    def _get_samples(self, batch_inds, env=None, env_indices=None):
        if env_indices is None:
            env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        obs_ = {key: obs[batch_inds, env_indices, :] for key, obs in self.observations.items()}
        next_obs_ = {key: obs[batch_inds, env_indices, :] for key, obs in self.next_observations.items()}
        ids, next_ids = self.graph_ids[batch_inds, env_indices], self.next_graph_ids[batch_inds, env_indices]
        # Padding rows carry nothing (the encoder contract masks them out): a batch keeps only the
        # leading rows up to the last real node of its graphs, which saves most of the update time.
        n_nodes = self._batch_nodes(ids, next_ids) if self.trim_padding else None
        obs_.update(self.pooled_observation(ids, n_nodes))
        next_obs_.update(self.pooled_observation(next_ids, n_nodes))
        obs_ = self._normalize_obs(obs_, env)
        next_obs_ = self._normalize_obs(next_obs_, env)
        done = self.dones[batch_inds, env_indices] * (1 - self.timeouts[batch_inds, env_indices])
        return DictReplayBufferSamples(
            observations={k: self.to_torch(v) for k, v in obs_.items()},
            actions=self.to_torch(self.actions[batch_inds, env_indices]),
            next_observations={k: self.to_torch(v) for k, v in next_obs_.items()},
            dones=self.to_torch(done).reshape(-1, 1),
            rewards=self.to_torch(self._normalize_reward(self.rewards[batch_inds, env_indices].reshape(-1, 1), env)),
        )



class CirlSAC(SAC):
    """SAC that stores the executed (expert) action of demonstration steps in the replay buffer.

    With ``bc_weight`` > 0 every SAC gradient step is followed by ``bc_steps`` (default 1)
    behaviour-cloning steps of the actor on a batch of demonstration transitions (with
    ``expert_labels = "all"``: of every transition with an expert label), with the Q-filter of Nair
    et al. (2018, "Overcoming exploration in reinforcement learning with
    demonstrations"): the squared error between the actor's deterministic action and the
    expert's counts only where the critic rates the expert's action at least as high as
    the actor's own. ``bc_weight`` = 0 (the class default) is the paper's method:
    demonstrations reach the policy only through the shared replay buffer;
    ``baselines/sac-cirl.toml`` sets 1.0.

    :meth:`distill` (``[hyper] distill_steps`` > 0, run by :func:`run_training` after the
    budget's environment steps) fits the actor to every expert label of the replay buffer.
    """

    bc_weight: float = 0.0
    bc_q_filter: bool = True
    """Clone only where the critic prefers the expert's action (False: every demonstration step)."""
    bc_steps: int = 1
    """Behaviour-cloning steps after each SAC gradient step."""
    bc_batch_size: int = 0
    """Transitions per behaviour-cloning step (0: SAC's batch size)."""
    expert_labels: str = "demos"
    """Which transitions the cloning step reads: ``"demos"`` (demonstrations) or ``"all"``
    (every transition with an expert label: demonstrations and the policy's own labelled steps)."""

    def set_parameters(self, load_path_or_dict, exact_match: bool = True, device="auto") -> None:
        # an exported checkpoint (export_checkpoint) holds the actor's weights only: the rest starts new
        if isinstance(load_path_or_dict, dict) and "actor.optimizer" not in load_path_or_dict:
            exact_match = False
        super().set_parameters(load_path_or_dict, exact_match=exact_match, device=device)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        super().train(gradient_steps, batch_size)
        if self.bc_weight > 0:
            for _ in range(gradient_steps * self.bc_steps):
                self._behaviour_cloning_step(self.bc_batch_size or batch_size)

    def _behaviour_cloning_step(self, batch_size: int) -> None:
        import torch as th

        buffer = self.replay_buffer
        if self.expert_labels == "all":
            data = buffer.sample_labelled(batch_size, env=self._vec_normalize_env)
        else:
            data = buffer.sample_demonstrations(batch_size, env=self._vec_normalize_env)
        if data is None:
            return
        with th.no_grad():
            if self.bc_q_filter:
                own = self.actor(data.observations, deterministic=True)
                q_expert = th.cat(self.critic(data.observations, data.actions), dim=1).min(dim=1).values
                q_own = th.cat(self.critic(data.observations, own), dim=1).min(dim=1).values
                keep = (q_expert >= q_own).float()
            else:
                keep = th.ones(data.actions.shape[0], device=data.actions.device)
        mean = self.actor(data.observations, deterministic=True)
        error = ((mean - data.actions) ** 2).sum(dim=1)
        loss = self.bc_weight * (keep * error).sum() / keep.sum().clamp(min=1.0)
        self.actor.optimizer.zero_grad()
        loss.backward()
        self.actor.optimizer.step()
        self.logger.record("train/bc_loss", float(loss.detach()))
        self.logger.record("train/bc_kept", float(keep.mean()))

    def distill(self, steps: int, batch_size: int = 256, learning_rate: float = 1e-3, fresh: bool = False,
                progress: bool = False, net_arch: list[int] | None = None, standardize: bool = False,
                whiten: bool = False) -> float:
        """Fit the actor's head to the expert's actions of the replay buffer, after the environment steps.

        ``steps`` Adam steps (``learning_rate``, batches of ``batch_size`` drawn uniformly with
        replacement) on the squared error between the actor's deterministic action and the
        expert's, over every transition with an expert label (``expert_labels = "all"``) or
        every demonstration step (``"demos"``), without the Q-filter: behaviour cloning of
        the DAgger data set that training collected. Uses no environment step.

        The actor's features extractor (the graph encoder and the state features) is kept as
        training left it, a learnable encoder included: the features of the data set are
        extracted once, and only the MLP head (hidden layers, mean and log-std) is fitted.
        ``fresh``: the head starts from new weights instead of the trained actor's.
        ``net_arch``: the head's hidden widths where they differ from the trained actor's
        (needs ``fresh``): a new actor of those widths, on the same extractor, replaces it, and
        the model saves and loads with them (``policy_kwargs``). The critics and the entropy
        coefficient are left as they are.

        ``standardize``: fit the head's first layer on the features standardized over the data
        set (zero mean, unit variance), leaving out the features that do not vary across it
        (on ``pole`` 772 of 780: the command and all but 2 graph features are the same in
        every episode), then fold the scaling back into that layer, which gets zero weight on
        the left-out features.
        The actor then takes the raw features as before. Better conditioned, and each step
        multiplies only the features that vary.

        ``whiten`` (needs ``standardize``): project the standardized features onto their
        principal directions, keeping those above the numerical rank's tolerance (singular
        values above the largest times max(rows, features) times float32's epsilon, as
        ``numpy.linalg.matrix_rank``), each scaled to unit variance; fold that projection back
        into the first layer too. The graph features of a task span few directions (9 of 771
        on ``two-wall``: 6 of the state, the rest the scene configuration), so each step
        multiplies a handful of inputs instead of hundreds, and correlated features no longer
        slow Adam down. Directions the data set never varies along get zero weight.

        :returns: the mean squared error of the last 10% of the steps (per transition,
            summed over the two action dimensions, in the actor's [-1, 1] action terms).
        """
        import torch as th
        from tqdm import tqdm

        if steps <= 0 or batch_size <= 0 or learning_rate <= 0:
            raise ValueError(f"need steps, batch_size and learning_rate > 0, got {steps}, {batch_size}, {learning_rate}")
        if whiten and not standardize:
            raise ValueError("whiten projects the standardized features: needs standardize=True")
        buffer = self.replay_buffer
        flags = buffer.has_label if self.expert_labels == "all" else buffer.is_demo
        rows, envs = np.nonzero(flags[: buffer.size()])
        if rows.size == 0:
            raise ValueError("nothing to distill: the replay buffer holds no expert-labelled transition")
        if net_arch is not None and list(net_arch) != list(self.actor.net_arch):
            if not fresh:
                raise ValueError(f"a distilled actor of widths {list(net_arch)} (the trained one's: "
                                 f"{list(self.actor.net_arch)}) must start from new weights: needs fresh=True")
            self._replace_actor(list(net_arch))
        actor = self.actor
        head_modules = (actor.latent_pi, actor.mu, actor.log_std)
        if fresh:
            for part in head_modules:
                for module in part.modules():
                    if hasattr(module, "reset_parameters"):
                        module.reset_parameters()
        targets = th.as_tensor(buffer.expert_actions[rows, envs])
        actor.set_training_mode(False)
        with th.no_grad():  # the extractor is not fitted: each transition's features once
            features = th.cat([actor.extract_features(buffer._get_samples(rows[i:i + 1024], env_indices=envs[i:i + 1024],
                                                                          env=self._vec_normalize_env).observations,
                                                      actor.features_extractor)
                               for i in range(0, rows.size, 1024)])
        hidden, first = actor.latent_pi, None
        if standardize and len(actor.latent_pi) and isinstance(actor.latent_pi[0], th.nn.Linear):
            first = actor.latent_pi[0]
            mean, std = features.mean(dim=0), features.std(dim=0)
            varies = std > 1e-5 * (1.0 + mean.abs())
            scale = std[varies]
            features = (features[:, varies] - mean[varies]) / scale
            project = unproject = th.eye(features.shape[1])  # the standardized features -> the fitted inputs, and back
            if whiten:
                gram = features.double().T @ features.double()
                power, axes = th.linalg.eigh(gram)  # ascending; power = squared singular values of `features`
                singular = power.clamp(min=0.0).sqrt()
                keep = singular > singular[-1] * max(features.shape) * th.finfo(th.float32).eps
                spread = (singular[keep] / max(features.shape[0] - 1, 1) ** 0.5).float()  # each direction's std
                project, unproject = axes[:, keep].float() / spread, axes[:, keep].float() * spread
                features = features @ project
            inner = th.nn.Linear(int(features.shape[1]), first.out_features)  # fresh: its own initialization
            if not fresh:
                with th.no_grad():  # on this data set the same function of the features as `first`
                    inner.weight.copy_((first.weight[:, varies] * scale) @ unproject)
                    inner.bias.copy_(first.bias + first.weight @ mean)
            hidden = th.nn.Sequential(inner, *actor.latent_pi[1:])
        self.distill_inputs = int(features.shape[1])  # what the first layer is fitted on (bench train's bare fit)
        params = [p for part in (hidden, actor.mu, actor.log_std) for p in part.parameters()]
        optimizer = th.optim.Adam(params, lr=learning_rate)
        tail = []
        for k in tqdm(range(steps), desc="distilling the actor", unit="step", disable=not progress, mininterval=0.5):
            pick = np.random.randint(0, rows.size, size=batch_size)
            latent = hidden(features[pick])
            action = actor.action_dist.actions_from_params(actor.mu(latent), actor.log_std(latent), deterministic=True)
            loss = ((action - targets[pick]) ** 2).sum(dim=1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if k >= steps - max(steps // 10, 1):
                tail.append(float(loss.detach()))
        if first is not None:  # fold the standardization into the first layer: it takes the raw features again
            with th.no_grad():
                weight = (inner.weight @ project.T) / scale
                first.weight.zero_()
                first.weight[:, varies] = weight
                first.bias.copy_(inner.bias - weight @ mean[varies])
        return float(np.mean(tail))

    def _replace_actor(self, net_arch: list[int]) -> None:
        """A new actor with hidden widths ``net_arch`` (and its own optimizer) on the trained
        actor's features extractor, in place of the trained actor; the critics keep theirs.
        Set in ``policy_kwargs`` so that saved models load with it."""
        policy = self.policy
        critic_arch = list(policy.critic_kwargs["net_arch"])
        policy.actor_kwargs["net_arch"] = list(net_arch)
        policy.net_arch = dict(pi=list(net_arch), qf=critic_arch)
        self.policy_kwargs["net_arch"] = dict(policy.net_arch)
        policy.actor = policy.make_actor(policy.actor.features_extractor)  # the trained encoder stays
        policy.actor.optimizer = policy.optimizer_class(policy.actor.parameters(), lr=self.lr_schedule(1),
                                                        **policy.optimizer_kwargs)
        self._create_aliases()

    def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos):
        buffer_action = np.array(buffer_action, copy=True)
        infos = list(infos)
        for i, info in enumerate(infos):
            if info.get("demo") and info.get("executed_action") is not None:
                buffer_action[i] = self.policy.scale_action(np.asarray(info["executed_action"], np.float32))
            if info.get("expert_action") is not None:
                infos[i] = dict(info, expert_action=self.policy.scale_action(
                    np.asarray(info["expert_action"], np.float32)))
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)



# ---------------------------------------------------------------------------- settings
@dataclass
class TrainSettings:
    task: str
    builder: str = "ground-truth"
    builder_options: dict = field(default_factory=dict)
    encoder: str = "scene"
    encoder_options: dict = field(default_factory=dict)
    text_encoder: str = DEFAULT_TEXT_ENCODER
    track: str = "state"
    seed: int = 0
    budget: int | None = None
    out: str = "runs/train"
    curriculum: bool | None = None
    """The (R, phi) curriculum on or off; None: the baseline file's ``[train] curriculum``."""
    imitation: bool = True
    imitation_share: float | None = None
    shaping: bool = True
    """Train on the paper's reward plus :mod:`sgbench.shaping`'s progress term (weights in ``[hyper]``)."""
    hyper: dict = field(default_factory=dict)
    """Overrides of the ``[hyper]`` table of ``baselines/sac-cirl.toml``."""
    curriculum_options: dict = field(default_factory=dict)
    """Overrides of the ``[curriculum]`` table."""

    def __post_init__(self):
        if self.curriculum is None:
            self.curriculum = bool(standard_switches()["curriculum"])

    def identity(self) -> dict:
        """What a checkpoint must match to be evaluated or resumed under these settings."""
        from sgbench.sim.tasks import get_task_spec

        return dict(task=get_task_spec(self.task).name, track=self.track, builder=self.builder,
                    builder_options=self.builder_options, encoder=self.encoder, encoder_options=self.encoder_options,
                    text_encoder=self.text_encoder)

    def run_dir(self) -> Path:
        from sgbench.sim.tasks import get_task_spec

        name = f"{get_task_spec(self.task).name}-{self.builder}-{self.encoder}-{self.track}-seed{self.seed}"
        return Path(self.out) / name


def standard_budget(task: str) -> int:
    from sgbench.sim.tasks import get_task_spec

    budgets = load_baseline()["budgets"]
    name = get_task_spec(task).name
    if name not in budgets:
        raise ValueError(f"no sac-cirl budget for task {name!r} in {BASELINE_FILE}; pass --budget")
    return int(budgets[name])


def expert_options(hyper: dict) -> dict:
    """The control module's :class:`sgbench.agents.oracle.OracleAgent` options from the ``[hyper]`` table."""
    return dict(speed=float(hyper["expert_speed"]),
                follower_options=dict(turn_gain=float(hyper["expert_turn_gain"]),
                                      slowdown_distance=float(hyper["expert_slowdown_distance"])))


def make_env(settings: TrainSettings, hyper: dict, curriculum: Curriculum | None, episode_index: int = 0):
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.wrappers import SceneGraphObservation

    env = NavigationGymEnv(task=settings.task, track=settings.track, text_encoder=settings.text_encoder)
    distance_weight, angle_weight = float(hyper["shaping_distance"]), float(hyper["shaping_angle"])
    if settings.shaping and (distance_weight > 0 or angle_weight > 0):
        from sgbench.shaping import ProgressShaping

        env = ProgressShaping(env, distance_weight=distance_weight, angle_weight=angle_weight)
    env = SceneGraphObservation(env, builder=settings.builder, builder_options=settings.builder_options)
    share = float(hyper["imitation_share"])
    env = ImitationWrapper(env, share=share if settings.imitation else 0.0, seed=settings.seed,
                           expert_options=expert_options(hyper), starts=str(hyper["demo_starts"]),
                           labels=str(hyper["expert_labels"]))
    env = CurriculumWrapper(env, curriculum, seed=settings.seed, episode_index=episode_index)
    action_map = str(hyper["action_map"])
    if action_map != "paper":
        from sgbench.action_maps import AgentAction

        env = AgentAction(env, action_map)
    return env


# ---------------------------------------------------------------------------- checkpoints
RUN_KEYS = ("seed", "curriculum", "imitation", "shaping", "hyper")
"""What a finished or interrupted run in the same directory must share with a new request."""


def _run_difference(found: dict, wanted: dict, before_distill: bool = False) -> str | None:
    """The first of :data:`RUN_KEYS` on which a checkpoint's sidecar ``found`` and ``wanted``
    differ (hyper-parameters it predates count with their :data:`HYPER_ADDED` value), or None.

    ``before_distill``: ``found`` is a resume checkpoint, taken before the distillation, so
    the ``distill_*`` hyper-parameters do not tell it apart: a run whose distillation
    settings changed resumes from it and distils again, without a new environment step.
    """
    for key in RUN_KEYS:
        have = dict(HYPER_ADDED, **found.get(key, {})) if key == "hyper" else found.get(key)
        want = wanted[key]
        if key == "hyper" and before_distill:
            have, want = ({k: v for k, v in h.items() if not k.startswith("distill_")} for h in (have, want))
        if have != want:
            return key
    return None


def _check_same_run(found: dict, wanted: dict, where: str, before_distill: bool = False) -> None:
    key = _run_difference(found, wanted, before_distill)
    if key is not None:
        raise ValueError(f"{where} has {key}={found.get(key)!r}, this run {wanted[key]!r}: "
                         f"use another --out or delete it")


def sidecar_path(checkpoint: str | Path) -> Path:
    p = Path(checkpoint)
    return p.with_suffix(".json") if p.suffix == ".zip" else Path(str(p) + ".json")


def read_sidecar(checkpoint: str | Path) -> dict:
    path = sidecar_path(checkpoint)
    if not Path(checkpoint).exists():
        raise FileNotFoundError(f"checkpoint {checkpoint} does not exist")
    if not path.exists():
        raise ValueError(f"checkpoint {checkpoint} has no sidecar {path.name}: not a sac-cirl checkpoint")
    return json.loads(path.read_text())


def check_identity(meta: dict, expected: dict, where: str) -> None:
    if meta.get("checkpoint_version") != CHECKPOINT_VERSION:
        raise ValueError(f"{where}: checkpoint format version {meta.get('checkpoint_version')!r}, "
                         f"this sgbench reads {CHECKPOINT_VERSION}")
    for key, want in expected.items():
        got = meta.get(key)
        if got != want:
            raise ValueError(f"{where} was trained for {key} {got!r}, but this run uses {key} {want!r}")


def _save_checkpoint(model, path: Path, meta: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    sidecar_path(path).write_text(json.dumps(meta, indent=2, sort_keys=True))
    return path


SHIPPED_DIR = BASELINE_FILE.parent / "checkpoints"
"""Where the repository ships trained checkpoints (``baselines/checkpoints/<run name>/model.zip``)."""


def export_checkpoint(checkpoint: str | Path, out_dir: str | Path) -> Path:
    """Write ``checkpoint`` (a final ``model.zip``) to ``out_dir/model.zip`` with the actor's
    weights only (no critics, no optimizer state: a tenth of the size), its sidecar and its
    training plots.

    The result acts exactly like the original (acting reads the actor alone); it cannot
    resume training (its critics load as new). This is how ``baselines/checkpoints/`` is
    written.
    """
    import shutil

    src = Path(checkpoint)
    meta = read_sidecar(src)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = CirlSAC.load(src, device="cpu")
    full = model.get_parameters

    def actor_only():  # acting reads the actor alone: no critics, no optimizer state
        return {"policy": {k: v for k, v in full()["policy"].items() if k.startswith("actor.")}}

    model.get_parameters = actor_only
    model._get_torch_save_params = lambda: (["policy"], [])
    dst = out / "model.zip"
    model.save(dst, exclude=["get_parameters", "_get_torch_save_params"])  # not the overrides themselves
    sidecar_path(dst).write_text(json.dumps(dict(meta, exported_from=str(src)), indent=2, sort_keys=True))
    for name in ("episodes.csv", "curriculum.png", "success.png"):
        if (src.parent / name).exists():
            shutil.copy2(src.parent / name, out / name)
    return dst


def shipped_checkpoint(settings: "TrainSettings", budget: int) -> Path | None:
    """The checkpoint shipped in :data:`SHIPPED_DIR` for these settings and budget, or None.

    It must have been trained with the same identity (task, track, builder, encoder, text
    encoder and their options), seed, switches, number of steps and the hyper-parameters
    and curriculum of today's ``baselines/sac-cirl.toml``: a checkpoint made under other
    settings is not used.
    """
    path = SHIPPED_DIR / settings.run_dir().name / "model.zip"
    if not path.exists():
        return None
    meta = read_sidecar(path)
    try:
        check_identity(meta, settings.identity(), f"shipped checkpoint {path}")
    except ValueError:
        return None
    hyper, cur = _hyper(settings)
    wanted = dict(seed=settings.seed, curriculum=settings.curriculum, imitation=settings.imitation,
                  shaping=settings.shaping, hyper=hyper)
    same = (_run_difference(meta, wanted) is None and meta.get("steps_done") == budget
            and meta.get("curriculum_config") == asdict(cur))
    return path if same else None


def shipped_seeds(task: str, builder: str = "ground-truth", encoder: str = "scene", max_seed: int = 10) -> list[int]:
    """The seeds (of 0 .. max_seed - 1) with a usable shipped checkpoint for (task, builder, encoder) at the standard budget."""
    budget = standard_budget(task)
    return [seed for seed in range(max_seed)
            if shipped_checkpoint(TrainSettings(task=task, builder=builder, encoder=encoder, seed=seed), budget)]


def _rng_state() -> dict:
    import torch

    return dict(torch=torch.get_rng_state(), numpy=np.random.get_state(), python=random.getstate())


def _set_rng_state(state: dict) -> None:
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])


# ---------------------------------------------------------------------------- logs and plots
def plot_training(csv_path: Path, out_dir: Path, window: int = 30,
                  curriculum: CurriculumConfig | None = None) -> list[Path]:
    """``curriculum.png`` (R and phi against episodes, paper Fig. 6/9) and ``success.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    frame = pd.read_csv(csv_path)
    if frame.empty:
        return []
    written = []
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.step(frame["episode"], frame["level_R"], where="post", color="tab:blue", label="R (m)")
    ax.set_xlabel("episode")
    ax.set_ylabel("start distance R (m)", color="tab:blue")
    ax2 = ax.twinx()
    ax2.step(frame["episode"], np.degrees(frame["level_phi"]), where="post", color="tab:orange", label="phi")
    ax2.set_ylabel("heading error phi (deg)", color="tab:orange")
    if curriculum is not None:  # the whole range of levels, so progress reads at a glance
        pad = 0.05 * (curriculum.r_max - curriculum.r_start or 1.0)
        ax.set_ylim(curriculum.r_start - pad, curriculum.r_max + pad)
        ax2.set_ylim(math.degrees(curriculum.phi_start) - 5, math.degrees(curriculum.phi_max) + 5)
    if frame["level_R"].isna().all():
        from sgbench.viz.training import NO_CURRICULUM

        ax.text(0.5, 0.5, NO_CURRICULUM, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_title("curriculum level")
    fig.tight_layout()
    fig.savefig(out_dir / "curriculum.png", dpi=100)
    plt.close(fig)
    written.append(out_dir / "curriculum.png")

    agent = frame[frame["demo"] == 0]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if len(agent):
        ax.plot(agent["episode"], agent["success"].rolling(window, min_periods=1).mean(), label="policy episodes")
    demo = frame[frame["demo"] == 1]
    if len(demo):
        ax.plot(demo["episode"], demo["success"].rolling(window, min_periods=1).mean(), alpha=0.5,
                label="demonstrations")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"success rate (last {window})")
    ax.legend(loc="lower right")
    ax.set_title("training success rate")
    fig.tight_layout()
    fig.savefig(out_dir / "success.png", dpi=100)
    plt.close(fig)
    written.append(out_dir / "success.png")
    return written


def _truncate_csv(path: Path, episodes: int) -> None:
    """Keep the header and the rows of the first ``episodes`` episodes (those a checkpoint holds)."""
    if not path.exists():
        return
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    kept = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) < episodes] if rows else []
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(kept)


def tensorboard_available() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True


# ---------------------------------------------------------------------------- the run
def _hyper(settings: TrainSettings) -> tuple[dict, CurriculumConfig]:
    base = load_baseline()
    hyper = dict(base["hyper"])
    unknown = set(settings.hyper) - set(hyper)
    if unknown:
        raise ValueError(f"unknown sac-cirl hyper-parameters {sorted(unknown)}; valid: {sorted(hyper)}")
    hyper.update(settings.hyper)
    if int(hyper["bc_steps"]) < 1 or int(hyper["bc_batch_size"]) < 0:
        raise ValueError(f"need bc_steps >= 1 and bc_batch_size >= 0 (0: SAC's batch size), "
                         f"got bc_steps={hyper['bc_steps']}, bc_batch_size={hyper['bc_batch_size']}")
    _one_of("expert_labels", hyper["expert_labels"], ImitationWrapper.LABELS)  # before any file is written
    if int(hyper["distill_steps"]) < 0 or int(hyper["distill_batch_size"]) < 1 or float(hyper["distill_learning_rate"]) <= 0:
        raise ValueError(f"need distill_steps >= 0, distill_batch_size >= 1 and distill_learning_rate > 0, got "
                         f"distill_steps={hyper['distill_steps']}, distill_batch_size={hyper['distill_batch_size']}, "
                         f"distill_learning_rate={hyper['distill_learning_rate']}")
    for key, empty in (("actor_net_arch", "net_arch"), ("distill_net_arch", "the actor's")):
        arch = hyper[key]
        if not (isinstance(arch, list) and all(isinstance(n, int) and n > 0 for n in arch)):
            raise ValueError(f"{key} must be a list of positive layer widths ([]: {empty}), got {arch!r}")
    if hyper["distill_net_arch"] and int(hyper["distill_steps"]) > 0 and not hyper["distill_fresh"]:
        raise ValueError(f"distill_net_arch={hyper['distill_net_arch']} needs distill_fresh=true: "
                         f"an actor of new widths starts from new weights")
    if hyper["distill_whiten"] and not hyper["distill_standardize"]:
        raise ValueError("distill_whiten=true needs distill_standardize=true: it projects the standardized features")
    if settings.imitation_share is not None:
        hyper["imitation_share"] = float(settings.imitation_share)
    cur = CurriculumConfig.from_dict({**base["curriculum"], **settings.curriculum_options})
    return hyper, cur


def policy_net_arch(hyper: dict):
    """SB3's ``net_arch``: ``net_arch`` for actor and critics, or ``actor_net_arch`` for the actor where set."""
    if list(hyper["actor_net_arch"]):
        return dict(pi=list(hyper["actor_net_arch"]), qf=list(hyper["net_arch"]))
    return list(hyper["net_arch"])


def run_training(settings: TrainSettings, progress: bool = True, log=print) -> str:
    """Train (or resume, or return the finished checkpoint of) one run; returns the final ``model.zip``."""
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv
    from tqdm import tqdm

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.protocol import PROTOCOL_VERSION

    torch.set_num_threads(1)
    Buffer = SceneGraphReplayBuffer
    hyper, cur_config = _hyper(settings)
    budget = int(settings.budget if settings.budget is not None else standard_budget(settings.task))
    if budget <= 0:
        raise ValueError(f"budget must be positive, got {budget}")
    run_dir = settings.run_dir()
    run_dir.mkdir(parents=True, exist_ok=True)
    identity = settings.identity()
    final = run_dir / "model.zip"
    resume_dir = run_dir / "resume"
    meta = dict(identity, checkpoint_version=CHECKPOINT_VERSION, protocol_version=PROTOCOL_VERSION, agent="sac-cirl",
                seed=settings.seed, budget=budget, curriculum=settings.curriculum, imitation=settings.imitation,
                shaping=settings.shaping, hyper=hyper, curriculum_config=asdict(cur_config))
    if final.exists():
        done = read_sidecar(final)
        check_identity(done, identity, f"checkpoint {final}")
        if _run_difference(done, meta) is not None and _run_difference(done, meta, before_distill=True) is None \
                and (resume_dir / "state.pkl").exists():
            raise ValueError(f"checkpoint {final} was distilled with other distill_* settings than this run's: "
                             f"delete {final.name} (and {sidecar_path(final).name}) to distil again from {resume_dir}, "
                             f"without new environment steps, or use another --out")
        _check_same_run(done, meta, f"checkpoint {final}")
        if done.get("steps_done", 0) >= budget:
            log(f"{final} already trained for {done['steps_done']} steps: nothing to do")
            return str(final)

    curriculum = Curriculum(cur_config) if settings.curriculum else None
    state = None
    state_path = resume_dir / "state.pkl"
    if state_path.exists():
        with state_path.open("rb") as f:
            state = pickle.load(f)
        check_identity(state["meta"], identity, f"resume checkpoint {resume_dir}")
        _check_same_run(state["meta"], meta, f"resume checkpoint {resume_dir}", before_distill=True)
        if curriculum is not None:
            curriculum.load_state_dict(state["curriculum"])
    episode_index = state["episodes"] if state else 0
    env = DummyVecEnv([lambda: make_env(settings, hyper, curriculum, episode_index)])
    tb = tensorboard_available()
    if not tb:
        log("tensorboard is not installed: logging CSV only (pip install tensorboard for TensorBoard events)")
    sb3_logger = configure(str(run_dir / "sb3"), ["csv"] + (["tensorboard"] if tb else []))

    if state:
        model = CirlSAC.load(resume_dir / "model.zip", env=env, device="cpu")
        model.load_replay_buffer(resume_dir / "replay.pkl")
        _set_rng_state(state["rng"])
        steps_done = int(model.num_timesteps)
        log(f"resuming {run_dir} at step {steps_done}, episode {episode_index}")
    else:
        policy_kwargs = dict(features_extractor_class=SceneGraphExtractor,
                             features_extractor_kwargs=dict(encoder=settings.encoder,
                                                            encoder_options=settings.encoder_options),
                             net_arch=policy_net_arch(hyper))
        model = CirlSAC("MultiInputPolicy", env, learning_rate=float(hyper["learning_rate"]),
                        buffer_size=int(hyper["buffer_size"]), learning_starts=int(hyper["learning_starts"]),
                        batch_size=int(hyper["batch_size"]), tau=float(hyper["tau"]), gamma=float(hyper["gamma"]),
                        train_freq=int(hyper["train_freq"]), gradient_steps=int(hyper["gradient_steps"]),
                        ent_coef=hyper["ent_coef"], target_entropy=hyper["target_entropy"],
                        replay_buffer_class=Buffer, policy_kwargs=policy_kwargs,
                        seed=settings.seed, device="cpu", verbose=0)
        steps_done = 0
        _truncate_csv(run_dir / "episodes.csv", 0)
    model.bc_weight = float(hyper["bc_weight"])
    model.bc_q_filter = bool(hyper["bc_q_filter"])
    model.expert_labels = str(hyper["expert_labels"])
    model.bc_steps = int(hyper["bc_steps"])
    model.bc_batch_size = int(hyper["bc_batch_size"])
    model.set_logger(sb3_logger)
    csv_path = run_dir / "episodes.csv"
    _truncate_csv(csv_path, episode_index)
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    csv_file = csv_path.open("a", newline="")
    writer = csv.writer(csv_file)
    if new_file:
        writer.writerow(CSV_COLUMNS)
    every = int(hyper["checkpoint_every"])

    def save_resume(model, episodes: int, **done) -> None:
        resume_dir.mkdir(parents=True, exist_ok=True)
        model.save(resume_dir / "model.zip")
        model.save_replay_buffer(resume_dir / "replay.pkl")
        payload = dict(meta=dict(meta, steps_done=int(model.num_timesteps), **done), episodes=episodes, rng=_rng_state(),
                       curriculum=curriculum.state_dict() if curriculum else None)
        tmp = state_path.with_suffix(".tmp")
        with tmp.open("wb") as f:
            pickle.dump(payload, f)
        tmp.replace(state_path)
        csv_file.flush()
        plot_training(csv_path, run_dir, curriculum=cur_config)

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.bar = tqdm(total=budget, initial=steps_done, unit="step", disable=not progress, dynamic_ncols=True,
                            mininterval=0.5,
                            desc=f"sac-cirl {identity['task']} seed {settings.seed}")
            self.last_save = steps_done
            self.episodes = episode_index
            self.recent: list[bool] = []
            self.t0, self.n0 = time.perf_counter(), steps_done

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if not done or "episode_index" not in info:
                    continue
                writer.writerow([info["episode_index"], self.num_timesteps, info["episode_length"],
                                 f"{info['level_R']:.4f}", f"{info['level_phi']:.4f}", int(info["demo"]),
                                 int(info["success"]), int(info["collision"]), int(info["time_out"]),
                                 f"{info['episode_return']:.3f}"])
                self.episodes = info["episode_index"] + 1
                if not info["demo"]:
                    self.recent = (self.recent + [bool(info["success"])])[-30:]
                sr = sum(self.recent) / max(len(self.recent), 1)
                level = "" if curriculum is None else f" R {curriculum.distance:.2f} phi {math.degrees(curriculum.heading_error):.0f}"
                self.bar.set_postfix_str(f"ep {self.episodes}{level} SR {sr:.2f}")
                self.logger.record("train/success_rate", sr)
                if curriculum is not None:
                    self.logger.record("curriculum/R", curriculum.distance)
                    self.logger.record("curriculum/phi", curriculum.heading_error)
                if self.num_timesteps - self.last_save >= every:  # at an episode end: resume replays no half-episode
                    save_resume(self.model, self.episodes)
                    self.last_save = self.num_timesteps
            return True

        def _on_training_end(self) -> None:
            self.bar.close()
            dt = time.perf_counter() - self.t0
            self.steps_per_s = (self.num_timesteps - self.n0) / max(dt, 1e-9)

    callback = Progress()
    try:
        if steps_done < budget:
            model.learn(total_timesteps=budget - steps_done, callback=callback, reset_num_timesteps=False,
                        progress_bar=False)
            speed = round(callback.steps_per_s, 1)
            # before distilling: an interrupted (or re-configured) distillation starts again from here
            save_resume(model, callback.episodes, steps_per_s=speed)
        else:  # trained already; only the distillation is left (or its settings changed)
            callback.bar.close()
            speed = state["meta"].get("steps_per_s")
            log(f"{steps_done} environment steps done already: distilling only")
        meta_final = dict(meta, steps_done=int(model.num_timesteps), episodes=callback.episodes,
                          curriculum_state=curriculum.state_dict() if curriculum else None, steps_per_s=speed)
        if int(hyper["distill_steps"]) > 0:
            t0 = time.perf_counter()
            meta_final["distill_loss"] = round(model.distill(
                int(hyper["distill_steps"]), int(hyper["distill_batch_size"]), float(hyper["distill_learning_rate"]),
                fresh=bool(hyper["distill_fresh"]), progress=progress,
                net_arch=list(hyper["distill_net_arch"]) or None, standardize=bool(hyper["distill_standardize"]),
                whiten=bool(hyper["distill_whiten"])), 4)
            meta_final["distill_s"] = round(time.perf_counter() - t0, 3)  # ms: a short fit can take < 0.05 s
            meta_final["distill_inputs"] = model.distill_inputs
            log(f"distilled the actor: {hyper['distill_steps']} steps in {meta_final['distill_s']:.0f} s, "
                f"squared error {meta_final['distill_loss']:.3f}")
        _save_checkpoint(model, final, meta_final)
    finally:
        csv_file.close()
        env.close()
    plot_training(csv_path, run_dir, curriculum=cur_config)
    pace = f"{callback.steps_per_s:.0f} steps/s this session" if steps_done < budget else "no new step this session"
    log(f"trained {model.num_timesteps} steps ({callback.episodes} episodes, {pace}): {final}")
    return str(final)
