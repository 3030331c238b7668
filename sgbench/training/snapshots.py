"""Snapshots of a training run: full, evaluable checkpoints of the policy at chosen step counts
(``sgbench train --snapshots 12000,25000``), for a learning curve of one run.

A snapshot at S steps is ``<run dir>/snapshots/<S>/model.zip`` with the sidecar ``model.json`` a
finished run writes, its ``budget`` and ``steps_done`` being S (so ``sgbench evaluate --checkpoint``
records it as a training of S steps); ``snapshot_of`` names the run's own budget. It holds the
weights after S environment steps and their gradient updates, as a finished run of budget S would:
the snapshot at the run's budget is the final ``model.zip``. Taking snapshots changes nothing in
the training (no random draw, no update; tested bit for bit).

A snapshot's folder appears whole or not at all (:func:`sgbench.files.write_folder_atomic`); one
already written is kept when the run resumes (from ``resume/``, as without snapshots; a resumed run
goes on exactly as an uninterrupted one, so its later snapshots are the same too), and the next
episode end after a snapshot writes a resume checkpoint, so an interruption after a snapshot
resumes past it. A snapshot at a step the run had passed before it was asked for is not taken
(the run cannot go back): the caller is told which.
"""

from __future__ import annotations

from pathlib import Path
from typing import Callable

from stable_baselines3.common.callbacks import BaseCallback

from sgbench.files import write_folder_atomic

SNAPSHOTS_DIR = "snapshots"
"""The folder of a run's snapshots, beside its ``model.zip``."""


def parse_snapshots(text: str | None) -> tuple[int, ...]:
    """``"12000,25000"`` -> ``(12000, 25000)`` (sorted, without repeats); None or ``""`` -> ``()``."""
    if not text or not str(text).strip():
        return ()
    try:
        steps = [int(s) for s in str(text).split(",") if s.strip()]
    except ValueError:
        raise ValueError(f"--snapshots must be comma-separated whole step counts, e.g. 12000,25000; got {text!r}") from None
    return tuple(sorted(set(steps)))


def check_snapshots(steps: tuple[int, ...], budget: int, hyper: dict) -> tuple[int, ...]:
    """``steps`` if each is a step count the run reaches (1 .. ``budget``) and its agent's actor is
    SAC's own; else a ValueError that says what to change."""
    steps = tuple(sorted(set(int(s) for s in steps)))
    bad = [s for s in steps if s <= 0 or s > budget]
    if bad:
        raise ValueError(f"snapshot steps {', '.join(map(str, bad))} are outside 1..{budget} (the run's budget): "
                         f"give --snapshots within the budget, or a larger --budget")
    if steps and int(hyper.get("distill_steps", 0)) > 0:
        raise ValueError(f"--snapshots with distill_steps={hyper['distill_steps']}: a snapshot would hold the actor "
                         f"before its distillation, not the agent this run trains; train with --hyper distill_steps=0 "
                         f"(sac-cirl's standard) or without --snapshots")
    return steps


def snapshot_path(run_dir: str | Path, steps: int) -> Path:
    """``<run dir>/snapshots/<steps>/model.zip``."""
    return Path(run_dir) / SNAPSHOTS_DIR / str(int(steps)) / "model.zip"


def taken(run_dir: str | Path, steps: tuple[int, ...]) -> list[int]:
    """Which of ``steps`` have a snapshot in ``run_dir``."""
    return [s for s in steps if snapshot_path(run_dir, s).exists()]


def write_snapshot(model, run_dir: str | Path, steps: int, sidecar: dict) -> Path:
    """Save ``model`` and its ``sidecar`` (a finished run's ``model.json`` fields) as the snapshot at
    ``steps``, all at once; returns its ``model.zip``."""
    from sgbench.training.checkpoints import save_checkpoint

    path = snapshot_path(run_dir, steps)
    write_folder_atomic(path.parent, lambda tmp: save_checkpoint(model, tmp / path.name, sidecar))
    return path


class SnapshotCallback(BaseCallback):
    """Write the snapshots of ``steps`` not yet in ``run_dir`` as training passes them.

    A snapshot is taken where the next rollout starts (after the gradient update of its last step:
    what a run of that budget would hold); one at the run's budget is left to the end of training
    (:meth:`finish`), where no rollout follows. ``sidecar(steps)`` gives its sidecar (the run's own
    count of finished episodes with it); ``after_write``: called after each snapshot (the run's resume
    checkpoint follows at the next episode end)."""

    def __init__(self, run_dir: Path, steps: tuple[int, ...], sidecar: Callable[[int], dict],
                 after_write: Callable[[], None] | None = None):
        super().__init__()
        self.run_dir = Path(run_dir)
        self.pending = [s for s in sorted(steps) if not snapshot_path(run_dir, s).exists()]
        self.sidecar = sidecar
        self.after_write = after_write
        self.written: list[int] = []

    def _on_step(self) -> bool:
        return True

    def _on_rollout_start(self) -> None:
        self.take(self.model)

    def take(self, model) -> None:
        """Write every pending snapshot the model's step count has reached."""
        while self.pending and model.num_timesteps >= self.pending[0]:
            steps = self.pending.pop(0)
            write_snapshot(model, self.run_dir, steps, self.sidecar(steps))
            self.written.append(steps)
            if self.after_write is not None:
                self.after_write()

    def finish(self, model) -> None:
        """At the end of training (the budget reached): the snapshots left, from the final weights."""
        self.take(model)
