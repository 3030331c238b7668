"""The long-budget sac-cirl reference: its learning curve, SR against training steps, on v1 pole and v2 two-wall.

One training of 180k steps (10 x the standard budget) per (task, encoder, seed) with snapshots along the way, each snapshot
evaluated, drawn as SR against training steps.

    mkdir -p runs/learning-curve && OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python scripts/learning_curve.py >> runs/learning-curve/log.txt 2>&1
    .venv/bin/python scripts/learning_curve.py --summary        # redraw the curves from what has finished
    .venv/bin/python scripts/learning_curve.py --tasks two-wall:2 --encoders scene --jobs 2

Each (task, protocol, encoder, seed) is one ``sgbench train --agent sac-cirl --budget B --snapshots ...``
(ground-truth graphs; into ``<out>/<task>-v<P>/train/``, its output in ``.../<encoder>/seed<S>/train.log``),
and each snapshot one ``sgbench evaluate --checkpoint <run>/snapshots/<steps>/model.zip`` into
``<out>/<task>-v<P>/<encoder>/seed<S>/<steps>/`` (``records.sqlite``, ``evaluate.log``): on protocol 2 the
**val** split (never test), on protocol 1 its one fixed episode set (v1 has no val split). The
snapshots default to 10k steps, the task's standard budget (``baselines/sac-cirl.toml``), then 50k and
100k steps (those within the budget, and the budget). One run at a time; ``--jobs 2`` runs two
(task, encoder, seed) side by side (one core each); ``--no-train`` only evaluates the snapshots written
so far (beside trainings that run in another process). Resumable: rerun the same command; an interrupted
training resumes from its last checkpoint (its snapshots kept), an evaluated snapshot is skipped,
recorded episodes are kept, and a snapshot already written is evaluated before the training goes on.
Stopping the script (SIGTERM, Ctrl-C) stops the command it runs; none is left running behind it.

Each snapshot whose whole episode set is recorded is published: its records, compressed, to
``<board>/v<P>/training/sac-cirl-learning-curve-runs/<task>/<encoder>/seed<S>/<steps>/records.sqlite.gz``,
and a finished training's log (``episodes.csv``, ``model.json``: ``scripts/sac_cirl_diagnosis.py``
draws where its episodes end) to ``.../<encoder>/seed<S>/training/``. A published snapshot counts as
evaluated, so a run whose snapshots are all published is not trained again, and the curves of
encoders run in different sessions (on different machines) come together. Records of uncommitted code
(``code_version`` ending in ``.dirty``) are not published (``--allow-dirty`` publishes them).

After each step, per task ``<board>/v<P>/training/sac-cirl-learning-curve-<task>.csv`` (one row per
encoder and snapshot: steps, SR of the scored episodes with its seed- and layout-aware 95% interval,
:func:`sgbench.stats.seed_aware`) and its figure (``.png``, ``.svg``: one line per encoder, the
standard budget marked), from every published snapshot of the task (any encoder and seed) and those of
this invocation's runs evaluated but not published. The curve is read against the board of the same
episode set (``<board>/v1/<task>-state-v1.csv``, ``<board>/v2/<task>-state-v2-val.csv``): its floor, and
the published ``sac-cirl`` rows at the standard budget (all their seeds), in the CSV's ``floor*`` and
``board_*`` columns and on the figure.
"""

from __future__ import annotations

import argparse
import contextlib
import os
import subprocess
import sys
import threading
import time
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

AGENT, BUILDER = "sac-cirl", "ground-truth"
DEFAULT_TASKS = ("pole:1", "two-wall:2")
"""The reference's (task, protocol) pairs: v1 ``pole`` and v2 ``two-wall``."""
DEFAULT_BUDGET = 180_000
"""10 x the standard budget (18,000 steps on every task, ``baselines/sac-cirl.toml``)."""
OTHER_SNAPSHOTS = (10_000, 50_000, 100_000)
"""The snapshots beside the standard budget's (those within the budget)."""
V1_NOTE = "protocol 1 has one fixed episode set per task (the paper's scenes), no val split: its SR is on that set"
PUBLISHED = "sac-cirl-learning-curve-runs"
"""The folder, in ``<board>/v<P>/training/``, of the curves' published records and training logs."""


