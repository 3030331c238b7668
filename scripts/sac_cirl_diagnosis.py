"""Where sac-cirl's training episodes end, per curriculum level: the committed rows' figures and note.

For every configuration (task, builder, encoder) with training logs among the run folders
(default: the shipped ``baselines/checkpoints/sac-cirl/*/``, each holding ``episodes.csv`` and
``model.json``), one figure of its seeds (:func:`sgbench.viz.curriculum_outcomes.plot_outcomes`)
as ``<out>/<task>-state-sac-cirl-<builder>-<encoder>-outcomes.{svg,png}`` beside the board's
training curves, and a Markdown note with the outcome shares per level, with and without the
free one-step episodes.

    .venv/bin/python scripts/sac_cirl_diagnosis.py                      # the committed v2 rows
    .venv/bin/python scripts/sac_cirl_diagnosis.py --note runs/ablation/diagnosis.md \\
        --out runs/ablation/figures runs/ablation/*/runs/sac-cirl-two-wall-*    # any run folders
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import pandas as pd

from sgbench.viz.curriculum_outcomes import (closest_start_distances, level_name, level_outcomes, load_episodes,
                                              plot_outcomes, run_curriculum, run_outcomes)

SHIPPED = sorted(Path("baselines/checkpoints/sac-cirl").glob("*/episodes.csv"))


def rows(folders: list[Path]) -> dict[tuple, dict[int, Path]]:
    """``{(task, protocol, builder, encoder): {seed: folder}}`` from the folders' sidecars."""
    out: dict[tuple, dict[int, Path]] = {}
    for folder in folders:
        meta = json.loads((folder / "model.json").read_text())
        key = (meta["task"], int(meta.get("protocol_version", 1)), meta["builder"], meta["encoder"])
        out.setdefault(key, {})[int(meta["seed"])] = folder
    return out


def fmt(value: float) -> str:
    return "" if value != value else f"{value:.1f}"


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("folders", nargs="*", type=Path, help="training run folders (default: the shipped sac-cirl ones)")
    p.add_argument("--out", type=Path, default=Path("leaderboard/v2/training"), help="folder of the figures")
    p.add_argument("--note", type=Path, default=Path("leaderboard/v2/sac-cirl-diagnosis.md"),
                   help="the Markdown note with the per-level shares")
    p.add_argument("--layouts", type=int, default=20, help="train layouts sampled for the closest start distance")
    args = p.parse_args(argv)
    folders = args.folders or [f.parent for f in SHIPPED]
    missing = [str(f) for f in folders if not (f / "episodes.csv").exists() or not (f / "model.json").exists()]
    if missing:
        print(f"error: no episodes.csv and model.json in {', '.join(missing)}: pass training run folders", file=sys.stderr)
        return 2
    table, figures, references = [], [], {}
    for (task, protocol, builder, encoder), runs in sorted(rows(folders).items()):
        if (task, protocol) not in references:
            references[task, protocol] = closest_start_distances(task, protocol, layouts=args.layouts)
        closest = references[task, protocol]
        stem = args.out / f"{task}-state-sac-cirl-{builder}-{encoder}-outcomes"
        title = (f"sac-cirl on {task} (protocol {protocol}), {builder} graphs, {encoder} encoder: "
                 f"where the policy's training episodes end")
        figures += plot_outcomes(runs, title, stem, closest=closest)
        for seed, folder in sorted(runs.items()):
            cur = run_curriculum(folder)
            frame = load_episodes(folder, cur)
            for r in level_outcomes(frame).itertuples():
                table.append(dict(r._asdict(), task=task, protocol=protocol, builder=builder, encoder=encoder,
                                  seed=seed, level_index=r.level, level=level_name(r.level, cur)))
            table.append(dict(run_outcomes(frame), task=task, protocol=protocol, builder=builder, encoder=encoder,
                              seed=seed, level="all levels", level_index=-1,
                              last_quarter_success_driven=float("nan")))
    frame = pd.DataFrame(table)
    args.note.parent.mkdir(parents=True, exist_ok=True)
    args.note.write_text(note(frame, figures, references, args.note.parent).replace("{layouts}", str(args.layouts))
                         + "\n")
    for path in [*figures, args.note]:
        print(path)
    return 0


