"""The ``noisy`` builder: ground truth through a detection-noise model.

Parameters (all set with ``--builder-opt name=value``):

- ``center_std`` (m): Gaussian jitter of each box centre, per axis;
- ``extent_std``: log-normal jitter of each box side, ``extent * exp(N(0, extent_std))``;
- ``miss_prob``: probability that an object is not detected at all;
- ``false_positives``: mean number (Poisson) of spurious detections per scene, with a tag
  drawn from the scene's vocabulary, anywhere on the floor;
- ``label_confusion``: probability that a detected object gets another tag of the vocabulary;
- ``level`` (dimensionless, >= 0; default 1): one severity scale for all of the above. The
  builder uses ``center_std * level`` (m), ``extent_std * level``, ``min(1, miss_prob * level)``,
  ``false_positives * level`` (detections per scene) and ``min(1, label_confusion * level)``:
  level 0 is the ground truth's boxes and tags exactly, 1 the values above (the defaults:
  0.1 m, 0.15, 10% misses, 0.5 false positives, 5% confusion), 2 twice as much noise;
- ``noise``: ``"per-episode"`` (the default, and what records without this option mean) or
  ``"per-layout"``.

``noise="per-episode"``: everything random is drawn from ``numpy.random.default_rng(seed)``
with the episode's seed, so the same episode always sees the same noisy graph and every
episode another one (``stochastic`` is True).

``noise="per-layout"``: one detector run per scene, as a real detector would be run once
over a scanned room. Nothing depends on the episode seed (``stochastic`` is False): each
object's noise is drawn from a generator seeded by SHA-256 of (the scene spec's
``content_hash``, which names the v2 layout, or v1's one scene; the object's id, centre
and extent), and the false positives from one seeded by (``content_hash``, "false-positives").
So the same layout gives the same graph in every episode, process and worker: its walls,
furniture and obstacles get the same boxes whichever target or chair configuration an
episode has (the target and each chair get their own draw per placement). The draws are
common random numbers across levels: a higher ``level`` scales the same standard-normal
jitter, misses every object a lower one misses (one uniform per object against the miss
probability) and keeps a lower one's false positives (their count is that of a Poisson
process of rate ``false_positives`` up to ``level``), so a sweep over levels degrades one
graph monotonically.
"""

from __future__ import annotations

import hashlib
import json
import math

import numpy as np

from sgbench.builders import SceneView, register_builder
from sgbench.graph import Node, SceneGraph, spatial_edges


@register_builder("noisy")
class NoisyBuilder:
    """Ground truth through a detection-noise model: centre/extent jitter, misses, false positives, label confusion."""

    stochastic = True
    """Per instance: True with ``noise="per-episode"``, False with ``"per-layout"``."""

    def __init__(self, center_std: float = 0.1, extent_std: float = 0.15, miss_prob: float = 0.1,
                 false_positives: float = 0.5, label_confusion: float = 0.05, level: float = 1.0,
                 noise: str = "per-episode"):
        for name, value in dict(center_std=center_std, extent_std=extent_std, false_positives=false_positives).items():
            if not value >= 0:
                raise ValueError(f"noisy builder: {name} must be >= 0, got {value}")
        for name, value in dict(miss_prob=miss_prob, label_confusion=label_confusion).items():
            if not 0 <= value <= 1:
                raise ValueError(f"noisy builder: {name} must be in [0, 1], got {value}")
        if isinstance(level, bool) or not isinstance(level, (int, float)) or not (math.isfinite(level) and level >= 0):
            raise ValueError(f"noisy builder: level must be a finite number >= 0 (0: ground truth, 1: the defaults), "
                             f"got {level!r}")
        if noise not in NOISE_MODES:
            raise ValueError(f"noisy builder: noise must be one of {', '.join(NOISE_MODES)}, got {noise!r}")
        self.level, self.noise = float(level), str(noise)
        self.stochastic = self.noise == "per-episode"
        self.center_std, self.extent_std = float(center_std) * self.level, float(extent_std) * self.level
        self.miss_prob = min(1.0, float(miss_prob) * self.level)
        self.false_positives = float(false_positives) * self.level
        self.label_confusion = min(1.0, float(label_confusion) * self.level)

    def build(self, view: SceneView, text_encoder, seed: int | None = None) -> SceneGraph:
        objects = view.objects()
        vocabulary = sorted({o.tag for o in objects})
        colours = {o.tag: o.color for o in objects}
        if self.noise == "per-layout":
            detections = self._per_layout(view, objects, vocabulary, colours)
        else:
            detections = self._per_episode(view, objects, vocabulary, colours, seed)
        embeddings = text_encoder.encode([det[0] for det in detections]) if detections else []
        nodes = [Node(tag, c, e, emb, color=col, confidence=conf, yaw=yaw, object_id=oid)
                 for (tag, c, e, yaw, col, conf, oid), emb in zip(detections, embeddings)]
        return SceneGraph(nodes, spatial_edges(nodes))

    def _per_episode(self, view, objects, vocabulary, colours, seed) -> list[tuple]:
        rng = np.random.default_rng(seed)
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
        return detections

    def _per_layout(self, view, objects, vocabulary, colours) -> list[tuple]:
        detections = []
        for obj in objects:  # a fixed number of draws per object, whatever is used: common random numbers
            rng = np.random.default_rng(scene_seed(view, "object", obj.id, obj.center, obj.extent))
            u_miss, u_confuse, u_pick = rng.random(3)
            z_centre, z_extent = rng.standard_normal(3), rng.standard_normal(3)
            confidence = float(rng.uniform(0.6, 1.0))
            if u_miss < self.miss_prob:
                continue
            tag, others = obj.tag, [t for t in vocabulary if t != obj.tag]
            if others and u_confuse < self.label_confusion:
                tag = others[min(int(u_pick * len(others)), len(others) - 1)]
            centre = obj.center_array + self.center_std * z_centre
            extent = obj.extent_array * np.exp(self.extent_std * z_extent)
            detections.append((tag, centre, extent, obj.yaw, obj.color, confidence, obj.id))
        w, d = view.spec.room.size
        rng = np.random.default_rng(scene_seed(view, "false-positives"))
        arrival = 0.0
        while (arrival := arrival + float(rng.exponential())) < self.false_positives:  # a Poisson process
            tag = vocabulary[min(int(rng.random() * len(vocabulary)), len(vocabulary) - 1)]
            extent = rng.uniform(0.2, 1.0, 3)
            centre = np.array([rng.uniform(0, w), rng.uniform(0, d), extent[2] / 2])
            detections.append((tag, centre, extent, float(rng.uniform(-np.pi, np.pi)), colours[tag],
                               float(rng.uniform(0.2, 0.6)), None))
        return detections


NOISE_MODES = ("per-episode", "per-layout")
"""The noisy builder's ``noise`` option: a redraw every episode, or one detector graph per scene."""


def scene_seed(view: SceneView, *parts) -> int:
    """A generator seed from the scene's content (its spec's ``content_hash``: a v2 layout, or
    v1's one scene) and ``parts``: the same in every process, never the episode's seed."""
    blob = json.dumps([view.spec.content_hash, *parts], default=lambda v: list(v)).encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "little")
