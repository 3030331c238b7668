"""The sac-cirl ablation on val: one variant per switchable detail of the authors' code (and the rule's
literal reading, and the one action-map deviation), each trained on protocol 2 ``two-wall`` (ground-truth
graphs, ``scene`` encoder) at :data:`BUDGET` steps (the standard budget when it ran) and scored on the
**val** split only (never test).

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python scripts/ablate_sac_cirl.py >> runs/ablation/log.txt 2>&1
    .venv/bin/python scripts/ablate_sac_cirl.py --summary          # the table of what has finished
    .venv/bin/python scripts/ablate_sac_cirl.py --seeds 0 --options baseline literal-rule

Each (variant, seed) is ``sgbench evaluate --agent sac-cirl --protocol 2 --split val --hyper ...``
into ``<out>/<variant>/seed<S>/`` (``records.sqlite``, the training run under ``checkpoints/``, the
command's output in ``evaluate.log``): it trains once, then plays the val episodes. One run at a time,
seed-major (seed 0 of every variant before any seed 1); ``--jobs 2`` runs two side by side (one core
each). Resumable: rerun the same command; a finished (variant, seed) is skipped, an interrupted
training resumes from its last checkpoint, recorded episodes are kept.

After each run, ``<out>/summary.md`` and ``summary.csv`` (``--publish``: also
``leaderboard/v2/sac-cirl-ablation.{md,csv}``, the committed table, and the runs' records and
training logs in ``leaderboard/v2/sac-cirl-ablation-runs/``; ``--out`` that folder with ``--summary``
compiles the table again from a clone): per variant, val SR with its seed-aware 95%
interval (:func:`sgbench.stats.seed_aware`), the curriculum level each seed reached, and the
collision share of the policy's own episodes at level 2 (1.0 m, 60 degrees) from the training log.
"""

from __future__ import annotations

import argparse
import json
import threading
from concurrent.futures import ThreadPoolExecutor
import os
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd

EARLIER = ["curriculum_rule=phi-then-r"]
"""The standard the ablation started from (``baselines/sac-cirl.toml`` before it chose the literal rule):
every variant but ``literal-rule`` changes one detail of it."""
VARIANTS = {
    "baseline": EARLIER,
    "authors-start": EARLIER + ["curriculum_start=authors"],
    "authors-steps": EARLIER + ["curriculum_steps=authors"],
    "easier-replays": EARLIER + ["easier_replays=5"],
    "contact-grace": EARLIER + ["contact_grace=8"],
    "literal-rule": ["curriculum_rule=literal"],
    "stop-zone": EARLIER + ["action_map=stop-zone"],
}
"""Each variant's ``--hyper`` overrides of ``baselines/sac-cirl.toml``."""
BUDGET = 12_000
"""Training steps of every run: the standard budget when the ablation ran (two-wall); the standard has
18,000 since."""
SOURCES = {
    "baseline": "the earlier standard (R grows only after a passed window at phi's maximum)",
    "authors-start": "authors' code: R = 1.2 m + radius term",
    "authors-steps": "authors' code: R by 4/60 m, phi by 30 deg",
    "easier-replays": "authors' code: every 5th reset an easier task",
    "contact-grace": "authors' code: contacts in the first 8 physics steps ignored",
    "literal-rule": "the paper's rule read literally: R grows whenever the window fails",
    "stop-zone": "ours (a deviation): forward speed 0 for every a0 <= 0",
}
FAITHFUL = [v for v in VARIANTS if v != "stop-zone"]
"""The variants within the paper and the authors' code: the standard is chosen among them only (the
stop-zone map is a listed deviation of ours)."""
TASK, BUILDER, ENCODER, PROTOCOL, SPLIT = "two-wall", "ground-truth", "scene", 2, "val"
ROOT = Path(__file__).resolve().parents[1]
PUBLISHED = ROOT / "leaderboard" / "v2" / "sac-cirl-ablation"
"""The committed ablation table (``.md`` and ``.csv``)."""
PUBLISHED_RUNS = ROOT / "leaderboard" / "v2" / "sac-cirl-ablation-runs"
"""The committed records and training logs of the table's runs (``--out`` it with ``--summary`` to
compile the table again from a clone)."""


def val_episodes() -> int:
    from sgbench.protocol import load_episode_set

    return len(load_episode_set(TASK, protocol=PROTOCOL, split=SPLIT).episodes)


def records_db(folder: Path) -> Path | None:
    """``folder``'s records: ``records.sqlite`` (a run's own) or ``records.sqlite.gz`` (the committed copy)."""
    for name in ("records.sqlite", "records.sqlite.gz"):
        if (folder / name).exists():
            return folder / name
    return None


def recorded(folder: Path) -> int:
    """Val episodes recorded in ``folder``'s records (0 if none)."""
    from sgbench.records import recorded_episodes

    db = records_db(folder)
    return 0 if db is None else recorded_episodes(db, SPLIT)


