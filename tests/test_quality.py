"""Graph-quality metrics against ground truth (no rendering)."""

import math

import numpy as np
import pandas as pd
import pytest

from sgbench.builders import SceneView, build_graph, make_builder
from sgbench.builders.ground_truth import nodes_from_objects
from sgbench.graph import SceneGraph, spatial_edges
from sgbench.quality import (
    METRICS,
    box_iou,
    box_surface_points,
    evaluate_builders,
    ground_truth_points,
    scene_configs,
    score_graph,
    write_quality_table,
)
from sgbench.sim.tasks import get_task_spec
from sgbench.text import make_text_encoder

LIGHT = dict(center_std=0.02, extent_std=0.02, miss_prob=0.0, false_positives=0.0, label_confusion=0.0)
HEAVY = dict(center_std=0.3, extent_std=0.4, miss_prob=0.3, false_positives=2.0, label_confusion=0.2)


@pytest.fixture(scope="module")
def text_encoder():
    return make_text_encoder("hashing")


def _view(task, target=0, chairs=None):
    spec = get_task_spec(task)
    return SceneView(spec, target, chairs if chairs is not None or not spec.chair_configs else 0)


@pytest.mark.parametrize("task,target,chairs", [("pole", 2, None), ("two-wall", 4, None), ("random-chairs", 1, 7)])
def test_ground_truth_builder_scores_one(text_encoder, task, target, chairs):
    view = _view(task, target, chairs)
    graph = build_graph(view, make_builder("ground-truth"), text_encoder, cache=None)
    scores = score_graph(graph, view)
    for name in METRICS:  # box IoU: float32 node boxes against float64 ground truth
        assert scores[name] == pytest.approx(1.0, abs=1e-5), name
    assert scores["nodes"] == scores["objects"] == len(view.objects())


def _mean_scores(view, options, text_encoder, seeds=range(4)):
    builder = make_builder("noisy", **options)
    rows = [score_graph(build_graph(view, builder, text_encoder, seed=s, cache=None), view) for s in seeds]
    return pd.DataFrame(rows).mean()


@pytest.mark.parametrize("task", ["pole", "two-wall"])
def test_heavy_noise_scores_lower_than_light_noise(text_encoder, task):
    view = _view(task, 1)
    light, heavy = _mean_scores(view, LIGHT, text_encoder), _mean_scores(view, HEAVY, text_encoder)
    for name in ("miou", "fmiou", "mrecall", "mprecision", "acc", "box_iou", "node_precision", "node_recall"):
        assert heavy[name] < light[name], name
    assert light["miou"] > 0.9 and light["node_recall"] > 0.95
    assert heavy["miou"] < 0.5


def test_missing_target_lowers_recall(text_encoder):
    view = _view("pole", 3)
    full = build_graph(view, make_builder("ground-truth"), text_encoder, cache=None)
    nodes = [n for n in full.nodes if n.tag != "bowl"]
    missing = SceneGraph(nodes, spatial_edges(nodes))
    a, b = score_graph(full, view), score_graph(missing, view)
    assert b["mrecall"] < a["mrecall"] and b["node_recall"] < a["node_recall"] and b["miou"] < a["miou"]
    assert b["node_recall"] == pytest.approx(6 / 7) and b["node_precision"] == 1.0
    # the bowl is one of the scene's 4 classes: its recall drops from 1 to 0
    assert b["mrecall"] == pytest.approx(3 / 4, abs=1e-3)


def test_fused_points_are_scored_when_present(text_encoder):
    """A graph with ``extras['points']`` is scored by those points, not by its boxes."""
    view = _view("two-wall", 0)
    gt_points, gt_obj, objects = ground_truth_points(view)
    nodes = nodes_from_objects(objects, text_encoder)
    # boxes all wrong, points exactly right: the point metrics only see the points
    for n in nodes:
        n.center = n.center + np.float32(5.0)
    graph = SceneGraph(nodes, extras=dict(points=gt_points.astype(np.float32), labels=gt_obj.astype(np.int32)))
    scores = score_graph(graph, view)
    assert scores["miou"] == pytest.approx(1.0) and scores["box_iou"] == 0.0
    # unlabelled points (-1) are ignored: nothing is labelled, recall is zero
    graph.extras["labels"] = np.full(len(gt_points), -1, dtype=np.int32)
    assert score_graph(graph, view)["mrecall"] == 0.0


def test_empty_graph_scores_zero(text_encoder):
    view = _view("pole", 0)
    scores = score_graph(SceneGraph([]), view)
    assert scores["miou"] == scores["mrecall"] == scores["box_iou"] == scores["node_recall"] == 0.0
    assert scores["node_precision"] == 0.0 and math.isnan(scores["color_acc"])


