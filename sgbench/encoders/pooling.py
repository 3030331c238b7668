"""The paper's fixed encoders: ``none``, ``target`` and ``scene`` (no parameters)."""

from __future__ import annotations

import torch
from torch import nn

from sgbench.encoders import register_encoder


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


@register_encoder("target")
class TargetNode(nn.Module):
    """SGN-CIRL (target): the row (extent, centre, embedding) of the node most similar to the goal text."""

    def __init__(self, text_dim: int):
        super().__init__()
        self.output_dim = 6 + text_dim

    def forward(self, nodes, mask, goal, pose):
        sim = goal_similarity(nodes, mask, goal).masked_fill(mask <= 0, float("-inf"))
        best = sim.argmax(dim=1)
        row = nodes[torch.arange(nodes.shape[0]), best]
        has_nodes = (mask.sum(dim=1, keepdim=True) > 0).to(row.dtype)
        return row * has_nodes


@register_encoder("scene")
class ScenePooling(nn.Module):
    """SGN-CIRL (scene): all nodes pooled into one row, weighted by cosine similarity to the goal text.

    Weights are the similarities clipped at 0 and normalised by their sum (uniform where
    every similarity is <= 0); an empty graph pools to zeros.
    """

    def __init__(self, text_dim: int):
        super().__init__()
        self.output_dim = 6 + text_dim

    def forward(self, nodes, mask, goal, pose):
        w = goal_similarity(nodes, mask, goal).clamp(min=0.0) * mask
        total = w.sum(dim=1, keepdim=True)
        uniform = mask / mask.sum(dim=1, keepdim=True).clamp(min=1.0)
        w = torch.where(total > 1e-8, w / total.clamp(min=1e-8), uniform)
        return torch.einsum("bn,bnf->bf", w, nodes)
