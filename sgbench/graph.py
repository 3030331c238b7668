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
import math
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


# ---------------------------------------------------------------------------- points of a graph's boxes
SPACING = 0.05
"""Box surface sampling: cell size, metres."""
CONTACT_EPS = 1e-3
"""Tolerance (metres) for samples on the floor or on another box."""


def _rotation(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def box_surface_points(center, extent, yaw: float = 0.0, spacing: float = SPACING) -> np.ndarray:
    """(N, 3) samples of a yawed box's six faces: centres of a grid of ``spacing``-sized cells."""
    center, extent = np.asarray(center, dtype=np.float64), np.asarray(extent, dtype=np.float64)
    half = extent / 2
    counts = np.maximum(1, np.ceil(extent / spacing - 1e-9)).astype(int)
    grids = [(np.arange(n) + 0.5) / n * e - e / 2 for n, e in zip(counts, extent)]
    out = []
    for axis in range(3):
        a, b = [i for i in range(3) if i != axis]
        ga, gb = np.meshgrid(grids[a], grids[b], indexing="ij")
        for sign in (-1.0, 1.0):
            face = np.empty((ga.size, 3))
            face[:, axis] = sign * half[axis]
            face[:, a], face[:, b] = ga.ravel(), gb.ravel()
            out.append(face)
    local = np.concatenate(out)
    return local @ _rotation(float(yaw)).T + center


def _inside(points: np.ndarray, center, extent, yaw: float, eps: float) -> np.ndarray:
    local = (points - np.asarray(center, dtype=np.float64)) @ _rotation(float(yaw))
    return np.all(np.abs(local) <= np.asarray(extent, dtype=np.float64) / 2 + eps, axis=1)


def sample_boxes(boxes: list[tuple], spacing: float = SPACING, eps: float = CONTACT_EPS):
    """Surface samples of ``boxes`` (``(center, extent, yaw)`` each), without those on the
    floor or inside/on another box: ``(points (N, 3), box index (N,))``."""
    pts, idx = [], []
    centres = np.array([np.asarray(c, dtype=np.float64) for c, _, _ in boxes]).reshape(-1, 3)
    radii = np.array([np.linalg.norm(np.asarray(e, dtype=np.float64)) / 2 for _, e, _ in boxes])
    for i, (c, e, yaw) in enumerate(boxes):
        p = box_surface_points(c, e, yaw, spacing)
        keep = p[:, 2] > eps
        for j, (c2, e2, yaw2) in enumerate(boxes):
            if j != i and np.linalg.norm(centres[i] - centres[j]) <= radii[i] + radii[j] + 2 * eps:
                keep &= ~_inside(p, c2, e2, yaw2, eps)
        pts.append(p[keep])
        idx.append(np.full(int(keep.sum()), i, dtype=np.int64))
    if not pts:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    return np.concatenate(pts), np.concatenate(idx)


def graph_points(graph: SceneGraph, spacing: float = SPACING):
    """A graph's labelled cloud: ``(points (N, 3), node index (N,))`` -- its fused points
    (``extras["points"]``/``["labels"]``, unlabelled ones dropped) or its boxes' surface samples."""
    if "points" in graph.extras and "labels" in graph.extras:
        points = np.asarray(graph.extras["points"], dtype=np.float64).reshape(-1, 3)
        labels = np.asarray(graph.extras["labels"], dtype=np.int64).reshape(-1)
        keep = (labels >= 0) & (labels < len(graph.nodes))
        return points[keep], labels[keep]
    return sample_boxes([(n.center, n.extent, n.yaw) for n in graph.nodes], spacing)