def test_box_iou():
    unit = ((0.0, 0.0, 0.5), (1.0, 1.0, 1.0), 0.0)
    assert box_iou(unit, unit) == pytest.approx(1.0)
    assert box_iou(unit, ((0.5, 0.0, 0.5), (1.0, 1.0, 1.0), 0.0)) == pytest.approx(1 / 3)
    assert box_iou(unit, ((0.0, 0.0, 1.0), (1.0, 1.0, 1.0), 0.0)) == pytest.approx(1 / 3)  # half in z
    # a square against itself turned 45 degrees: the octagon 2 (sqrt 2 - 1) over 2 minus it
    octagon = 2 * (math.sqrt(2) - 1)
    assert box_iou(unit, ((0.0, 0.0, 0.5), (1.0, 1.0, 1.0), math.pi / 4)) == pytest.approx(octagon / (2 - octagon))
    # the same box described with swapped sides and a quarter turn
    assert box_iou(((1, 2, 0.5), (2.0, 1.0, 1.0), 0.3), ((1, 2, 0.5), (1.0, 2.0, 1.0), 0.3 + math.pi / 2)) \
        == pytest.approx(1.0)
    assert box_iou(unit, ((3.0, 0.0, 0.5), (1.0, 1.0, 1.0), 0.0)) == 0.0


def test_ground_truth_cloud_is_deterministic_and_skips_contacts():
    pts = box_surface_points((0, 0, 0.5), (1.0, 0.5, 1.0), 0.0, spacing=0.25)
    assert len(pts) == 2 * (2 * 4 + 4 * 4 + 2 * 4)
    view = _view("pole", 2)
    a, ia, objects = ground_truth_points(view)
    b, ib, _ = ground_truth_points(SceneView(view.spec, 2, None))
    np.testing.assert_array_equal(a, b)
    np.testing.assert_array_equal(ia, ib)
    assert a[:, 2].min() > 0  # nothing on the floor
    table = next(i for i, o in enumerate(objects) if o.id == "table")
    bowl = next(i for i, o in enumerate(objects) if o.id == "target")
    east = next(i for i, o in enumerate(objects) if o.id == "wall-east")
    table_pts = a[ia == table]
    assert not np.any(np.isclose(table_pts[:, 0], 8.0))  # the side against the east wall is gone
    assert not np.any((ia == east) & (a[:, 0] < 8.0 + 1e-6) & (a[:, 2] < 0.7) & (np.abs(a[:, 1] - 3.0) < 1.0))
    assert not np.any(np.isclose(a[ia == bowl][:, 2], 0.7))  # the bowl's bottom on the table


def test_scene_configs():
    assert scene_configs(get_task_spec("pole")) == [(t, None) for t in range(5)]
    chairs = get_task_spec("random-chairs")
    assert len(scene_configs(chairs)) == 6 * 9
    subset = scene_configs(chairs, max_configs=5)
    assert len(subset) == 5 and subset[0] == (0, 0) and subset[-1] == (5, 8)


def test_evaluate_builders_and_write_table(text_encoder, tmp_path):
    messages = []
    df = evaluate_builders(["pole", "two-wall"], [("ground-truth", {}), ("noisy", HEAVY)], text_encoder, [0, 1],
                           progress=messages.append)
    assert list(df["task"]) == ["pole", "pole", "two-wall", "two-wall"]
    assert list(df["builder"]) == ["ground-truth", "noisy"] * 2
    assert list(df["configs"]) == [5, 5, 6, 6] and list(df["seeds"]) == [1, 2, 1, 2]
    assert list(df["graphs"]) == [5, 10, 6, 12] and len(messages) == 33
    assert set(METRICS) <= set(df.columns)
    gt, noisy = df[df.builder == "ground-truth"], df[df.builder == "noisy"]
    assert np.allclose(gt["miou"], 1.0) and np.allclose(gt["box_iou"], 1.0, atol=1e-5)
    assert (noisy["miou"].to_numpy() < 0.6).all()

    paths = write_quality_table(df, tmp_path / "board")
    assert [p.name for p in paths] == ["graph-quality.csv", "graph-quality.md"]
    assert sorted(p.name for p in (tmp_path / "board").iterdir()) == ["graph-quality.csv", "graph-quality.md"]
    again = pd.read_csv(paths[0])
    assert list(again.columns) == list(df.columns) and np.allclose(again["miou"], df["miou"])
    text = paths[1].read_text()
    assert "| task" in text and "ground-truth" in text and "1.000" in text


def test_markdown_without_tabulate(tmp_path, monkeypatch):
    df = pd.DataFrame([dict(task="pole", builder="noisy", miou=0.5, note="a|b")])

    def no_tabulate(*args, **kwargs):
        raise ImportError("Missing optional dependency 'tabulate'")

    monkeypatch.setattr(pd.DataFrame, "to_markdown", no_tabulate)
    _, md = write_quality_table(df, tmp_path)
    lines = md.read_text().strip().splitlines()
    assert "| task | builder | miou | note |" in lines
    assert "| pole | noisy | 0.500 | a\\|b |" in lines
