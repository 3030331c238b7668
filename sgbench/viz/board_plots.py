"""The leaderboard's figures, in one style across every board (the robustness figure's).

- :func:`plot_board`: one board's success rate (%) against the start distance R (m), one line
  per learned row, its **seed-aware** 95% band per distance bin (:func:`sgbench.stats.seed_aware`
  of the row's records at that distance), the oracle (the ceiling) and the graph-free floor
  (:func:`sgbench.stats.is_floor_candidate`: the best row that sees no graph and no target) as
  black reference lines, x ticks at the protocol's start distances; on protocol v2 the starts
  that are not scored (:func:`sgbench.protocol.is_scored`: inside the success distance + 0.25 m)
  are shaded grey. The other graph-free reference agents (spin, sweep, random, ...) are on the
  board's table, not in its figure.
- :func:`plot_summary`: one protocol's headline, rliable's interval-estimate plot: per task a
  panel, per row a horizontal bar from the seed-aware interval's low to high end with the SR as
  a tick (``rliable.plot_utils.plot_interval_estimates``).

Colours are fixed per encoder (:data:`ENCODER_COLOURS`, the same in every figure), line styles
per builder (:data:`BUILDER_STYLES`), markers per agent (:data:`AGENT_MARKERS`). Every figure is
written as SVG and as PNG at :data:`DPI`, atomically, byte-stable for the same input (no date in
the SVG, a fixed hash salt), so a recompiled board changes only where its numbers do.
"""

from __future__ import annotations

import zlib
from pathlib import Path

import numpy as np
import pandas as pd

ENCODER_COLOURS = {
    "attention": "#0072B2",  # blue (Okabe-Ito: readable in grey and for colour-blind readers)
    "target": "#009E73",     # green
    "scene": "#E69F00",      # orange
    "none": "#CC79A7",       # reddish purple
    "-": "#555555",          # reference agents (no encoder)
}
"""One colour per graph encoder, fixed across every figure of every board."""
OTHER_COLOURS = ("#D55E00", "#56B4E9", "#8C564B", "#F0E442", "#7F7F7F", "#17BECF")
"""Colours of encoders not in :data:`ENCODER_COLOURS` (plugins), chosen by the name's CRC32."""
BUILDER_STYLES = {"ground-truth": "-", "noisy": "--", "perception": ":", "-": "-"}
"""One line style per scene-graph builder (its name without options); others: dash-dot."""
AGENT_MARKERS = {"dagger": "o", "sac-cirl": "s", "oracle": "", "prior-goal": "v", "prior-search": "^",
                 "spin": "P", "sweep": "X", "random": "D", "greedy": "*"}
"""One marker per agent (its name without options); others: a pentagon."""
ENCODER_ORDER = ("attention", "target", "scene", "none", "-")
"""Legend and summary order of the encoders (others after, alphabetically)."""
BUILDER_ORDER = ("ground-truth", "noisy", "perception", "-")
DPI = 200
"""Print resolution of the PNG figures (dots per inch)."""
WIDTH_IN, HEIGHT_IN = 5.6, 4.0
"""A board figure's axes area (inches); the legend goes to its right, the saved figure is cropped to both."""
NOT_SCORED_COLOUR = "#DDDDDD"


def base_name(name) -> str:
    """``noisy (level=1.0)`` -> ``noisy``."""
    return str(name).split(" (")[0]


def encoder_colour(encoder) -> str:
    """The fixed colour of an encoder name (options ignored)."""
    name = base_name(encoder)
    if name in ENCODER_COLOURS:
        return ENCODER_COLOURS[name]
    return OTHER_COLOURS[zlib.crc32(name.encode()) % len(OTHER_COLOURS)]


def builder_style(builder) -> str:
    return BUILDER_STYLES.get(base_name(builder), "-.")


def agent_marker(agent) -> str:
    return AGENT_MARKERS.get(base_name(agent), "p")


def _order(values, order) -> tuple:
    name = base_name(values)
    return (order.index(name) if name in order else len(order), str(values))


