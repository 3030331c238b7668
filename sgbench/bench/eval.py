"""``sgbench bench eval``: episodes/s of the protocol and where the time goes.

Plays the first K episodes of a task's set in one process, timing each part of the loop
by wrapping the callables that do it: simulation (``SceneGraphNavEnv.advance``: physics
and collision checks), rendering (the camera, rgb track), graph building and padding
(``SceneGraphObservation._attach``, once per episode), the policy (``agent.act``,
including a graph encoder that runs inside it), planning (the grid planner's shortest
path for SPL), resets (which include the graph once per episode) and the rest
(observation assembly, bookkeeping).
"""

from __future__ import annotations

import time
from collections import defaultdict
from dataclasses import replace

from sgbench.bench import timed
from sgbench.evaluate import EpisodeRunner, EvalConfig, check_config
from sgbench.protocol import load_episode_set


def bench_eval(config: EvalConfig, episodes: int = 20) -> dict:
    import torch

    check_config(config)
    torch.set_num_threads(1)  # as in evaluate's workers (one core each): more threads contend on a loaded host
    episode_set = load_episode_set(config.task, protocol=config.protocol_version, split=config.eval_split)
    runner = EpisodeRunner(replace(config, workers=1), config.seeds[0], config.checkpoint)
    totals: dict[str, float] = defaultdict(float)
    sim = runner.env.unwrapped.sim
    sim.advance = timed(sim.advance, "simulation", totals)
    sim.camera_images = timed(sim.camera_images, "rendering", totals)
    if hasattr(runner.env, "_attach"):
        runner.env._attach = timed(runner.env._attach, "graph", totals)
    runner.agent.act = timed(runner.agent.act, "policy", totals)
    runner.shortest_path = timed(runner.shortest_path, "planning", totals)
    runner.env.reset = timed(runner.env.reset, "reset", totals)
    steps = 0
    t0 = time.perf_counter()
    try:
        for episode in episode_set.episodes[:episodes]:
            steps += runner.run(episode).steps
    finally:
        wall = time.perf_counter() - t0
        runner.close()
    parts = {k: totals.get(k, 0.0) for k in ("simulation", "rendering", "graph", "policy", "planning", "reset")}
    parts["reset"] = max(0.0, parts["reset"] - parts["graph"])  # the graph is built inside the wrapper's reset
    parts["other"] = max(0.0, wall - sum(parts.values()))
    return dict(task=config.task, protocol=config.protocol_version, split=config.eval_split, agent=config.agent,
                track=config.track, episodes=episodes, steps=steps,
                wall_s=wall, episodes_per_s=episodes / wall, steps_per_s=steps / wall,
                share={k: v / wall for k, v in parts.items()})
