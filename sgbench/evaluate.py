"""``sgbench evaluate``: run the protocol's episode set and stream records to SQLite.

For each seed: train the agent under the task's standard budget (trainable agents
without ``--checkpoint``), then play every episode of the frozen set and commit one
record per episode. Runs resume: episodes already recorded for the same run id are
skipped. Episodes are independent and seeded by their ids, so any number of workers
(processes, or Ray tasks with ``--backend ray``) gives the same records.
"""

from __future__ import annotations

import math
import subprocess
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable

from sgbench.protocol import Episode, load_episode_set, representative_subset
from sgbench.plugins import run_plugins
from sgbench.records import EpisodeRecord, RecordStore, RunInfo, checkpoint_sha256
from sgbench.runner import EpisodeRunner
from sgbench.text import DEFAULT_TEXT_ENCODER

BACKENDS = ("local", "ray")


@dataclass(frozen=True)
class EvalConfig:
    """What ``sgbench evaluate`` was asked to do (see ``sgbench evaluate --help``)."""

    task: str
    agent: str
    builder: str = "ground-truth"
    builder_options: dict = field(default_factory=dict)
    encoder: str = "none"
    encoder_options: dict = field(default_factory=dict)
    text_encoder: str = DEFAULT_TEXT_ENCODER
    agent_options: dict = field(default_factory=dict)
    track: str = "state"
    seeds: tuple[int, ...] = (0,)
    budget: int | None = None
    checkpoint: str | None = None
    workers: int = 1
    episodes: int | None = None
    out: str = "runs/eval"
    backend: str = "local"
    video: int = 0
    retrain: bool = False
    """Train a trainable agent even where ``baselines/checkpoints/`` ships a checkpoint for it."""
    hyper: dict = field(default_factory=dict)
    """Training hyper-parameters of a trainable agent (``--hyper KEY=VALUE``, e.g. ``distill_steps=500``
    for a small smoke run); its records name every one that differs from the standard."""
    protocol: int = 1
    """``1``: the paper's fixed scenes; ``2``: layouts that vary (``tasks/v2/``), trained on train
    layouts, evaluated on ``split``."""
    split: str | None = None
    """Protocol 2: ``val`` (for choosing settings) or ``test`` (the default; for reporting only)."""
    train_builder: str | None = None
    """(Trainable agents) the builder the agent was trained with, where the evaluation's graphs come
    from another (``builder``): a ground-truth-trained agent tested on noisy graphs. ``None``: ``builder``.
    Records name it in the run's agent options where it differs (``dagger (train_builder="ground-truth")``)."""
    train_builder_options: dict = field(default_factory=dict)
    """Its options (with ``train_builder``)."""
    fresh_layouts: int = 0
    """Protocol 2: play ``fresh_layouts`` new layouts of ``split``'s id range, outside its frozen set
    (:func:`sgbench.protocol.fresh_episode_set`), instead of the frozen set; 0: the frozen set."""
    fresh_seed: int = 0
    """Which fresh layouts (with ``fresh_layouts``): the same seed, the same layouts and episodes."""

    @property
    def protocol_version(self) -> str:
        """The protocol of the records: ``"2"`` for a task with layouts, else ``"1"``."""
        from sgbench.sim.tasks import get_task_spec

        return "2" if get_task_spec(self.task, self.protocol).has_layouts else "1"

    @property
    def eval_split(self) -> str | None:
        from sgbench.protocol import check_split

        return check_split(self.protocol_version, self.split)

    @property
    def record_split(self) -> str | None:
        """The split the records carry: ``eval_split``, or the fresh set's label (``test-fresh20-seed0``)."""
        from sgbench.protocol import fresh_split_label

        if not self.fresh_layouts:
            return self.eval_split
        return fresh_split_label(self.eval_split, self.fresh_layouts, self.fresh_seed)

    def episode_set(self):
        """The episodes this evaluation plays: the frozen set of its task and split, or its fresh set."""
        from sgbench.protocol import fresh_episode_set
        from sgbench.sim.tasks import get_task_spec

        spec = get_task_spec(self.task, self.protocol)
        if self.fresh_layouts:
            return fresh_episode_set(spec.name, self.fresh_layouts, self.fresh_seed, self.eval_split)
        return load_episode_set(self.task if str(self.task).endswith(".toml") else spec.name,
                                protocol=self.protocol_version, split=self.eval_split)


