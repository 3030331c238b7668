"""Graph quality: how well a built scene graph matches the ground truth (the paper's Table I).

The reference is ConceptGraphs' evaluation -- semantic segmentation of a labelled
ground-truth point cloud -- plus box- and node-level scores. Everything is in the map
frame, metres; classes are node tags (``"table"``, ``"blue wall"``, ``"bowl"``, ...).

**Ground-truth cloud.** Each ground-truth object (:meth:`SceneView.objects`: walls,
furniture, obstacles, chairs, target) is a yawed box; its six faces are sampled at the
centres of a grid of cells ``spacing`` metres (default 0.05) on a side (at least one cell
per side), deterministically. Samples that cannot be surfaces are removed: those on the
floor (``z <= 1 mm``: the bottoms of objects standing on it) and those inside or on
another box of the same set (within 1 mm: contact faces, such as a bowl's bottom on a
table top or a table's side against a wall). Each sample is labelled with its object's tag.

**Predicted cloud.** The builder's fused points where it gives them
(``graph.extras["points"]`` with ``labels`` node indices; points labelled -1 are ignored),
each labelled with its node's tag; otherwise the same box-surface sampling of the
predicted node boxes (:func:`graph_points`). So the ``ground-truth`` builder reproduces
the ground-truth cloud exactly and scores 1 on every metric.

**Point metrics.** Each ground-truth point takes the tag of its nearest predicted point
if that lies within ``distance`` metres (default 0.15), else it is unlabelled. For each
ground-truth class ``c``: ``TP`` = its points labelled ``c``; ``FN`` = its points labelled
otherwise or unlabelled; ``FP`` = points of other classes labelled ``c``. Then
``IoU_c = TP / (TP + FP + FN)``, ``recall_c = TP / (TP + FN)``, ``precision_c = TP / (TP + FP)``
(0 when ``TP + FP = 0``). ``miou``, ``mrecall``, ``mprecision``: means over the scene's
ground-truth classes; ``fmiou``: the mean of ``IoU_c`` weighted by the class's share of
ground-truth points; ``acc``: the fraction of all ground-truth points labelled correctly.
As in ConceptGraphs, these are ground-truth-centric: predicted points far from any
object (false detections in empty space) do not lower them; node precision does.

**Box IoU.** 3D IoU of two gravity-aligned boxes turned by their yaws: the intersection
of the two footprint rectangles (convex polygon clipping) times the overlap in ``z``,
over the union of the volumes. ``box_iou``: predicted nodes and ground-truth objects are
matched one to one, whatever their tags, maximising the summed IoU
(``scipy.optimize.linear_sum_assignment``); the mean IoU over ground-truth objects,
unmatched ones counting 0 -- a measure of geometry alone.

**Node precision / recall.** A second one-to-one matching among pairs with equal tags
and IoU >= 0.25 (maximising summed IoU): ``node_recall`` = matched / ground-truth objects,
``node_precision`` = matched / predicted nodes (0 for an empty graph), ``node_f1`` their
harmonic mean; ``color_acc``: the fraction of those matched nodes whose colour equals the
object's (NaN when nothing matched).

:func:`evaluate_builders` averages these over every scene configuration of a task
(each target index x each chair configuration; ``max_configs`` picks an evenly spaced
subset) and, for stochastic builders, over the given seeds.
"""

from __future__ import annotations

import json
import math
import os
import tempfile
import time
from collections import OrderedDict
from pathlib import Path
from typing import Callable, Iterable

import numpy as np

from sgbench.builders import SceneView, build_graph, make_builder
from sgbench.graph import (CONTACT_EPS, SPACING, SceneGraph, box_surface_points, graph_points,  # noqa: F401
                           sample_boxes)
DISTANCE = 0.15
"""Largest distance (metres) from a ground-truth point to the predicted point that labels it."""
MATCH_IOU = 0.25
"""Box IoU from which a same-tag node counts as a detection of an object."""
METRICS = ("miou", "fmiou", "mrecall", "mprecision", "acc", "box_iou", "node_precision", "node_recall",
           "node_f1", "color_acc")

# ---------------------------------------------------------------------------------- boxes


def object_box(obj) -> tuple:
    """A ground-truth object's box ``(center, extent, yaw)`` at the precision graph nodes keep
    (float32 centre and extent, :class:`sgbench.graph.Node`): so an exact copy of the objects
    (the ``ground-truth`` builder) reproduces the ground-truth cloud and boxes exactly, on any layout."""
    return (np.asarray(obj.center, dtype=np.float32).astype(np.float64),
            np.asarray(obj.extent, dtype=np.float32).astype(np.float64), float(obj.yaw))


_GT_CACHE: dict[tuple, tuple] = {}