@dataclass(frozen=True)
class Job:
    """One training run of the curve and its snapshots' evaluations."""

    task: str
    protocol: int
    encoder: str
    seed: int

    def __str__(self) -> str:
        return f"{self.task} v{self.protocol} {self.encoder} seed {self.seed}"


def parse_task(text: str) -> tuple[str, int]:
    """``"two-wall:2"`` -> ``("two-wall", 2)``; a bare task is protocol 2's."""
    task, _, protocol = text.partition(":")
    if not task or protocol not in ("", "1", "2"):
        raise ValueError(f"--tasks takes TASK:PROTOCOL (protocol 1 or 2), e.g. pole:1 two-wall:2; got {text!r}")
    return task, int(protocol or 2)


def standard_budget(task: str) -> int:
    from sgbench.training.config import standard_budget as budget

    return budget(task, AGENT)


def default_snapshots(task: str, budget: int) -> tuple[int, ...]:
    """The task's standard budget and :data:`OTHER_SNAPSHOTS`, those within ``budget``, and ``budget``."""
    return tuple(sorted({s for s in (standard_budget(task), *OTHER_SNAPSHOTS) if s <= budget} | {budget}))


class Curve:
    """Where one invocation's runs, records and figures lie, and what of them has finished."""

    def __init__(self, out: Path, board: Path, budget: int, snapshots: tuple[int, ...] | None, text_encoder: str,
                 episodes: int | None, hyper: list[str], sgbench: str, device: str = "cpu", allow_dirty: bool = False):
        self.out, self.board, self.budget, self.text_encoder = Path(out), Path(board), int(budget), text_encoder
        self.given_snapshots, self.episodes, self.hyper, self.sgbench = snapshots, episodes, list(hyper), sgbench
        self.device, self.allow_dirty = device, allow_dirty

    def snapshots(self, task: str) -> tuple[int, ...]:
        return self.given_snapshots or default_snapshots(task, self.budget)

    def task_dir(self, task: str, protocol: int) -> Path:
        return self.out / f"{task}-v{protocol}"

    def job_dir(self, job: Job) -> Path:
        return self.task_dir(job.task, job.protocol) / job.encoder / f"seed{job.seed}"

    def settings(self, job: Job):
        from sgbench.training.config import TrainSettings

        return TrainSettings(task=job.task, builder=BUILDER, encoder=job.encoder, text_encoder=self.text_encoder,
                             seed=job.seed, budget=self.budget, out=str(self.task_dir(job.task, job.protocol) / "train"),
                             protocol=job.protocol, agent=AGENT, snapshots=self.snapshots(job.task))

    def snapshot(self, job: Job, steps: int) -> Path:
        from sgbench.training.snapshots import snapshot_path

        return snapshot_path(self.settings(job).run_dir(), steps)

    def eval_dir(self, job: Job, steps: int) -> Path:
        return self.job_dir(job) / str(steps)

    def set_size(self, task: str, protocol: int) -> int:
        """Episodes a seed plays at a snapshot: the whole set (v2: val), or ``--episodes``."""
        from sgbench.protocol import load_episode_set

        if self.episodes is not None:
            return self.episodes
        split = "val" if protocol == 2 else None
        return len(load_episode_set(task, protocol=protocol, split=split).episodes)

    def trained(self, job: Job) -> bool:
        import json

        final = self.settings(job).run_dir() / "model.zip"
        sidecar = final.with_suffix(".json")
        if not (final.exists() and sidecar.exists()):
            return False
        try:
            return int(json.loads(sidecar.read_text()).get("steps_done", 0)) >= self.budget
        except (ValueError, OSError):
            return False

    def published_dir(self, task: str, protocol: int) -> Path:
        """The task's published records and training logs (committed with the board)."""
        return self.board / f"v{protocol}" / "training" / PUBLISHED / task

    def published_records(self, job: Job, steps: int) -> Path:
        return self.published_dir(job.task, job.protocol) / job.encoder / f"seed{job.seed}" / str(steps) / \
            "records.sqlite.gz"

    def published(self, job: Job, steps: int) -> bool:
        from sgbench.records import recorded_episodes

        return recorded_episodes(self.published_records(job, steps)) >= self.set_size(job.task, job.protocol)

    def evaluated(self, job: Job, steps: int) -> bool:
        """The snapshot's whole episode set is recorded: in this invocation's runs, or published."""
        return (recorded(self.eval_dir(job, steps)) >= self.set_size(job.task, job.protocol)
                or self.published(job, steps))

    def finished(self, job: Job) -> bool:
        """Every snapshot of the run is evaluated (and the training done, unless all are published)."""
        snapshots = self.snapshots(job.task)
        if all(self.published(job, s) for s in snapshots):
            return True
        return self.trained(job) and all(self.evaluated(job, s) for s in snapshots if self.snapshot(job, s).exists())

    def publish(self, job: Job) -> None:
        """Publish the run's evaluated snapshots not published yet (records from committed code only,
        unless ``allow_dirty``), and its training log once the training is done."""
        import shutil

        from sgbench.records import pack_records

        for steps in self.snapshots(job.task):
            db = self.eval_dir(job, steps) / "records.sqlite"
            if self.published(job, steps) or recorded(db.parent) < self.set_size(job.task, job.protocol):
                continue
            dirty = [v for v in code_versions(db) if v.endswith(".dirty")]
            if dirty and not self.allow_dirty:
                _say(f"not published: {db} was recorded from uncommitted code ({dirty[0]}); commit and evaluate "
                     f"again (--allow-dirty publishes it)")
                continue
            pack_records(db, self.published_records(job, steps))
        run = self.settings(job).run_dir()
        if self.trained(job):
            target = self.published_dir(job.task, job.protocol) / job.encoder / f"seed{job.seed}" / "training"
            target.mkdir(parents=True, exist_ok=True)
            for name in ("episodes.csv", "model.json"):
                if (run / name).exists():
                    shutil.copyfile(run / name, target / name)

    def train_command(self, job: Job) -> list[str]:
        command = [self.sgbench, "train", "--agent", AGENT, "--task", job.task, "--protocol", str(job.protocol),
                   "--builder", BUILDER, "--encoder", job.encoder, "--text-encoder", self.text_encoder,
                   "--seed", str(job.seed), "--budget", str(self.budget),
                   "--snapshots", ",".join(map(str, self.snapshots(job.task))),
                   "--out", str(self.task_dir(job.task, job.protocol) / "train"), "--device", self.device, "--quiet"]
        for pair in self.hyper:
            command += ["--hyper", pair]
        return command

    def evaluate_command(self, job: Job, steps: int) -> list[str]:
        command = [self.sgbench, "evaluate", "--task", job.task, "--protocol", str(job.protocol), "--agent", AGENT,
                   "--builder", BUILDER, "--encoder", job.encoder, "--text-encoder", self.text_encoder,
                   "--checkpoint", str(self.snapshot(job, steps)), "--out", str(self.eval_dir(job, steps)),
                   "--workers", "1", "--quiet"]
        if job.protocol == 2:
            command += ["--split", "val"]
        if self.episodes is not None:
            command += ["--episodes", str(self.episodes)]
        return command


