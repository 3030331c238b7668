"""``sgbench robustness``: success rate against graph quality, per encoder.

**The sweep.** :func:`robustness` evaluates one agent and encoder on protocol v2's test set
at several severities of the ``noisy`` builder (its ``level`` option: 0 is the ground
truth, 1 its default noise, 2 twice as much; see :mod:`sgbench.builders.noisy`), each level
a normal ``sgbench evaluate`` run in the records (``builder_options`` carry ``level`` and
``noise``), so a sweep resumes like ``evaluate`` and its rows are on the ordinary board too.
Every episode record keeps the quality of the graph its agent saw
(:data:`sgbench.records.GRAPH_QUALITY_COLUMNS`). A trainable agent is trained once per seed
(on ``--train-builder``, ground truth by default: the standard baselines') and that
checkpoint plays every level; with ``--checkpoint`` the checkpoint's own training graphs
are read from its sidecar. Records of an agent evaluated on other graphs than it was
trained on name its training builder in the run's agent options (``train_builder``).

**The board.** :func:`robustness_curves` finds, in any records, the configurations that
differ only in the builder's ``level`` (two levels or more): one *curve* each. Per level:
the seed-aware SR and its 95% interval (:func:`sgbench.stats.seed_aware`, the same numbers
as that row of the ordinary board: on protocol v2 its scored episodes only) and the mean over
those episodes of each graph-quality column. Each curve's reference is the graph-free ``none`` encoder of the same agent
(options but ``train_builder``), budget, task, track and split: its SR does not depend on
the graph. Where several ``none`` configurations qualify, the one with the most records
(then ground-truth or no builder, then the lowest level, then the config hash) is used.
:func:`falls_below_none` says, per curve, at which level (and graph quality) its SR first
falls below that reference, where the line crosses it (linear between the two levels around
the crossing), and from which level the two seed-aware intervals no longer overlap.
:func:`write_robustness` writes ``robustness.md``, ``robustness.csv`` (the points) and
``robustness.png`` (SR against the level, node recall and mIoU; bands: seed-aware 95%).
"""

from __future__ import annotations

import json
import math
from dataclasses import replace
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

from sgbench.records import GRAPH_QUALITY_COLUMNS, TRAIN_KEYS

DEFAULT_LEVELS = (0.0, 0.5, 1.0, 1.5, 2.0)
"""``--levels`` unless given: ground truth to twice the noisy builder's default noise."""
QUALITY_AXES = (("graph_node_recall", "node recall"), ("graph_miou", "mIoU"))
"""Quality columns on the plot's x axes (beside the level)."""


# ---------------------------------------------------------------------------- the sweep
def parse_levels(text: str) -> tuple[float, ...]:
    """``"0,0.5,1"`` -> ``(0.0, 0.5, 1.0)``: finite numbers >= 0, at least two, no repeats, ascending."""
    try:
        levels = tuple(float(s) for s in str(text).split(",") if s.strip())
    except ValueError:
        raise ValueError(f"--levels must be comma-separated numbers >= 0 (e.g. 0,0.5,1,1.5,2), got {text!r}") from None
    if len(levels) < 2:
        raise ValueError(f"--levels needs at least two levels to sweep (e.g. 0,1,2), got {text!r}")
    bad = [v for v in levels if not (math.isfinite(v) and v >= 0)]
    if bad:
        raise ValueError(f"--levels: each level must be a finite number >= 0 (0: ground truth, 1: the builder's "
                         f"default noise), got {bad[0]:g}")
    if len(set(levels)) < len(levels):
        raise ValueError(f"--levels {text}: a level is repeated")
    return tuple(sorted(levels))


def level_configs(base, levels, noise: str) -> list:
    """One :class:`~sgbench.evaluate.EvalConfig` per level: ``base`` with ``level`` and ``noise``
    added to its builder options (a level of 1 is written ``1.0``: one run id per level)."""
    return [replace(base, builder_options={**base.builder_options, "level": float(level), "noise": noise})
            for level in levels]


def _checkpoint_graphs(checkpoint: str) -> tuple[str, dict] | None:
    """The builder and options a checkpoint was trained with (its sidecar), or None if unknown."""
    from sgbench.training.checkpoints import read_sidecar

    try:
        meta = read_sidecar(checkpoint)
    except (OSError, ValueError):
        return None  # check_checkpoint says what is wrong with it
    if "builder" not in meta:
        return None
    return str(meta["builder"]), dict(meta.get("builder_options") or {})


