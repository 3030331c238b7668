"""The SGN-CIRL paper's Tables II and III beside the protocol-v1 rows that correspond to them.

The paper reports success rates at fixed start distances (2.0 / 2.4 m in Table II, 3.0 m in
Table III), each from one trained model, without intervals. Its scenes are protocol v1's tasks:
the simple stage is ``pole``, the complex stage ``two-wall``, the randomly placed obstacles
``random-chairs``. Each paper row is set against the v1 board's ground-truth row of the same
encoder for each agent (``sac-cirl``: the paper's method at about 2% of its budget; ``dagger``:
the imitation recipe, not the paper's method), at the same distance: SR over that distance's
episodes of every seed, with a seed-aware 95% interval (:func:`sgbench.stats.seed_aware` on those
episodes alone). Only standard rows count: default text encoder, no agent options, the standard
budget, ground-truth graphs without options.

What the paper's rows are and ours are not (also in ``baselines/sac-cirl.toml``):

- Table II's top half and Table III's first row are "RL" *without* the control module; ``sac-cirl``
  always has it (30% of its episodes), as in Table II's bottom half and Table III's second row.
- The paper's graphs in Table II come from its detector (BBQ / ConceptGraphs); ours here are
  ground truth. Table III's are ground truth, as here.
- The paper trains 500,000-650,000 steps; ``sac-cirl``'s standard budget is 18,000.
"""

from __future__ import annotations

from dataclasses import dataclass

import pandas as pd

from sgbench.stats import row_seed, seed_aware
from sgbench.text import DEFAULT_TEXT_ENCODER

AGENTS = ("sac-cirl", "dagger")
"""The agents set against the paper's rows, in column order."""


@dataclass(frozen=True)
class PaperRow:
    """One row of the paper's Table II or III: success rates (%) by start distance (m)."""

    table: str
    stage: str
    model: str
    task: str
    encoder: str
    success: tuple[tuple[float, float], ...]
    """((distance in m, SR in %), ...) as printed."""


PAPER_ROWS = (
    PaperRow("II", "simple stage, without the control module", "RL with scene graph", "pole", "scene",
             ((2.0, 75.0), (2.4, 71.0))),
    PaperRow("II", "simple stage, without the control module", "RL without scene graph", "pole", "none",
             ((2.0, 55.0), (2.4, 52.0))),
    PaperRow("II", "complex stage, with the control module", "SGN-CIRL (scene)", "two-wall", "scene",
             ((2.0, 84.0), (2.4, 81.0))),
    PaperRow("II", "complex stage, with the control module", "SGN-CIRL (target)", "two-wall", "target",
             ((2.0, 72.0), (2.4, 66.0))),
    PaperRow("II", "complex stage, with the control module", "SGN-CIRL without scene graph", "two-wall", "none",
             ((2.0, 67.0), (2.4, 59.0))),
    PaperRow("III", "randomly placed obstacles (ground-truth graphs)", "RL with scene graph", "random-chairs",
             "scene", ((3.0, 21.0),)),
    PaperRow("III", "randomly placed obstacles (ground-truth graphs)", "SGN-CIRL (ground truth graphs)",
             "random-chairs", "scene", ((3.0, 82.0),)),
)


def _standard_rows(frame: pd.DataFrame) -> pd.DataFrame:
    """Records of standard v1 state-track ground-truth rows (see the module docstring)."""
    if frame.empty:
        return frame

    def column(name, default):  # records of older schemas (and synthetic ones) may lack a column
        return frame[name].fillna(default) if name in frame else pd.Series(default, index=frame.index)

    unset = ("", "{}")
    keep = ((frame["protocol_version"].astype(str) == "1") & (frame["track"] == "state")
            & (frame["builder"] == "ground-truth") & column("builder_options", "").isin(unset)
            & column("agent_options", "").isin(unset) & column("encoder_options", "").isin(unset)
            & (column("text_encoder", DEFAULT_TEXT_ENCODER) == DEFAULT_TEXT_ENCODER)
            & (frame["budget"] == frame["standard_budget"]))
    return frame[keep]


def paper_comparison(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per (paper row, distance): the paper's SR and, per agent of :data:`AGENTS`, ours at that
    distance as fractions (``<agent>``, ``<agent>_lo``, ``<agent>_hi``, ``<agent>_seeds``; NaN and 0
    seeds where the board has no such row); empty where the records hold no such row at all."""
    records = _standard_rows(frame)
    if records.empty:
        return pd.DataFrame()
    rows = []
    for paper in PAPER_ROWS:
        for distance, sr in paper.success:
            row = dict(table=paper.table, stage=paper.stage, model=paper.model, task=paper.task,
                       encoder=paper.encoder, distance=distance, paper=sr / 100)
            for agent in AGENTS:
                sel = records[(records["task"] == paper.task) & (records["agent"] == agent)
                              & (records["encoder"] == paper.encoder)
                              & ((records["start_distance"] - distance).abs() < 1e-6)]
                if sel.empty or sel["config_hash"].nunique() != 1:
                    row.update({agent: float("nan"), f"{agent}_lo": float("nan"), f"{agent}_hi": float("nan"),
                                f"{agent}_seeds": 0})
                    continue
                stats = seed_aware(sel, seed=row_seed(f"{sel['config_hash'].iloc[0]}@{distance:g}"))
                row.update({agent: stats.SR, f"{agent}_lo": stats.SR_lo, f"{agent}_hi": stats.SR_hi,
                            f"{agent}_seeds": stats.seeds})
            rows.append(row)
    return pd.DataFrame(rows)


def paper_markdown(table: pd.DataFrame) -> str:
    """The comparison as a Markdown table (percentages)."""
    def cell(r, agent):
        if not r[f"{agent}_seeds"]:
            return "not run"
        sr, lo, hi = (100 * r[f"{agent}{part}"] for part in ("", "_lo", "_hi"))
        return f"{sr:.1f} [{lo:.1f}, {hi:.1f}] ({r[f'{agent}_seeds']})"

    head = ("| table | the paper's stage | the paper's model | task | encoder | start (m) | paper SR | "
            + " | ".join(f"`{a}` SR [seed-aware 95%] (seeds)" for a in AGENTS) + " |")
    lines = [head, "|" + "---|" * (7 + len(AGENTS))]
    for _, r in table.iterrows():
        lines.append(f"| {r['table']} | {r['stage']} | {r['model']} | `{r['task']}` | `{r['encoder']}` | "
                     f"{r['distance']:g} | {100 * r['paper']:.0f} | " + " | ".join(cell(r, a) for a in AGENTS) + " |")
    return "\n".join(lines)
