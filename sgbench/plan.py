"""What an ``sgbench evaluate`` command will run and about how long it takes, said before it starts.

A command is runs of (task, seed, split): per task and seed the agent's checkpoint (a shipped one
from ``baselines/checkpoints/``, one trained earlier in ``--out``, or a training run to make), then
the split's episodes. :func:`plan_runs` lists them with estimates from the measured speeds of
:mod:`sgbench.bench.speeds`; :class:`Progress` prints one line per step with the time elapsed and
an ETA (the remaining estimates, scaled by how the finished steps compared with theirs).
"""

from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path


@dataclass
class PlannedRun:
    task: str
    seed: int
    splits: tuple[str | None, ...]
    checkpoint: str
    """How the agent comes: ``shipped``, ``trained`` (finished in ``--out``), ``train`` (to be trained),
    ``given`` (``--checkpoint``) or ``-`` (an agent that does not train)."""
    budget: int
    train_s: float
    episodes: int
    eval_s: float
    """Seconds of all its splits' episodes."""


def _fmt_s(seconds: float) -> str:
    seconds = int(round(seconds))
    h, rest = divmod(seconds, 3600)
    return f"{h}:{rest // 60:02d}:{rest % 60:02d}" if h else f"{rest // 60}:{rest % 60:02d}"


def checkpoint_source(config, seed: int, budget: int, full: bool) -> str:
    """``shipped``, ``trained`` or ``train`` for a trainable agent's (task, seed). ``full``: the
    shipped checkpoint's whole identity is checked (imports torch and SB3); else a shipped file for
    the run's name counts (the first estimate, within a second of the start)."""
    from sgbench.training.config import BASELINES_DIR, TrainSettings

    settings = TrainSettings(task=config.task, builder=config.train_builder or config.builder,
                             encoder=config.encoder, track=config.track, seed=int(seed), budget=budget,
                             out=str(Path(config.out) / "checkpoints"), protocol=int(config.protocol),
                             agent=config.agent, hyper=dict(config.hyper or {}),
                             builder_options=dict(config.train_builder_options if config.train_builder
                                                  else config.builder_options),
                             encoder_options=dict(config.encoder_options), text_encoder=config.text_encoder)
    if not config.retrain and config.agent in ("dagger", "sac-cirl") and not config.hyper:
        if full:
            from sgbench.training.checkpoints import shipped_checkpoint

            if shipped_checkpoint(settings, budget) is not None:
                return "shipped"
        elif (BASELINES_DIR / "checkpoints" / config.agent / settings.run_name() / "model.zip").exists():
            return "shipped"
    if (settings.run_dir() / "model.zip").exists():
        return "trained"
    return "train"


def plan_runs(configs: list, trainable: bool, budgets: dict[str, int], set_sizes: dict[str, int],
              full: bool = True) -> list[PlannedRun]:
    """One :class:`PlannedRun` per (task, seed) of ``configs`` (one :class:`EvalConfig` per task,
    ``split`` None or one split; ``configs[i].splits`` the splits to play)."""
    from sgbench.bench.speeds import estimate_eval_s, estimate_train_s, load_speeds

    table = load_speeds()
    runs = []
    for config, splits in configs:
        protocol = str(config.protocol)
        budget = budgets.get(config.task, 0)
        n = set_sizes.get(config.task, 0)
        per_split = min(config.episodes, n) if config.episodes else n
        for seed in config.seeds:
            if config.checkpoint is not None:
                source = "given"
            elif trainable:
                source = checkpoint_source(config, seed, budget, full)
            else:
                source = "-"
            train_s = estimate_train_s(config.agent, config.task, protocol, budget, table) if source == "train" else 0.0
            eval_s = estimate_eval_s(config.agent, config.task, protocol, per_split * len(splits), config.workers,
                                     table)
            runs.append(PlannedRun(config.task, int(seed), tuple(splits), source, budget, train_s,
                                   per_split * len(splits), eval_s))
    return runs


def describe_plan(runs: list[PlannedRun], setup_s: float) -> list[str]:
    """The plan's lines: one per (task, seed), then the total."""
    lines = []
    for r in runs:
        how = {"shipped": "shipped checkpoint (baselines/checkpoints/), no training",
               "trained": "checkpoint trained earlier in --out, no training",
               "given": "--checkpoint", "-": "no training (the agent does not learn)",
               "train": f"trains {r.budget:,} steps (~{_fmt_s(r.train_s)})"}[r.checkpoint]
        splits = ", ".join(s or "the set" for s in r.splits)
        lines.append(f"  {r.task:14s} seed {r.seed}: {how}; then {r.episodes} episodes ({splits}, ~{_fmt_s(r.eval_s)})")
    trained = sum(r.checkpoint == "train" for r in runs)
    total = total_seconds(runs, setup_s)
    lines.append(f"  {len(runs)} runs, {trained} trained here, {len(runs) - trained} without training: about "
                 f"{_fmt_s(total)} in all (from the measured speeds of baselines/speeds.csv; "
                 f"`sgbench bench speeds` measures them)")
    return lines


def total_seconds(runs: list[PlannedRun], setup_s: float) -> float:
    return sum(r.train_s + r.eval_s + setup_s * (len(r.splits) + (r.checkpoint == "train")) for r in runs)


class Progress:
    """One line per step on stderr: ``[k/N] what | elapsed | ETA``; the ETA is the steps' remaining
    estimate, scaled by the ratio of the time the finished ones took to their estimate."""

    def __init__(self, total_steps: int, estimate_s: float, enabled: bool = True, stream=None,
                 start: float | None = None):
        self.total, self.left_s, self.enabled = total_steps, float(estimate_s), enabled
        self.stream = stream or sys.stderr
        self.start = time.perf_counter() if start is None else start
        self.done_steps, self.done_estimate = 0, 0.0
        self.current = 0.0

    def elapsed(self) -> float:
        return time.perf_counter() - self.start

    def eta(self) -> float:
        ratio = self.elapsed() / self.done_estimate if self.done_estimate > 30 else 1.0
        return max(0.0, self.left_s * min(max(ratio, 0.25), 4.0))

    def step(self, what: str, estimate_s: float) -> None:
        """Start a step of about ``estimate_s`` seconds (the previous one is finished)."""
        self._finish()
        self.current = float(estimate_s)
        self.done_steps += 1
        self.say(f"[{self.done_steps}/{self.total}] {what}")

    def _finish(self) -> None:
        self.done_estimate += self.current
        self.left_s = max(0.0, self.left_s - self.current)
        self.current = 0.0

    def say(self, what: str) -> None:
        if self.enabled:
            print(f"{what} | elapsed {_fmt_s(self.elapsed())} | ETA {_fmt_s(self.eta())}", file=self.stream,
                  flush=True)

    def close(self) -> None:
        self._finish()
        if self.enabled:
            print(f"done in {_fmt_s(self.elapsed())}", file=self.stream, flush=True)