def row_label(row) -> str:
    return f"{row['agent']} / {row['builder']} / {row['encoder']}"


def _is_reference(row) -> bool:
    return base_name(row["encoder"]) == "-"


def _full_set_records(records: pd.DataFrame) -> pd.DataFrame:
    """The records of the seeds that played the whole episode set (a partial seed is a row of its own)."""
    if "set_size" not in records or records.empty:
        return records
    size = pd.to_numeric(records["set_size"], errors="coerce").fillna(0).max()
    if size <= 0:
        return records
    per_seed = records.groupby("seed")["episode_id"].transform("nunique")
    full = records[per_seed >= size]
    return full if len(full) else records


def distance_curve(records: pd.DataFrame, config_hash: str, split: str = "") -> pd.DataFrame:
    """One row's SR per start distance with its seed-aware 95% interval (fractions): columns
    ``distance`` (m), ``SR``, ``lo``, ``hi``, ``episodes`` (per seed), ``seeds``."""
    from sgbench.stats import CONFIDENCE, REPS, bootstrap_per_seed_rates, row_seed, score_array

    out = []
    tail = 100 * (1 - CONFIDENCE) / 2
    for level, at in records.groupby(records["start_distance"].astype(float).round(6)):
        # sgbench.stats.seed_aware's SR and interval (the same draws), without its IQM
        arr = score_array(at)
        replicates = bootstrap_per_seed_rates(arr, REPS, row_seed(config_hash, f"{split}@{level:g}")).mean(axis=1)
        lo, hi = np.percentile(replicates, [tail, 100 - tail])
        out.append(dict(distance=float(level), SR=float(arr.scores.mean()), lo=float(lo), hi=float(hi),
                        seeds=len(arr.seeds), episodes=at["episode_id"].nunique()))
    return pd.DataFrame(out, columns=["distance", "SR", "lo", "hi", "seeds", "episodes"])


def board_curves(table: pd.DataFrame, records: pd.DataFrame) -> dict:
    """{config_hash: :func:`distance_curve`} of one board's full-set rows (``table``: its rows as
    :func:`sgbench.leaderboard.leaderboard_tables` gives them; ``records``: its per-episode records,
    every start distance)."""
    curves = {}
    split = str(table["split"].iloc[0]) if "split" in table and len(table) else ""
    for _, row in table.iterrows():
        if bool(row.get("partial", False)):
            continue
        mine = _full_set_records(records[records["config_hash"] == row["config_hash"]])
        if not mine.empty:
            curves[row["config_hash"]] = distance_curve(mine, row["config_hash"], split)
    return curves


def _floor_row(table: pd.DataFrame):
    """The board's floor row (its ``floor`` column names it), or None."""
    from sgbench.stats import is_floor_candidate

    if "floor" not in table or table.empty or not str(table["floor"].iloc[0]):
        return None
    for _, row in table.iterrows():
        if is_floor_candidate(row) and row_label(row) == str(row["floor"]):
            return row
    return None


def _pyplot():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt



def style_success_axes(ax, xlabel: str, title: str) -> None:
    """A success-rate figure's axes as every board figure has them: SR in % (0-100, ticks every 20)
    with the seed-aware band's label, ``xlabel``, a light horizontal grid, no top or right spine,
    ``title``."""
    ax.set_ylim(-2, 102)
    ax.set_yticks(range(0, 101, 20))
    ax.set_xlabel(xlabel)
    ax.set_ylabel("success rate (%), seed-aware 95% band")
    ax.grid(True, axis="y", alpha=0.25)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    ax.set_title(title, fontsize=10, pad=14)

def _save(fig, path: Path, **kwargs) -> list[Path]:
    """``path`` (.png, at :data:`DPI`) and its ``.svg`` sibling, each written atomically."""
    import matplotlib

    from sgbench.files import write_atomic as _atomic

    path = Path(path)
    svg = path.with_suffix(".svg")
    with matplotlib.rc_context({"svg.hashsalt": "sgbench", "svg.fonttype": "path"}):
        _atomic(svg, lambda tmp: fig.savefig(tmp, format="svg", metadata={"Date": None}, **kwargs))
    _atomic(path, lambda tmp: fig.savefig(tmp, format="png", dpi=DPI, metadata={"Software": None}, **kwargs))
    return [path, svg]


