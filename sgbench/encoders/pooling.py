"""The paper's fixed encoders: ``none``, ``target`` and ``scene`` (no parameters).

Each is poolable (see :mod:`sgbench.encoders`): ``pool(nodes, mask, goal)`` gives one row per
graph that does not depend on the pose (the pooled node in the map frame, then a 1/0 column:
whether the graph has a node; ``none``: no column at all), and ``from_pooled(pooled, pose)``
finishes it (the centre into the encoder's frame); ``forward`` is the two in turn.
"""

from __future__ import annotations

import torch
from torch import nn

from sgbench.encoders import register_encoder
from sgbench.encoders.attention import robot_frame_geometry

FRAMES = ("robot", "map")


def row_in_frame(rows: torch.Tensor, pose: torch.Tensor, frame: str, present: torch.Tensor) -> torch.Tensor:
    """Pooled rows (B, 6 + D) with their centre (columns 3:6) in ``frame``.

    ``map`` leaves them as they are; ``robot`` gives (x forward, y left, z) relative to the
    robot at ``pose`` (B, 3: x, y, yaw), metres. A convex combination of centres commutes
    with this change of frame, so pooling in the map frame and converting the pooled row is
    the same as pooling converted nodes (and B rows are cheaper to convert than B x N).
    Rows with ``present`` (B, 1) = 0 (empty graphs) stay zero.
    """
    if frame == "map":
        return rows
    local = robot_frame_geometry(rows[:, None, :6], pose)[:, 0, 3:6] * present
    return torch.cat([rows[:, :3], local, rows[:, 6:]], dim=1)


def _check_frame(frame: str) -> str:
    if frame not in FRAMES:
        raise ValueError(f"frame must be one of {FRAMES}, got {frame!r}")
    return frame


def goal_similarity(nodes: torch.Tensor, mask: torch.Tensor, goal: torch.Tensor) -> torch.Tensor:
    """Cosine similarity (B, N) of each node's text embedding (columns 6:) to the goal's."""
    emb = nn.functional.normalize(nodes[..., 6:], dim=-1)
    return torch.einsum("bnd,bd->bn", emb, nn.functional.normalize(goal, dim=-1)) * mask


@register_encoder("none")
class NoGraph(nn.Module):
    """No graph: the paper's baseline (an empty feature vector)."""

    def __init__(self, text_dim: int):
        super().__init__()
        self.output_dim = 0

    def forward(self, nodes, mask, goal, pose):
        return nodes.new_zeros((nodes.shape[0], 0))

    def pool(self, nodes, mask, goal):
        return nodes.new_zeros((nodes.shape[0], 0))

    def from_pooled(self, pooled, pose):
        return pooled


@register_encoder("target")
class TargetNode(nn.Module):
    """SGN-CIRL (target): the row (extent, centre, embedding) of the node most similar to the goal text.

    :param frame: ``robot`` (default): the centre relative to the robot, in its frame (x
        forward, y left, metres), computed from the pose; ``map``: the centre in the map
        frame, as in the paper, whose observation had no pose. The pooling is the paper's
        either way; see ``baselines/dagger.toml`` for why the default is ``robot``
        (``sac-cirl`` trains with ``map``: ``[hyper] graph_frame``).
    """

    def __init__(self, text_dim: int, frame: str = "robot"):
        super().__init__()
        self.output_dim = 6 + text_dim
        self.frame = _check_frame(frame)

    def forward(self, nodes, mask, goal, pose):
        return self.from_pooled(self.pool(nodes, mask, goal), pose)

    def pool(self, nodes, mask, goal):
        sim = goal_similarity(nodes, mask, goal).masked_fill(mask <= 0, float("-inf"))
        best = sim.argmax(dim=1)
        has_nodes = (mask.sum(dim=1, keepdim=True) > 0).to(nodes.dtype)
        return torch.cat([nodes[torch.arange(nodes.shape[0]), best] * has_nodes, has_nodes], dim=1)

    def from_pooled(self, pooled, pose):
        return row_in_frame(pooled[:, :-1], pose, self.frame, pooled[:, -1:])


@register_encoder("scene")
class ScenePooling(nn.Module):
    """SGN-CIRL (scene): all nodes pooled into one row, weighted by cosine similarity to the goal text.

    Weights are the similarities clipped at 0 and normalised by their sum (uniform where
    every similarity is <= 0); an empty graph pools to zeros.

    :param frame: ``robot`` (default) or ``map``: the frame of the node centres that are
        pooled (see :class:`TargetNode`).
    """

    def __init__(self, text_dim: int, frame: str = "robot"):
        super().__init__()
        self.output_dim = 6 + text_dim
        self.frame = _check_frame(frame)

    def forward(self, nodes, mask, goal, pose):
        return self.from_pooled(self.pool(nodes, mask, goal), pose)

    def pool(self, nodes, mask, goal):
        w = goal_similarity(nodes, mask, goal).clamp(min=0.0) * mask
        total = w.sum(dim=1, keepdim=True)
        uniform = mask / mask.sum(dim=1, keepdim=True).clamp(min=1.0)
        w = torch.where(total > 1e-8, w / total.clamp(min=1e-8), uniform)
        has_nodes = (mask.sum(dim=1, keepdim=True) > 0).to(nodes.dtype)
        return torch.cat([torch.einsum("bn,bnf->bf", w, nodes), has_nodes], dim=1)

    def from_pooled(self, pooled, pose):
        return row_in_frame(pooled[:, :-1], pose, self.frame, pooled[:, -1:])
