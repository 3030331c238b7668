"""``sgbench validity``: does a v2 episode set need the scene graph? The floor, measured per task and split.

Per frozen v2 set (val and test):

- **scored** episodes: those whose start lies more than the success distance plus
  :data:`sgbench.protocol.SCORING_MARGIN` from the goal (:func:`sgbench.protocol.is_scored`);
  every number below counts them only;
- **ambiguous**: the goal lies farther than the success distance (1.1 m) from the command's
  most likely goal over train layouts (:func:`sgbench.agents.prior_goal.goal_prior`): the
  best single guess of an agent without the graph misses it;
- **blocked**: the chair-free planner path from the start to the goal meets a chair
  (:func:`sgbench.sim.layouts.blocked_by_chairs`): an agent that ignores chairs runs into one;
- the **reference family**, each played through ``sgbench evaluate`` (records resume and land
  on the board): the graph-free agents of :mod:`sgbench.agents.reference` (``spin``,
  ``sweep``, ``prior-search``; each with its setting chosen on val, :data:`REFERENCE_SETTINGS`),
  ``prior-goal`` (graph-free, but it knows the floor plan: marked), and the ``oracle``
  (planner on the true map: the ceiling, never in the floor); plus the learned ``none`` rows
  of every trainable agent found in the committed records (``leaderboard/v2/records``);
- the **floor**: the best SR of the family but the oracle, with its seed- and layout-aware 95%
  interval (:func:`sgbench.stats.seed_aware`). A graph encoder beats the floor when its own
  interval lies wholly above the floor's (the boards' *vs floor*).

A set is *valid* when the floor is at most :data:`MAX_FLOOR_SR` and, on a chair task, chairs
block at least :data:`MIN_BLOCKED` of the scored episodes' chair-free paths.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

MAX_FLOOR_SR = 0.5
"""A v2 set is valid when the floor scores at most this (the oracle: 100%)."""
MIN_BLOCKED = 0.3
"""...and, on a chair task, chairs block at least this share of chair-free paths."""
FAMILY = ("spin", "sweep", "prior-search", "prior-goal", "oracle")
"""The reference agents ``validity`` plays (the learned ``none`` rows come from the records)."""
KNOWS = {"spin": "nothing", "sweep": "pose", "prior-search": "pose, command, train layouts",
         "prior-goal": "pose, command, train layouts, floor plan", "oracle": "floor plan, target (ceiling)"}
"""What each reference agent sees beyond its velocity (none sees the graph)."""
REFERENCE_SETTINGS: dict[str, dict[str, dict]] = {
    "pole": {"sweep": {"leg": 1.0}, "prior-search": {"points": 3, "speed": 1.0}},
    "two-wall": {"sweep": {"leg": 0.5}, "prior-search": {"points": 1}},
    "random-chairs": {"sweep": {"leg": 0.5}, "prior-search": {"points": 3}},
}
"""Per task, the options of the reference agents that have any: each the best on the task's **val**
set of the settings ``scripts/tune-reference.sh`` plays, ties to fewer points, then the default speed
(never chosen on test; the table: ``leaderboard/v2/reference-tuning.md``)."""
COMMITTED_V2 = Path(__file__).resolve().parents[1] / "leaderboard" / "v2" / "records"


def episode_validity(task: str, split: str = "test", episodes: int | None = None) -> pd.DataFrame:
    """Per episode of ``task``'s v2 ``split`` set (``episodes``: its representative subset of that many):
    id, layout, distance, ``scored``, ``ambiguous``, ``blocked``."""
    from sgbench.agents.prior_goal import goal_prior
    from sgbench.protocol import is_scored, load_episode_set, representative_subset
    from sgbench.sim.layouts import blocked_by_chairs, make_layout
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, 2)
    played = load_episode_set(spec.name, protocol="2", split=split).episodes
    if episodes is not None:
        played = representative_subset(played, episodes)
    prior = goal_prior(spec)
    rows = []
    for ep in played:
        layout = make_layout(spec, ep.layout)
        target = layout.targets[ep.target_index]
        gx, gy, _ = prior[target.command]
        miss = float(np.hypot(gx - target.position[0], gy - target.position[1]))
        rows.append(dict(episode_id=ep.id, layout=ep.layout, start_distance=ep.distance,
                         scored=bool(is_scored(ep.distance, spec.episode.success_distance)), prior_miss=miss,
                         ambiguous=miss > spec.episode.success_distance,
                         blocked=blocked_by_chairs(layout, ep.start_pose[:2], ep.target_index),
                         chairs=len(layout.chair_configs[0]) if layout.chair_configs else 0))
    return pd.DataFrame(rows)


def scored_summary(records: pd.DataFrame, task: str, key: str) -> dict:
    """SR (scored episodes) with its seed- and layout-aware interval; ``key`` seeds the bootstrap."""
    from sgbench.leaderboard import scored_records
    from sgbench.stats import row_seed, seed_aware

    r = seed_aware(scored_records(records, "2", task), seed=row_seed(key))
    return dict(SR=r.SR, lo=r.SR_lo, hi=r.SR_hi, seeds=r.seeds, basis=r.basis)


def learned_none_rows(task: str, split: str, records: str | Path = COMMITTED_V2) -> list[dict]:
    """The learned graph-free rows (encoder ``none``, standard options) of ``task``/``split`` in ``records``."""
    from sgbench.leaderboard import load_records

    folder = Path(records) / task
    if not folder.is_dir():
        return []
    frame = load_records([folder])
    if frame.empty:
        return []
    frame = frame[(frame["encoder"] == "none") & (frame["split"] == split)
                  & (frame["agent_options"].fillna("{}").isin(["{}", ""]))]
    rows = []
    for (agent, builder), g in frame.groupby(["agent", "builder"]):
        rows.append(dict(agent=f"{agent} none", options=f"builder {builder}", knows="pose, command (learned)",
                         **scored_summary(g, task, f"{task}|{split}|{agent}|none")))
    return rows


def measure_validity(task: str, split: str = "test", records: str | Path = "runs/validity", workers: int = 2,
                     progress: bool = True, log: Callable[[str], None] = print,
                     learned: str | Path | None = COMMITTED_V2, settings: dict | None = None,
                     episodes: int | None = None) -> tuple[dict, list[dict]]:
    """The validity of one set: ``(summary row, one row per reference agent)`` (module docstring).

    Records of the reference agents go to ``records/<agent>`` (both splits in one database);
    ``learned``: where the learned ``none`` rows are read from (``None``: none); ``settings``:
    the agents' options instead of :data:`REFERENCE_SETTINGS`' for this task; ``episodes``: a
    representative subset of that many episodes (``--episodes``) instead of the whole set."""
    from sgbench.evaluate import EvalConfig, evaluate
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, 2)
    if not spec.has_layouts:
        raise ValueError(f"task {task!r}: validity is measured on protocol-2 tasks (with layouts)")
    per_episode = episode_validity(spec.name, split, episodes)
    scored = per_episode[per_episode["scored"]]
    summary = dict(task=spec.name, split=split, episodes=len(per_episode), scored=len(scored),
                   layouts=int(per_episode["layout"].nunique()), ambiguous=float(scored["ambiguous"].mean()),
                   blocked=float(scored["blocked"].mean()) if spec.layouts.chairs else float("nan"))
    agents = []
    for agent in FAMILY:
        options = (REFERENCE_SETTINGS.get(spec.name, {}) if settings is None else settings).get(agent, {})
        frame = evaluate(EvalConfig(task=spec.name, agent=agent, protocol=2, split=split, workers=workers,
                                    agent_options=dict(options), out=str(Path(records) / agent), episodes=episodes),
                         progress=progress, log=log)
        label = ", ".join(f"{k}={v}" for k, v in sorted(options.items()))
        agents.append(dict(agent=agent, options=label, knows=KNOWS[agent],
                           **scored_summary(frame, spec.name, f"{spec.name}|{split}|{agent}")))
    if learned is not None:
        agents += learned_none_rows(spec.name, split, learned)
    candidates = [a for a in agents if a["agent"] != "oracle"]
    floor = max(candidates, key=lambda a: (a["SR"], a["lo"]))
    oracle = next(a for a in agents if a["agent"] == "oracle")
    summary.update(oracle_SR=oracle["SR"], floor_agent=floor["agent"], floor_SR=floor["SR"], floor_lo=floor["lo"],
                   floor_hi=floor["hi"])
    summary["valid"] = bool(floor["SR"] <= MAX_FLOOR_SR and (not spec.layouts.chairs or summary["blocked"] >= MIN_BLOCKED))
    for a in agents:
        a.update(task=spec.name, split=split, floor=a is floor)
    return summary, agents


def _pct(v: float) -> str:
    return "-" if v != v else f"{100 * v:.1f}"


def write_validity(summaries: list[dict], agents: list[dict], out: str | Path) -> list[Path]:
    """``validity.csv`` (one row per set and reference agent) and ``validity.md`` into ``out``
    (atomically: temporary file, then rename)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(summaries).sort_values(["task", "split"], key=lambda c: c.map({"test": 0, "val": 1})
                                                if c.name == "split" else c)
    family = pd.DataFrame(agents)
    lines = [
        "# Protocol v2: the floor, and does each set need the graph?",
        "",
        "Written by `sgbench validity` (definitions in `sgbench/validity.py`). Every number counts the *scored* "
        "episodes only: those that start more than the success distance plus 0.25 m from the goal (1.5 m and "
        "beyond; a start inside the 1.1 m success distance is won by turning on the spot). *ambiguous*: the goal "
        "lies more than 1.1 m from the command's most likely goal over 200 train layouts; *blocked*: the "
        "chair-free planner path meets a chair. The **floor** is the best of the reference family but the "
        "oracle: agents that see no graph (`spin`, `sweep`, `prior-search`, each with its setting chosen on "
        "val; `prior-goal`, which also knows the floor plan; the learned `none` rows of the trainable agents). "
        "Intervals: seed- and layout-aware 95% (`sgbench/stats.py`). "
        f"*valid*: floor <= {100 * MAX_FLOOR_SR:.0f}% and, with chairs, blocked >= {100 * MIN_BLOCKED:.0f}%.",
        "",
        "| task | split | scored episodes (of) | layouts | ambiguous % | blocked by chairs % | oracle SR % "
        "| floor SR % [95%] | floor agent | valid |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(f"| {r.task} | {r.split} | {r.scored} ({r.episodes}) | {r.layouts} | {_pct(r.ambiguous)} | "
                     f"{_pct(r.blocked)} | {_pct(r.oracle_SR)} | {_pct(r.floor_SR)} [{_pct(r.floor_lo)}, "
                     f"{_pct(r.floor_hi)}] | {r.floor_agent} | {'yes' if r.valid else 'NO'} |")
    lines += ["", "## The reference family", "",
              "| task | split | agent | setting | sees (besides its velocity) | SR % [95%] | seeds |",
              "|---|---|---|---|---|---|---|"]
    for r in family.sort_values(["task", "split", "SR"], ascending=[True, False, False]).itertuples():
        name = f"**{r.agent}** (floor)" if r.floor else r.agent
        lines.append(f"| {r.task} | {r.split} | {name} | {r.options or '-'} | {r.knows} | {_pct(r.SR)} "
                     f"[{_pct(r.lo)}, {_pct(r.hi)}] | {r.seeds} |")
    paths = []
    csv = family.merge(table, on=["task", "split"], suffixes=("", "_set"))
    for name, text in (("validity.csv", csv.to_csv(index=False)), ("validity.md", "\n".join(lines) + "\n")):
        path = out / name
        tmp = path.with_name(f".{name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        paths.append(path)
    return paths
