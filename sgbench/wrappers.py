"""Gymnasium wrappers that add scene graphs to a task's observation."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sgbench.builders import DEFAULT_CACHE, GraphCache, SceneView, build_graph, make_builder
from sgbench.graph import SceneGraph


class SceneGraphObservation(gym.Wrapper, gym.utils.RecordConstructorArgs):
    """Adds the episode's scene graph to each observation, padded to ``max_nodes``.

    New keys: ``graph`` (max_nodes, 6 + D) float32 in the paper's layout (extent, centre,
    text embedding; map frame, metres) and ``graph_mask`` (max_nodes,) float32, 1 for real
    nodes. The graph is built once per scene configuration and builder settings (and per
    episode seed for stochastic builders), cached, and stays fixed during the episode.
    Graphs with more than ``max_nodes`` nodes keep the most confident ones.

    :param env: a :class:`sgbench.sim.gym_env.NavigationGymEnv` (possibly wrapped).
    :param builder: registered builder name (``sgbench list builders``) or ``module:attr``.
    :param builder_options: the builder's options.
    :param max_nodes: rows of ``graph``.
    :param cache: where built graphs are kept (not part of ``env.spec``: a re-made
        environment uses the default cache).

    The same observation is an option of the registered ids:
    ``gym.make("sgbench/TwoWall-Paper-v0", builder="noisy", builder_options=..., max_nodes=...)``
    (:func:`sgbench.sim.entry_points.navigation_env`), and ``env.spec`` re-makes it. Added
    by hand, the wrapper records its arguments too, so ``gym.make(env.spec)`` re-makes that
    stack as well.
    """

    def __init__(self, env: gym.Env, builder: str = "ground-truth", builder_options: dict | None = None,
                 max_nodes: int = 32, cache: GraphCache | None = DEFAULT_CACHE):
        if isinstance(max_nodes, bool) or not isinstance(max_nodes, (int, np.integer)) or max_nodes < 1:
            raise ValueError(f"max_nodes must be a positive integer; got {max_nodes!r}")
        if builder_options is not None and not isinstance(builder_options, dict):
            raise ValueError(f"builder_options must be a dict of the builder's options; got {builder_options!r}")
        gym.utils.RecordConstructorArgs.__init__(self, builder=builder, builder_options=builder_options,
                                                 max_nodes=int(max_nodes))
        super().__init__(env)
        self._in_spec_kwargs = False  # True when the registered id's kwargs made it (see `spec`)
        base = env.unwrapped
        self.builder_name = builder
        self.builder = make_builder(builder, **(builder_options or {}))
        self.text_encoder = base.text_encoder
        self.text_encoder_name = base.text_encoder_name
        self.max_nodes = int(max_nodes)
        self.cache = cache
        dim = 6 + self.text_encoder.dim
        self.observation_space = spaces.Dict({
            **env.observation_space.spaces,
            "graph": spaces.Box(-np.inf, np.inf, (self.max_nodes, dim), dtype=np.float32),
            "graph_mask": spaces.Box(0.0, 1.0, (self.max_nodes,), dtype=np.float32),
        })
        self.graph: SceneGraph | None = None
        self.view = self.graph_key = self.observed_graph = None  # set on reset (see _attach)
        self._graph_obs: dict[str, np.ndarray] = {}

    @property
    def spec(self):
        """As any wrapper's, except when the id's own ``builder=...`` option made this one:
        then the option is already in the spec's kwargs and re-making adds no second wrapper."""
        if self._in_spec_kwargs:
            return self.env.spec
        return super().spec

    def _view(self, info: dict) -> SceneView:
        return SceneView(self.env.unwrapped.scene_spec, info["target_index"], info["chair_config"])

    def _attach(self, info: dict) -> None:
        view = self._view(info)
        graph = build_graph(view, self.builder, self.text_encoder, self.text_encoder_name,
                            seed=info["episode_seed"], cache=self.cache)
        self.graph = graph
        self.view = view
        """The episode's scene configuration (what ``graph`` was built from)."""
        self.graph_key = GraphCache.key(view, self.builder, self.text_encoder_name, info["episode_seed"])
        """Names the content of ``graph`` (the cache's key)."""
        self.observed_graph = graph
        """The nodes in the observation: ``graph``, or its ``max_nodes`` most confident nodes (no edges)."""
        tensor = graph.to_tensor(self.text_encoder.dim)
        if len(tensor) > self.max_nodes:
            keep = np.sort(np.argsort([-n.confidence for n in graph.nodes], kind="stable")[: self.max_nodes])
            tensor = tensor[keep]
            self.observed_graph = SceneGraph([graph.nodes[i] for i in keep], builder=graph.builder,
                                             text_encoder=graph.text_encoder)
            self.graph_key += f"/first {self.max_nodes}"
        padded = np.zeros((self.max_nodes, tensor.shape[1]), dtype=np.float32)
        padded[: len(tensor)] = tensor
        mask = np.zeros(self.max_nodes, dtype=np.float32)
        mask[: len(tensor)] = 1.0
        self._graph_obs = {"graph": padded, "graph_mask": mask}

    def _extend(self, obs: dict) -> dict:
        return {**obs, "graph": self._graph_obs["graph"].copy(), "graph_mask": self._graph_obs["graph_mask"].copy()}

    def reset(self, **kwargs):
        obs, info = self.env.reset(**kwargs)
        self._attach(info)
        return self._extend(obs), info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        return self._extend(obs), reward, terminated, truncated, info

    def get_state_dict(self) -> dict:
        """The episode's state (:meth:`sgbench.sim.gym_env.NavigationGymEnv.get_state_dict`)."""
        return self.env.unwrapped.get_state_dict()

    def set_state_dict(self, state: dict) -> None:
        """Restore a state of :meth:`get_state_dict`, the graph with it: the restored episode's
        (its scene configuration and episode seed), as its reset built it."""
        base = self.env.unwrapped
        base.set_state_dict(state)
        self._attach(base._info(base.sim.outcome()))
