"""``sgbench leaderboard``: tables and plots compiled from per-episode records.

One table per (protocol version, track, task): rows are agent x builder x encoder
configurations, columns SR at 2.0 / 2.4 / 3.0 m (the paper's columns), SR overall with its
95% Wilson interval (pooled over the seeds' episodes), its seed-aware 95% interval, the IQM over
seeds and, for graph encoders, P(> none) (``sgbench.stats``), the spread of SR over seeds, SPL,
collision and time-out rates, the number of seeds and the training budget. Rows whose
budget differs from the task's standard budget are marked. Versions and tracks are never
mixed in one table. Everything is written atomically (temporary file, then rename).
"""

from __future__ import annotations

import glob
import sqlite3
from pathlib import Path

import pandas as pd

from sgbench.files import write_atomic as _atomic
from sgbench.protocol import ProtocolError, is_scored, success_distance_of, wilson_interval
from sgbench.records import PARTIAL_SUFFIX, TRAIN_KEYS, open_records
from sgbench.registry import options_dict as _options_dict
from sgbench.registry import with_options as _with_options
from sgbench.stats import (STATS_EXPLANATION, floor_columns, has_splits, seed_aware_columns, split_labels,
                           split_rank)

PAPER_LEVELS = (2.0, 2.4, 3.0)
COMMITTED_RECORDS = tuple(Path(__file__).resolve().parents[1] / "leaderboard" / board / "records"
                          for board in ("v1", "v2"))
"""Per-episode records of the committed boards' rows (v1: the paper's scenes, v2: layouts that vary):
``sgbench leaderboard`` adds them by default."""


RECORD_FILES = ("records.sqlite", "records.sqlite.gz")
"""What a records folder holds: a run's database, or its gzip-compressed copy (the committed boards':
about a third of the size)."""


def check_board_fit(frame: pd.DataFrame, meta_version: str | None, source) -> None:
    """Refuse (:class:`ProtocolError`, one line) records of ``source`` that would land on a board not
    theirs: a run of another protocol than its database's (``meta``), a protocol-2 run without a val or
    test split, a protocol-1 run with one, or episodes of the other protocol (v2's carry a layout id,
    v1's none) under a run."""
    from sgbench.protocol import EVAL_SPLITS, is_fresh_split

    if frame.empty:
        return
    runs = frame.drop_duplicates("run_id")
    versions = runs["protocol_version"].astype(str)
    split = runs["split"] if "split" in runs else pd.Series(None, index=runs.index, dtype=object)
    layout = frame["layout"] if "layout" in frame else pd.Series(None, index=frame.index, dtype=object)
    leave_out = "leave this database out (or record the run again with `sgbench evaluate` into a folder of its own)"
    for r, version, sp in zip(runs.itertuples(), versions, split):
        sp = None if pd.isna(sp) else str(sp)
        if meta_version is not None and version != str(meta_version):
            raise ProtocolError(f"{source}: run {r.run_id} says protocol v{version}, but the database holds "
                                f"protocol v{meta_version}'s records (its meta row): it would land on the wrong "
                                f"board; {leave_out}")
        if version == "1" and sp is not None:
            raise ProtocolError(f"{source}: run {r.run_id} is a protocol-v1 run with split {sp!r}, but v1 has no "
                                f"splits: it would land on the wrong board; {leave_out}")
        if version != "1" and sp not in EVAL_SPLITS and not is_fresh_split(sp):
            raise ProtocolError(f"{source}: run {r.run_id} is a protocol-v{version} run with "
                                f"{'no split' if sp is None else f'split {sp!r}'} (v{version}'s boards are "
                                f"{' and '.join(EVAL_SPLITS)}, and fresh layouts' <split>-fresh<K>-seed<S>): it "
                                f"would land on no board of its own; {leave_out}")
    mixed = frame[(frame["protocol_version"].astype(str) == "1") != layout.isna()]
    if not mixed.empty:
        r = mixed.iloc[0]
        has = "a layout id (protocol v2's)" if pd.notna(r["layout"]) else "no layout id (protocol v1's)"
        raise ProtocolError(f"{source}: episode {r['episode_id']} of run {r['run_id']} (protocol "
                            f"v{r['protocol_version']}) has {has}: another protocol's episode under this run; "
                            f"{leave_out}")