def ground_truth_points(view: SceneView, spacing: float = SPACING):
    """The labelled ground-truth cloud: ``(points (N, 3), object index (N,), objects)`` (cached per scene)."""
    key = (view.key, float(spacing))
    if key not in _GT_CACHE:
        objects = view.objects()
        pts, idx = sample_boxes([object_box(o) for o in objects], spacing)
        pts.setflags(write=False)
        idx.setflags(write=False)
        if len(_GT_CACHE) >= 128:
            _GT_CACHE.pop(next(iter(_GT_CACHE)))
        _GT_CACHE[key] = (pts, idx, objects)
    return _GT_CACHE[key]


def _footprint(center, extent, yaw) -> np.ndarray:
    hx, hy = float(extent[0]) / 2, float(extent[1]) / 2
    local = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy]])
    c, s = math.cos(yaw), math.sin(yaw)
    return local @ np.array([[c, s], [-s, c]]) + np.asarray(center[:2], dtype=np.float64)


def _clip(subject: np.ndarray, clipper: np.ndarray) -> np.ndarray:
    """Sutherland-Hodgman: the part of convex polygon ``subject`` inside convex ``clipper`` (both CCW)."""
    out = subject
    for i in range(len(clipper)):
        if len(out) == 0:
            break
        a, b = clipper[i], clipper[(i + 1) % len(clipper)]
        edge = b - a
        side = edge[0] * (out[:, 1] - a[1]) - edge[1] * (out[:, 0] - a[0])
        new = []
        for j in range(len(out)):
            p, q, sp, sq = out[j], out[(j + 1) % len(out)], side[j], side[(j + 1) % len(out)]
            if sp >= 0:
                new.append(p)
            if (sp >= 0) != (sq >= 0):
                new.append(p + (q - p) * (sp / (sp - sq)))
        out = np.array(new).reshape(-1, 2)
    return out


def _area(poly: np.ndarray) -> float:
    if len(poly) < 3:
        return 0.0
    x, y = poly[:, 0], poly[:, 1]
    return float(abs(np.dot(x, np.roll(y, -1)) - np.dot(y, np.roll(x, -1))) / 2)


def box_iou(a: tuple, b: tuple) -> float:
    """3D IoU of two yawed boxes ``(center, extent, yaw)``."""
    (ca, ea, ya), (cb, eb, yb) = a, b
    ca, ea, cb, eb = (np.asarray(v, dtype=np.float64) for v in (ca, ea, cb, eb))
    dz = min(ca[2] + ea[2] / 2, cb[2] + eb[2] / 2) - max(ca[2] - ea[2] / 2, cb[2] - eb[2] / 2)
    if dz <= 0:
        return 0.0
    if np.array_equal(ca, cb) and np.array_equal(ea, eb) and float(ya) == float(yb):
        return 1.0  # the same box (exactly 1, where the clipped polygon's area would round)
    if np.linalg.norm(ca[:2] - cb[:2]) > (np.linalg.norm(ea[:2]) + np.linalg.norm(eb[:2])) / 2:
        return 0.0
    inter = _area(_clip(_footprint(ca, ea, float(ya)), _footprint(cb, eb, float(yb)))) * dz
    union = float(np.prod(ea) + np.prod(eb)) - inter
    return float(inter / union) if union > 0 else 0.0


# ---------------------------------------------------------------------------------- scores


def _point_metrics(gt: np.ndarray, pred: np.ndarray, num_classes: int) -> dict[str, float]:
    """Point metrics from class codes: ``gt`` (N,) in ``[0, num_classes)``, ``pred`` (N,) with -1 unlabelled."""
    nan = float("nan")
    if len(gt) == 0:
        return dict(miou=nan, fmiou=nan, mrecall=nan, mprecision=nan, acc=nan)
    k = num_classes + 1  # the last row/column: unlabelled
    confusion = np.bincount(gt * k + np.where(pred < 0, num_classes, pred), minlength=k * k).reshape(k, k)
    classes = np.unique(gt)
    tp = confusion[classes, classes].astype(np.float64)
    support = confusion[classes].sum(1).astype(np.float64)
    predicted = confusion[:, classes].sum(0).astype(np.float64)
    union = support + predicted - tp

    def ratio(a, b):
        return np.divide(a, b, out=np.zeros_like(a), where=b > 0)

    iou = ratio(tp, union)
    return dict(miou=float(iou.mean()), fmiou=float(np.dot(support, iou) / support.sum()),
                mrecall=float(ratio(tp, support).mean()), mprecision=float(ratio(tp, predicted).mean()),
                acc=float(np.trace(confusion[:num_classes, :num_classes]) / len(gt)))


