"""Graph encoders: a scene graph, the goal text and the robot pose to a fixed-size vector.

Registered in :data:`ENCODERS` (entry-point group ``sgbench.encoders``). Every encoder is
a ``torch.nn.Module`` built as ``Encoder(text_dim=D, **options)`` with

- ``output_dim: int`` -- the size of its output (0 for ``none``);
- ``forward(nodes, mask, goal, pose) -> (B, output_dim)`` float32, where
  ``nodes`` is (B, N, 6 + D) in the paper's layout (extent, centre, text embedding; map
  frame, metres), ``mask`` (B, N) is 1 for real nodes and 0 for padding, ``goal`` (B, D)
  is the command's text embedding and ``pose`` (B, 3) the robot's (x, y, yaw).

A parameter-free encoder may also be *poolable*: ``pool(nodes, mask, goal) -> (B, P)``, rows
that do not depend on the pose, and ``from_pooled(pooled, pose) -> (B, output_dim)``, with
``forward`` = ``from_pooled(pool(nodes, mask, goal), pose)``. Training then pools each distinct
graph once, where the replay buffer stores it, instead of every graph of every update batch
(:func:`poolable`).

Encoders see the graph, the pose and the goal text, never the simulator's state. The
fixed ones (``target``, ``scene``) have no parameters; learnable ones train end-to-end
inside the policy through :class:`sgbench.encoders.extractor.SceneGraphExtractor`, a
stable-baselines3 ``BaseFeaturesExtractor``. :func:`validate_encoder` checks any encoder
on a dummy batch before training time is spent.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

from sgbench.registry import PluginError, Registry

if TYPE_CHECKING:
    import torch

ENCODERS: Registry = Registry("graph encoder", group="sgbench.encoders")


def register_encoder(name: str, **kwargs):
    return ENCODERS.register(name, **kwargs)


def make_encoder(name: str, text_dim: int, **options) -> torch.nn.Module:
    """Build and validate the encoder registered as ``name`` (or ``module:attr``)."""
    cls = ENCODERS.get(name)
    try:
        encoder = cls(text_dim=text_dim, **options)
    except TypeError as exc:
        raise ValueError(f"graph encoder {name!r}: bad options {options}: {exc}") from None
    return validate_encoder(encoder, name, text_dim)


def poolable(encoder) -> bool:
    """Whether ``encoder`` has no parameters and both ``pool`` and ``from_pooled`` (see above)."""
    return (not any(True for _ in encoder.parameters()) and callable(getattr(encoder, "pool", None))
            and callable(getattr(encoder, "from_pooled", None)))


def validate_encoder(encoder, name: str, text_dim: int, batch: int = 3, num_nodes: int = 5) -> torch.nn.Module:
    """Run ``encoder`` on a dummy batch (one graph empty) and check what comes back.

    :raises PluginError: naming the encoder, what was expected and what came back.
    """
    import torch

    where = f"graph encoder {name!r}"
    if not isinstance(encoder, torch.nn.Module):
        raise PluginError(f"{where}: must be a torch.nn.Module, got {type(encoder).__name__}")
    if not callable(getattr(encoder, "forward", None)):
        raise PluginError(f"{where}: has no forward(nodes, mask, goal, pose) method")
    out_dim = getattr(encoder, "output_dim", None)
    if not isinstance(out_dim, int) or out_dim < 0:
        raise PluginError(f"{where}: needs an int attribute output_dim >= 0, got {out_dim!r}")
    gen = torch.Generator().manual_seed(0)
    nodes = torch.randn(batch, num_nodes, 6 + text_dim, generator=gen)
    mask = torch.ones(batch, num_nodes)
    mask[0] = 0.0  # an empty graph
    mask[1, 3:] = 0.0  # padding
    goal = torch.nn.functional.normalize(torch.randn(batch, text_dim, generator=gen), dim=-1)
    pose = torch.randn(batch, 3, generator=gen)
    try:
        out = encoder(nodes, mask, goal, pose)
    except Exception as exc:
        raise PluginError(f"{where}: forward(nodes {tuple(nodes.shape)}, mask {tuple(mask.shape)}, goal "
                          f"{tuple(goal.shape)}, pose {tuple(pose.shape)}) raised {type(exc).__name__}: {exc}") from exc
    if not isinstance(out, torch.Tensor):
        raise PluginError(f"{where}: forward must return a torch.Tensor, got {type(out).__name__}")
    if tuple(out.shape) != (batch, out_dim):
        raise PluginError(f"{where}: expected output shape {(batch, out_dim)} (batch, output_dim), got {tuple(out.shape)}")
    if out.dtype != torch.float32:
        raise PluginError(f"{where}: expected float32 output, got {out.dtype}")
    if not torch.isfinite(out).all():
        raise PluginError(f"{where}: output has NaN/inf values (an empty graph is in the dummy batch)")
    return encoder


# The built-ins, listed without importing torch; imported when first asked for (their decorators
# register the classes; tests/test_registry.py checks the descriptions).
for _name, _target, _text in (
    ("attention", "sgbench.encoders.attention:GoalAttention",
     "Learnable: multi-head attention from the goal text over nodes with positions relative to the robot."),
    ("none", "sgbench.encoders.pooling:NoGraph", "No graph: the paper's baseline (an empty feature vector)."),
    ("scene", "sgbench.encoders.pooling:ScenePooling",
     "SGN-CIRL (scene): all nodes pooled into one row, weighted by cosine similarity to the goal text."),
    ("target", "sgbench.encoders.pooling:TargetNode",
     "SGN-CIRL (target): the row (extent, centre, embedding) of the node most similar to the goal text."),
):
    ENCODERS.register_lazy(_name, _target, _text)
