"""Playing episodes: one run's agent in its environment, one :class:`~sgbench.records.EpisodeRecord`
per episode of the protocol (``sgbench evaluate``'s workers, its videos and ``sgbench bench eval``)."""

from __future__ import annotations

import time
from typing import Callable

import numpy as np

from sgbench.protocol import Episode, spl
from sgbench.records import EpisodeRecord


class EpisodeRunner:
    """Plays episodes for one run inside one process (or Ray task)."""

    def __init__(self, config, seed: int, checkpoint: str | None):
        """:param config: the run's :class:`sgbench.evaluate.EvalConfig`."""
        from sgbench.agents import AGENTS
        from sgbench.planning.grid import planner_for
        from sgbench.sim.gym_env import NavigationGymEnv
        from sgbench.wrappers import SceneGraphObservation

        cls = AGENTS.get(config.agent)
        env = NavigationGymEnv(task=config.task, track=config.track, text_encoder=config.text_encoder,
                               protocol=config.protocol, split=config.eval_split or "train")
        self.graph_env = None
        """The :class:`SceneGraphObservation` of a graph agent: its graph's quality goes into each record."""
        if getattr(cls, "uses_graph", False):
            env = self.graph_env = SceneGraphObservation(env, builder=config.builder,
                                                         builder_options=config.builder_options)
        self.env = env
        kwargs = dict(config.agent_options, seed=seed)
        if checkpoint is not None:
            kwargs["checkpoint"] = checkpoint
        if getattr(cls, "uses_graph", False):
            kwargs.update(encoder=config.encoder, encoder_options=config.encoder_options)
        self.agent = cls(env, **kwargs)
        self._planner_for = planner_for

    def shortest_path(self, episode: Episode) -> float:
        """SPL's shortest path (m): the grid planner's, from the start to the success region (radius 1.1 m),
        in the scene of the episode (reset first: a v2 episode's layout)."""
        planner = self._planner_for(self.env.unwrapped.scene_spec, episode.chair_config, goal_margin=0.0)
        return float(planner.shortest_length(np.asarray(episode.start_pose[:2]), episode.target_index))

    def run(self, episode: Episode, on_step: Callable | None = None) -> EpisodeRecord:
        t0 = time.perf_counter()
        obs, info = self.env.reset(seed=episode.seed, options=episode.reset_options)
        quality = {}
        if self.graph_env is not None:  # the graph this episode's agent sees, scored once per distinct graph
            from sgbench.quality import episode_graph_quality

            g = self.graph_env
            quality = episode_graph_quality(g.observed_graph, g.view, g.graph_key)
        self.agent.reset(obs, info)
        shortest = self.shortest_path(episode)
        last = np.asarray(obs["pose"][:2], dtype=np.float64)
        length, steps = 0.0, 0
        if on_step:
            on_step(self.env, obs, info)
        while True:
            obs, _, terminated, truncated, info = self.env.step(self.agent.act(obs, info))
            steps += 1
            here = np.asarray(obs["pose"][:2], dtype=np.float64)
            length += float(np.linalg.norm(here - last))
            last = here
            if on_step:
                on_step(self.env, obs, info)
            if terminated or truncated:
                break
        return EpisodeRecord(
            episode_id=episode.id, target_index=episode.target_index, chair_config=episode.chair_config,
            start_distance=episode.distance, heading_error=episode.heading_error, success=bool(info["success"]),
            collision=bool(info["collision"]), time_out=bool(info["time_out"]),
            spl=spl(bool(info["success"]), shortest, length), shortest_path=shortest, path_length=length,
            final_distance_error=float(info["distance_error"]), final_angle_error=float(info["angle_error"]),
            steps=steps, wall_time=time.perf_counter() - t0, layout=episode.layout, **quality)

    def close(self) -> None:
        self.env.close()