def load_records(paths: list[str | Path]) -> pd.DataFrame:
    """All episode records (joined with their runs) of the given databases (``records.sqlite`` or
    ``records.sqlite.gz``) or folders (searched for both, recursively)."""
    files: list[Path] = []
    for p in paths:
        p = Path(p)
        if p.is_dir():
            files += sorted(Path(f) for name in RECORD_FILES
                            for f in glob.glob(str(p / "**" / name), recursive=True))
        elif p.exists():
            files.append(p)
        else:
            raise FileNotFoundError(f"{p}: no such records database or folder")
    frames = []
    for f in files:
        try:
            with open_records(f) as conn:
                df = pd.read_sql_query("SELECT * FROM episodes JOIN runs USING (run_id)", conn)
                meta = conn.execute("SELECT value FROM meta WHERE key='protocol_version'").fetchone()
        except (sqlite3.Error, pd.errors.DatabaseError) as exc:
            raise ProtocolError(f"{f}: not a sgbench record database ({exc}); give records.sqlite files or folders "
                                f"that hold them (leave this one out)") from None
        check_board_fit(df, None if meta is None else meta[0], f)
        df["source"] = str(f)
        frames.append(df)
    if not frames:
        return pd.DataFrame()
    # a column with no value in one database (the reference agents' graph quality, say) takes no part in the
    # dtypes, pandas' rule until now, kept explicitly (its FutureWarning); one with none anywhere stays None
    columns = list(dict.fromkeys(c for df in frames for c in df.columns))
    frame = pd.concat([df.dropna(axis=1, how="all") for df in frames], ignore_index=True)
    for column in columns:
        if column not in frame:
            frame[column] = pd.Series([None] * len(frame), index=frame.index, dtype=object)
    frame = frame[columns]
    if "checkpoint_sha256" in frame:  # one run id in two databases must be one agent (the same checkpoint file)
        hashed = frame.dropna(subset=["checkpoint_sha256"]).drop_duplicates(["run_id", "checkpoint_sha256", "source"])
        clash = hashed[hashed.groupby("run_id")["checkpoint_sha256"].transform("nunique") > 1]
        if not clash.empty:
            run_id = clash["run_id"].iloc[0]
            where = ", ".join(f"{r.source} ({r.checkpoint_sha256[:12]})" for r in clash[clash["run_id"] == run_id]
                              .itertuples())
            raise ProtocolError(f"run {run_id} comes from different checkpoint files in {where}: two agents "
                                f"under one name; leave one of these databases out")
    # the same run found in two databases must not count twice; episode order, not completion order,
    # so that means (and their last digits) do not depend on how a run was interrupted and resumed
    frame = frame.sort_values(["run_id", "episode_id", "source"], kind="stable")
    return frame.drop_duplicates(subset=["run_id", "episode_id"]).reset_index(drop=True)


def _row(g: pd.DataFrame, coverage: dict | None = None) -> dict:
    """One board row from one configuration's records; ``coverage``: :func:`_coverage` of all its
    records where ``g`` holds the scored ones only."""
    k, n = int(g["success"].sum()), len(g)
    lo, hi = wilson_interval(k, n)
    per_seed = g.groupby("seed")["success"].mean()
    first = g.iloc[0]
    budget, std = int(first["budget"]), int(first["standard_budget"])
    agent_options = _options_dict(first.get("agent_options"))
    row = dict(agent=_with_options(first["agent"], agent_options),
               agent_base=_with_options(first["agent"], {k: v for k, v in agent_options.items() if k not in TRAIN_KEYS}),
               builder=_with_options(first["builder"], first.get("builder_options")),
               encoder=_with_options(first["encoder"], first.get("encoder_options")))
    for level in PAPER_LEVELS:
        sel = g[(g["start_distance"] - level).abs() < 1e-6]
        row[f"SR@{level:g}"] = sel["success"].mean() if len(sel) else float("nan")
    row.update(SR=k / n, SR_lo=lo, SR_hi=hi, SR_seed_std=per_seed.std(ddof=1) if len(per_seed) > 1 else float("nan"),
               SPL=g["spl"].mean(), collisions=g["collision"].mean(), time_outs=g["time_out"].mean(),
               seeds=int(g["seed"].nunique()), episodes=n, budget=budget, standard_budget=std,
               nonstandard_budget=budget != std, uncommitted=_uncommitted(g),
               **(_coverage(g) if coverage is None else coverage))
    return row