def _matching(iou: np.ndarray, allowed: np.ndarray | None = None) -> list[tuple[int, int, float]]:
    """One-to-one (gt, pred, iou) pairs maximising summed IoU (pairs not ``allowed`` excluded)."""
    from scipy.optimize import linear_sum_assignment

    if iou.size == 0:
        return []
    score = iou if allowed is None else np.where(allowed, iou, 0.0)
    rows, cols = linear_sum_assignment(-score)
    return [(int(r), int(c), float(iou[r, c])) for r, c in zip(rows, cols)
            if score[r, c] > 0 and (allowed is None or allowed[r, c])]


def score_graph(graph: SceneGraph, view: SceneView, spacing: float = SPACING, distance: float | None = DISTANCE,
                match_iou: float = MATCH_IOU) -> dict[str, float]:
    """Graph-quality metrics of ``graph`` against ``view``'s ground truth (see the module docstring).

    :param distance: labelling radius in metres; ``None`` for none (nearest point, any distance).
    """
    from scipy.spatial import cKDTree

    gt_pts, gt_obj, objects = ground_truth_points(view, spacing)
    pred_pts, pred_idx = graph_points(graph, spacing)
    classes = sorted({o.tag for o in objects} | {n.tag for n in graph.nodes})
    code = {c: i for i, c in enumerate(classes)}
    gt_codes = np.array([code[o.tag] for o in objects], dtype=np.int64)[gt_obj] if len(gt_obj) else gt_obj
    node_codes = np.array([code[n.tag] for n in graph.nodes], dtype=np.int64)
    pred_codes = np.full(len(gt_pts), -1, dtype=np.int64)
    if len(pred_pts) and len(gt_pts):
        dist, nearest = cKDTree(pred_pts).query(gt_pts, k=1,
                                                distance_upper_bound=np.inf if distance is None else float(distance))
        hit = np.isfinite(dist)
        pred_codes[hit] = node_codes[pred_idx[nearest[hit]]]
    scores = _point_metrics(np.asarray(gt_codes, dtype=np.int64), pred_codes, len(classes))

    gt_boxes = [object_box(o) for o in objects]
    pr_boxes = [(n.center, n.extent, n.yaw) for n in graph.nodes]
    iou = np.array([[box_iou(g, p) for p in pr_boxes] for g in gt_boxes]).reshape(len(gt_boxes), len(pr_boxes))
    matched = _matching(iou)
    scores["box_iou"] = float(sum(m[2] for m in matched) / len(gt_boxes)) if gt_boxes else float("nan")
    same_tag = np.array([[o.tag == n.tag for n in graph.nodes] for o in objects], dtype=bool).reshape(iou.shape)
    nodes = _matching(iou, same_tag & (iou >= match_iou))
    tp = len(nodes)
    recall = tp / len(objects) if objects else float("nan")
    precision = tp / len(graph.nodes) if graph.nodes else 0.0
    scores["node_precision"], scores["node_recall"] = float(precision), float(recall)
    scores["node_f1"] = float(2 * precision * recall / (precision + recall)) if precision + recall > 0 else 0.0
    scores["color_acc"] = (float(np.mean([objects[g].color == graph.nodes[p].color for g, p, _ in nodes]))
                           if nodes else float("nan"))
    scores["nodes"] = float(len(graph.nodes))
    scores["objects"] = float(len(objects))
    return scores


EPISODE_METRICS = {"graph_node_precision": "node_precision", "graph_node_recall": "node_recall",
                   "graph_box_iou": "box_iou", "graph_miou": "miou"}
"""Episode-record column -> :func:`score_graph` metric: what each evaluated episode keeps of its graph."""

_EPISODE_CACHE: OrderedDict[str, dict] = OrderedDict()
_EPISODE_CACHE_SIZE = 4096


def episode_graph_quality(graph: SceneGraph, view: SceneView, key: str | None = None) -> dict[str, float]:
    """The :data:`EPISODE_METRICS` of ``graph`` (the graph one episode's agent saw) against ``view``'s
    ground truth, as ``sgbench graph-quality`` scores it (:func:`score_graph`, default settings).

    ``key`` names the graph's content (the wrapper's :meth:`GraphCache.key`: scene, builder and
    options, text encoder and, for stochastic builders, the episode seed): each distinct graph is
    scored once per process, so a builder that gives one graph per scene costs one scoring per
    scene (about 0.05 s), and one that redraws every episode one per episode."""
    if key is not None and key in _EPISODE_CACHE:
        _EPISODE_CACHE.move_to_end(key)
        return dict(_EPISODE_CACHE[key])
    scores = score_graph(graph, view)
    out = {column: float(scores[metric]) for column, metric in EPISODE_METRICS.items()}
    if key is not None:
        _EPISODE_CACHE[key] = out
        while len(_EPISODE_CACHE) > _EPISODE_CACHE_SIZE:
            _EPISODE_CACHE.popitem(last=False)
    return dict(out)


# ---------------------------------------------------------------------------------- tables