#: Folders of a checkout that hold results and user docs, not code: a change there leaves the
#: code that evaluates unchanged, so :func:`code_version` does not call it dirty.
NOT_CODE = ("leaderboard", "docs")


def code_version(root: str | Path | None = None) -> str:
    """The git commit of the code (with ``.dirty`` for uncommitted changes to tracked files outside
    :data:`NOT_CODE`), else the package version.

    :param root: the checkout (default: the one this package is imported from).
    """
    import sgbench

    root = Path(root) if root is not None else Path(__file__).resolve().parents[1]
    try:
        rev = subprocess.run(["git", "-C", str(root), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=5, check=True).stdout.strip()
        dirty = subprocess.run(["git", "-C", str(root), "status", "--porcelain", "--untracked-files=no", "--", ".",
                                *(f":(exclude){folder}" for folder in NOT_CODE)],
                               capture_output=True, text=True, timeout=5, check=True).stdout.strip()
        return f"{sgbench.__version__}+{rev}{'.dirty' if dirty else ''}"
    except (OSError, subprocess.SubprocessError):
        return sgbench.__version__


def _agent_class(name: str):
    from sgbench.agents import AGENTS

    return AGENTS.get(name)


def check_config(config: EvalConfig):
    """Validate every name and option before anything is written; returns the agent class."""
    from sgbench.builders import make_builder
    from sgbench.encoders import make_encoder
    from sgbench.protocol import check_split
    from sgbench.sim.gym_env import TRACKS
    from sgbench.sim.tasks import get_task_spec
    from sgbench.text import make_text_encoder

    _check_task_name(config.task, get_task_spec(config.task, config.protocol))
    check_split(config.protocol_version, config.split)  # a split the protocol lacks fails before anything is written
    if config.fresh_layouts and config.protocol_version != "2":  # its count is fresh_episode_set's to check
        raise ValueError(f"--fresh-layouts: task {config.task!r} has one fixed scene (protocol 1), so there are "
                         f"no fresh layouts; use --protocol 2")
    if config.episodes is not None and (isinstance(config.episodes, bool) or not isinstance(config.episodes, int)
                                        or config.episodes < 1):
        raise ValueError(f"--episodes must be a whole number of at least 1, got {config.episodes!r}; leave it out "
                         f"to run the whole episode set")
    if config.track not in TRACKS:
        raise ValueError(f"unknown track {config.track!r}; valid tracks: {', '.join(TRACKS)}")
    if config.backend not in BACKENDS:
        raise ValueError(f"unknown backend {config.backend!r}; valid backends: {', '.join(BACKENDS)}")
    if config.workers < 1:
        raise ValueError(f"--workers must be >= 1, got {config.workers}")
    agent_cls = _agent_class(config.agent)
    text = make_text_encoder(config.text_encoder)
    make_builder(config.builder, **config.builder_options)
    if config.train_builder is not None:
        if not getattr(agent_cls, "trainable", False):
            raise ValueError(f"agent {config.agent!r} is not trainable: it takes no --train-builder")
        make_builder(config.train_builder, **config.train_builder_options)
    elif config.train_builder_options:
        raise ValueError("--train-builder-opt needs --train-builder")
    make_encoder(config.encoder, text.dim, **config.encoder_options)
    check_graph_options(agent_cls, config)
    check_agent_options(agent_cls, config)
    check_out_folder(config.out)
    if config.checkpoint is not None:
        if not getattr(agent_cls, "trainable", False):
            raise ValueError(f"agent {config.agent!r} is not trainable: it takes no --checkpoint")
        if len(config.seeds) > 1:
            raise ValueError(f"--checkpoint is one trained agent: its records carry its own training seed, "
                             f"so give no --seeds (got {','.join(map(str, config.seeds))})")
        agent_cls.check_checkpoint(config.checkpoint, training_config(config))
    return agent_cls


def training_config(config: EvalConfig) -> EvalConfig:
    """``config`` as its agent was (or is to be) trained: its builder is ``train_builder`` where set."""
    from dataclasses import replace

    if config.train_builder is None:
        return config
    return replace(config, builder=config.train_builder, builder_options=dict(config.train_builder_options),
                   train_builder=None, train_builder_options={})


def train_graphs(config: EvalConfig) -> dict:
    """What the run's agent options add for an agent trained on other graphs than it is evaluated on:
    ``train_builder`` (and ``train_builder_options`` unless empty); ``{}`` where they are the same."""
    if config.train_builder is None or (config.train_builder, dict(config.train_builder_options)) == (
            config.builder, dict(config.builder_options)):
        return {}
    out = {"train_builder": config.train_builder}
    if config.train_builder_options:
        out["train_builder_options"] = dict(config.train_builder_options)
    return out


def _check_task_name(task: str, spec) -> None:
    """A spec file under a built-in task's name must be that task: else its records would pass for
    the built-in task's (and be played on its episode set)."""
    from sgbench.sim.tasks import TASKS, get_task_spec, task_path

    if not str(task).endswith(".toml") or spec.name not in TASKS:
        return
    protocol = 2 if spec.has_layouts else 1
    builtin = get_task_spec(spec.name, protocol)
    if (task_path(task).resolve() != task_path(spec.name, protocol).resolve()
            and builtin.content_hash != spec.content_hash):
        raise ValueError(f"{task}: names the built-in task {spec.name!r} (name = \"{spec.name}\") but its content "
                         f"differs (spec hash {spec.content_hash}, {spec.name!r} has {builtin.content_hash}): its "
                         f"records would pass for {spec.name!r}'s. Give it a name of its own and make its episode "
                         f"set with `sgbench episodes --task {task}`")


def ignored_graph_options(config: EvalConfig) -> list[str]:
    """The graph options of ``config`` that differ from the defaults (the flags that set them):
    an agent that reads no graph would ignore every one."""
    given = [("--builder", config.builder != "ground-truth"), ("--builder-opt", bool(config.builder_options)),
             ("--encoder", config.encoder != "none"), ("--encoder-opt", bool(config.encoder_options)),
             ("--train-builder", config.train_builder is not None)]
    return [flag for flag, set_ in given if set_]


def check_graph_options(agent_cls, config: EvalConfig) -> None:
    """Refuse a builder or encoder for an agent that reads no scene graph (it would be silently
    ignored, and its records would say ``-``)."""
    if getattr(agent_cls, "uses_graph", False):
        return
    ignored = ignored_graph_options(config)
    if ignored:
        raise ValueError(f"agent {config.agent!r} reads no scene graph, so {' and '.join(ignored)} would be ignored: "
                         f"leave {'them' if len(ignored) > 1 else 'it'} out, or give an agent that reads graphs "
                         f"(dagger, sac-cirl, or your own with uses_graph = True)")


def check_agent_options(agent_cls, config: EvalConfig) -> None:
    """Refuse ``--agent-opt`` keys the agent does not take and ``--hyper`` for agents that do not
    train, before anything is written. An agent may check its own (``check_options(config)``)."""
    import inspect

    name = config.agent
    if config.hyper and not getattr(agent_cls, "trainable", False):
        raise ValueError(f"agent {name!r} is not trainable: it takes no --hyper")
    if config.hyper and config.checkpoint is not None:
        raise ValueError(f"--hyper sets how {name!r} trains, but --checkpoint {config.checkpoint} is trained "
                         f"already: give one or the other")
    if hasattr(agent_cls, "check_options"):
        agent_cls.check_options(config)
        return
    try:
        params = inspect.signature(agent_cls).parameters
    except (TypeError, ValueError):
        return
    if any(p.kind is inspect.Parameter.VAR_KEYWORD for p in params.values()):
        return
    reserved = {"env", "seed", "checkpoint", "encoder", "encoder_options"}
    valid = [k for k, p in params.items() if k not in reserved and k != "self"
             and p.kind in (inspect.Parameter.POSITIONAL_OR_KEYWORD, inspect.Parameter.KEYWORD_ONLY)]
    unknown = sorted(set(config.agent_options) - set(valid))
    if unknown:
        raise ValueError(f"agent {name!r}: unknown --agent-opt {', '.join(unknown)}; its options: "
                         f"{', '.join(valid) or '(none)'}")


def check_out_folder(out: str | Path) -> None:
    """``--out`` must be a folder this process can write (made if missing); checked without creating it."""
    import os

    path = Path(out)
    probe = path
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if probe.exists() and not probe.is_dir():
        where = "is a file" if probe == path else f"cannot be made: {probe} is a file"
        raise ValueError(f"--out {out}: {where}, not a folder; give a folder (it is made if missing)")
    if not os.access(probe, os.W_OK | os.X_OK):
        where = "is not writable" if probe == path else f"cannot be made: {probe} is not writable"
        raise ValueError(f"--out {out}: {where} (read-only or no permission); give a folder you can write to")


def standard_budget(task: str, agent: str) -> int:
    """The task's standard training budget (environment steps) for ``agent`` from ``baselines/``; 0 if untrained."""
    cls = _agent_class(agent)
    if not getattr(cls, "trainable", False):
        return 0
    return int(cls.standard_budget(task))


def run_info(config: EvalConfig, seed: int, episode_set_hash: str, task_spec_hash: str,
             checkpoint: str | None, set_size: int = 0) -> RunInfo:
    """The run a record belongs to. A trained agent's checkpoint decides its seed, budget and
    settings (``checkpoint_run``: the training seed, the steps it trained, the settings that
    differ from the standard ones, kept with ``agent_options``), so that two checkpoints of
    other seeds or settings never share a run, whatever ``--seeds`` said. The checkpoint file's
    hash goes with it: another file of the same settings and seed (retrained, re-distilled, a
    changed standard) is refused in the same ``--out`` (:meth:`RecordStore.ensure_run`)."""
    cls = _agent_class(config.agent)
    uses_graph = getattr(cls, "uses_graph", False)
    std = standard_budget(config.task, config.agent)
    budget = std if config.budget is None else int(config.budget)
    agent_options = config.agent_options
    if checkpoint is not None and hasattr(cls, "checkpoint_run"):
        seed, budget, settings = cls.checkpoint_run(checkpoint)
        agent_options = dict(config.agent_options, **settings)
    agent_options = dict(agent_options, **train_graphs(config))  # trained on other graphs: says which
    return RunInfo(
        task=config.task, task_spec_hash=task_spec_hash, episode_set_hash=episode_set_hash, track=config.track,
        builder=config.builder if uses_graph else "-", builder_options=config.builder_options if uses_graph else {},
        encoder=config.encoder if uses_graph else "-", encoder_options=config.encoder_options if uses_graph else {},
        text_encoder=config.text_encoder, agent=config.agent, agent_options=agent_options, seed=seed,
        budget=budget, standard_budget=std, checkpoint=checkpoint, code_version=code_version(),
        checkpoint_sha256=None if checkpoint is None else checkpoint_sha256(checkpoint),
        plugins=run_plugins(config, uses_graph), set_size=int(set_size),
        protocol_version=config.protocol_version, split=config.record_split)


# ---------------------------------------------------------------------------- episodes
_RUNNER: EpisodeRunner | None = None
_USER_ERRORS = (ValueError, KeyError, FileNotFoundError)
"""What a runner's construction raises for a user's mistake (a bad checkpoint, option or name): shown as is."""


def _worker_init(config: EvalConfig, seed: int, checkpoint: str | None) -> None:
    import torch

    torch.set_num_threads(1)
    global _RUNNER
    try:
        _RUNNER = EpisodeRunner(config, seed, checkpoint)
    except _USER_ERRORS:
        raise
    except Exception as exc:  # the agent's (or a plugin's) own failure: say whose
        from sgbench.registry import PluginError

        raise PluginError(f"agent {config.agent!r} failed to start: {type(exc).__name__}: {exc}") from exc


def _worker_run(episode: Episode) -> EpisodeRecord:
    from sgbench.registry import PluginError

    try:
        return _RUNNER.run(episode)
    except PluginError as exc:
        raise PluginError(f"{exc} (in episode {episode.id})") from exc
    except Exception as exc:
        raise PluginError(f"episode {episode.id} failed: {type(exc).__name__}: {exc}") from exc


class _LocalRunners:
    """The runners of one run: in this process (``workers == 1``) or a :class:`WorkerPool`.
    Built before any record is written: a runner that fails to start ends the command."""

    def __init__(self, config: EvalConfig, seed: int, checkpoint: str | None):
        from sgbench.workers import WorkerPool

        self.pool = None
        if config.workers == 1:
            _worker_init(config, seed, checkpoint)
        else:
            self.pool = WorkerPool(config.workers, _worker_init, (config, seed, checkpoint), _worker_run,
                                   what=f"agent {config.agent!r}")

    def imap(self, todo):
        if self.pool is None:
            for ep in todo:
                yield _worker_run(ep)
        else:
            yield from self.pool.imap_unordered(todo)

    def close(self, failed: bool = False) -> None:
        global _RUNNER
        if self.pool is not None:
            self.pool.close(force=failed)
        elif _RUNNER is not None:
            _RUNNER.close()
            _RUNNER = None


class _RayRunners:
    """Ray actors, one per worker, each checked to have started before any record is written."""

    def __init__(self, config: EvalConfig, seed: int, checkpoint: str | None):
        try:
            import ray
        except ImportError:
            raise ValueError("--backend ray needs Ray: pip install 'sgbench[ray]'") from None
        if not ray.is_initialized():
            # Ray lowers its workers' priority to nice 15 by default; here they do all the work while
            # the driver waits, and at nice 15 beside other jobs they ran 20 times slower (measured)
            ray.init(num_cpus=config.workers, include_dashboard=False, log_to_driver=False,
                     _system_config={"worker_niceness": 0})
        from sgbench.workers import WorkerError

        @ray.remote(num_cpus=1, max_restarts=0)
        class RayRunner:
            def __init__(self):
                _worker_init(config, seed, checkpoint)

            def ready(self):
                return True

            def run(self, episodes):
                return [_worker_run(ep) for ep in episodes]

        self.ray, self.workers = ray, config.workers
        self.actors = [RayRunner.remote() for _ in range(config.workers)]
        try:
            ray.get([a.ready.remote() for a in self.actors])
        except Exception as exc:
            self.close()
            cause = getattr(exc, "cause", None) or exc
            raise WorkerError(f"a Ray worker failed to start: {cause}") from None

    def imap(self, todo):
        shards = [todo[i::self.workers * 4] for i in range(self.workers * 4)]
        pending = {self.actors[i % len(self.actors)].run.remote(s): i for i, s in enumerate(shards) if s}
        while pending:
            done, _ = self.ray.wait(list(pending), num_returns=1)
            pending.pop(done[0])
            yield from self.ray.get(done[0])

    def close(self, failed: bool = False) -> None:
        for a in self.actors:
            self.ray.kill(a)


def _train(agent_cls, config: EvalConfig, seed: int, budget: int, out_dir: Path, progress: bool) -> str:
    """``agent_cls.train``, quiet when ``progress`` is off (where the agent takes ``progress``)."""
    import inspect

    kwargs = dict(seed=seed, budget=budget, out_dir=out_dir)
    try:
        if "progress" in inspect.signature(agent_cls.train).parameters:
            kwargs["progress"] = progress
    except (TypeError, ValueError):
        pass
    return agent_cls.train(config, **kwargs)


def _done_ids(path: Path, run: RunInfo) -> set[str]:
    """The run's recorded episodes, read without creating the database; refuses (as
    :meth:`RecordStore.ensure_run` would) a run whose records would mix with these."""
    if not path.exists() or path.stat().st_size == 0:
        return set()
    with RecordStore(path, run.protocol_version) as store:
        store.check_run(run)
        return store.done_episode_ids(run.run_id)


# ---------------------------------------------------------------------------- the job
def evaluate(config: EvalConfig, progress: bool = True, log: Callable[[str], None] = print):
    """Run the protocol; returns the per-episode records of this evaluation as a DataFrame.

    Everything that can be refused is refused before anything is written: names, options,
    the output folder and database, then (per seed, after training) the runners, which all
    start before the run's first record."""
    from tqdm import tqdm

    from sgbench.sim.tasks import get_task_spec

    agent_cls = check_config(config)
    spec = get_task_spec(config.task, config.protocol)
    version = config.protocol_version
    episode_set = config.episode_set()
    episodes = list(representative_subset(episode_set.episodes, config.episodes) if config.episodes is not None
                    else episode_set.episodes)
    out = Path(config.out)
    db = out / "records.sqlite"
    RecordStore.check(db, version)  # a foreign or broken database is refused before any training
    store = None
    run_ids = []
    try:
        for seed in config.seeds:
            checkpoint = config.checkpoint
            if checkpoint is None and getattr(agent_cls, "trainable", False):
                budget = config.budget if config.budget is not None else standard_budget(spec.name, config.agent)
                log(f"{config.agent} on {spec.name}, seed {seed}: a checkpoint of {budget} training steps")
                checkpoint = _train(agent_cls, training_config(config), seed, budget, out / "checkpoints", progress)
            run = run_info(config, seed, episode_set.content_hash, spec.content_hash, checkpoint,
                           set_size=len(episode_set))
            seed = run.seed  # a checkpoint's own training seed
            done = _done_ids(db, run) if store is None else (store.check_run(run) or store.done_episode_ids(run.run_id))
            todo = [ep for ep in episodes if ep.id not in done]
            runners = None
            if todo:  # every runner starts (or the command ends with its error) before a record is written
                runners = (_RayRunners if config.backend == "ray" else _LocalRunners)(config, seed, checkpoint)
            failed = True
            try:
                if store is None:
                    store = RecordStore(db, version)
                store.ensure_run(run)
                run_ids.append(run.run_id)
                frame = store.episodes_frame([run.run_id])
                successes, finished = int(frame["success"].sum()), len(frame)
                bar = tqdm(total=len(episodes), initial=len(done), desc=f"{spec.name} {config.agent} seed {seed}",
                           unit="ep", disable=not progress, dynamic_ncols=True, mininterval=0.5)
                for record in (runners.imap(todo) if runners else ()):
                    if store.add(run.run_id, record):
                        finished += 1
                        successes += int(record.success)
                    bar.update(1)
                    bar.set_postfix_str(f"SR {successes / max(finished, 1):.3f}")
                bar.close()
                failed = False
            finally:
                if runners is not None:
                    runners.close(failed=failed)
        if config.video:
            from sgbench.video import record_videos

            for path in record_videos(config, episodes[: config.video], out / "videos"):
                log(f"wrote {path}")
        return store.episodes_frame(run_ids)
    finally:
        if store is not None:
            store.close()


def summarize(frame, levels=None):
    """Per-seed and mean +- spread summary of one configuration's records.

    Returns a DataFrame with rows per seed plus ``mean`` and ``std`` rows; columns: ``n``,
    ``SR``, ``SR_lo``/``SR_hi`` (95% Wilson), ``SR@<level>`` per start distance, ``SPL``,
    ``collision``, ``time_out``, ``steps``.
    """
    import pandas as pd

    from sgbench.protocol import wilson_interval

    rows = []
    for seed, g in frame.groupby("seed"):
        k, n = int(g["success"].sum()), len(g)
        lo, hi = wilson_interval(k, n)
        row = dict(seed=str(seed), n=n, SR=k / n, SR_lo=lo, SR_hi=hi)
        for level, gl in g.groupby("start_distance"):
            row[f"SR@{level:g}"] = gl["success"].mean()
        row.update(SPL=g["spl"].mean(), collision=g["collision"].mean(), time_out=g["time_out"].mean(),
                   steps=g["steps"].mean())
        rows.append(row)
    table = pd.DataFrame(rows)
    numeric = table.drop(columns=["seed"])
    mean = dict(numeric.mean(), seed="mean")
    std = dict(numeric.std(ddof=1) if len(table) > 1 else numeric.mean() * math.nan, seed="std")
    return pd.concat([table, pd.DataFrame([mean, std])], ignore_index=True)
