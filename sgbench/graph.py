"""The scene graph: objects as nodes, spatial relations as edges.

Node geometry is a 3D box in the map frame (metres): ``center`` is the box centre,
``extent`` its full size along the object's own x, y, z, ``yaw`` its rotation about z
(radians). ``embedding`` is the L2-normalised text embedding of the node's tag.

``to_tensor()`` gives the paper's layout, one row per node:
``[extent (3), centre (3), embedding (D)]`` -> shape (num_nodes, 6 + D), float32.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass, field
from typing import Literal

import numpy as np

Relation = Literal["on", "near"]
RELATIONS: tuple[str, ...] = ("on", "near")

ON_TOLERANCE = 0.05
"""How far (metres) a box's bottom may be from another's top for ``on``."""
NEAR_DISTANCE = 0.6
"""Largest horizontal gap (metres) between two footprints for ``near``."""


@dataclass
class Node:
    tag: str
    center: np.ndarray
    extent: np.ndarray
    embedding: np.ndarray
    color: str | None = None
    confidence: float = 1.0
    yaw: float = 0.0
    object_id: str | None = None
    """The ground-truth object this node stands for, where the builder knows it."""

    def __post_init__(self):
        self.center = np.asarray(self.center, dtype=np.float32).reshape(3)
        self.extent = np.asarray(self.extent, dtype=np.float32).reshape(3)
        self.embedding = np.asarray(self.embedding, dtype=np.float32).reshape(-1)

    @property
    def bottom(self) -> float:
        return float(self.center[2] - self.extent[2] / 2)

    @property
    def top(self) -> float:
        return float(self.center[2] + self.extent[2] / 2)

    def footprint_corners(self) -> np.ndarray:
        """(4, 2) corners of the node's footprint in the map frame."""
        hx, hy = self.extent[0] / 2, self.extent[1] / 2
        local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
        c, s = np.cos(self.yaw), np.sin(self.yaw)
        return local @ np.array([[c, s], [-s, c]]) + self.center[:2]


@dataclass(frozen=True)
class Edge:
    source: int
    target: int
    relation: Relation


def _footprint_gap(a: Node, b: Node) -> float:
    """Horizontal gap (metres) between two footprints: 0 when they overlap (separating axes)."""
    pa, pb = a.footprint_corners(), b.footprint_corners()
    gap = 0.0
    for poly in (pa, pb):
        for i in range(4):
            edge = poly[(i + 1) % 4] - poly[i]
            axis = np.array([-edge[1], edge[0]])
            norm = np.linalg.norm(axis)
            if norm == 0:
                continue
            axis /= norm
            sa, sb = pa @ axis, pb @ axis
            gap = max(gap, sb.min() - sa.max(), sa.min() - sb.max())
    return float(gap)


def _inside_footprint(point_xy: np.ndarray, node: Node) -> bool:
    c, s = np.cos(node.yaw), np.sin(node.yaw)
    d = point_xy - node.center[:2]
    local = np.array([c * d[0] + s * d[1], -s * d[0] + c * d[1]])
    return bool(np.all(np.abs(local) <= node.extent[:2] / 2 + 1e-6))


def spatial_edges(nodes: list[Node], near_distance: float = NEAR_DISTANCE,
                  on_tolerance: float = ON_TOLERANCE) -> list[Edge]:
    """``on`` (a rests on b's top, its centre over b's footprint) and ``near`` (footprints
    within ``near_distance`` metres; symmetric, listed once with source < target)."""
    edges: list[Edge] = []
    on_pairs = set()
    if not nodes:
        return edges
    bottoms = np.array([n.bottom for n in nodes])
    tops = np.array([n.top for n in nodes])
    areas = np.array([n.extent[0] * n.extent[1] for n in nodes])
    for i, j in zip(*np.nonzero(np.abs(bottoms[:, None] - tops[None, :]) <= on_tolerance)):
        if i != j and areas[i] <= areas[j] and _inside_footprint(nodes[i].center[:2], nodes[j]):
            edges.append(Edge(int(i), int(j), "on"))
            on_pairs.add(frozenset((int(i), int(j))))
    # bounding circles first: only pairs whose circles come within near_distance need the exact gap
    centres = np.array([n.center[:2] for n in nodes])
    radii = np.array([float(np.hypot(*n.extent[:2])) / 2 for n in nodes])
    dist = np.linalg.norm(centres[:, None] - centres[None, :], axis=-1)
    candidates = dist - radii[:, None] - radii[None, :] <= near_distance
    for i, j in zip(*np.nonzero(np.triu(candidates, k=1))):
        i, j = int(i), int(j)
        if frozenset((i, j)) not in on_pairs and _footprint_gap(nodes[i], nodes[j]) <= near_distance:
            edges.append(Edge(i, j, "near"))
    return edges


@dataclass
class SceneGraph:
    """Nodes, edges and where they came from.

    :param nodes: the objects.
    :param edges: spatial relations between node indices.
    :param builder: the builder's name and options, for provenance.
    :param text_encoder: the text encoder that made the embeddings.
    """

    nodes: list[Node]
    edges: list[Edge] = field(default_factory=list)
    builder: str = ""
    text_encoder: str = ""
    extras: dict = field(default_factory=dict)
    """Builder by-products (a perception builder's fused point cloud, for instance)."""

    @property
    def embedding_dim(self) -> int:
        return int(self.nodes[0].embedding.shape[0]) if self.nodes else 0

    def __len__(self) -> int:
        return len(self.nodes)

    def to_tensor(self, embedding_dim: int | None = None) -> np.ndarray:
        """(num_nodes, 6 + D) float32: extent, centre, embedding per row."""
        d = self.embedding_dim if embedding_dim is None else embedding_dim
        if not self.nodes:
            return np.zeros((0, 6 + d), dtype=np.float32)
        return np.stack([np.concatenate([n.extent, n.center, n.embedding]) for n in self.nodes]).astype(np.float32)

    def tags(self) -> list[str]:
        return [n.tag for n in self.nodes]

    def relations(self, relation: str | None = None) -> list[tuple[str, str, str]]:
        """Edges as (source tag, relation, target tag)."""
        return [(self.nodes[e.source].tag, e.relation, self.nodes[e.target].tag) for e in self.edges
                if relation is None or e.relation == relation]

    def content_hash(self) -> str:
        h = hashlib.sha256()
        h.update(self.to_tensor().tobytes())
        h.update(json.dumps([(n.tag, n.color, round(n.confidence, 6), round(n.yaw, 6)) for n in self.nodes]).encode())
        h.update(json.dumps([(e.source, e.target, e.relation) for e in self.edges]).encode())
        return h.hexdigest()[:16]
