"""``sgbench bench train``: dagger or sac-cirl training steps/s, where the time goes, and a bare SB3 SAC beside it.

Runs a short training of the agent (the standard settings of ``baselines/<agent>.toml``,
with ``learning_starts`` lowered so that nearly every measured step trains) and times its
parts by wrapping the callables that do them: environment steps (simulation, graph
observation, imitation, shaping, curriculum), SAC gradient steps (``SAC.train``: sampling
the replay buffer, the graph encoder, critic and actor updates), behaviour-cloning steps,
the control module's labels of the policy's own steps (``expert_labels = "all"`` only;
taken out of the environment's share), and the rest of SB3's loop (acting, storing
transitions, callbacks). With ``distill_steps`` > 0 the distillation after the budget is
timed too, against a plain torch MLP of the actor's head (the distilled widths, on as many
inputs as the distillation fits) fitted on random features with the same steps and batch.
``hyper`` overrides ``[hyper]`` values as ``sgbench train --hyper`` does. ``start_distance`` (m)
moves the curriculum's first level there (``[curriculum] r_start``; ``r_max`` stays): 3.0 times the
training as it runs at the last distance level, where ``sac-cirl``'s literal rule spends most of its
budget (the starts 3.0 m from the goal: the longest episodes, the most resets into collisions).

The bare baseline is stable-baselines3's own SAC with the same network, batch, update ratio,
learning rate, ``learning_starts`` and feature size, on an environment that costs nothing (a
flat ``Box`` observation), on the same device: the ratio says what the scene-graph
observation, the simulator, the pooled replay buffer, the encoder and the demonstrations
cost on top of SB3 itself. The two alternate in the same process, ``chunk`` steps each
(the bare SAC runs inside the agent's ``learn``, its random streams kept apart from the
agent's, so the agent trains as it would alone), so a machine whose load changes during
the run slows both alike. Steps/s counts the time inside SB3's ``learn`` (not the
start-up). ``cold_store``: the agent's v2 layouts start from an empty layout store (in
memory and on disk), as on a fresh machine that never generated them: the train-layout packs
shipped with the package still answer (:mod:`sgbench.sim.layout_store`); with
``SGBENCH_LAYOUT_PACK=off`` as well every layout is generated (ahead of need, by the helper).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from collections import defaultdict
from pathlib import Path

import gymnasium as gym
import numpy as np
from stable_baselines3.common.callbacks import BaseCallback

from sgbench.bench import timed


class _FreeEnv(gym.Env):
    """A flat observation of ``dim`` floats and the sac-cirl action space; steps cost nothing."""

    def __init__(self, dim: int, episode_length: int = 40):
        self.observation_space = gym.spaces.Box(-1.0, 1.0, (dim,), dtype=np.float32)
        self.action_space = gym.spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._obs = np.zeros(dim, dtype=np.float32)
        self._t, self._length = 0, episode_length

    def reset(self, *, seed=None, options=None):
        super().reset(seed=seed)
        self._t = 0
        return self._obs, {}

    def step(self, action):
        self._t += 1
        return self._obs, -0.2, self._t >= self._length, False, {}


class _BareBeside(BaseCallback):
    """An SB3 callback that runs a bare SB3 SAC for ``chunk`` steps after every ``chunk`` steps of the
    agent's training, and times both (``agent_s``, ``bare_s``: seconds inside their ``learn``).

    The bare SAC draws from its own copies of the global random streams (numpy's, torch's,
    Python's), so the agent's training is the one it would be alone."""

    def __init__(self, hyper: dict, learning_starts: int, chunk: int, device: str):
        super().__init__()
        self.hyper, self.learning_starts, self.chunk, self.device = hyper, learning_starts, chunk, device
        self.agent_s = self.bare_s = 0.0
        self.bare_steps = 0
        self.chunks: list[tuple[float, float]] = []  # (agent s, bare s) of each full chunk, in order
        self.bare = None
        self.features = 0
        self._streams = None  # the bare SAC's random streams between its chunks

    def _on_training_start(self) -> None:
        from stable_baselines3 import SAC

        hyper = self.hyper
        self.features = int(self.model.policy.actor.features_extractor.features_dim)
        agent_streams = _streams()  # SAC(seed=0) seeds the global streams: the bare SAC's own from here
        self.bare = SAC("MlpPolicy", _FreeEnv(self.features), learning_rate=float(hyper["learning_rate"]),
                        batch_size=int(hyper["batch_size"]), learning_starts=self.learning_starts,
                        train_freq=int(hyper["train_freq"]), gradient_steps=int(hyper["gradient_steps"]),
                        policy_kwargs=dict(net_arch=list(hyper["net_arch"])), seed=0, device=self.device,
                        verbose=0)
        self._streams = _streams()
        _set_streams(agent_streams)
        self._t0 = time.perf_counter()

    def _on_step(self) -> bool:
        if self.num_timesteps % self.chunk == 0:
            self._bare_chunk(self.chunk)
        return True

    def late_ratio(self) -> float | None:
        """The agent's steps/s over the bare SAC's in the second half of the full chunks (the agent's
        later curriculum levels, where its episodes are longest), or None with fewer than two chunks."""
        if len(self.chunks) < 2:
            return None
        late = self.chunks[len(self.chunks) // 2:]
        return sum(b for _, b in late) / sum(a for a, _ in late)

    def _on_training_end(self) -> None:
        self.agent_s += time.perf_counter() - self._t0
        left = self.num_timesteps - self.model._num_timesteps_at_start - self.bare_steps
        if left > 0:
            self._bare_chunk(left, last=True)

    def _bare_chunk(self, steps: int, last: bool = False) -> None:
        agent_chunk = time.perf_counter() - self._t0
        if not last:
            self.agent_s += agent_chunk
        agent_streams = _streams()
        _set_streams(self._streams)
        t0 = time.perf_counter()
        self.bare.learn(steps, reset_num_timesteps=self.bare_steps == 0)
        bare_chunk = time.perf_counter() - t0
        self.bare_s += bare_chunk
        if not last and steps == self.chunk:
            self.chunks.append((agent_chunk, bare_chunk))
        self.bare_steps += steps
        self._streams = _streams()
        _set_streams(agent_streams)
        self._t0 = time.perf_counter()


def _distances(run_dir: Path) -> list[float]:
    """The start distances R (m) of the curriculum levels the run's episodes played, ascending (from its
    ``episodes.csv``, beside its model; empty where it keeps none or trains without a curriculum)."""
    import pandas as pd

    log = run_dir / "episodes.csv"
    frame = pd.read_csv(log) if log.exists() else pd.DataFrame()
    return sorted({round(float(r), 4) for r in frame.get("level_R", pd.Series(dtype=float)).dropna()})


def _streams() -> tuple:
    """The global random streams SB3 draws from: numpy's, torch's (CPU and CUDA) and Python's."""
    import random

    import torch

    cuda = torch.cuda.get_rng_state_all() if torch.cuda.is_available() else None
    return np.random.get_state(), torch.get_rng_state(), cuda, random.getstate()