def sweep_base(config):
    """``config`` on the v2 test set, with its training graphs resolved: its ``train_builder`` if
    set; else, for a trainable agent, the checkpoint's own (``--checkpoint``) or ground truth."""
    from sgbench.evaluate import _agent_class

    train_builder, train_builder_options = config.train_builder, dict(config.train_builder_options)
    config = replace(config, protocol=2, split="test")
    swept = sorted({"level", "noise"} & set(config.builder_options))
    if swept:
        raise ValueError(f"--builder-opt {swept[0]}: the sweep sets it (give --levels and --noise instead)")
    cls = _agent_class(config.agent)
    if not getattr(cls, "uses_graph", False):
        raise ValueError(f"agent {config.agent!r} uses no graph: its success cannot depend on graph quality; "
                         f"sweep a graph agent (e.g. dagger or sac-cirl)")
    if train_builder is None and train_builder_options:
        raise ValueError("--train-builder-opt needs --train-builder")
    if train_builder is None and getattr(cls, "trainable", False):
        graphs = _checkpoint_graphs(config.checkpoint) if config.checkpoint is not None else ("ground-truth", {})
        if graphs is not None:
            train_builder, train_builder_options = graphs
    if train_builder is not None:
        config = replace(config, train_builder=train_builder, train_builder_options=dict(train_builder_options or {}))
    return config


def robustness(base, levels=DEFAULT_LEVELS, noise: str = "per-layout", progress: bool = True,
               log: Callable[[str], None] = print) -> pd.DataFrame:
    """Evaluate ``base`` (an :class:`~sgbench.evaluate.EvalConfig` from :func:`sweep_base`) at
    every level; returns one row per level (SR, quality means, episodes: of the scored episodes, as
    the board). Every level's
    configuration is checked before anything is written or trained."""
    from sgbench.evaluate import check_config, evaluate
    from sgbench.protocol import scored_episodes

    configs = level_configs(base, levels, noise)
    for config in configs:
        check_config(config)
    rows = []
    for i, (level, config) in enumerate(zip(levels, configs)):
        log(f"robustness: level {level:g} ({i + 1} of {len(configs)}), {config.builder} "
            f"{json.dumps(config.builder_options, sort_keys=True)}")
        frame = scored_episodes(evaluate(config, progress=progress, log=log))  # the episodes the board counts
        row = dict(level=float(level), episodes=len(frame), seeds=int(frame["seed"].nunique()),
                   SR=float(frame["success"].mean()))
        row.update({c: _mean(frame, c) for c in GRAPH_QUALITY_COLUMNS})
        rows.append(row)
        log(f"robustness: level {level:g}: SR {100 * row['SR']:.1f}% over {row['episodes']} episodes; graph node "
            f"precision {row['graph_node_precision']:.3f}, recall {row['graph_node_recall']:.3f}, box IoU "
            f"{row['graph_box_iou']:.3f}, mIoU {row['graph_miou']:.3f}")
    return pd.DataFrame(rows)


def _mean(frame: pd.DataFrame, column: str) -> float:
    if column not in frame:
        return float("nan")
    values = pd.to_numeric(frame[column], errors="coerce")
    return float(values.mean()) if values.notna().any() else float("nan")


# ---------------------------------------------------------------------------- the board
def _options(value) -> dict:
    if isinstance(value, dict):
        return dict(value)
    if value is None or (isinstance(value, float) and value != value) or not str(value).strip():
        return {}
    return json.loads(value)


def _level(builder_options: dict) -> float:
    value = builder_options.get("level")
    if value is None or isinstance(value, bool):
        return float("nan")
    try:
        return float(value)
    except (TypeError, ValueError):
        return float("nan")


def _label(name, options: dict) -> str:
    from sgbench.registry import with_options as _with_options

    return _with_options(name, options)


