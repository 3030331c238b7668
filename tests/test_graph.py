"""Scene graphs, builders, the cache and plugin validation."""

import numpy as np
import pytest

from sgbench.builders import BUILDERS, GraphCache, PluginError, SceneView, build_graph, make_builder
from sgbench.graph import Node, SceneGraph
from sgbench.registry import parse_options
from sgbench.sim.tasks import get_task_spec
from sgbench.text import make_text_encoder

TEXT = make_text_encoder("hashing")


def view(task="two-wall", target=0, chairs=None):
    return SceneView(get_task_spec(task), target, chairs)


def test_ground_truth_graph_layout_and_relations():
    v = view("random-chairs", target=3, chairs=7)
    graph = build_graph(v, make_builder("ground-truth"), TEXT, "hashing", cache=None)
    objects = v.objects()
    assert graph.tags() == [o.tag for o in objects]
    tensor = graph.to_tensor()
    assert tensor.shape == (len(objects), 6 + TEXT.dim) and tensor.dtype == np.float32
    bowl = next(i for i, o in enumerate(objects) if o.tag == "bowl")
    np.testing.assert_allclose(tensor[bowl, 0:3], objects[bowl].extent, rtol=1e-6)  # extent first
    np.testing.assert_allclose(tensor[bowl, 3:6], objects[bowl].center, rtol=1e-6)  # then centre
    np.testing.assert_allclose(tensor[bowl, 6:], TEXT.encode(["bowl"])[0])          # then the embedding
    assert graph.relations("on") == [("bowl", "on", "table")]
    on_edge = next(e for e in graph.edges if e.relation == "on")
    assert objects[on_edge.target].id == "table-blue"  # target 3 is on the blue wall's table
    near = [(e.source, e.target) for e in graph.edges if e.relation == "near"]
    assert all(a < b for a, b in near) and len(set(near)) == len(near)
    chairs = [i for i, o in enumerate(objects) if o.tag == "chair"]
    assert len(chairs) == 3


def test_noisy_builder_is_seeded_and_parameterised():
    v = view()
    noisy = make_builder("noisy", **parse_options(["miss_prob=0.3", "center_std=0.2"]))
    assert noisy.miss_prob == 0.3 and noisy.center_std == 0.2
    a = build_graph(v, noisy, TEXT, seed=1, cache=None)
    b = build_graph(v, noisy, TEXT, seed=1, cache=None)
    c = build_graph(v, noisy, TEXT, seed=2, cache=None)
    assert a.content_hash() == b.content_hash() != c.content_hash()
    exact = make_builder("noisy", center_std=0, extent_std=0, miss_prob=0, false_positives=0, label_confusion=0)
    truth = build_graph(v, make_builder("ground-truth"), TEXT, cache=None)
    np.testing.assert_allclose(build_graph(v, exact, TEXT, seed=5, cache=None).to_tensor(), truth.to_tensor(), atol=1e-6)
    empty = make_builder("noisy", miss_prob=1.0, false_positives=0)
    assert len(build_graph(v, empty, TEXT, seed=0, cache=None)) == 0
    # heavier noise moves boxes further from the truth, on average
    def centre_error(builder):
        errs = []
        for seed in range(20):
            g = build_graph(v, builder, TEXT, seed=seed, cache=None)
            truth_by_id = {n.object_id: n for n in truth.nodes}
            errs += [np.linalg.norm(n.center - truth_by_id[n.object_id].center) for n in g.nodes if n.object_id]
        return np.mean(errs)
    assert centre_error(make_builder("noisy", center_std=0.3)) > centre_error(make_builder("noisy", center_std=0.05))


def test_bad_builder_options_are_clear():
    with pytest.raises(ValueError, match="graph builder 'noisy': bad options .*miss_rate"):
        make_builder("noisy", miss_rate=0.1)
    with pytest.raises(ValueError, match="miss_prob must be in \\[0, 1\\]"):
        make_builder("noisy", miss_prob=2)
    with pytest.raises(ValueError, match="not of the form key=value"):
        parse_options(["miss_prob"])
    assert parse_options(["a=1", "b=x", "c=true"]) == {"a": 1, "b": "x", "c": True}


def test_cache_never_builds_twice():
    calls = []

    class Counting:
        """Counts builds."""
        stochastic = False

        def build(self, v, text_encoder, seed=None):
            calls.append(seed)
            return SceneGraph([Node("bowl", [1, 1, 1], [0.1, 0.1, 0.1], text_encoder.encode(["bowl"])[0])])

    cache = GraphCache()
    for seed in (1, 2, 3):  # a deterministic builder ignores the seed
        build_graph(view(), Counting(), TEXT, "hashing", seed=seed, cache=cache)
    assert len(calls) == 1 and cache.hits == 2
    build_graph(view(target=1), Counting(), TEXT, "hashing", cache=cache)  # another scene configuration
    assert len(calls) == 2
    noisy = make_builder("noisy")
    g1 = build_graph(view(), noisy, TEXT, "hashing", seed=4, cache=cache)
    assert build_graph(view(), noisy, TEXT, "hashing", seed=4, cache=cache) is g1
    assert build_graph(view(), noisy, TEXT, "hashing", seed=5, cache=cache) is not g1


@pytest.mark.parametrize("bad, message", [
    (lambda te: "not a graph", "must return a sgbench.graph.SceneGraph, got str"),
    (lambda te: SceneGraph([Node("x", [0, 0, 0], [1, 1, 1], np.ones(5))]), r"embedding has shape \(5,\), expected \(128,\)"),
    (lambda te: SceneGraph([Node("x", [np.nan, 0, 0], [1, 1, 1], te.encode(["x"])[0])]), "center has NaN/inf"),
    (lambda te: SceneGraph([Node("x", [0, 0, 0], [0, 1, 1], te.encode(["x"])[0])]), "extent must be positive"),
])
def test_builder_output_is_validated(bad, message, scratch_registries):
    class Bad:
        """A broken plugin."""
        stochastic = False

        def build(self, v, text_encoder, seed=None):
            return bad(text_encoder)

    BUILDERS.register("bad-test-builder", Bad, override=True)
    with pytest.raises(PluginError, match="graph builder 'bad-test-builder': .*" + message):
        build_graph(view(), make_builder("bad-test-builder"), TEXT, cache=None)


def test_builder_without_build_method(scratch_registries):
    class NoBuild:
        """No build method."""

    BUILDERS.register("no-build-test", NoBuild, override=True)
    with pytest.raises(PluginError, match="'no-build-test': has no build"):
        build_graph(view(), make_builder("no-build-test"), TEXT, cache=None)
