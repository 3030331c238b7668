"""The ``ground-truth`` builder: every object of the scene, exactly."""

from __future__ import annotations

from sgbench.builders import SceneView, register_builder
from sgbench.graph import Node, SceneGraph, spatial_edges


def nodes_from_objects(objects, text_encoder) -> list[Node]:
    tags = [o.tag for o in objects]
    embeddings = text_encoder.encode(tags) if tags else []
    return [Node(o.tag, o.center, o.extent, emb, color=o.color, confidence=1.0, yaw=o.yaw, object_id=o.id)
            for o, emb in zip(objects, embeddings)]


@register_builder("ground-truth")
class GroundTruthBuilder:
    """Ground truth: the simulator's objects (walls, furniture, obstacles, chairs, target), exact boxes and tags."""

    stochastic = False

    def build(self, view: SceneView, text_encoder, seed: int | None = None) -> SceneGraph:
        nodes = nodes_from_objects(view.objects(), text_encoder)
        return SceneGraph(nodes, spatial_edges(nodes))
