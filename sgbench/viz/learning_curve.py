"""A trained agent's learning curve: its success rate against training steps, from the records of
its training snapshots (:mod:`sgbench.training.snapshots`), one line per graph encoder.

- :func:`curve_table`: per (encoder, steps) the SR of the scored episodes
  (:func:`sgbench.leaderboard.scored_records`) with the seed- and layout-aware 95% interval
  (:func:`sgbench.stats.seed_aware`), in %;
- :func:`board_references`: what the curve is read against, from the board's own CSV of the same
  episode set: its floor (the best graph-free row) and the agent's published rows at the standard
  budget (all their seeds);
- :func:`plot_learning_curve`: the figure, in the board figures' style
  (:mod:`sgbench.viz.board_plots`: its fixed encoder colours, line styles, markers and files), the
  standard budget marked with a vertical line, the floor as a grey band and the published rows as
  open markers with their intervals.

A snapshot's records carry its steps as their ``budget`` (the snapshot's sidecar says so), so
the records alone place a point on the steps axis.
"""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from sgbench.viz.board_plots import (ENCODER_ORDER, HEIGHT_IN, WIDTH_IN, _order, _pyplot, _save, agent_marker,
                                     builder_style, encoder_colour, style_success_axes)

COLUMNS = ("agent", "builder", "encoder", "steps", "seeds", "episodes", "SR", "SR_lo", "SR_hi", "per_seed", "basis")
""":func:`curve_table`'s columns: ``steps`` (environment steps of training), ``episodes`` (scored
episodes per seed), ``SR``, ``SR_lo``, ``SR_hi`` (%, the seed-aware 95% interval), ``per_seed`` (each
seed's SR, %, ``" / "``-joined), ``basis`` (what the interval resamples)."""


def curve_table(records: pd.DataFrame, version: str, task: str) -> pd.DataFrame:
    """One row per (agent, builder, encoder, steps) of ``records`` (one task's, of protocol ``version``
    and one split, each seed's records a whole episode set): the SR of the scored episodes and its
    seed-aware 95% interval, in %, ordered by encoder (the boards' order) and steps."""
    from sgbench.leaderboard import scored_records
    from sgbench.stats import seed_aware

    rows = []
    scored = scored_records(records, str(version), task)
    for (agent, builder, encoder, steps), g in scored.groupby(["agent", "builder", "encoder", "budget"]):
        stats = seed_aware(g)
        rows.append(dict(agent=agent, builder=builder, encoder=encoder, steps=int(steps), seeds=stats.seeds,
                         episodes=int(len(g) / max(stats.seeds, 1)), SR=100 * stats.SR, SR_lo=100 * stats.SR_lo,
                         SR_hi=100 * stats.SR_hi, per_seed=" / ".join(f"{100 * v:.1f}" for v in stats.per_seed),
                         basis=stats.basis))
    table = pd.DataFrame(rows, columns=list(COLUMNS))
    if table.empty:
        return table
    order = table.apply(lambda r: (_order(r["encoder"], ENCODER_ORDER), str(r["builder"]), str(r["agent"]), r["steps"]),
                        axis=1)
    return table.iloc[sorted(range(len(table)), key=lambda i: order.iloc[i])].reset_index(drop=True)


def board_references(board_csv: str | Path, agent: str, builder: str) -> tuple[dict | None, pd.DataFrame]:
    """From a board's CSV (``sgbench leaderboard``'s ``<task>-state-v1.csv`` or
    ``<task>-state-v2-<split>.csv``): its floor as ``{"name", "SR", "lo", "hi"}`` (%; None where the
    board has none) and ``agent``'s ``builder`` rows, one per encoder: ``encoder``, ``SR``, ``lo``,
    ``hi`` (%, the seed-aware interval), ``seeds``, ``budget``. Both empty where there is no CSV."""
    columns = ["encoder", "SR", "lo", "hi", "seeds", "budget"]
    path = Path(board_csv)
    if not path.exists():
        return None, pd.DataFrame(columns=columns)
    board = pd.read_csv(path)
    floor = None
    has_floor = {"floor", "floor_SR", "floor_lo", "floor_hi"} <= set(board.columns)
    named = board.dropna(subset=["floor", "floor_SR"]) if has_floor else board.iloc[:0]
    if len(named):
        first = named.iloc[0]
        floor = dict(name=str(first["floor"]).replace(" / - / -", ""), SR=100 * float(first["floor_SR"]),
                     lo=100 * float(first["floor_lo"]), hi=100 * float(first["floor_hi"]))
    mine = board[(board["agent"] == agent) & (board["builder"] == builder)]
    rows = pd.DataFrame({"encoder": mine["encoder"], "SR": 100 * mine["SR"], "lo": 100 * mine["SR_seed_lo"],
                         "hi": 100 * mine["SR_seed_hi"], "seeds": mine["seeds"].astype(int),
                         "budget": mine["budget"].astype(int)}, columns=columns)
    return floor, rows.reset_index(drop=True)


