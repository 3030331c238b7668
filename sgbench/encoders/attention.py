"""A learnable encoder: goal-conditioned attention over nodes, in the robot's frame."""

from __future__ import annotations

import torch
from torch import nn

from sgbench.encoders import register_encoder


def robot_frame_geometry(nodes: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """(B, N, 7): extent (3), centre relative to the robot in its frame (x fwd, y left, z), distance (m)."""
    extent, centre = nodes[..., 0:3], nodes[..., 3:6]
    d = centre[..., :2] - pose[:, None, :2]
    c, s = torch.cos(pose[:, 2])[:, None], torch.sin(pose[:, 2])[:, None]
    x = c * d[..., 0] + s * d[..., 1]
    y = -s * d[..., 0] + c * d[..., 1]
    dist = torch.sqrt(x * x + y * y + 1e-8)
    return torch.stack([extent[..., 0], extent[..., 1], extent[..., 2], x, y, centre[..., 2], dist], dim=-1)


@register_encoder("attention")
class GoalAttention(nn.Module):
    """Learnable: multi-head attention from the goal text over nodes with positions relative to the robot.

    Each node becomes ``MLP([robot-frame geometry (7), text embedding (D)])``; the query is
    ``Linear(goal)``; a learned empty token lets an empty graph attend somewhere. Output:
    ``Linear([attended, goal query])`` of size ``output_dim``.
    """

    def __init__(self, text_dim: int, hidden: int = 64, heads: int = 4, output_dim: int = 64):
        super().__init__()
        self.output_dim = int(output_dim)
        self.node_mlp = nn.Sequential(nn.Linear(7 + text_dim, hidden), nn.ReLU(), nn.Linear(hidden, hidden))
        self.query = nn.Linear(text_dim, hidden)
        self.empty = nn.Parameter(torch.zeros(1, 1, hidden))
        self.attn = nn.MultiheadAttention(hidden, heads, batch_first=True)
        self.out = nn.Sequential(nn.Linear(2 * hidden, self.output_dim), nn.ReLU())

    def forward(self, nodes, mask, goal, pose):
        feats = self.node_mlp(torch.cat([robot_frame_geometry(nodes, pose), nodes[..., 6:]], dim=-1))
        b = nodes.shape[0]
        keys = torch.cat([self.empty.expand(b, 1, -1), feats], dim=1)
        pad = torch.cat([torch.zeros(b, 1, dtype=torch.bool, device=mask.device), mask <= 0], dim=1)
        q = self.query(goal)[:, None, :]
        attended, _ = self.attn(q, keys, keys, key_padding_mask=pad, need_weights=False)
        return self.out(torch.cat([attended[:, 0], q[:, 0]], dim=-1))
