"""``sgbench validity``: does a v2 test set need the scene graph? Measured, per task.

For each episode of a frozen v2 set:

- **ambiguous**: the goal lies farther than the success distance (1.1 m) from the command's
  most likely goal over train layouts (:func:`sgbench.agents.prior_goal.goal_prior`): an
  agent without the graph cannot know where to stop, even with the best guess;
- **blocked**: the chair-free planner path from the start to the goal meets a chair
  (:func:`sgbench.sim.layouts.blocked_by_chairs`): an agent that ignores chairs runs into one;

and over the set, the success rates (95% Wilson) of the ``oracle`` (planner on the true
map: the ceiling) and of ``prior-goal`` (the same planner aimed at the most likely goal:
everything but this layout), both played through ``sgbench evaluate`` so their records
resume and land on the leaderboard. The prior-goal SR is the floor a graph encoder must
beat; a task whose floor comes near the oracle does not test the graph.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Callable

import numpy as np
import pandas as pd

MAX_FLOOR_SR = 0.5
"""A v2 test set is valid when the graph-free reference scores at most this (the oracle: 100%)."""
MIN_BLOCKED = 0.3
"""...and, on a chair task, chairs block at least this share of chair-free paths."""


def episode_validity(task: str, split: str = "test") -> pd.DataFrame:
    """Per episode of ``task``'s v2 ``split`` set: id, layout, distance, ``ambiguous``, ``blocked``."""
    from sgbench.agents.prior_goal import goal_prior
    from sgbench.protocol import load_episode_set
    from sgbench.sim.layouts import blocked_by_chairs, make_layout
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, 2)
    episodes = load_episode_set(spec.name, protocol="2", split=split).episodes
    prior = goal_prior(spec)
    rows = []
    for ep in episodes:
        layout = make_layout(spec, ep.layout)
        target = layout.targets[ep.target_index]
        gx, gy, _ = prior[target.command]
        miss = float(np.hypot(gx - target.position[0], gy - target.position[1]))
        rows.append(dict(episode_id=ep.id, layout=ep.layout, start_distance=ep.distance, prior_miss=miss,
                         ambiguous=miss > spec.episode.success_distance,
                         blocked=blocked_by_chairs(layout, ep.start_pose[:2], ep.target_index),
                         chairs=len(layout.chair_configs[0]) if layout.chair_configs else 0))
    return pd.DataFrame(rows)


def measure_validity(task: str, split: str = "test", records: str | Path = "runs/validity", workers: int = 2,
                     progress: bool = True, log: Callable[[str], None] = print) -> dict:
    """One row of the validity table (see the module docstring); records go to ``records/<agent>``."""
    from sgbench.evaluate import EvalConfig, evaluate
    from sgbench.protocol import wilson_interval
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, 2)
    if not spec.has_layouts:
        raise ValueError(f"task {task!r}: validity is measured on protocol-2 tasks (with layouts)")
    per_episode = episode_validity(spec.name, split)
    row = dict(task=spec.name, split=split, episodes=len(per_episode), layouts=int(per_episode["layout"].nunique()),
               ambiguous=float(per_episode["ambiguous"].mean()),
               blocked=float(per_episode["blocked"].mean()) if spec.layouts.chairs else float("nan"))
    for agent in ("oracle", "prior-goal"):
        frame = evaluate(EvalConfig(task=spec.name, agent=agent, protocol=2, split=split, workers=workers,
                                    out=str(Path(records) / agent)), progress=progress, log=log)
        k, n = int(frame["success"].sum()), len(frame)
        lo, hi = wilson_interval(k, n)
        key = "oracle" if agent == "oracle" else "floor"
        row.update({f"{key}_SR": k / n, f"{key}_lo": lo, f"{key}_hi": hi})
    valid = row["floor_SR"] <= MAX_FLOOR_SR and (not spec.layouts.chairs or row["blocked"] >= MIN_BLOCKED)
    row["valid"] = bool(valid)
    return row


def _pct(v: float) -> str:
    return "-" if v != v else f"{100 * v:.1f}"


def write_validity(rows: list[dict], out: str | Path) -> list[Path]:
    """``validity.csv`` and ``validity.md`` into ``out`` (atomically: temporary file, then rename)."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    table = pd.DataFrame(rows).sort_values(["task", "split"])
    lines = [
        "# Protocol v2: does the test set need the graph?",
        "",
        "Written by `sgbench validity` (definitions in `sgbench/validity.py`). Per frozen set: the share of "
        "episodes whose goal lies more than the success distance (1.1 m) from the command's most likely goal "
        "over 200 train layouts (*ambiguous*: without the graph even the best guess fails), the share whose "
        "chair-free planner path meets a chair (*blocked*), and the success rates (95% Wilson) of the "
        "`oracle` (planner on the true map) and of `prior-goal` (the same planner, aimed at the most likely "
        "goal: everything but this layout). `prior-goal`'s SR is the floor a graph encoder must beat. "
        f"*valid*: floor <= {100 * MAX_FLOOR_SR:.0f}% and, with chairs, blocked >= {100 * MIN_BLOCKED:.0f}%.",
        "",
        "| task | split | episodes | layouts | ambiguous % | blocked by chairs % | oracle SR % | prior-goal SR % (floor) | valid |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for r in table.itertuples():
        lines.append(f"| {r.task} | {r.split} | {r.episodes} | {r.layouts} | {_pct(r.ambiguous)} | {_pct(r.blocked)} | "
                     f"{_pct(r.oracle_SR)} [{_pct(r.oracle_lo)}, {_pct(r.oracle_hi)}] | "
                     f"{_pct(r.floor_SR)} [{_pct(r.floor_lo)}, {_pct(r.floor_hi)}] | {'yes' if r.valid else 'NO'} |")
    paths = []
    for name, text in (("validity.csv", table.to_csv(index=False)), ("validity.md", "\n".join(lines) + "\n")):
        path = out / name
        tmp = path.with_name(f".{name}.{os.getpid()}.tmp")
        tmp.write_text(text)
        os.replace(tmp, path)
        paths.append(path)
    return paths