def scene_configs(spec, max_configs: int | None = None) -> list[tuple[int, int | None]]:
    """Every (target index, chair configuration) of a task; ``max_configs``: an evenly spaced subset."""
    chairs = list(range(len(spec.chair_configs))) if spec.chair_configs else [None]
    configs = [(t, c) for t in range(len(spec.targets)) for c in chairs]
    if max_configs is not None and 0 < max_configs < len(configs):
        picks = np.unique(np.round(np.linspace(0, len(configs) - 1, int(max_configs))).astype(int))
        configs = [configs[i] for i in picks]
    return configs


def evaluate_builders(tasks: Iterable[str], builders: list[tuple[str, dict]], text_encoder, seeds: list[int],
                      progress: Callable[[str], None] | None = None, max_configs: int | None = None,
                      spacing: float = SPACING, distance: float | None = DISTANCE):
    """Score builders on tasks: a :class:`pandas.DataFrame`, one row per task x builder.

    Metrics are means over the task's scene configurations (:func:`scene_configs`) and,
    for stochastic builders, over ``seeds`` (deterministic builders run once per
    configuration, seed ``None``). Columns: ``task``, ``builder``, ``options`` (JSON),
    ``configs`` (scene configurations), ``seeds`` (per configuration: 1 for deterministic
    builders), ``graphs`` (how many graphs were scored), the metrics of
    :func:`score_graph` (``nodes``/``objects``: mean counts) and ``build_s`` (mean
    seconds per graph). ``progress`` is called with one line per graph.
    """
    import pandas as pd

    from sgbench.sim.tasks import get_task_spec

    text_encoder_name = getattr(text_encoder, "name", type(text_encoder).__name__)
    rows = []
    for task in tasks:
        spec = get_task_spec(task)
        configs = scene_configs(spec, max_configs)
        for name, options in builders:
            builder = make_builder(name, **dict(options or {}))
            run_seeds = list(seeds) if getattr(builder, "stochastic", False) else [None]
            if not run_seeds:
                run_seeds = [None]
            per_graph, times = [], []
            for target_index, chair_config in configs:
                view = SceneView(spec, target_index, chair_config)
                for seed in run_seeds:
                    t0 = time.perf_counter()
                    graph = build_graph(view, builder, text_encoder, text_encoder_name, seed=seed, cache=None)
                    times.append(time.perf_counter() - t0)
                    scores = score_graph(graph, view, spacing, distance)
                    per_graph.append(scores)
                    if progress is not None:
                        progress(f"{spec.name} {name} target={target_index} chairs={chair_config} seed={seed}: "
                                 f"mIoU {scores['miou']:.3f} box IoU {scores['box_iou']:.3f} "
                                 f"nodes {int(scores['nodes'])} ({times[-1]:.2f} s)")
            frame = pd.DataFrame(per_graph)
            row = dict(task=spec.name, builder=name, options=json.dumps(dict(options or {}), sort_keys=True),
                       configs=len(configs), seeds=len(run_seeds), graphs=len(per_graph))
            row.update({k: float(frame[k].mean()) for k in (*METRICS, "nodes", "objects")})
            row["build_s"] = float(np.mean(times)) if times else float("nan")
            rows.append(row)
    return pd.DataFrame(rows)



def _markdown(df) -> str:
    try:
        return df.to_markdown(index=False, floatfmt=".3f") + "\n"
    except ImportError:  # pandas needs `tabulate` for to_markdown
        def cell(v):
            if isinstance(v, float):
                return "nan" if math.isnan(v) else f"{v:.3f}"
            return str(v).replace("|", "\\|")

        cols = [str(c) for c in df.columns]
        lines = ["| " + " | ".join(cols) + " |", "|" + "|".join("---" for _ in cols) + "|"]
        for row in df.itertuples(index=False):
            lines.append("| " + " | ".join(cell(v) for v in row) + " |")
        return "\n".join(lines) + "\n"


def _write_atomic(path: Path, text: str) -> None:
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "w", encoding="utf-8", newline="") as fh:
            fh.write(text)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def write_quality_table(df, out_dir: str | Path) -> list[Path]:
    """Write ``graph-quality.csv`` and ``graph-quality.md`` into ``out_dir`` (each atomically)."""
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    csv_path, md_path = out / "graph-quality.csv", out / "graph-quality.md"
    _write_atomic(csv_path, df.to_csv(index=False))
    header = ("# Graph quality\n\nPoint metrics: semantic segmentation of the ground-truth box-surface cloud "
              f"(spacing {SPACING} m, labelling radius {DISTANCE} m); box IoU: mean 3D IoU over ground-truth "
              f"objects after one-to-one matching; node precision/recall: same tag and IoU >= {MATCH_IOU}. "
              "Definitions: `sgbench/quality.py`.\n\n")
    _write_atomic(md_path, header + _markdown(df))
    return [csv_path, md_path]
