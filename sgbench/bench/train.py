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
``hyper`` overrides ``[hyper]`` values as ``sgbench train --hyper`` does. Steps/s counts the
time inside SB3's ``learn`` (not the start-up). In the same run, the bare baseline is stable-baselines3's own SAC with the same
network, batch, update ratio and feature size on an environment that costs nothing
(a flat ``Box`` observation): the ratio says what the scene-graph observation, the pooled
replay buffer, the encoder and the demonstrations cost on top of SB3 itself.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from collections import defaultdict

import gymnasium as gym
import numpy as np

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


def bench_train(task: str = "pole", encoder: str = "scene", steps: int = 2000, text_encoder: str | None = None,
                learning_starts: int = 200, hyper: dict | None = None, progress=print, agent: str = "dagger",
                protocol: int = 1) -> dict:
    """Steps/s of the agent's training and of the bare SB3 SAC, and the agent's time split (shares of wall time)."""
    import torch
    from stable_baselines3 import SAC

    from sgbench.agents.oracle import OracleAgent
    from sgbench.training import run as training_run
    from sgbench.training.checkpoints import read_sidecar
    from sgbench.training.cirl_sac import CirlSAC
    from sgbench.training.config import TrainSettings, resolve_hyper
    from sgbench.text import DEFAULT_TEXT_ENCODER

    torch.set_num_threads(1)
    out = tempfile.mkdtemp(prefix="sgbench-bench-train-")
    settings = TrainSettings(task=task, encoder=encoder, text_encoder=text_encoder or DEFAULT_TEXT_ENCODER,
                             budget=steps, out=out, hyper=dict(hyper or {}, learning_starts=learning_starts,
                                                               checkpoint_every=10 * steps), agent=agent,
                             protocol=protocol)
    hyper, _ = resolve_hyper(settings)
    totals: dict[str, float] = defaultdict(float)
    real = (CirlSAC.train, CirlSAC._behaviour_cloning_step, training_run.make_env, OracleAgent.label)
    sac_train = SAC.train

    def timed_make_env(*args, **kwargs):
        env = real[2](*args, **kwargs)
        env.step = timed(env.step, "environment", totals)
        env.reset = timed(env.reset, "environment", totals)
        return env

    features = {}
    try:
        SAC.train = timed(sac_train, "sac_update", totals)
        CirlSAC._behaviour_cloning_step = timed(real[1], "bc_update", totals)
        training_run.make_env = timed_make_env
        OracleAgent.label = timed(real[3], "expert_labels", totals)
        progress(f"{agent}: {steps} steps on {task} ({encoder} encoder, {settings.text_encoder} text)")
        t0 = time.perf_counter()
        path = training_run.run_training(settings, progress=False, log=lambda m: None)
        wall = time.perf_counter() - t0
        model = CirlSAC.load(path, device="cpu")
        features["dim"] = int(model.policy.actor.features_extractor.features_dim)
        features["widths"] = list(model.actor.net_arch)  # the final actor's: the distilled head where there is one
        meta = read_sidecar(path)
        learn_s = steps / float(meta["steps_per_s"])  # the time inside SB3's learn()
        distill_s, distill_inputs = meta.get("distill_s"), meta.get("distill_inputs")
    finally:
        SAC.train = sac_train
        CirlSAC._behaviour_cloning_step = real[1]
        training_run.make_env = real[2]
        OracleAgent.label = real[3]
        shutil.rmtree(out, ignore_errors=True)

    progress(f"bare SB3 SAC: {steps} steps, {features['dim']} flat features, free environment")
    bare = SAC("MlpPolicy", _FreeEnv(features["dim"]), learning_rate=float(hyper["learning_rate"]),
               batch_size=int(hyper["batch_size"]), learning_starts=learning_starts,
               train_freq=int(hyper["train_freq"]), gradient_steps=int(hyper["gradient_steps"]),
               policy_kwargs=dict(net_arch=list(hyper["net_arch"])), seed=0, device="cpu", verbose=0)
    t0 = time.perf_counter()
    bare.learn(steps)
    bare_s = time.perf_counter() - t0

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
    bare_steps_per_s = steps / bare_s
    return dict(task=task, protocol=protocol, encoder=encoder, steps=steps, features=features["dim"], wall_s=wall,
                steps_per_s=ours_steps_per_s, bare_steps_per_s=bare_steps_per_s,
                ratio=ours_steps_per_s / bare_steps_per_s, distill=distill,
                share={"environment": (totals["environment"] - totals["expert_labels"]) / learn_s,
                       "expert_labels": totals["expert_labels"] / learn_s,
                       **{k: totals[k] / learn_s for k in ("sac_update", "bc_update")},
                       "other": max(0.0, 1.0 - (totals["environment"] + totals["sac_update"]
                                                + totals["bc_update"]) / learn_s)})
