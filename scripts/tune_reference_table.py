"""leaderboard/v2/reference-tuning.md: each reference-agent setting's SR on every task's VAL set
(scored episodes; layout-aware 95% intervals), and the one chosen per task and agent.

    python scripts/tune_reference_table.py --records runs/tune-reference --out leaderboard/v2/reference-tuning.md
"""

from __future__ import annotations

import argparse
from pathlib import Path

import pandas as pd

from sgbench.leaderboard import load_records, scored_records
from sgbench.validity import REFERENCE_SETTINGS, scored_summary


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--records", default="runs/tune-reference")
    ap.add_argument("--out", default="leaderboard/v2/reference-tuning.md")
    args = ap.parse_args()
    rows = []
    for db in sorted(Path(args.records).glob("*/*/records.sqlite")):
        task, name = db.parts[-3], db.parts[-2]
        frame = load_records([db])
        options = frame["agent_options"].iloc[0]
        s = scored_summary(frame, task, name)
        scored = scored_records(frame, "2", task)
        rows.append(dict(task=task, agent=frame["agent"].iloc[0], options=options, SR=s["SR"], lo=s["lo"], hi=s["hi"],
                         collisions=scored["collision"].mean(), episodes=len(scored)))
    table = pd.DataFrame(rows).sort_values(["task", "agent", "SR"], ascending=[True, True, False])
    lines = ["# The reference agents' settings, chosen on val", "",
             "Every setting of `scripts/tune-reference.sh` on each task's **val** set (scored episodes: starts beyond "
             "1.35 m; layout-aware 95% intervals). Per task and agent the best val SR is chosen (ties: fewer points, "
             "then the default speed); `sgbench validity` plays the chosen one (`sgbench/validity.py`, "
             "`REFERENCE_SETTINGS`) on val and test. Test was never used to choose.", "",
             "| task | agent | options | val SR % [95%] | collisions % | scored episodes | chosen |",
             "|---|---|---|---|---|---|---|"]
    import json

    for r in table.itertuples():
        opts = json.loads(r.options) if r.options else {}
        chosen = opts == REFERENCE_SETTINGS.get(r.task, {}).get(r.agent, {})
        label = ", ".join(f"{k}={v}" for k, v in sorted(opts.items())) or "-"
        lines.append(f"| {r.task} | {r.agent} | {label} | {100 * r.SR:.1f} [{100 * r.lo:.1f}, {100 * r.hi:.1f}] | "
                     f"{100 * r.collisions:.1f} | {r.episodes} | {'**yes**' if chosen else ''} |")
    Path(args.out).write_text("\n".join(lines) + "\n")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