def _uncommitted(g: pd.DataFrame) -> bool:
    """Whether some record of the row was made by code with uncommitted changes (``code_version`` ends
    in ``.dirty``): marked ◊ on the boards, since no commit holds the code that made it."""
    return "code_version" in g and bool(g["code_version"].astype(str).str.endswith(".dirty").any())


def _coverage(g: pd.DataFrame) -> dict:
    """``set_size`` (episodes of the whole set; 0 where records predate it) and ``partial``: some
    seed recorded fewer (``--episodes K``). Partial rows are marked ‡ and ranked after full ones."""
    sizes = pd.to_numeric(g["set_size"], errors="coerce").fillna(0) if "set_size" in g else pd.Series([0])
    size = int(sizes.max()) if len(sizes) else 0
    per_seed = g.groupby("seed")["episode_id"].nunique()
    return dict(set_size=size, partial=bool(size > 0 and (per_seed < size).any()))





def _partial_seeds_apart(g: pd.DataFrame) -> pd.DataFrame:
    """The records of one table, with each configuration's partial-set seeds (``--episodes K``, fewer
    episodes than the set) under a ``config_hash`` of their own where the configuration also has seeds
    of the whole set: a quick run of a committed configuration (a new seed, 10 episodes) is a ‡ row
    beside the committed one and never dilutes it."""
    if "set_size" not in g or g.empty:
        return g
    key = [split_labels(g), g["config_hash"], g["seed"]]
    size = pd.to_numeric(g["set_size"], errors="coerce").fillna(0).groupby(key).transform("max")
    partial = (size > 0) & (g.groupby(key)["episode_id"].transform("nunique") < size)
    mixed = partial & g["config_hash"].isin(set(g.loc[~partial, "config_hash"]))
    if not mixed.any():
        return g
    g = g.copy()
    g.loc[mixed, "config_hash"] = g.loc[mixed, "config_hash"] + PARTIAL_SUFFIX
    return g


def scored_records(g: pd.DataFrame, version: str, task: str) -> pd.DataFrame:
    """The records of one (protocol, task) that count: on protocol v2 the scored episodes only (the start
    farther than the success distance plus :data:`sgbench.protocol.SCORING_MARGIN` from the goal); v1 stays
    the paper's (every episode counts, its unscored starts flagged on its board)."""
    if version != "2" or g.empty:
        return g
    return g[is_scored(g["start_distance"], success_distance_of(task))]


def leaderboard_tables(frame: pd.DataFrame) -> dict[tuple[str, str, str], pd.DataFrame]:
    """{(protocol version, track, task): table}, each sorted by SR."""
    tables = {}
    if frame.empty:
        return tables
    for (version, track, task), g in frame.groupby(["protocol_version", "track", "task"]):
        g = _partial_seeds_apart(g)  # a seed's coverage is of the whole set, scored or not
        coverage = {key: _coverage(c) for key, c in g.groupby([split_labels(g), "config_hash"])}
        g = scored_records(g, str(version), str(task))
        if g.empty:
            continue
        # one row per (split, configuration): val and test never pool, rank or compare (v1: no split)
        table = pd.DataFrame([dict(_row(c, coverage[(split, config)]), split=split, config_hash=config)
                              for (split, config), c in g.groupby([split_labels(g), "config_hash"])])
        table = table.join(seed_aware_columns(g, table))
        table = table.join(floor_columns(table)).assign(_split=lambda t: split_rank(t["split"]))
        if not has_splits(g):
            table = table.drop(columns="split")  # v1 tables stay without the column
        tables[(str(version), str(track), str(task))] = (  # partial-set rows apart, after the full-set ones
            table.sort_values(["_split", "partial", "SR", "SPL"], ascending=[True, True, False, False],
                              kind="stable").drop(columns="_split").reset_index(drop=True))
    return tables




def _fmt(v, pct=True):
    if isinstance(v, float) and v != v:
        return ""
    return f"{100 * v:.1f}" if pct else f"{v:.3f}"


