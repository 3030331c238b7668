"""leaderboard/v2/fresh-layouts.md: each row's SR on the frozen test set beside its SR on fresh
test-range layouts (scored episodes, the same seeds; seed- and layout-aware 95% intervals), and
the share of random-chairs' scored episodes whose chair-free path meets a chair, on both.

    python scripts/fresh_layouts_table.py --fresh runs/fresh --k 20 --out leaderboard/v2/fresh-layouts.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from sgbench.leaderboard import COMMITTED_RECORDS, load_records, scored_records
from sgbench.protocol import fresh_episode_set, fresh_split_label, is_scored, load_episode_set
from sgbench.stats import row_seed, seed_aware


def _label(r) -> str:
    return f"{r.agent} / {r.builder} / {r.encoder}"


def _cell(records: pd.DataFrame, key: str) -> str:
    if records.empty:
        return "-"
    s = seed_aware(records, seed=row_seed(key))
    return f"{100 * s.SR:.1f} [{100 * s.SR_lo:.1f}, {100 * s.SR_hi:.1f}]"


def blocked_share(task: str, episodes) -> float:
    from sgbench.sim.layouts import blocked_by_chairs, make_layout
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, 2)
    scored = [e for e in episodes if is_scored(e.distance, spec.episode.success_distance)]
    return sum(blocked_by_chairs(make_layout(spec, e.layout), e.start_pose[:2], e.target_index)
               for e in scored) / len(scored)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fresh", default="runs/fresh")
    ap.add_argument("--k", type=int, default=20)
    ap.add_argument("--blocked-layouts", type=int, default=100, help="fresh layouts for the blocked share")
    ap.add_argument("--out", default="leaderboard/v2/fresh-layouts.md")
    args = ap.parse_args()
    label = fresh_split_label("test", args.k, 0)
    committed = load_records([COMMITTED_RECORDS[-1]])
    lines = ["# Frozen test set against fresh test-range layouts", "",
             f"Each row's SR on the frozen test set (50 layouts, 250 scored episodes) beside its SR on {args.k} fresh "
             f"layouts of the test id range outside the frozen set (`sgbench evaluate --fresh-layouts {args.k} "
             f"--fresh-seed 0`: {5 * args.k} scored episodes), with the same checkpoints (dagger: the shipped seeds "
             "1 and 2). Scored episodes only; seed- and layout-aware 95% intervals. Made by "
             "`bash scripts/fresh-layouts.sh`.", "",
             "| task | row | seeds | frozen test SR % | fresh SR % | fresh - frozen (points) |", "|---|---|---|---|---|---|"]
    for task_dir in sorted(Path(args.fresh).iterdir()):
        if not task_dir.is_dir():
            continue
        task = task_dir.name
        fresh = scored_records(load_records([task_dir]), "2", task)
        fresh = fresh[fresh["split"] == label]
        for key, g in fresh.groupby(["agent", "builder", "encoder"]):
            seeds = sorted(g["seed"].unique())
            frozen = committed[(committed["task"] == task) & (committed["split"] == "test")
                               & (committed["agent"] == key[0]) & (committed["builder"] == key[1])
                               & (committed["encoder"] == key[2]) & committed["seed"].isin(seeds)
                               & (committed["agent_options"].fillna("{}").isin(["{}", ""]) | (key[0] != "dagger"))]
            frozen = scored_records(frozen, "2", task)
            if key[0] != "dagger":  # a reference agent: the frozen row of the same options
                opts = g["agent_options"].iloc[0]
                frozen = frozen[frozen["agent_options"] == opts]
            gap = (g["success"].mean() - frozen["success"].mean()) * 100 if len(frozen) else float("nan")
            name = " / ".join(key)
            lines.append(f"| {task} | {name} | {','.join(map(str, seeds))} | {_cell(frozen, f'frozen|{task}|{name}')} | "
                         f"{_cell(g, f'fresh|{task}|{name}')} | {gap:+.1f} |")
    frozen_set = load_episode_set("random-chairs", protocol="2", split="test").episodes
    fresh_set = fresh_episode_set("random-chairs", args.blocked_layouts, seed=0).episodes
    lines += ["", "## random-chairs: how often chairs block the chair-free path", "",
              "The chair placement was tuned until the frozen test set's blocked share passed 30%: a choice made on "
              "the test set. On fresh test-range layouts the share is:", "",
              "| set | layouts | scored episodes | blocked % |", "|---|---|---|---|",
              f"| frozen test | 50 | {sum(is_scored(e.distance, 1.1) for e in frozen_set)} | "
              f"{100 * blocked_share('random-chairs', frozen_set):.1f} |",
              f"| fresh test-range (seed 0) | {args.blocked_layouts} | "
              f"{sum(is_scored(e.distance, 1.1) for e in fresh_set)} | {100 * blocked_share('random-chairs', fresh_set):.1f} |"]
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
