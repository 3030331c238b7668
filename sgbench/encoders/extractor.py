"""Where a graph encoder plugs into a stable-baselines3 policy."""

from __future__ import annotations

import gymnasium as gym
import torch
from stable_baselines3.common.torch_layers import BaseFeaturesExtractor

from sgbench.encoders import make_encoder, poolable

STATE_KEYS = ("velocity", "pose", "command")


_SHARED_MEMO: dict[tuple, list] = {}
"""The recent features of each parameter-free encoder's extractors, shared by them (see ``__init__``)."""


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

    A parameter-free encoder with ``pool`` and ``from_pooled`` (:func:`sgbench.encoders.poolable`:
    ``none``, ``target``, ``scene``) pools each graph once, where the replay buffer stores it
    (:meth:`pool_rows`), and a batch may then carry those rows instead of the padded graphs:
    ``graph`` (B, P) pooled rows and no ``graph_mask`` key; :meth:`forward` finishes them with the
    batch's pose (:class:`sgbench.training.replay.SceneGraphReplayBuffer` serves its samples so).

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
        # With a parameter-free encoder (none, target, scene) the features are the same for the same
        # input tensors; SB3's SAC update feeds one batch to the actor's, the critic's and the target
        # critic's extractors (obs three times, next obs twice, the Q-filter once more), so the
        # last two results are kept, keyed by the identity of the input tensors (held, so their
        # memory cannot be reused) and shared by every extractor of the same encoder: the same
        # class, name, options and buffers compute the same function.
        self._static = not any(True for _ in graph_encoder.parameters())
        self._memo: list[tuple[tuple, tuple, torch.Tensor]] = (
            _SHARED_MEMO.setdefault(_encoder_identity(graph_encoder, encoder, encoder_options), [])
            if self._static else [])
        self.poolable = poolable(graph_encoder)

    @torch.no_grad()
    def pool_rows(self, graph, mask, command):
        """The encoder's pose-free rows (G, P) of graphs ``graph`` (G, N, 6 + D), ``mask`` (G, N) and
        ``command`` (G, D) (numpy arrays or CPU tensors; computed on the CPU), as float32 numpy: what :meth:`forward` finishes
        when a batch carries them. Checked finite (a :class:`PluginError` otherwise)."""
        import numpy as np

        from sgbench.registry import PluginError

        rows = self.graph_encoder.pool(*(torch.as_tensor(np.asarray(x), dtype=torch.float32)
                                         for x in (graph, mask, command)))
        if not bool(torch.isfinite(rows).all()):
            raise PluginError(f"graph encoder {self.encoder_name!r}: pool() gave NaN/inf values on a real graph "
                              f"({int(np.asarray(mask).sum())} nodes): fix its pool()")
        return rows.cpu().numpy().astype(np.float32, copy=False)

    def _recalled(self, inputs: tuple) -> torch.Tensor | None:
        for key, seen, value in self._memo:
            if len(key) == len(inputs) and all(a is b for a, b in zip(key, inputs)) \
                    and seen == tuple(t._version for t in inputs):  # in-place changes bump a tensor's version
                return value
        return None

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
        keys = ("velocity", "pose", "command", "graph") + (("graph_mask",) if "graph_mask" in observations else ())
        inputs = tuple(observations[k] for k in keys)
        memo = self._static and not (torch.is_grad_enabled() and any(t.requires_grad for t in inputs))
        if memo and (features := self._recalled(inputs)) is not None:
            return features
        pose = observations["pose"]
        if "graph_mask" not in observations:  # pooled rows (checked when they were pooled)
            if not self.poolable:
                raise ValueError(f"graph encoder {self.encoder_name!r} cannot take pooled rows: it needs the "
                                 f"padded graph and its graph_mask")
            graph = self.graph_encoder.from_pooled(observations["graph"], pose)
        else:
            graph = self._checked(self.graph_encoder(observations["graph"], observations["graph_mask"],
                                                     observations["command"], pose), observations)
        pose = torch.cat([pose[:, :2], torch.cos(pose[:, 2:3]), torch.sin(pose[:, 2:3])], dim=1)
        features = torch.cat([observations["velocity"], pose, observations["command"], graph], dim=1)
        if memo:
            self._memo[:] = [(inputs, tuple(t._version for t in inputs), features)] + self._memo[:1]  # shared list
        return features