def _seed_aware_cells(r) -> list[str]:
    """``[lo, hi]`` (§: one seed, episodes only), IQM, ``P [lo, hi]`` (empty without a ``none`` row)."""
    if "SR_seed_lo" not in r:
        return ["", "", ""]
    one_seed = " §" if " only (1 seed" in str(r["seed_aware_basis"]) else ""
    p = r["P_gt_none"]
    return [f"[{_fmt(r['SR_seed_lo'])}, {_fmt(r['SR_seed_hi'])}]{one_seed}", _fmt(r["IQM"]),
            "" if p != p else f"{p:.2f} [{r['P_gt_none_lo']:.2f}, {r['P_gt_none_hi']:.2f}]"]


def markdown_table(table: pd.DataFrame, mine: set | None = None, committed: set | None = None) -> str:
    """The table in Markdown; with ``mine`` (the config hashes of the user's records), a first column
    ``run`` says which rows are the user's (``yours``), which the committed records' (``committed``)
    and which both (``yours = committed``: the same agent files, e.g. a shipped checkpoint), and
    where the table has ``P_vs_committed`` (:func:`sgbench.stats.improvement_over`) a last column
    gives each of the user's rows its probability of improvement over each committed row."""
    text = _markdown_table(table)
    if mine is None:
        return text
    committed = committed or set()

    def mark(config_hash) -> str:
        h = str(config_hash).removesuffix(PARTIAL_SUFFIX)
        if h in mine:
            return "yours = committed" if h in committed else "**yours**"
        return "committed"

    lines = text.split("\n")
    marks = ["run", "---"] + [mark(h) for h in table["config_hash"]]
    lines = [f"|{m}{line}" if i == 1 else f"| {m} {line}" for i, (m, line) in enumerate(zip(marks, lines))]
    if "P_vs_committed" in table:  # the user's rows against each committed one (sgbench.stats.improvement_over)
        extra = ["P(> committed)", "---"] + [str(v or "") for v in table["P_vs_committed"]]
        lines = [f"{line}{e}|" if i == 1 else f"{line} {e} |" for i, (line, e) in enumerate(zip(lines, extra))]
    return "\n".join(lines)


def _markdown_table(table: pd.DataFrame) -> str:
    header = ["agent", "builder", "encoder", "SR@2.0", "SR@2.4", "SR@3.0", "SR (95% CI)", "SR [seed-aware 95%]",
              "IQM", "P(> none)", "vs floor", "seed std",
              "SPL", "collisions", "time-outs", "seeds", "episodes", "budget"]
    if "split" in table:  # protocol v2: the episode set (val / test) of each row
        header.insert(3, "split")
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for _, r in table.iterrows():
        budget = f"{r['budget']:,}" + (" †" if r["nonstandard_budget"] else "")
        lines.append("| " + " | ".join([
            r["agent"], r["builder"], r["encoder"], *([r["split"]] if "split" in table else []),
            _fmt(r["SR@2"]), _fmt(r["SR@2.4"]), _fmt(r["SR@3"]),
            f"{_fmt(r['SR'])} [{_fmt(r['SR_lo'])}, {_fmt(r['SR_hi'])}]", *_seed_aware_cells(r), str(r.get("vs_floor", "")),
            _fmt(r["SR_seed_std"]),
            _fmt(r["SPL"], pct=False), _fmt(r["collisions"]), _fmt(r["time_outs"]),
            str(r["seeds"]) + (" ◊" if r.get("uncommitted", False) else ""),
            _episodes_cell(r), budget]) + " |")
    return "\n".join(lines)


def _episodes_cell(r) -> str:
    """Episodes per seed, ``30 of 300 ‡`` for a partial set (``--episodes K``; not ranked with full sets)."""
    per_seed = r["episodes"] / max(int(r["seeds"]), 1)
    text = f"{per_seed:.0f}" if float(per_seed).is_integer() else f"{per_seed:.1f}"
    if r.get("partial", False):
        return f"{text} of {int(r['set_size'])} ‡"
    return text


