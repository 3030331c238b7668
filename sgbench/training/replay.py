"""The replay buffer of sac-cirl and dagger: demonstration flags, expert labels and pooled graphs."""

from __future__ import annotations

import hashlib

import numpy as np
from gymnasium import spaces
from stable_baselines3.common.buffers import DictReplayBuffer
from stable_baselines3.common.type_aliases import DictReplayBufferSamples

POOLED_KEYS = ("graph", "graph_mask", "command")
"""Observation keys stored once per distinct value (the graph changes only with the scene)."""


class SceneGraphReplayBuffer(DictReplayBuffer):
    """DictReplayBuffer with ``is_demo``, expert labels and pooled graph keys (stored once per distinct graph).

    ``expert_actions``/``has_label``: the expert's action at each transition's observation,
    in the buffer's (scaled) action terms: a demonstration's own action, or a policy step's
    ``info["expert_action"]`` (:class:`ImitationWrapper` with ``labels="all"``).

    With a poolable graph encoder (:meth:`set_pooling`, which :class:`CirlSAC` calls), each
    distinct graph is also pooled once, as it is stored (a batch of one at its full padding,
    as the policy pools it when it acts), and samples carry those rows under ``graph``, without
    ``graph_mask`` (:class:`sgbench.encoders.extractor.SceneGraphExtractor` finishes them with
    the batch's pose): an update then reads a few hundred floats a transition instead of the
    padded graph, and never runs the encoder. ``serve_pooled = False`` serves the padded graphs.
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
        self._rows: np.ndarray | None = None  # the pooled row of each pool entry (set_pooling)
        self._pool_fn = None
        self.serve_pooled = True

    def __getstate__(self):
        state = dict(self.__dict__)
        state["_pool_fn"] = None  # the encoder's method: set again by set_pooling after a load
        return state

    def __setstate__(self, state):
        state = dict({"_rows": None, "_pool_fn": None, "serve_pooled": True}, **state)  # older pickles
        self.__dict__.update(state)
        if "has_label" not in state:  # pickled before expert labels: each demonstration is its own label
            self.has_label = self.is_demo.copy()
            self.expert_actions = np.where(self.is_demo[..., None], self.actions, 0.0).astype(np.float32)

    # the pool ---------------------------------------------------------
    def set_pooling(self, pool_fn) -> None:
        """Pool every stored graph with ``pool_fn(graph (G, N, F), graph_mask (G, N), command (G, D))
        -> rows (G, P)`` (float32 numpy; :meth:`SceneGraphExtractor.pool_rows`), from now on as
        each new graph is stored, and serve the rows in samples. Rows already held (a loaded
        buffer of the same run) are kept; entries without one are pooled now, one at a time."""
        if self.pooled != POOLED_KEYS:
            raise ValueError(f"pooled rows need the observation keys {POOLED_KEYS}, this buffer pools {self.pooled}")
        self._pool_fn = pool_fn
        capacity = len(self._pool[self.pooled[0]])
        if self._rows is not None and len(self._rows) == capacity:
            return
        width = self._pool_row({k: np.zeros(self._pool[k].shape[1:], np.float32) for k in self.pooled}).shape[0]
        self._rows = np.zeros((capacity, width), dtype=np.float32)
        for gid in range(self._pool_size):
            self._rows[gid] = self._pool_row({k: self._pool[k][gid] for k in self.pooled})

    def _pool_row(self, values: dict[str, np.ndarray]) -> np.ndarray:
        return self._pool_fn(*(values[k][None] for k in POOLED_KEYS))[0]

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
            if self._pool_fn is not None:
                self._rows[gid] = self._pool_row(values)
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
            if self._rows is not None:
                self._rows[: len(used)] = self._rows[used]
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
        if self._rows is not None:
            grown = np.zeros((capacity, self._rows.shape[1]), dtype=np.float32)
            grown[:live] = self._rows[:live]
            self._rows = grown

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

    def flagged_transitions(self, labelled: bool = False) -> tuple[np.ndarray, np.ndarray]:
        """(buffer rows, env indices) of the demonstration transitions, or with ``labelled`` of
        every transition that carries an expert label (demonstrations and labelled policy steps)."""
        flags = self.has_label if labelled else self.is_demo
        return np.nonzero(flags[: self.size()])

    def sample_demonstrations(self, batch_size: int, env=None):
        """A batch of demonstration transitions (uniformly, with replacement), or None if there are none."""
        return self._sample_flagged(batch_size, env, labelled=False)

    def sample_labelled(self, batch_size: int, env=None):
        """A batch of transitions that carry an expert label (demonstrations and labelled policy
        steps, uniformly, with replacement) whose ``actions`` are the expert's; or None if none."""
        return self._sample_flagged(batch_size, env, labelled=True)

    def _sample_flagged(self, batch_size: int, env=None, labelled: bool = False):
        rows, envs = self.flagged_transitions(labelled)
        if rows.size == 0:
            return None
        pick = np.random.randint(0, rows.size, size=batch_size)
        batch_inds, env_indices = rows[pick], envs[pick]
        data = self._get_samples(batch_inds, env=env, env_indices=env_indices)
        if labelled:
            data = data._replace(actions=self.to_torch(self.expert_actions[batch_inds, env_indices]))
        return data

    def _get_samples(self, batch_inds, env=None, env_indices=None):
        if env_indices is None:
            env_indices = np.random.randint(0, high=self.n_envs, size=(len(batch_inds),))
        obs_ = {key: obs[batch_inds, env_indices, :] for key, obs in self.observations.items()}
        next_obs_ = {key: obs[batch_inds, env_indices, :] for key, obs in self.next_observations.items()}
        ids, next_ids = self.graph_ids[batch_inds, env_indices], self.next_graph_ids[batch_inds, env_indices]
        if self._pool_fn is not None and self.serve_pooled:  # the pooled rows: see the class docstring
            obs_.update(graph=self._rows[ids], command=self._pool["command"][ids])
            next_obs_.update(graph=self._rows[next_ids], command=self._pool["command"][next_ids])
            return self._samples(batch_inds, env_indices, obs_, next_obs_, env)
        # Padding rows carry nothing (the encoder contract masks them out): a batch keeps only the
        # leading rows up to the last real node of its graphs, which saves most of the update time.
        n_nodes = self._batch_nodes(ids, next_ids) if self.trim_padding else None
        obs_.update(self.pooled_observation(ids, n_nodes))
        next_obs_.update(self.pooled_observation(next_ids, n_nodes))
        return self._samples(batch_inds, env_indices, obs_, next_obs_, env)

    def _samples(self, batch_inds, env_indices, obs_, next_obs_, env) -> DictReplayBufferSamples:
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