def run_one(sgbench: str, out: Path, variant: str, seed: int) -> int:
    folder = out / variant / f"seed{seed}"
    folder.mkdir(parents=True, exist_ok=True)
    command = [sgbench, "evaluate", "--task", TASK, "--protocol", str(PROTOCOL), "--split", SPLIT,
               "--agent", "sac-cirl", "--builder", BUILDER, "--encoder", ENCODER, "--seeds", str(seed),
               "--budget", str(BUDGET), "--out", str(folder), "--workers", "1", "--quiet"]
    for pair in VARIANTS[variant]:
        command += ["--hyper", pair]
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} start {variant} seed {seed}: {' '.join(command)}", flush=True)
    t0 = time.time()
    with (folder / "evaluate.log").open("a") as log:
        rc = subprocess.call(command, stdout=log, stderr=subprocess.STDOUT)
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {'done' if rc == 0 else f'FAILED (exit {rc})'} {variant} seed "
          f"{seed} in {(time.time() - t0) / 60:.1f} min (log: {folder / 'evaluate.log'})", flush=True)
    return rc


def training_log(folder: Path) -> Path | None:
    """The training run's log folder (``episodes.csv``, ``model.json``) of ``folder``: its committed copy
    (``folder/training/``), else the run folder of the checkpoint its records name (as recorded, or
    under ``folder/checkpoints/``)."""
    if (folder / "training" / "episodes.csv").exists():
        return folder / "training"
    db = folder / "records.sqlite"
    if not db.exists():
        return None
    with sqlite3.connect(f"file:{db}?mode=ro", uri=True) as conn:
        row = conn.execute("SELECT checkpoint FROM runs WHERE checkpoint IS NOT NULL LIMIT 1").fetchone()
    if not row:
        return None
    for run in (Path(row[0]).parent, folder / "checkpoints" / Path(row[0]).parent.name):
        if (run / "episodes.csv").exists():
            return run
    return None


def publish_runs(out: Path, seeds: list[int], variants: list[str], full: int) -> int:
    """Copy every finished (variant, seed)'s records (gzip) and training log (``episodes.csv``,
    ``model.json``) to :data:`PUBLISHED_RUNS`, from which ``--out`` of that folder with ``--summary``
    compiles the committed table again; returns how many were copied."""
    import shutil

    from sgbench.records import pack_records

    copied = 0
    for variant in variants:
        for seed in seeds:
            folder = out / variant / f"seed{seed}"
            run = training_log(folder)
            if recorded(folder) < full or run is None or not (folder / "records.sqlite").exists():
                continue
            target = PUBLISHED_RUNS / variant / f"seed{seed}"
            (target / "training").mkdir(parents=True, exist_ok=True)
            pack_records(folder / "records.sqlite", target / "records.sqlite.gz")
            for name in ("episodes.csv", "model.json"):
                shutil.copyfile(run / name, target / "training" / name)
            copied += 1
    return copied


def chosen(frame: pd.DataFrame, seeds: list[int]) -> str | None:
    """The val rule that picks the standard ``sac-cirl``: among :data:`FAITHFUL` variants with every
    seed finished, the one with the highest mean val SR; a tie goes to ``baseline`` (the standard
    already). ``None`` while a faithful variant still has a seed to run."""
    faithful = frame[frame["variant"].isin(FAITHFUL)]
    if len(faithful) < len(FAITHFUL) or (faithful["seeds_done"] < len(seeds)).any():
        return None
    best = faithful["val_SR"].max()
    winners = faithful.loc[faithful["val_SR"] == best, "variant"].tolist()
    return "baseline" if "baseline" in winners else winners[0]