def plot_board(table: pd.DataFrame, records: pd.DataFrame, title: str, path: str | Path,
               protocol: str, task: str) -> list[Path]:
    """One board's figure (:func:`draw_board`): ``path`` (PNG) and the SVG beside it."""
    plt = _pyplot()
    fig = draw_board(table, records, title, protocol, task)
    written = _save(fig, Path(path), bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    return written


def draw_board(table: pd.DataFrame, records: pd.DataFrame, title: str, protocol: str, task: str):
    """One board's figure as a matplotlib Figure (see the module docstring).

    ``table``: the board's rows (one protocol, track, task and split); ``records``: its
    per-episode records with every start distance; ``protocol``: "1" or "2"."""
    from sgbench.protocol import min_scored_distance, success_distance_of
    from sgbench.sim.episode import DISTANCE_LEVELS

    plt = _pyplot()
    curves = board_curves(table, records)
    floor = _floor_row(table)
    fig, ax = plt.subplots(figsize=(WIDTH_IN, HEIGHT_IN))
    distances = sorted(set(DISTANCE_LEVELS) | {round(float(d), 6) for d in records["start_distance"]})
    left, right = distances[0] - 0.15, distances[-1] + 0.15
    if str(protocol) == "2":
        edge = min_scored_distance(success_distance_of(task))
        if edge > left:
            ax.axvspan(left, edge, color=NOT_SCORED_COLOUR, alpha=0.7, lw=0, zorder=0)
            ax.text((left + edge) / 2, 1.005, "not\nscored", transform=ax.get_xaxis_transform(), ha="center",
                    va="bottom", fontsize=7, color="#555555")
    rows = [r for _, r in table.iterrows() if r["config_hash"] in curves]
    oracle = [r for r in rows if base_name(r.get("agent_base", r["agent"])) == "oracle"]
    learned = sorted((r for r in rows if not _is_reference(r)
                      and (floor is None or r["config_hash"] != floor["config_hash"])),
                     key=lambda r: (_order(r["encoder"], ENCODER_ORDER), _order(r["builder"], BUILDER_ORDER),
                                    str(r["agent"])))
    for r in learned:
        c = curves[r["config_hash"]]
        colour = encoder_colour(r["encoder"])
        ax.plot(c["distance"], 100 * c["SR"], color=colour, ls=builder_style(r["builder"]),
                marker=agent_marker(r["agent"]), ms=4, lw=1.5, label=row_label(r), zorder=3)
        ax.fill_between(c["distance"], 100 * c["lo"], 100 * c["hi"], color=colour, alpha=0.12, lw=0, zorder=2)
    for r in oracle[:1]:
        c = curves[r["config_hash"]]
        ax.plot(c["distance"], 100 * c["SR"], color="black", lw=1.0, ls="-", label=f"oracle (ceiling): {row_label(r)}",
                zorder=4)
    if floor is not None and floor["config_hash"] in curves:
        c = curves[floor["config_hash"]]
        ax.plot(c["distance"], 100 * c["SR"], color="black", lw=1.2, ls=(0, (4, 2)),
                label=f"floor (best graph-free): {row_label(floor)}", zorder=4)
        ax.fill_between(c["distance"], 100 * c["lo"], 100 * c["hi"], color="black", alpha=0.08, lw=0, zorder=1)
    ax.set_xticks(distances)
    ax.set_xticklabels([f"{d:g}" for d in distances])
    ax.set_xlim(left, right)
    style_success_axes(ax, "start distance R from the target (m)", title)
    shown = {r["config_hash"] for r in oracle[:1]} | ({floor["config_hash"]} if floor is not None else set())
    others = sum(1 for r in rows if _is_reference(r) and r["config_hash"] not in shown)
    note = f"\n{others} other graph-free reference row(s): in the table" if others else ""
    if learned or oracle or floor is not None:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7.5, frameon=False,
                  title=f"agent / builder / encoder{note}", title_fontsize=7.5, alignment="left")
    return fig