def recorded(folder: Path) -> int:
    """Episodes recorded in ``folder/records.sqlite`` (0 if none)."""
    from sgbench.records import recorded_episodes

    return recorded_episodes(folder / "records.sqlite")


def code_versions(db: Path) -> list[str]:
    """The ``code_version`` of every run in the records database ``db``."""
    from sgbench.records import open_records

    with open_records(db) as conn:
        return [row[0] for row in conn.execute("SELECT code_version FROM runs")]


RUNNING: set = set()
"""The sgbench commands running now (stopped with this script)."""
STOPPING = threading.Event()
"""Set when this script is told to stop: no command starts after it."""


def call(command: list[str], log: Path) -> int:
    """Run one sgbench command, its output appended to ``log``; its exit status."""
    log.parent.mkdir(parents=True, exist_ok=True)
    with log.open("a") as f:
        if STOPPING.is_set():
            return 1
        proc = subprocess.Popen(command, stdout=f, stderr=subprocess.STDOUT)
        RUNNING.add(proc)
        try:
            return proc.wait()
        finally:
            RUNNING.discard(proc)
            if proc.poll() is None:  # this script is stopping: so does its command
                proc.terminate()
                proc.wait()


@contextlib.contextmanager
def stopping_commands():
    """While inside: SIGTERM and SIGINT stop the running commands too (:func:`_stop`)."""
    import signal

    if threading.current_thread() is not threading.main_thread():
        yield
        return
    before = {sig: signal.signal(sig, _stop) for sig in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for sig, handler in before.items():
            signal.signal(sig, handler)


def _stop(signum, frame) -> None:
    """SIGTERM or SIGINT: stop the running commands (each resumes from its last checkpoint when run
    again), start no other, and exit."""
    STOPPING.set()
    for proc in list(RUNNING):
        proc.terminate()
    raise SystemExit(128 + signum)


def _say(message: str) -> None:
    print(f"{time.strftime('%Y-%m-%d %H:%M:%S')} {message}", flush=True)


def _step(what: str, command: list[str], log: Path) -> int:
    if STOPPING.is_set():
        return 1
    _say(f"start {what}: {' '.join(command)}")
    t0 = time.time()
    rc = call(command, log)
    _say(f"{'done' if rc == 0 else f'FAILED (exit {rc})'} {what} in {(time.time() - t0) / 60:.1f} min (log: {log})")
    return rc


def run_job(curve: Curve, job: Job, after_step=lambda: None, train: bool = True) -> int:
    """Evaluate the snapshots written already, train (or resume) to the budget (unless not ``train``),
    evaluate the rest; the number of failed commands."""
    failed = 0

    def evaluate_written() -> None:
        nonlocal failed
        for steps in curve.snapshots(job.task):
            if curve.snapshot(job, steps).exists() and not curve.evaluated(job, steps):
                failed += _step(f"evaluate {job} at {steps} steps", curve.evaluate_command(job, steps),
                                curve.eval_dir(job, steps) / "evaluate.log") != 0
                after_step()

    evaluate_written()
    if not train:
        return failed
    if not curve.trained(job):
        failed += _step(f"train {job} to {curve.budget} steps", curve.train_command(job),
                        curve.job_dir(job) / "train.log") != 0
        evaluate_written()
        after_step()
    missing = [s for s in curve.snapshots(job.task) if not curve.snapshot(job, s).exists()]
    if missing and curve.trained(job):
        _say(f"{job}: no snapshot at {', '.join(map(str, missing))} steps (the run had passed them before they were "
             f"asked for: see {curve.job_dir(job) / 'train.log'})")
    return failed


def summary(curve: Curve, task: str, protocol: int, encoders: list[str], seeds: list[int]) -> list[Path]:
    """Write the task's curve (CSV, PNG, SVG) from the snapshots whose seeds' whole sets are recorded;
    the files written ([] where nothing has finished)."""
    import pandas as pd

    from sgbench.files import write_atomic
    from sgbench.leaderboard import load_records
    from sgbench.records import recorded_episodes
    from sgbench.viz.learning_curve import board_references, curve_table, plot_learning_curve

    size = curve.set_size(task, protocol)
    folders = [p for p in sorted(curve.published_dir(task, protocol).glob("*/seed*/*/records.sqlite.gz"))
               if recorded_episodes(p) >= size]
    folders += [curve.eval_dir(job, steps) / "records.sqlite"
                for job in (Job(task, protocol, e, s) for e in encoders for s in seeds)
                for steps in curve.snapshots(task)
                if not curve.published(job, steps) and recorded(curve.eval_dir(job, steps)) >= size]
    if not folders:
        _say(f"{task} v{protocol}: no snapshot evaluated yet: no curve")
        return []
    records = load_records(folders)
    version = str(records["protocol_version"].iloc[0])
    table = curve_table(records, version, task)
    std = standard_budget(task)
    split = "val" if version == "2" else "the v1 episode set"
    table.insert(0, "task", task)
    table.insert(1, "protocol", version)
    table.insert(2, "episode_set", "val" if version == "2" else "v1 fixed set (no val split)")
    table["standard_budget"] = std
    board_name = f"{task}-state-v1.csv" if version == "1" else f"{task}-state-v2-val.csv"  # the same episodes
    board_csv = curve.board / f"v{version}" / board_name
    floor, board_rows = board_references(board_csv, AGENT, BUILDER)
    table["floor"] = floor["name"] if floor else ""
    for column in ("SR", "lo", "hi"):
        table[f"floor_{column}"] = floor[column] if floor else float("nan")
    rows = board_rows.set_index("encoder")
    for column, source in (("board_SR", "SR"), ("board_lo", "lo"), ("board_hi", "hi"), ("board_seeds", "seeds")):
        table[column] = table["encoder"].map(rows[source]) if len(rows) else float("nan")
    base = curve.board / f"v{version}" / "training" / f"{AGENT}-learning-curve-{task}"
    write_atomic(base.with_suffix(".csv"), lambda tmp: table.to_csv(tmp, index=False, float_format="%.2f"))
    note = "v1: its one fixed episode set\n(no val split)" if version == "1" else "v2: val split, scored starts"
    title = f"{AGENT} on {task} (protocol v{version}, {split}): SR against training steps"
    written = [base.with_suffix(".csv"), *plot_learning_curve(table, title, base.with_suffix(".png"), std, note,
                                                              floor=floor, board_rows=board_rows)]
    shown = table.assign(**{c: table[c].map(lambda v: f"{v:.1f}") for c in ("SR", "SR_lo", "SR_hi")})
    with pd.option_context("display.width", 200):
        print(shown[["encoder", "steps", "seeds", "episodes", "SR", "SR_lo", "SR_hi", "per_seed"]].to_string(index=False))
    if version == "1":
        print(f"({V1_NOTE})")
    _say(f"wrote {', '.join(map(str, written))}")
    return written


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0],
                                formatter_class=argparse.ArgumentDefaultsHelpFormatter)
    p.add_argument("--tasks", nargs="+", default=list(DEFAULT_TASKS), metavar="TASK:PROTOCOL",
                   help="tasks and their protocol (1 or 2; a bare task: 2)")
    p.add_argument("--encoders", nargs="+", default=["scene", "none"], help="graph encoders, one line each")
    p.add_argument("--seeds", type=int, nargs="+", default=[0], help="training seeds")
    p.add_argument("--budget", type=int, default=DEFAULT_BUDGET, help="training steps of each run")
    p.add_argument("--snapshots", default=None, metavar="STEPS",
                   help="comma-separated step counts (default: 10k, the task's standard budget, 50k, 100k, "
                        "those within --budget, and --budget)")
    p.add_argument("--out", type=Path, default=Path("runs/learning-curve"), help="runs and records")
    p.add_argument("--board", type=Path, default=Path("leaderboard"),
                   help="the curves go to <board>/v<P>/training/sac-cirl-learning-curve-<task>.{csv,png,svg}")
    p.add_argument("--jobs", type=int, default=1, help="runs side by side (one core each)")
    p.add_argument("--summary", action="store_true", help="only redraw the curves from what has finished")
    p.add_argument("--no-train", action="store_true",
                   help="evaluate (and publish) the snapshots written so far, train nothing: beside a training "
                        "that runs in another process")
    p.add_argument("--episodes", type=int, default=None,
                   help="episodes a snapshot plays (default: the whole set; fewer only to try the pipeline)")
    p.add_argument("--text-encoder", default=None, help="text encoder (default: sgbench's)")
    p.add_argument("--hyper", action="append", default=[], metavar="KEY=VALUE",
                   help="a [hyper] override of baselines/sac-cirl.toml (not the reference: only to try the pipeline)")
    p.add_argument("--device", default="cpu", help="where the networks train (sgbench train --device): cpu, cuda")
    p.add_argument("--allow-dirty", action="store_true",
                   help="publish records made from uncommitted code too (not for the committed board)")
    p.add_argument("--sgbench", default=str(Path(sys.executable).parent / "sgbench"), help="the sgbench command")
    args = p.parse_args(argv)
    from sgbench.encoders import ENCODERS
    from sgbench.registry import RegistryError
    from sgbench.sim.tasks import get_task_spec
    from sgbench.text import DEFAULT_TEXT_ENCODER, TEXT_ENCODERS
    from sgbench.training.snapshots import check_snapshots, parse_snapshots

    try:
        tasks = [parse_task(t) for t in args.tasks]
        for task, protocol in tasks:
            get_task_spec(task, protocol)
        for encoder in args.encoders:
            ENCODERS.get(encoder)
        TEXT_ENCODERS.get(args.text_encoder or DEFAULT_TEXT_ENCODER)
        snapshots = parse_snapshots(args.snapshots) or None
        for task, _ in tasks:
            check_snapshots(snapshots or default_snapshots(task, args.budget), args.budget, {})
        if args.jobs < 1:
            raise ValueError(f"--jobs must be at least 1, got {args.jobs}")
    except (ValueError, FileNotFoundError, RegistryError) as exc:
        print(f"learning_curve.py: error: {exc.args[0] if isinstance(exc, KeyError) else exc}", file=sys.stderr)
        return 2
    curve = Curve(args.out, args.board, args.budget, snapshots, args.text_encoder or DEFAULT_TEXT_ENCODER,
                  args.episodes, args.hyper, args.sgbench, args.device, args.allow_dirty)
    jobs = [Job(task, protocol, encoder, seed) for task, protocol in tasks for seed in args.seeds
            for encoder in args.encoders]
    failed = 0
    lock = threading.Lock()

    def draw(task: str, protocol: int) -> None:
        with lock:  # one summary writer at a time
            summary(curve, task, protocol, args.encoders, args.seeds)

    if not args.summary:
        os.environ.setdefault("OMP_NUM_THREADS", "1")
        args.out.mkdir(parents=True, exist_ok=True)
        todo = []
        for job in jobs:
            if curve.finished(job):
                curve.publish(job)
                _say(f"skip {job}: every snapshot evaluated ({curve.budget} steps trained, or all published)")
            else:
                todo.append(job)

        def one(job: Job) -> int:
            def after_step() -> None:
                with lock:
                    curve.publish(job)
                draw(job.task, job.protocol)

            failed = run_job(curve, job, after_step=after_step, train=not args.no_train)
            with lock:  # snapshots evaluated by another process while the training still runs
                curve.publish(job)
            return failed

        with stopping_commands(), ThreadPoolExecutor(max_workers=args.jobs) as pool:
            failed = sum(pool.map(one, todo))
    for task, protocol in tasks:
        draw(task, protocol)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
