"""A trained agent's learning curve: its success rate against training steps, from the records of
its training snapshots (:mod:`sgbench.training.snapshots`), one line per graph encoder.

- :func:`curve_table`: per (encoder, steps) the SR of the scored episodes
  (:func:`sgbench.leaderboard.scored_records`) with the seed- and layout-aware 95% interval
  (:func:`sgbench.stats.seed_aware`), in %;
- :func:`plot_learning_curve`: the figure, in the board figures' style
  (:mod:`sgbench.viz.board_plots`: its fixed encoder colours, line styles, markers and files), the
  standard budget marked with a vertical line.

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


def _steps_label(steps: int) -> str:
    return f"{steps / 1000:g}k" if steps >= 1000 else str(steps)


def plot_learning_curve(table: pd.DataFrame, title: str, path: str | Path, standard_budget: int | None = None,
                        note: str = "") -> list[Path]:
    """``path`` (PNG) and its SVG: SR (%) against training steps, one line per (agent, builder,
    encoder) of ``table`` (:func:`curve_table`) with its seed-aware band, x ticks at the steps
    played, a dotted vertical line at ``standard_budget``; ``note`` goes under the legend."""
    plt = _pyplot()
    fig, ax = plt.subplots(figsize=(WIDTH_IN, HEIGHT_IN))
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