def summary_rows(tables: dict, version: str, track: str, split: str | None) -> pd.DataFrame:
    """Every full-set row of one protocol and track (and split: v2's test), one per (task,
    configuration): columns task, label, encoder, SR, lo, hi (the seed-aware interval, fractions)."""
    out = []
    for (v, tr, task), table in sorted(tables.items()):
        if v != version or tr != track:
            continue
        rows = table if split is None or "split" not in table else table[table["split"] == split]
        for _, r in rows.iterrows():
            if bool(r.get("partial", False)) or "SR_seed_lo" not in r:
                continue
            out.append(dict(task=task, label=row_label(r), encoder=r["encoder"], builder=r["builder"],
                            agent=r["agent"], SR=r["SR"], lo=r["SR_seed_lo"], hi=r["SR_seed_hi"]))
    return pd.DataFrame(out, columns=["task", "label", "encoder", "builder", "agent", "SR", "lo", "hi"])


def plot_summary(tables: dict, version: str, track: str, split: str | None, path: str | Path,
                 title: str | None = None) -> list[Path]:
    """One protocol's summary (rliable's interval estimates: a panel per task, a bar per row):
    ``path`` (PNG) and its SVG; ``[]`` where no row has a seed-aware interval."""
    from rliable import plot_utils

    plt = _pyplot()
    rows = summary_rows(tables, version, track, split)
    if rows.empty:
        return []
    tasks = sorted(rows["task"].unique())
    first = rows.drop_duplicates("label").set_index("label")
    # the plot stacks the first row at the bottom: the reference agents, then the encoders, bottom up
    labels = sorted(first.index, key=lambda k: (_order(first.loc[k, "encoder"], ENCODER_ORDER),
                                                _order(first.loc[k, "builder"], BUILDER_ORDER),
                                                str(first.loc[k, "agent"])), reverse=True)
    point, interval = {}, {}
    for label in labels:
        mine = rows[rows["label"] == label].set_index("task").reindex(tasks)
        point[label] = 100 * mine["SR"].to_numpy(dtype=float)
        interval[label] = 100 * np.vstack([mine["lo"].to_numpy(dtype=float), mine["hi"].to_numpy(dtype=float)])
    colours = {label: encoder_colour(first.loc[label, "encoder"]) for label in labels}
    fig, axes = plot_utils.plot_interval_estimates(
        point, interval, metric_names=tasks, algorithms=labels, colors=colours, subfigure_width=3.2,
        row_height=0.32, xlabel="success rate (%), seed-aware 95% interval", xlabel_y_coordinate=-0.02)
    for ax in np.atleast_1d(axes):
        ax.set_xlim(-2, 102)
        ax.set_xticks(range(0, 101, 25))
        ax.title.set_fontsize(10)
        ax.tick_params(labelsize=8)
    for text in fig.texts:  # rliable's x label, sized for its own (larger) panels
        text.set_fontsize(9)
    if title:
        fig.suptitle(title, fontsize=10, y=1.0 + 0.2 / fig.get_figheight())
    written = _save(fig, Path(path), bbox_inches="tight")
    plt.close(fig)
    return written


def write_summaries(tables: dict, out_dir: str | Path) -> list[Path]:
    """``summary-<track>-v<version>[-test].png`` and ``.svg`` per protocol version and track of
    ``tables`` (protocol v2: its test split, the one to report) in ``out_dir``."""
    written = []
    for version, track in sorted({(v, tr) for v, tr, _ in tables}):
        has_split = any("split" in t for (v, tr, _), t in tables.items() if v == version and tr == track)
        split = "test" if has_split else None
        stem = f"summary-{track}-v{version}" + (f"-{split}" if split else "")
        what = f"protocol v{version}, {track} track" + (f", {split} split" if split else "")
        written += plot_summary(tables, version, track, split, Path(out_dir) / f"{stem}.png", title=what)
    return written