def _steps_label(steps: int) -> str:
    return f"{steps / 1000:g}k" if steps >= 1000 else str(steps)


def plot_learning_curve(table: pd.DataFrame, title: str, path: str | Path, standard_budget: int | None = None,
                        note: str = "", floor: dict | None = None,
                        board_rows: pd.DataFrame | None = None) -> list[Path]:
    """``path`` (PNG) and its SVG: SR (%) against training steps, one line per (agent, builder,
    encoder) of ``table`` (:func:`curve_table`) with its seed-aware band, x ticks at the steps
    played, a dotted vertical line at ``standard_budget``; ``floor`` (:func:`board_references`) a
    grey dashed line with its band, ``board_rows`` (of the encoders drawn) open markers with their
    intervals at their budget; ``note`` goes under the legend."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(WIDTH_IN, HEIGHT_IN))
    if floor is not None:
        ax.axhspan(floor["lo"], floor["hi"], color="0.6", alpha=0.18, lw=0, zorder=1)
        ax.axhline(floor["SR"], color="0.45", lw=1.0, ls="--", zorder=1,
                   label=f"the board's floor: {floor['name']} {floor['SR']:.1f}%")
    drawn = set(table["encoder"]) if len(table) else set()
    for _, row in (board_rows if board_rows is not None else pd.DataFrame()).iterrows():
        if row["encoder"] not in drawn:
            continue
        ax.errorbar([row["budget"]], [row["SR"]], yerr=[[row["SR"] - row["lo"]], [row["hi"] - row["SR"]]], fmt="o",
                    mfc="white", mec=encoder_colour(row["encoder"]), ecolor=encoder_colour(row["encoder"]), ms=6,
                    capsize=3, lw=1.0, zorder=4,
                    label=f"the board's {row['encoder']} row ({int(row['seeds'])} seeds) {row['SR']:.1f}%")
    for (agent, builder, encoder), g in table.groupby(["agent", "builder", "encoder"], sort=False):
        g = g.sort_values("steps")
        colour = encoder_colour(encoder)
        ax.plot(g["steps"], g["SR"], color=colour, ls=builder_style(builder), marker=agent_marker(agent), ms=4, lw=1.5,
                label=f"{agent} / {builder} / {encoder}", zorder=3)
        ax.fill_between(g["steps"], g["SR_lo"], g["SR_hi"], color=colour, alpha=0.12, lw=0, zorder=2)
    steps = sorted(set(int(s) for s in table["steps"]))
    if standard_budget is not None:
        ax.axvline(standard_budget, color="black", lw=1.0, ls=":", zorder=1,
                   label=f"standard budget ({_steps_label(int(standard_budget))} steps)")
    ticks = sorted(set(steps) | ({int(standard_budget)} if standard_budget is not None else set()))
    if ticks:
        ax.set_xticks(ticks)
        ax.set_xticklabels([_steps_label(s) for s in ticks], fontsize=8)
        span = max(ticks[-1] - ticks[0], ticks[-1] * 0.1, 1)
        ax.set_xlim(max(0, ticks[0] - 0.04 * span), ticks[-1] + 0.04 * span)
    style_success_axes(ax, "training steps (environment steps)", title)
    if len(table) or standard_budget is not None:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), fontsize=7.5, frameon=False,
                  title="agent / builder / encoder" + (f"\n{note}" if note else ""), title_fontsize=7.5,
                  alignment="left")
    written = _save(fig, Path(path), bbox_inches="tight", pad_inches=0.08)
    plt.close(fig)
    return written