def _runs(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (config_hash, split) of ``frame`` with what the board groups by."""
    from sgbench.stats import split_labels

    f = frame.assign(_split=split_labels(frame))
    runs = f.drop_duplicates(["config_hash", "_split"]).copy()
    bopts = runs["builder_options"].map(_options)
    aopts = runs["agent_options"].map(_options)
    runs["level"] = [(_level(b) if name != "-" else float("nan")) for name, b in zip(runs["builder"], bopts)]
    runs["curve_builder"] = [_label(name, {k: v for k, v in b.items() if k != "level"})
                             for name, b in zip(runs["builder"], bopts)]
    runs["agent_label"] = [_label(a, o) for a, o in zip(runs["agent"], aopts)]
    runs["agent_base"] = [_label(a, {k: v for k, v in o.items() if k not in TRAIN_KEYS})
                          for a, o in zip(runs["agent"], aopts)]
    trained = runs["checkpoint"].notna() if "checkpoint" in runs else pd.Series(False, index=runs.index)
    runs["trained_on"] = [_label(o["train_builder"], o.get("train_builder_options") or {}) if "train_builder" in o
                          else "the evaluated graphs" if t else "-" for o, t in zip(aopts, trained)]
    runs["encoder_label"] = [_label(e, _options(o)) for e, o in zip(runs["encoder"], runs["encoder_options"])]
    runs["records"] = runs.apply(lambda r: int(((f["config_hash"] == r["config_hash"])
                                               & (f["_split"] == r["_split"])).sum()), axis=1)
    return runs.reset_index(drop=True)


CURVE_KEYS = ("protocol_version", "track", "task", "_split", "agent_label", "encoder_label", "curve_builder",
              "text_encoder", "budget")
REFERENCE_KEYS = ("protocol_version", "track", "task", "_split", "agent_base", "budget")


def _stats(frame: pd.DataFrame, config_hash: str, split: str, cache: dict):
    from sgbench.stats import row_seed, seed_aware, split_labels

    if (config_hash, split) not in cache:
        records = frame[(frame["config_hash"] == config_hash) & (split_labels(frame) == split)]
        cache[config_hash, split] = records, seed_aware(records, seed=row_seed(config_hash, split))
    return cache[config_hash, split]


def robustness_curves(frame: pd.DataFrame) -> pd.DataFrame:
    """The points of every curve in ``frame`` (records as :func:`sgbench.leaderboard.load_records`
    gives them): one row per (curve, level) with ``curve`` (a number), the curve's labels,
    ``level``, ``SR`` (seed-aware: the mean of per-seed rates), ``SR_lo``/``SR_hi`` (its 95%
    interval), ``seeds``, ``episodes``, the mean of each graph-quality column, ``collision`` and
    ``time_out`` (shares of the level's episodes), and the ``none``
    reference's ``none_SR``/``none_lo``/``none_hi``/``none_config`` (NaN/"" where none). Empty
    where no configuration has records at two levels or more."""
    from sgbench.protocol import scored_episodes

    if frame.empty or "builder_options" not in frame:
        return pd.DataFrame()
    frame = scored_episodes(frame)  # as the ordinary board counts them
    runs = _runs(frame)
    swept = runs[runs["level"].notna()]
    refs = runs[runs["encoder"].map(lambda e: str(e).split(" (")[0]) == "none"]
    rows, cache = [], {}
    curve_id = 0
    for key, g in swept.groupby(list(CURVE_KEYS), dropna=False, sort=True):
        if g["level"].nunique() < 2:
            continue
        first = g.iloc[0]
        ref = _reference(refs, first) if str(first["encoder"]).split(" (")[0] != "none" else None
        ref_cols = dict(none_SR=np.nan, none_lo=np.nan, none_hi=np.nan, none_config="", none_seeds=0)
        if ref is not None:
            _, r = _stats(frame, ref["config_hash"], ref["_split"], cache)
            ref_cols = dict(none_SR=r.SR, none_lo=r.SR_lo, none_hi=r.SR_hi, none_seeds=r.seeds,
                            none_config=f"{ref['agent_label']} / {ref['builder']} / {ref['encoder_label']}")
        for level, gl in g.groupby("level", sort=True):
            pick = gl.sort_values(["records", "config_hash"], ascending=[False, True]).iloc[0]
            records, s = _stats(frame, pick["config_hash"], pick["_split"], cache)
            row = dict(curve=curve_id, protocol_version=str(first["protocol_version"]), track=first["track"],
                       task=first["task"], split=first["_split"], agent=first["agent_base"],
                       trained_on=first["trained_on"], encoder=first["encoder_label"],
                       builder=first["curve_builder"], budget=int(first["budget"]), level=float(level),
                       SR=s.SR, SR_lo=s.SR_lo, SR_hi=s.SR_hi, seeds=s.seeds, episodes=len(records),
                       config_hash=pick["config_hash"])
            row.update({c: _mean(records, c) for c in GRAPH_QUALITY_COLUMNS})
            row.update(collision=_mean(records, "collision"), time_out=_mean(records, "time_out"))
            row.update(ref_cols)
            rows.append(row)
        curve_id += 1
    return pd.DataFrame(rows)


def _reference(refs: pd.DataFrame, run) -> pd.Series | None:
    same = refs
    for k in REFERENCE_KEYS:
        same = same[same[k].astype(str) == str(run[k])]
    if same.empty:
        return None
    plain = same["builder"].isin(["ground-truth", "-"]).map({True: 0, False: 1})
    order = same.assign(_plain=plain, _lv=same["level"].fillna(-1.0))
    return order.sort_values(["records", "_plain", "_lv", "config_hash"], ascending=[False, True, True, True]).iloc[0]


def falls_below_none(curves: pd.DataFrame) -> pd.DataFrame:
    """Per curve (graph encoders with a ``none`` reference): ``stops_level`` (the first level whose
    seed-aware interval no longer lies wholly above none's: where the encoder stops beating it; NaN if
    it beats it at every level), that level's ``stops_node_recall`` and ``stops_miou``;
    ``below_level`` (the first level whose
    SR is under none's; NaN if none is), that level's ``below_node_recall`` and ``below_miou``,
    ``cross_level`` / ``cross_node_recall`` / ``cross_miou`` (where the line from the last level
    at or above none's SR to the first under it meets it; the first level itself where it is
    under from the start), ``apart_level`` (the first level whose seed-aware interval lies wholly
    under none's) and ``verdict`` (words)."""
    if curves.empty:
        return pd.DataFrame()
    out = []
    for _, c in curves.groupby("curve", sort=True):
        c = c.sort_values("level").reset_index(drop=True)
        first = c.iloc[0]
        row = dict(task=first["task"], split=first["split"], agent=first["agent"], trained_on=first["trained_on"],
                   encoder=first["encoder"], builder=first["builder"], levels=", ".join(f"{v:g}" for v in c["level"]),
                   seeds=int(c["seeds"].max()), none_SR=first["none_SR"], none_config=first["none_config"],
                   SR_first=c["SR"].iloc[0], SR_last=c["SR"].iloc[-1])
        nan = float("nan")
        row.update(below_level=nan, below_node_recall=nan, below_miou=nan, cross_level=nan, cross_node_recall=nan,
                   cross_miou=nan, apart_level=nan, stops_level=nan, stops_node_recall=nan, stops_miou=nan)
        ref = first["none_SR"]
        if str(first["encoder"]).split(" (")[0] == "none":
            row["verdict"] = "the reference (graph-free)"
        elif ref != ref:
            row["verdict"] = "no `none` records of this agent, budget, task and split"
        else:
            under = np.flatnonzero(c["SR"].to_numpy() < ref)
            apart = np.flatnonzero(c["SR_hi"].to_numpy() < first["none_lo"])
            not_above = np.flatnonzero(~(c["SR_lo"].to_numpy() > first["none_hi"]))
            if len(apart):
                row["apart_level"] = float(c["level"].iloc[apart[0]])
            if not len(not_above):
                beats = f"beats none at every level (up to {c['level'].iloc[-1]:g})"
            else:
                k = int(not_above[0])
                stop = c.iloc[k]
                row.update(stops_level=float(stop["level"]), stops_node_recall=stop["graph_node_recall"],
                           stops_miou=stop["graph_miou"])
                beats = (f"beats none up to level {c['level'].iloc[k - 1]:g}" if k else
                         "never beats none (the intervals meet from the first level)")
            if not len(under):
                row["verdict"] = beats if not len(not_above) else \
                    f"{beats}; at or above none at every level (up to {c['level'].iloc[-1]:g})"
            else:
                j = int(under[0])
                b = c.iloc[j]
                row.update(below_level=float(b["level"]), below_node_recall=b["graph_node_recall"],
                           below_miou=b["graph_miou"])
                if j == 0:
                    row.update(cross_level=float(b["level"]), cross_node_recall=b["graph_node_recall"],
                               cross_miou=b["graph_miou"])
                    row["verdict"] = f"{beats}; under none from the first level ({b['level']:g})"
                else:
                    a = c.iloc[j - 1]
                    t = (a["SR"] - ref) / (a["SR"] - b["SR"])
                    row.update(cross_level=a["level"] + t * (b["level"] - a["level"]),
                               cross_node_recall=a["graph_node_recall"] + t * (b["graph_node_recall"]
                                                                               - a["graph_node_recall"]),
                               cross_miou=a["graph_miou"] + t * (b["graph_miou"] - a["graph_miou"]))
                    row["verdict"] = f"{beats}; falls under none between levels {a['level']:g} and {b['level']:g}"
        out.append(row)
    return pd.DataFrame(out)


def _pct(v) -> str:
    return "" if v != v else f"{100 * v:.1f}"


def _q(v) -> str:
    return "" if v != v else f"{v:.3f}"


def _lv(v) -> str:
    return "" if v != v else f"{v:.2f}".rstrip("0").rstrip(".")


def _at_level(verdict, name: str) -> str:
    """A verdict's ``<name>_level`` with its node recall and mIoU, "level (recall, mIoU)"; "" where none."""
    level = verdict[f"{name}_level"]
    if level != level:
        return ""
    return f"{_lv(level)} ({_q(verdict[f'{name}_node_recall'])}, {_q(verdict[f'{name}_miou'])})"


def markdown(curves: pd.DataFrame, verdicts: pd.DataFrame, image: str = "robustness.png") -> str:
    """``robustness.md``: where each encoder falls below ``none``, the plot, then every point."""
    lines = ["# Robustness: success rate against graph quality", "",
             "Each curve is one agent and encoder evaluated on the `noisy` builder's graphs at several severity "
             "levels (`sgbench robustness`; level 0: ground truth, 1: the builder's default noise, 2: twice it; "
             "from 10 on, every object is missed and the graph holds false positives only; "
             "`sgbench/builders/noisy.py`). Graph quality is the mean over the level's episodes of the quality of "
             "the graph each episode's agent saw, as `sgbench graph-quality` scores it (node recall: objects found "
             "with their tag and box IoU >= 0.25; mIoU: semantic segmentation of the ground-truth box surfaces; "
             "`sgbench/quality.py`). SR is the seed-aware mean with its 95% interval (`sgbench/stats.py`). On "
             "protocol v2 every figure counts the scored episodes only (the start beyond the success distance "
             "plus 0.25 m), as the ordinary board does. The "
             "reference is the graph-free `none` encoder of the same agent, budget, task and split, whose SR does "
             "not depend on the graph. Success rates in %.", "",
             "## Where each encoder stops beating `none`", "",
             "'stops beating none at level': the first level whose seed-aware interval no longer lies wholly above "
             "none's (with that level's node recall and mIoU); 'first level under none': the first level whose SR "
             "is below none's; 'crossing': where the line between the levels around it meets none's SR; 'intervals "
             "apart from': the first level whose seed-aware interval lies wholly below none's.", "",
             "| task | split | agent | trained on | encoder | builder | levels | seeds | none SR | SR at first / last "
             "level | stops beating none at level (node recall, mIoU) | first level under none (node recall, mIoU) "
             "| crossing: level (node recall, mIoU) | intervals apart from level | verdict |",
             "|" + "---|" * 15]
    for _, r in verdicts.iterrows():
        stops, below, cross = (_at_level(r, name) for name in ("stops", "below", "cross"))
        lines.append("| " + " | ".join([
            str(r["task"]), str(r["split"]), str(r["agent"]), str(r["trained_on"]), str(r["encoder"]),
            str(r["builder"]), str(r["levels"]), str(r["seeds"]), _pct(r["none_SR"]),
            f"{_pct(r['SR_first'])} / {_pct(r['SR_last'])}", stops, below, cross, _lv(r["apart_level"]),
            str(r["verdict"])]) + " |")
    lines += ["", f"![robustness]({image})", "", "## Every point", "",
              "How the other episodes end: 'collisions' and 'time-outs' are shares of the level's episodes (%).", "",
              "| task | split | agent | trained on | encoder | builder | level | SR [seed-aware 95%] | collisions | "
              "time-outs | seeds | episodes | node precision | node recall | box IoU | mIoU | none SR [95%] |",
              "|" + "---|" * 17]
    for _, r in curves.sort_values(["curve", "level"]).iterrows():
        none = ("" if r["none_SR"] != r["none_SR"] else
                f"{_pct(r['none_SR'])} [{_pct(r['none_lo'])}, {_pct(r['none_hi'])}]")
        lines.append("| " + " | ".join([
            str(r["task"]), str(r["split"]), str(r["agent"]), str(r["trained_on"]), str(r["encoder"]),
            str(r["builder"]), _lv(r["level"]), f"{_pct(r['SR'])} [{_pct(r['SR_lo'])}, {_pct(r['SR_hi'])}]",
            _pct(r["collision"]), _pct(r["time_out"]), str(r["seeds"]), str(r["episodes"]),
            _q(r["graph_node_precision"]), _q(r["graph_node_recall"]),
            _q(r["graph_box_iou"]), _q(r["graph_miou"]), none]) + " |")
    return "\n".join(lines) + "\n"


def plot(curves: pd.DataFrame, path: Path) -> Path:
    """``robustness.png``: one row of panels per (task, track, split, protocol): SR against the
    level, node recall and mIoU, one line per curve with its seed-aware band, the ``none``
    references as dashed lines with their bands."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sgbench.files import write_atomic as _atomic

    groups = list(curves.groupby(["protocol_version", "track", "task", "split"], sort=True))
    axes_spec = [("level", "noise level (0: ground truth, 1: default noise)")] + list(QUALITY_AXES)
    fig, axes = plt.subplots(len(groups), len(axes_spec), figsize=(4.2 * len(axes_spec), 3.6 * len(groups)),
                             squeeze=False)
    # one colour per agent and encoder, one line style per training graphs, the same in every row
    palette = plt.get_cmap("tab10").colors
    colours = {k: palette[i % len(palette)] for i, k in enumerate(
        sorted({(a, e) for a, e in zip(curves["agent"], curves["encoder"])}))}
    trained = sorted(set(curves["trained_on"]), key=lambda t: (t != "ground-truth", t))
    styles = {t: (("-", "o"), ("-.", "s"), (":", "^"))[min(i, 2)] for i, t in enumerate(trained)}
    for row, ((version, track, task, split), g) in enumerate(groups):
        for curve, c in g.groupby("curve", sort=True):
            c = c.sort_values("level")
            first = c.iloc[0]
            label = f"{first['agent']} (trained on {first['trained_on']}) / {first['encoder']}"
            colour, (ls, marker) = colours[(first["agent"], first["encoder"])], styles[first["trained_on"]]
            for col, (x, xlabel) in enumerate(axes_spec):
                ax = axes[row, col]
                xs = pd.to_numeric(c[x], errors="coerce")
                ok = xs.notna().to_numpy()
                if not ok.any():
                    continue
                ax.plot(xs[ok], c["SR"][ok], marker=marker, ms=3.5, color=colour, ls=ls,
                        label=label if col == 0 else None)
                ax.fill_between(xs[ok], c["SR_lo"][ok], c["SR_hi"][ok], color=colour, alpha=0.12)
        refs = g.dropna(subset=["none_SR"]).drop_duplicates("none_config")
        for _, r in refs.iterrows():
            for col in range(len(axes_spec)):
                ax = axes[row, col]
                ax.axhline(r["none_SR"], color="black", ls="--", lw=1.0,
                           label=f"none: {r['none_config']}" if col == 0 else None)
                ax.axhspan(r["none_lo"], r["none_hi"], color="black", alpha=0.06)
        for col, (x, xlabel) in enumerate(axes_spec):
            ax = axes[row, col]
            ax.set_xlabel(xlabel)
            ax.set_ylim(-0.02, 1.02)
            if col == 0:
                ax.set_ylabel("success rate (seed-aware 95%)")
                ax.legend(fontsize=6.5, loc="best")
            ax.set_title(f"{task} ({track}, v{version}{', ' + split if split else ''})", fontsize=9)
    fig.tight_layout()
    _atomic(path, lambda tmp: fig.savefig(tmp, dpi=110, format="png"))
    plt.close(fig)
    return path


def write_robustness(frame: pd.DataFrame, out_dir: str | Path) -> tuple[list[Path], str]:
    """``robustness.md``, ``robustness.csv`` and ``robustness.png`` in ``out_dir`` where ``frame``
    holds curves; returns the files and the Markdown (both empty where it holds none)."""
    from sgbench.files import write_atomic as _atomic

    curves = robustness_curves(frame)
    if curves.empty:
        return [], ""
    out = Path(out_dir)
    verdicts = falls_below_none(curves)
    text = markdown(curves, verdicts)
    md, csv = out / "robustness.md", out / "robustness.csv"
    _atomic(md, lambda tmp: Path(tmp).write_text(text))
    _atomic(csv, lambda tmp: curves.to_csv(tmp, index=False))
    png = plot(curves, out / "robustness.png")
    return [md, csv, png], text
