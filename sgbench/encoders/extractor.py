"""Where a graph encoder plugs into a stable-baselines3 policy."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sgbench.encoders import make_encoder

STATE_KEYS = ("velocity", "pose", "command")


_SHARED_MEMO: dict[tuple, list] = {}
"""The recent outputs of each parameter-free encoder, shared by its extractors (see ``__init__``)."""


def _encoder_identity(graph_encoder: torch.nn.Module, name: str, options: dict | None) -> tuple:
    """What makes two parameter-free encoders the same function: class, name, options, buffers."""
    import hashlib
    import json

    digest = hashlib.sha256()
    for key, tensor in sorted(graph_encoder.state_dict().items()):
        digest.update(key.encode())
        digest.update(tensor.detach().cpu().contiguous().numpy().tobytes())
    return (type(graph_encoder).__module__, type(graph_encoder).__qualname__, str(name),
            json.dumps(options or {}, sort_keys=True, default=str), digest.hexdigest())


class SceneGraphExtractor(BaseFeaturesExtractor):
    """Features = [velocity (2), pose (x, y, cos yaw, sin yaw: 4), command embedding (D), graph encoder output].

    The yaw enters as its cosine and sine, which are continuous where the angle wraps at
    +-pi (a raw yaw jumps by 2 pi there, between two nearly equal headings).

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
        state_dim = sum(observation_space[k].shape[0] for k in STATE_KEYS) + 1  # yaw -> (cos, sin)
        super().__init__(observation_space, features_dim=state_dim + graph_encoder.output_dim)
        self.encoder_name = encoder
        self.graph_encoder = graph_encoder
        # A parameter-free encoder (none, target, scene) gives the same output for the same input
        # tensors; SB3's SAC update feeds one batch to the actor's, the critic's and the target
        # critic's extractors (obs three times, next obs twice, the Q-filter once more), so the
        # last two results are kept, keyed by the identity of the input tensors (held, so their
        # memory cannot be reused) and shared by every extractor of the same encoder: the same
        # class, name, options and buffers compute the same function.
        self._static = not any(True for _ in graph_encoder.parameters())
        self._memo: list[tuple[tuple, tuple, torch.Tensor]] = (
            _SHARED_MEMO.setdefault(_encoder_identity(graph_encoder, encoder, encoder_options), [])
            if self._static else [])

    def _encode(self, observations: dict[str, torch.Tensor]) -> tuple[torch.Tensor, bool]:
        """The graph encoder's output, and whether it was computed now (not recalled)."""
        inputs = (observations["graph"], observations["graph_mask"], observations["command"], observations["pose"])
        if not self._static or torch.is_grad_enabled() and any(t.requires_grad for t in inputs):
            return self.graph_encoder(*inputs), True
        versions = tuple(t._version for t in inputs)  # in-place changes bump a tensor's version
        for key, seen, value in self._memo:
            if seen == versions and all(a is b for a, b in zip(key, inputs)):
                return value, False
        value = self.graph_encoder(*inputs)
        self._memo[:] = [(inputs, versions, value)] + self._memo[:1]  # in place: the list is shared
        return value, True

    def _checked(self, value: torch.Tensor, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        """The encoder's output on real graphs, checked as on the dummy batch (cheaply: one
        reduction per batch); a :class:`PluginError` naming the encoder otherwise."""
        from sgbench.registry import PluginError

        batch = observations["graph"].shape[0]
        where = f"graph encoder {self.encoder_name!r}"
        if not isinstance(value, torch.Tensor) or tuple(value.shape) != (batch, self.graph_encoder.output_dim):
            got = tuple(value.shape) if isinstance(value, torch.Tensor) else type(value).__name__
            raise PluginError(f"{where}: returned {got} on a real graph batch, expected "
                              f"{(batch, self.graph_encoder.output_dim)} (batch, output_dim)")
        if not bool(torch.isfinite(value).all()):
            nodes = int(observations["graph_mask"].sum(dim=1).max()) if batch else 0
            raise PluginError(f"{where}: output has NaN/inf values on a real graph ({nodes} nodes, padded to "
                              f"{observations['graph'].shape[1]}); the dummy-batch check passed, so it fails only "
                              f"on real inputs: fix its forward()")
        return value

    def forward(self, observations: dict[str, torch.Tensor]) -> torch.Tensor:
        graph, fresh = self._encode(observations)
        if fresh:  # a recalled output was checked when it was computed
            graph = self._checked(graph, observations)
        pose = observations["pose"]
        pose = torch.cat([pose[:, :2], torch.cos(pose[:, 2:3]), torch.sin(pose[:, 2:3])], dim=1)
        return torch.cat([observations["velocity"], pose, observations["command"], graph], dim=1)