def findings(frame: pd.DataFrame, references: dict) -> list[str]:
    """The measured summary over every row and seed: where the runs stop and how their episodes end there."""
    per_level = frame[frame["level"] != "all levels"]
    totals = frame[frame["level"] == "all levels"]
    last = per_level.sort_values("level_index").groupby(["task", "encoder", "seed"]).tail(1)
    stuck = last["level"].value_counts()
    first = per_level[per_level["level_index"] == 0]
    span = lambda v, unit="%": (f"{v.min():.1f}{unit}" if v.min() == v.max()  # noqa: E731
                                else f"{v.min():.1f}-{v.max():.1f}{unit}")
    count = lambda v: f"{v.min()}" if v.min() == v.max() else f"{v.min()}-{v.max()}"  # noqa: E731
    runs = lambda n: f"{n} run" if n == 1 else f"{n} runs"  # noqa: E731
    touch = [ref["touch"] for ref in references.values()]
    n_rows = last[["task", "encoder"]].drop_duplicates().shape[0]
    lines = ["## What the logs show", "",
             f"- {runs(len(last))} ({n_rows} {'row' if n_rows == 1 else 'rows'} x seeds). The highest "
             f"level each run reached: " + ", ".join(f"{level} ({runs(n)})" for level, n in stuck.items()) + ".",
             f"- Level 1 is left after {count(first['episodes'])} policy episodes, {count(first['free'])} of them "
             "free (a success in one step: the start is inside the success region)."]
    if len(last):
        lines.append(f"- At the highest level reached: {count(last['episodes'])} policy "
                     f"episodes a run, success {span(last['success_driven'])}, collision {span(last['collision_driven'])}, "
                     f"time-out {span(last['time_out_driven'])}; the success share of the last quarter of them "
                     f"{span(last['last_quarter_success_driven'])}.")
    if len(totals):
        lines.append(f"- Over all levels, the policy's own success share is {span(totals['success'])} with the free "
                     f"episodes and {span(totals['success_driven'])} without them.")
    if touch:
        medians = sorted(1.0 - t[1] for t in touch)
        lines.append(f"- A start at 1.0 m leaves {1.0 - max(t[2] for t in touch):.2f} m between the footprint and the "
                     f"table at the closest target ({medians[0]:.2f}-{medians[-1]:.2f} m at the median target of "
                     f"each task); at full speed (1.2 m/s, 15 Hz) the robot covers 0.08 m a step.")
    return lines + [""]


def note(frame: pd.DataFrame, figures: list[Path], references: dict, base: Path) -> str:
    lines = ["# sac-cirl: where its training episodes end, per curriculum level", "",
             "Measured from the training logs (`episodes.csv`) of the committed runs by "
             "`scripts/sac_cirl_diagnosis.py`, which also draws the figures. Only the policy's own episodes "
             "count (no demonstration of the control module, no easier replay). A *free* episode is a success "
             "in one step: the start already lies inside the success region (R = 1.0 m <= 1.1 m, heading "
             "error 0 <= 13 degrees), so the policy did nothing. Shares in % of the level's episodes; "
             "*driven*: the same without the free episodes; *last quarter*: the driven success share of "
             "the level's last quarter of driven episodes.", ""]
    lines += findings(frame, references)
    lines += ["## Closest start distance", "",
              "The closest distance from the target at which the robot's centre may stand (over every target "
              "and, protocol 2, the first {layouts} train layouts; min / median / max, m): the footprint (radius "
              "0.34 m) touches the table, and the closest admissible start (0.05 m more clearance).", "",
              "| task | protocol | footprint touches | closest admissible start |", "|---|---|---|---|"]
    for (task, protocol), ref in sorted(references.items()):
        cells = [" / ".join(f"{v:.2f}" for v in ref[k]) for k in ("touch", "start")]
        lines.append(f"| {task} | {protocol} | {cells[0]} | {cells[1]} |")
    lines += ["", "## Per level and seed", "",
              "| task | encoder | seed | level | episodes | free | success | collision | time-out | "
              "driven | success (driven) | collision (driven) | time-out (driven) | last quarter |",
              "|" + "---|" * 14]
    for r in frame.itertuples():
        lines.append(f"| {r.task} | {r.encoder} | {r.seed} | {r.level} | {r.episodes} | {r.free} | {fmt(r.success)} | "
                     f"{fmt(r.collision)} | {fmt(r.time_out)} | {r.driven} | {fmt(r.success_driven)} | "
                     f"{fmt(r.collision_driven)} | {fmt(r.time_out_driven)} | {fmt(r.last_quarter_success_driven)} |")
    lines += ["", "## Ranges over the seeds of each level", "",
              "| task | encoder | level | seeds | success | success (driven) | collision (driven) | "
              "time-out (driven) | last quarter |", "|" + "---|" * 9]
    span = lambda v: "" if v.isna().all() else f"{v.min():.1f}-{v.max():.1f}"  # noqa: E731
    for (task, encoder, level), g in frame.groupby(["task", "encoder", "level"], sort=True):
        lines.append(f"| {task} | {encoder} | {level} | {len(g)} | {span(g.success)} | {span(g.success_driven)} | "
                     f"{span(g.collision_driven)} | {span(g.time_out_driven)} | "
                     f"{span(g.last_quarter_success_driven)} |")
    lines += ["", "## Figures", ""]
    for path in figures:
        if path.suffix == ".svg":
            rel = path.relative_to(base) if path.is_relative_to(base) else path.resolve()
            lines.append(f"- [{path.stem}]({rel.as_posix()}) (and `.png`)")
    return "\n".join(lines)


if __name__ == "__main__":
    sys.exit(main())