def write_training_figures(frame: pd.DataFrame, out_dir: Path) -> list[Path]:
    """One training-curve figure per (task, track, agent, training builder, encoder) of trained agents
    whose run folders (beside each record's checkpoint) hold an ``episodes.csv``. The training builder
    is the run's ``train_builder`` where it was tested on other graphs (a robustness level), else its
    builder."""
    from sgbench.viz.training import plot_training_runs

    written = []
    if frame.empty or "checkpoint" not in frame:
        return written
    runs = frame.dropna(subset=["checkpoint"]).drop_duplicates("run_id")
    trained_on = [_options_dict(o).get("train_builder", b) for o, b in
                  zip(runs["agent_options"] if "agent_options" in runs else [None] * len(runs), runs["builder"])]
    runs = runs.assign(trained_on=trained_on)
    for (task, track, agent, builder, encoder), g in runs.groupby(["task", "track", "agent", "trained_on", "encoder"]):
        folders = {int(r.seed): Path(r.checkpoint).parent for r in g.itertuples()
                   if (Path(r.checkpoint).parent / "episodes.csv").exists()}
        if folders:
            name = f"{task}-{track}-{agent}-{builder}-{encoder}.png"
            written.append(plot_training_runs(folders, f"{agent} on {task}: {builder} graphs, {encoder} encoder "
                                                       f"({track} track)", out_dir / name))
    return written


PAPER_EXPLANATION = (
    "Each row of the paper's tables (one trained model, success rate at one start distance) beside the v1 "
    "ground-truth row of the same task and encoder of each agent, at the same distance: SR over that "
    "distance's episodes of every seed, with its seed-aware 95% interval (`sgbench/paper.py` says which "
    "scene is which task, and how the paper's models differ from ours).")


def write_paper_comparison(frame: pd.DataFrame, out: Path) -> tuple[list[Path], str]:
    """``paper-tables.md`` and ``.csv`` where the records hold protocol-v1 ground-truth rows of the
    paper's tasks and encoders (:mod:`sgbench.paper`), and the Markdown table; ``([], "")`` otherwise."""
    from sgbench.paper import AGENTS, paper_comparison, paper_markdown

    table = paper_comparison(frame)
    if table.empty or not any(table[f"{agent}_seeds"].any() for agent in AGENTS):
        return [], ""
    md, csv = out / "paper-tables.md", out / "paper-tables.csv"
    text = paper_markdown(table)
    _atomic(md, lambda tmp: Path(tmp).write_text(text + "\n"))
    _atomic(csv, lambda tmp: table.to_csv(tmp, index=False))
    return [md, csv], text