def _set_streams(streams: tuple) -> None:
    import random

    import torch

    np.random.set_state(streams[0])
    torch.set_rng_state(streams[1])
    if streams[2] is not None:
        torch.cuda.set_rng_state_all(streams[2])
    random.setstate(streams[3])


def bench_train(task: str = "pole", encoder: str = "scene", steps: int = 2000, text_encoder: str | None = None,
                learning_starts: int = 200, hyper: dict | None = None, progress=print, agent: str = "dagger",
                protocol: int = 1, device: str = "cpu", cold_store: bool = False, chunk: int = 100,
                start_distance: float | None = None) -> dict:
    """Steps/s of the agent's training and of the bare SB3 SAC beside it, and the agent's time split (shares of wall time)."""

    import torch
    from stable_baselines3 import SAC

    from sgbench.agents.oracle import OracleAgent
    from sgbench.sim import layouts
    from sgbench.training import run as training_run
    from sgbench.training.checkpoints import read_sidecar
    from sgbench.training.cirl_sac import CirlSAC
    from sgbench.training.config import TrainSettings, check_device, resolve_hyper
    from sgbench.text import DEFAULT_TEXT_ENCODER

    if steps <= 0 or chunk <= 0:
        raise ValueError(f"need steps and chunk > 0, got {steps}, {chunk}")
    device = check_device(device)  # before anything is made
    curriculum_options = {}
    if start_distance is not None:
        from sgbench.training.config import load_baseline

        r_max = float(load_baseline(agent)["curriculum"]["r_max"])
        if not 0 < start_distance <= r_max:
            raise ValueError(f"--start-distance {start_distance:g}: the curriculum's first start distance must be "
                             f"in (0, {r_max:g}] m (its r_max in baselines/{agent}.toml)")
        curriculum_options["r_start"] = float(start_distance)
    torch.set_num_threads(1)
    out = tempfile.mkdtemp(prefix="sgbench-bench-train-")
    settings = TrainSettings(task=task, encoder=encoder, text_encoder=text_encoder or DEFAULT_TEXT_ENCODER,
                             budget=steps, out=out, hyper=dict(hyper or {}, learning_starts=learning_starts,
                                                               checkpoint_every=10 * steps), agent=agent,
                             protocol=protocol, device=device, curriculum_options=curriculum_options)
    hyper, _ = resolve_hyper(settings)
    totals: dict[str, float] = defaultdict(float)
    real = (SAC.train, CirlSAC._behaviour_cloning_step, training_run.make_env, OracleAgent.label)

    def agent_only(fn, bucket):  # the bare SAC's own updates are not the agent's
        def wrapper(self, *args, **kwargs):
            if not isinstance(self, CirlSAC):
                return fn(self, *args, **kwargs)
            return timed(fn, bucket, totals)(self, *args, **kwargs)
        return wrapper

    def timed_make_env(*args, **kwargs):
        env = real[2](*args, **kwargs)
        env.step = timed(env.step, "environment", totals)
        env.reset = timed(env.reset, "environment", totals)
        return env

    beside = _BareBeside(hyper, learning_starts, chunk, device)
    features = {}
    store = os.environ.get("SGBENCH_LAYOUT_STORE")
    load = [os.getloadavg()[0]]
    try:
        if cold_store:
            os.environ["SGBENCH_LAYOUT_STORE"] = os.path.join(out, "layouts")
            layouts.clear_memory_cache()
        SAC.train = agent_only(real[0], "sac_update")
        CirlSAC._behaviour_cloning_step = timed(real[1], "bc_update", totals)
        training_run.make_env = timed_make_env
        OracleAgent.label = timed(real[3], "expert_labels", totals)
        progress(f"{agent}: {steps} steps on {task} ({encoder} encoder, {settings.text_encoder} text, {device}), "
                 f"a bare SB3 SAC beside it every {chunk} steps")
        t0 = time.perf_counter()
        path = training_run.run_training(settings, progress=False, log=lambda m: None, callback=beside)
        wall = time.perf_counter() - t0
        model = CirlSAC.load(path, device="cpu")
        features["dim"] = int(model.policy.actor.features_extractor.features_dim)
        features["widths"] = list(model.actor.net_arch)  # the final actor's: the distilled head where there is one
        meta = read_sidecar(path)
        distill_s, distill_inputs = meta.get("distill_s"), meta.get("distill_inputs")
        distances = _distances(Path(path).parent)
    finally:
        SAC.train = real[0]
        CirlSAC._behaviour_cloning_step = real[1]
        training_run.make_env = real[2]
        OracleAgent.label = real[3]
        if cold_store:
            if store is None:
                os.environ.pop("SGBENCH_LAYOUT_STORE", None)
            else:
                os.environ["SGBENCH_LAYOUT_STORE"] = store
            layouts.clear_memory_cache()
        shutil.rmtree(out, ignore_errors=True)
    load.append(os.getloadavg()[0])
    learn_s, bare_s = beside.agent_s, beside.bare_s

    distill = None
    if distill_s is not None:  # the distillation after the budget, against a bare torch MLP fit of the same shape
        n, batch = int(hyper["distill_steps"]), int(hyper["distill_batch_size"])
        widths = features["widths"]
        inputs = int(distill_inputs or features["dim"])  # standardized / whitened: only the features (directions) that vary
        layers, d = [], inputs
        for w in widths:
            layers += [torch.nn.Linear(d, w), torch.nn.ReLU()]
            d = w
        mlp = torch.nn.Sequential(*layers, torch.nn.Linear(d, 4))  # the actor's head: mean and log-std (2 + 2)
        optimizer = torch.optim.Adam(mlp.parameters(), lr=float(hyper["distill_learning_rate"]))
        x, y = torch.randn(4096, inputs), torch.rand(4096, 2) * 2 - 1
        progress(f"bare MLP fit: {n} Adam steps, batch {batch}, {inputs} -> {widths} -> 4")
        t0 = time.perf_counter()
        for _ in range(n):
            pick = torch.randint(0, 4096, (batch,))
            loss = ((torch.tanh(mlp(x[pick])[:, :2]) - y[pick]) ** 2).sum(dim=1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
        bare_fit_s = time.perf_counter() - t0
        distill = dict(steps=n, seconds=float(distill_s), steps_per_s=n / float(distill_s),
                       bare_steps_per_s=n / bare_fit_s, ratio=bare_fit_s / float(distill_s))
    ours_steps_per_s = steps / learn_s
    bare_steps_per_s = beside.bare_steps / bare_s
    command = (f"sgbench bench train --agent {agent} --task {task} --protocol {protocol} --encoder {encoder} "
               f"--steps {steps}{' --device ' + device if device != 'cpu' else ''}{' --cold-store' if cold_store else ''}"
               f"{f' --start-distance {start_distance:g}' if start_distance is not None else ''}")
    return dict(task=task, protocol=protocol, encoder=encoder, steps=steps, features=features["dim"], wall_s=wall,
                device=device, cold_store=cold_store, start_distance=start_distance, distances=distances, chunk=chunk,
                command=command, load=load,
                steps_per_s=ours_steps_per_s, bare_steps_per_s=bare_steps_per_s,
                ratio=ours_steps_per_s / bare_steps_per_s, late_ratio=beside.late_ratio(), distill=distill,
                share={"environment": (totals["environment"] - totals["expert_labels"]) / learn_s,
                       "expert_labels": totals["expert_labels"] / learn_s,
                       **{k: totals[k] / learn_s for k in ("sac_update", "bc_update")},
                       "other": max(0.0, 1.0 - (totals["environment"] + totals["sac_update"]
                                                + totals["bc_update"]) / learn_s)})
