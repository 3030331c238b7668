"""Where a graph encoder plugs into a stable-baselines3 policy."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sgbench.encoders import make_encoder

STATE_KEYS = ("velocity", "pose", "command")


class SceneGraphExtractor(BaseFeaturesExtractor):
    """Features = [velocity (2), pose (3), command embedding (D), graph encoder output].

    The graph encoder (``encoder``, a registered name or ``module:attr``) runs inside the
    policy, so a learnable one trains end-to-end with the actor and critic losses.
    Observations come from :class:`sgbench.wrappers.SceneGraphObservation`.

    :param observation_space: a Dict space with ``velocity``, ``pose``, ``command``,
        ``graph`` and ``graph_mask``.
    :param encoder: graph encoder name.
    :param encoder_options: its options.
    """

    def __init__(self, observation_space: gym.spaces.Dict, encoder: str = "scene", encoder_options: dict | None = None):
        missing = [k for k in (*STATE_KEYS, "graph", "graph_mask") if k not in observation_space.spaces]
        if missing:
            raise ValueError(f"SceneGraphExtractor needs observation keys {missing}; wrap the env in "
                             f"sgbench.wrappers.SceneGraphObservation")
        text_dim = observation_space["command"].shape[0]
        node_dim = observation_space["graph"].shape[1]
        if node_dim != 6 + text_dim:
            raise ValueError(f"graph rows have {node_dim} columns but the command embedding has {text_dim}: "
                             f"expected 6 + {text_dim}; the graph and the command must use one text encoder")
        graph_encoder = make_encoder(encoder, text_dim, **(encoder_options or {}))
        state_dim = sum(observation_space[k].shape[0] for k in STATE_KEYS)
        super().__init__(observation_space, features_dim=state_dim + graph_encoder.output_dim)
        self.encoder_name = encoder
        self.graph_encoder = graph_encoder

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        graph = self.graph_encoder(observations["graph"], observations["graph_mask"], observations["command"],
                                   observations["pose"])
        return torch.cat([observations[k] for k in STATE_KEYS] + [graph], dim=1)