def write_leaderboard(frame: pd.DataFrame, out_dir: str | Path, tables: dict | None = None,
                      html: bool = False) -> list[Path]:
    """Write per-table Markdown, CSV, PNG and SVG (:mod:`sgbench.viz.board_plots`), the summary figures,
    the records summary and ``README.md``; with ``html``, ``index.html`` too (:mod:`sgbench.html_board`);
    ``tables``: the :func:`leaderboard_tables` of ``frame`` where the caller has them already (they are
    not made twice)."""
    out = Path(out_dir)
    written: list[Path] = []
    sections = []
    tables = leaderboard_tables(frame) if tables is None else tables
    from sgbench.viz.board_plots import plot_board, write_summaries

    for (version, track, task), whole in sorted(tables.items()):
        g_all = frame[(frame["protocol_version"].astype(str) == version) & (frame["track"] == track)
                      & (frame["task"] == task)]
        # protocol v2: one board per split (test, the one to report, first); v1: one board
        parts = ([(None, whole, g_all)] if "split" not in whole else
                 [(sp, whole[whole["split"] == sp].reset_index(drop=True), g_all[split_labels(g_all) == sp])
                  for sp in sorted(whole["split"].unique(), key=lambda v: (v != "test", v))])
        for split, table, g in parts:
            stem = f"{task}-{track}-v{version}" + (f"-{split}" if split else "")
            csv = out / f"{stem}.csv"
            _atomic(csv, lambda tmp: table.drop(columns="agent_base").to_csv(tmp, index=False))
            md_text = markdown_table(table)
            md = out / f"{stem}.md"
            _atomic(md, lambda tmp: Path(tmp).write_text(md_text + "\n"))
            what = f"{task} ({track} track, protocol v{version}" + (f", {split} split)" if split else ")")
            written += [md, csv, *plot_board(table, g, what, out / f"{stem}.png", version, task)]
            sections.append(f"## {what}\n\n{md_text}\n\n![{stem}]({stem}.png)\n")
    summaries = write_summaries(tables, out)  # one figure per protocol: every row's SR and interval per task
    written += summaries
    if summaries:
        sections.insert(0, "## Every row at a glance\n\nSR with its seed-aware 95% interval, one panel per task "
                           "(protocol v2: the test split):\n\n"
                        + "\n".join(f"![{p.stem}]({p.name})" for p in summaries if p.suffix == ".png") + "\n")
    if not frame.empty:
        # the checkpoint's hash names the agent file behind each run; untrained agents have none
        keys = ["protocol_version", "track", "task", "agent", "builder", "encoder", "seed", "budget",
                "config_hash", "run_id"] + (["checkpoint_sha256"] if "checkpoint_sha256" in frame else [])
        if has_splits(frame):
            keys.insert(3, "split")
        summary = frame.groupby(keys, dropna=False).agg(
            episodes=("success", "size"), SR=("success", "mean"), SPL=("spl", "mean"),
            collisions=("collision", "mean"), time_outs=("time_out", "mean"), steps=("steps", "mean")).reset_index()
        path = out / "records-summary.csv"
        _atomic(path, lambda tmp: summary.to_csv(tmp, index=False))
        written.append(path)
    from sgbench.robustness import write_robustness  # SR against graph quality, where records sweep a level

    robust, robust_md = write_robustness(frame, out)
    if robust:
        written += robust
        sections.append("## Robustness: success rate against graph quality\n\n[robustness.md](robustness.md) "
                        "(every point: [robustness.csv](robustness.csv)); `sgbench robustness` makes these "
                        "records.\n\n" + robust_md.split("## Where each encoder stops beating `none`\n\n", 1)[-1]
                        .split("\n## Every point", 1)[0])
    paper, paper_md = write_paper_comparison(frame, out)
    if paper:
        written += paper
        sections.append(f"## Beside the paper's Tables II and III\n\n{PAPER_EXPLANATION}\n\n{paper_md}\n")
    figures = write_training_figures(frame, out / "training")
    written += figures
    if figures:
        sections.append("## Training curves\n\nCurriculum level and training success of every seed "
                        "(`episodes.csv` of each training run):\n\n"
                        + "\n".join(f"![{p.stem}](training/{p.name})" for p in figures) + "\n")
    intro = ("# sgbench leaderboard\n\nSuccess rates (%) on the frozen episode sets of the standard protocol "
             "(`sgbench evaluate`), compiled by `sgbench leaderboard` from the per-episode records. "
             "SR@R is the success rate of the episodes starting R m from the target (the paper's columns); "
             "the 95% interval is Wilson's, pooled over the seeds' episodes; 'seed std' is the spread of SR "
             "over training seeds; † marks a training budget other than the task's standard one; 'episodes' is per seed, "
             "and ‡ marks a partial episode set (`--episodes K`), listed after the full-set rows and not ranked "
             "with them; ◊ beside its seeds marks a row some of whose records were made by code with uncommitted "
             "changes (its "
             "`code_version` ends in `.dirty`): re-evaluate its checkpoint from a commit to reproduce it.\n")
    intro += f"\n{STATS_EXPLANATION}\n"
    readme = out / "README.md"
    # hand-written parts of a board: CLAIMS.md opens it (what the results say), NOTES.md closes it
    claims, extra = out / "CLAIMS.md", out / "NOTES.md"
    if claims.exists():
        title, rest = intro.split("\n\n", 1)
        intro = f"{title}\n\n{claims.read_text().rstrip()}\n\n## How to read the tables\n\n{rest}"
    notes = f"\n{extra.read_text()}" if extra.exists() else ""
    body = intro + "\n" + ("\n".join(sections) if sections else "No records yet.\n") + notes
    _atomic(readme, lambda tmp: Path(tmp).write_text(body))
    written.append(readme)
    if html:
        from sgbench.html_board import write_html_board

        written.append(write_html_board(frame, tables, out / "index.html", figures=written))
    return written
