"""A training run's per-episode CSV and its plots (the curriculum level and the training success rate)."""

from __future__ import annotations

import csv
import math
from pathlib import Path

import numpy as np

from sgbench.curriculum import CurriculumConfig

CSV_COLUMNS = ("episode", "steps", "length", "level_R", "level_phi", "demo", "success", "collision", "time_out",
               "return", "replay", "level")
"""``episodes.csv``'s columns: ``level_R`` (m) and ``level_phi`` (rad) are the start played (an easier
replay's where ``replay`` is 1), ``level`` the curriculum's level index at the reset (-1: none).
Logs written before ``replay`` and ``level`` existed end at ``return``."""


def csv_header(path: Path) -> tuple[str, ...]:
    """The columns of an existing ``episodes.csv`` (its first row)."""
    with Path(path).open(newline="") as f:
        return tuple(next(csv.reader(f), CSV_COLUMNS))


def plot_training(csv_path: Path, out_dir: Path, window: int = 30,
                  curriculum: CurriculumConfig | None = None) -> list[Path]:
    """``curriculum.png`` (R and phi against episodes, paper Fig. 6/9) and ``success.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import pandas as pd

    frame = pd.read_csv(csv_path)
    if frame.empty:
        return []
    written = []
    fig, ax = plt.subplots(figsize=(7, 3.5))
    ax.step(frame["episode"], frame["level_R"], where="post", color="tab:blue", label="R (m)")
    ax.set_xlabel("episode")
    ax.set_ylabel("start distance R (m)", color="tab:blue")
    ax2 = ax.twinx()
    ax2.step(frame["episode"], np.degrees(frame["level_phi"]), where="post", color="tab:orange", label="phi")
    ax2.set_ylabel("heading error phi (deg)", color="tab:orange")
    if curriculum is not None:  # the whole range of levels, so progress reads at a glance
        pad = 0.05 * (curriculum.r_max - curriculum.r_start or 1.0)
        ax.set_ylim(curriculum.r_start - pad, curriculum.r_max + pad)
        ax2.set_ylim(math.degrees(curriculum.phi_start) - 5, math.degrees(curriculum.phi_max) + 5)
    if frame["level_R"].isna().all():
        from sgbench.viz.training import NO_CURRICULUM

        ax.text(0.5, 0.5, NO_CURRICULUM, ha="center", va="center", transform=ax.transAxes, color="0.4")
    ax.set_title("curriculum level")
    fig.tight_layout()
    fig.savefig(out_dir / "curriculum.png", dpi=100)
    plt.close(fig)
    written.append(out_dir / "curriculum.png")

    agent = frame[frame["demo"] == 0]
    fig, ax = plt.subplots(figsize=(7, 3.5))
    if len(agent):
        ax.plot(agent["episode"], agent["success"].rolling(window, min_periods=1).mean(), label="policy episodes")
    demo = frame[frame["demo"] == 1]
    if len(demo):
        ax.plot(demo["episode"], demo["success"].rolling(window, min_periods=1).mean(), alpha=0.5,
                label="demonstrations")
    ax.set_ylim(-0.02, 1.02)
    ax.set_xlabel("episode")
    ax.set_ylabel(f"success rate (last {window})")
    ax.legend(loc="lower right")
    ax.set_title("training success rate")
    fig.tight_layout()
    fig.savefig(out_dir / "success.png", dpi=100)
    plt.close(fig)
    written.append(out_dir / "success.png")
    return written


def truncate_csv(path: Path, episodes: int) -> None:
    """Keep the header and the rows of the first ``episodes`` episodes (those a checkpoint holds)."""
    if not path.exists():
        return
    with path.open(newline="") as f:
        rows = list(csv.reader(f))
    kept = [rows[0]] + [r for r in rows[1:] if r and int(r[0]) < episodes] if rows else []
    with path.open("w", newline="") as f:
        csv.writer(f).writerows(kept)


def tensorboard_available() -> bool:
    try:
        import tensorboard  # noqa: F401
    except ImportError:
        return False
    return True