def summary(out: Path, seeds: list[int], variants: list[str], full: int) -> pd.DataFrame:
    from sgbench.curriculum import Curriculum
    from sgbench.leaderboard import load_records, scored_records
    from sgbench.stats import seed_aware
    from sgbench.viz.curriculum_outcomes import level_name, level_outcomes, load_episodes, run_curriculum

    rows = []
    for variant in variants:
        done = [s for s in seeds if recorded(out / variant / f"seed{s}") >= full]
        row = dict(variant=variant, overrides=" ".join(VARIANTS[variant]) or "-", source=SOURCES[variant],
                   seeds_done=len(done))
        if done:
            records = load_records([records_db(out / variant / f"seed{s}") for s in done])
            records = scored_records(records[records["split"] == SPLIT], "2", TASK)  # the board's scored episodes
            stats = seed_aware(records)
            row.update(val_SR=100 * stats.SR, val_SR_lo=100 * stats.SR_lo, val_SR_hi=100 * stats.SR_hi,
                       per_seed=" / ".join(f"{100 * v:.1f}" for v in stats.per_seed),
                       collisions=100 * records["collision"].astype(float).mean())
        reached, level2 = [], []
        for s in done:
            run = training_log(out / variant / f"seed{s}")
            if run is None:
                continue
            cur = run_curriculum(run)
            state = json.loads((run / "model.json").read_text()).get("curriculum_state") or {}
            if cur is not None and state:
                c = Curriculum(cur)
                c.r_index, c.phi_index = int(state["r_index"]), int(state["phi_index"])
                reached.append(level_name(c.level_index, cur))
            table = level_outcomes(load_episodes(run, cur))
            at2 = table[table["level"] == 1]
            level2.append(f"{at2['collision'].iloc[0]:.1f}" if len(at2) else "-")
        row.update(level_reached=" / ".join(reached), collision_at_level2=" / ".join(level2))
        rows.append(row)
    frame = pd.DataFrame(rows)
    frame.to_csv(out / "summary.csv", index=False)
    lines = [f"# sac-cirl ablation on val ({TASK}, protocol {PROTOCOL}, {BUILDER} graphs, {ENCODER} encoder)", "",
             f"{BUDGET:,} steps a seed (the standard budget when the ablation ran), val split only ({full} episodes a seed); SR and collisions of the scored episodes (starts "
             "beyond 1.35 m) with the seed- and layout-aware 95% interval; level "
             "reached and collision share (% of the policy's own episodes) at level 2 (1.0 m, 60°; with the authors' "
             "start or steps, level 2 is that ladder's second level) per seed. Written by `scripts/ablate_sac_cirl.py`.",
             "", "| variant | overrides | source | seeds | val SR [95%] | per seed | collisions (val) | "
             "level reached | collision % at level 2 |", "|" + "---|" * 9]
    for r in frame.to_dict("records"):
        sr = f"{r['val_SR']:.1f} [{r['val_SR_lo']:.1f}, {r['val_SR_hi']:.1f}]" if "val_SR" in r and r["val_SR"] == r["val_SR"] else ""
        col = f"{r['collisions']:.1f}" if "collisions" in r and r["collisions"] == r["collisions"] else ""
        lines.append(f"| {r['variant']} | `{r['overrides']}` | {r['source']} | {r['seeds_done']} | {sr} | "
                     f"{r.get('per_seed', '') if isinstance(r.get('per_seed'), str) else ''} | {col} | "
                     f"{r['level_reached']} | {r['collision_at_level2']} |")
    pick = chosen(frame, seeds)
    lines += ["", "The standard is chosen on this table by one rule: among the variants within the paper and the authors' "
              "code (every one but stop-zone), the highest mean val SR over all seeds; a tie keeps the baseline."]
    lines.append(f"Chosen: **{pick}**." if pick else "Chosen: not yet (a faithful variant still has a seed to run).")
    (out / "summary.md").write_text("\n".join(lines) + "\n")
    return frame


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", type=Path, default=Path("runs/ablation"))
    p.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2])
    p.add_argument("--options", nargs="+", default=list(VARIANTS), metavar="VARIANT",
                   help=f"variants to run (default all): {', '.join(VARIANTS)}")
    p.add_argument("--jobs", type=int, default=1, help="runs side by side (default 1; one core each)")
    p.add_argument("--summary", action="store_true", help="only write the summary of what has finished")
    p.add_argument("--publish", action="store_true",
                   help=f"also write the summary to {PUBLISHED.relative_to(ROOT)}.md and .csv (the committed table) and "
                        f"the finished runs' records and training logs to {PUBLISHED_RUNS.relative_to(ROOT)}/")
    p.add_argument("--sgbench", default=str(Path(sys.executable).parent / "sgbench"))
    args = p.parse_args(argv)
    unknown = [v for v in args.options if v not in VARIANTS]
    if unknown:
        print(f"error: unknown variant(s) {', '.join(unknown)}; valid: {', '.join(VARIANTS)}", file=sys.stderr)
        return 2
    args.out.mkdir(parents=True, exist_ok=True)
    full = val_episodes()
    failed = 0
    if not args.summary:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        todo = []
        for seed in args.seeds:  # seed-major: seed 0 of every variant first
            for variant in args.options:
                if recorded(args.out / variant / f"seed{seed}") >= full:
                    print(f"skip {variant} seed {seed}: {full} val episodes recorded", flush=True)
                else:
                    todo.append((variant, seed))
        lock = threading.Lock()

        def one(job: tuple[str, int]) -> int:
            rc = run_one(args.sgbench, args.out, *job)
            with lock:  # one summary writer at a time
                summary(args.out, args.seeds, args.options, full)
            return rc

        with ThreadPoolExecutor(max_workers=max(1, args.jobs)) as pool:
            failed = sum(rc != 0 for rc in pool.map(one, todo))
    summary(args.out, args.seeds, args.options, full)
    if args.publish:
        print(f"copied {publish_runs(args.out, args.seeds, args.options, full)} runs' records and training logs "
              f"to {PUBLISHED_RUNS.relative_to(ROOT)}/")
        for ext in ("md", "csv"):
            PUBLISHED.with_suffix(f".{ext}").write_text((args.out / f"summary.{ext}").read_text())
        print(f"wrote {PUBLISHED.relative_to(ROOT)}.md and .csv")
    print((args.out / "summary.md").read_text())
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
