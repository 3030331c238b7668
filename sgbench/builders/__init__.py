"""Scene-graph builders: turn what a robot could know about a scene into a SceneGraph.

Registered in :data:`BUILDERS` (entry-point group ``sgbench.builders``). A builder is a
class built with its options (``Builder(**options)``) that has

- ``stochastic: bool`` -- whether its output depends on the episode seed;
- ``build(view: SceneView, text_encoder, seed: int | None) -> SceneGraph``.

:class:`SceneView` is what a builder may look at: the task spec, the scene
configuration (target index, chair configuration), the ground-truth object list (for
the ``ground-truth`` and ``noisy`` builders) and, lazily, a renderer (for perception).
:func:`build_graph` validates the output and caches it by content.
"""

from __future__ import annotations

import json
from collections import OrderedDict
from dataclasses import dataclass, field
from typing import Any, Callable

import numpy as np

from sgbench.graph import SceneGraph
from sgbench.registry import PluginError, Registry
from sgbench.sim.objects import SceneObject, ground_truth_objects
from sgbench.sim.spec import TaskSpec

BUILDERS: Registry = Registry("graph builder", group="sgbench.builders")


def register_builder(name: str, **kwargs):
    return BUILDERS.register(name, **kwargs)


@dataclass
class SceneView:
    """One scene configuration, as builders see it.

    :param spec: the task spec.
    :param target_index: which target placement.
    :param chair_config: which chair configuration (``None`` without chairs).
    :param renderer_factory: builds a renderer for perception builders; called at most once.
        ``None`` means the perception module's shared renderer of the view's task.
    """

    spec: TaskSpec
    target_index: int
    chair_config: int | None
    renderer_factory: Callable[[], Any] | None = None
    _renderer: Any = field(default=None, repr=False)

    def objects(self) -> list[SceneObject]:
        """The ground-truth objects (privileged: only ground-truth-like builders use them)."""
        return ground_truth_objects(self.spec, self.target_index, self.chair_config)

    def renderer(self):
        if self._renderer is None:
            if self.renderer_factory is None:  # imported only when a builder asks: it starts SAPIEN
                from sgbench.builders.perception import get_renderer

                self._renderer = get_renderer(self.spec)
            else:
                self._renderer = self.renderer_factory()
        return self._renderer

    @property
    def key(self) -> tuple:
        return (self.spec.content_hash, self.target_index, self.chair_config)


def make_builder(name: str, **options):
    """Build the builder registered as ``name`` (or ``module:attr``) with ``options``.

    Unknown options fail naming the builder and the valid ones.
    """
    cls = BUILDERS.get(name)
    try:
        builder = cls(**options)
    except TypeError as exc:
        raise ValueError(f"graph builder {name!r}: bad options {options}: {exc}") from None
    builder.registry_name = name
    builder.options = dict(options)
    return builder


def validate_graph(graph: Any, builder_name: str, embedding_dim: int) -> SceneGraph:
    """Check a builder's output; :class:`PluginError` naming the builder otherwise."""
    where = f"graph builder {builder_name!r}"
    if not isinstance(graph, SceneGraph):
        raise PluginError(f"{where}: build() must return a sgbench.graph.SceneGraph, got {type(graph).__name__}")
    for i, node in enumerate(graph.nodes):
        for name, shape in (("center", (3,)), ("extent", (3,)), ("embedding", (embedding_dim,))):
            value = getattr(node, name)
            if value.shape != shape:
                raise PluginError(f"{where}: node {i} ({node.tag!r}) {name} has shape {value.shape}, expected {shape}")
            if not np.all(np.isfinite(value)):
                raise PluginError(f"{where}: node {i} ({node.tag!r}) {name} has NaN/inf values: {value[:6]}")
        if np.any(node.extent <= 0):
            raise PluginError(f"{where}: node {i} ({node.tag!r}) extent must be positive, got {node.extent}")
        if not isinstance(node.tag, str) or not node.tag:
            raise PluginError(f"{where}: node {i} has no tag")
    for e in graph.edges:
        if not (0 <= e.source < len(graph.nodes) and 0 <= e.target < len(graph.nodes)):
            raise PluginError(f"{where}: edge {e} refers to a node that does not exist ({len(graph.nodes)} nodes)")
    return graph


class GraphCache:
    """In-memory LRU of built graphs, keyed by scene configuration and builder settings."""

    def __init__(self, max_items: int = 256):
        self.max_items = max_items
        self._items: OrderedDict[str, SceneGraph] = OrderedDict()
        self.hits = self.misses = 0

    @staticmethod
    def key(view: SceneView, builder, text_encoder_name: str, seed: int | None) -> str:
        return json.dumps([view.key, getattr(builder, "registry_name", type(builder).__name__),
                           getattr(builder, "options", {}), text_encoder_name,
                           seed if getattr(builder, "stochastic", False) else None], sort_keys=True, default=str)

    def get(self, key: str) -> SceneGraph | None:
        graph = self._items.get(key)
        if graph is None:
            self.misses += 1
            return None
        self.hits += 1
        self._items.move_to_end(key)
        return graph

    def put(self, key: str, graph: SceneGraph) -> None:
        self._items[key] = graph
        self._items.move_to_end(key)
        while len(self._items) > self.max_items:
            self._items.popitem(last=False)


DEFAULT_CACHE = GraphCache()


def build_graph(view: SceneView, builder, text_encoder, text_encoder_name: str = "", seed: int | None = None,
                cache: GraphCache | None = DEFAULT_CACHE) -> SceneGraph:
    """Build (or fetch from ``cache``) and validate the graph of one scene configuration."""
    key = GraphCache.key(view, builder, text_encoder_name, seed) if cache is not None else None
    if cache is not None and (hit := cache.get(key)) is not None:
        return hit
    name = getattr(builder, "registry_name", type(builder).__name__)
    if not callable(getattr(builder, "build", None)):
        raise PluginError(f"graph builder {name!r}: has no build(view, text_encoder, seed) method")
    graph = validate_graph(builder.build(view, text_encoder, seed), name, text_encoder.dim)
    graph.builder = graph.builder or json.dumps({"name": name, "options": getattr(builder, "options", {})})
    graph.text_encoder = graph.text_encoder or text_encoder_name
    if cache is not None:
        cache.put(key, graph)
    return graph


from sgbench.builders import ground_truth, noisy, perception  # noqa: E402,F401  (register the built-ins)
