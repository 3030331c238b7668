"""The ``noisy`` builder: ground truth through a detection-noise model.

Parameters (all set with ``--builder-opt name=value``):

- ``center_std`` (m): Gaussian jitter of each box centre, per axis;
- ``extent_std``: log-normal jitter of each box side, ``extent * exp(N(0, extent_std))``;
- ``miss_prob``: probability that an object is not detected at all;
- ``false_positives``: mean number (Poisson) of spurious detections per scene, with a tag
  drawn from the scene's vocabulary, anywhere on the floor;
- ``label_confusion``: probability that a detected object gets another tag of the vocabulary.

Everything random is drawn from ``numpy.random.default_rng(seed)`` with the episode's
seed, so the same episode always sees the same noisy graph.
"""

from __future__ import annotations

import numpy as np

from sgbench.builders import SceneView, register_builder
from sgbench.graph import Node, SceneGraph, spatial_edges


@register_builder("noisy")
class NoisyBuilder:
    """Ground truth through a detection-noise model: centre/extent jitter, misses, false positives, label confusion."""

    stochastic = True

    def __init__(self, center_std: float = 0.1, extent_std: float = 0.15, miss_prob: float = 0.1,
                 false_positives: float = 0.5, label_confusion: float = 0.05):
        for name, value in dict(center_std=center_std, extent_std=extent_std, false_positives=false_positives).items():
            if not value >= 0:
                raise ValueError(f"noisy builder: {name} must be >= 0, got {value}")
        for name, value in dict(miss_prob=miss_prob, label_confusion=label_confusion).items():
            if not 0 <= value <= 1:
                raise ValueError(f"noisy builder: {name} must be in [0, 1], got {value}")
        self.center_std, self.extent_std = float(center_std), float(extent_std)
        self.miss_prob, self.false_positives = float(miss_prob), float(false_positives)
        self.label_confusion = float(label_confusion)

    def build(self, view: SceneView, text_encoder, seed: int | None = None) -> SceneGraph:
        rng = np.random.default_rng(seed)
        objects = view.objects()
        vocabulary = sorted({o.tag for o in objects})
        colours = {o.tag: o.color for o in objects}
        detections = []  # (tag, centre, extent, yaw, colour, confidence, object id)
        for obj in objects:
            if rng.random() < self.miss_prob:
                continue
            tag = obj.tag
            if len(vocabulary) > 1 and rng.random() < self.label_confusion:
                tag = str(rng.choice([t for t in vocabulary if t != obj.tag]))
            centre = obj.center_array + rng.normal(0.0, self.center_std, 3)
            extent = obj.extent_array * np.exp(rng.normal(0.0, self.extent_std, 3))
            detections.append((tag, centre, extent, obj.yaw, obj.color, float(rng.uniform(0.6, 1.0)), obj.id))
        w, d = view.spec.room.size
        for _ in range(rng.poisson(self.false_positives)):
            tag = str(rng.choice(vocabulary))
            extent = rng.uniform(0.2, 1.0, 3)
            centre = np.array([rng.uniform(0, w), rng.uniform(0, d), extent[2] / 2])
            detections.append((tag, centre, extent, float(rng.uniform(-np.pi, np.pi)), colours[tag],
                               float(rng.uniform(0.2, 0.6)), None))
        embeddings = text_encoder.encode([det[0] for det in detections]) if detections else []
        nodes = [Node(tag, c, e, emb, color=col, confidence=conf, yaw=yaw, object_id=oid)
                 for (tag, c, e, yaw, col, conf, oid), emb in zip(detections, embeddings)]
        return SceneGraph(nodes, spatial_edges(nodes))
