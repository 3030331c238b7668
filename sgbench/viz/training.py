"""Training curves of trained agents, one figure per (task, builder, encoder): every seed's
curriculum level (R and phi against episodes, the paper's Fig. 6/9) and training success."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pandas as pd


NO_CURRICULUM = "no curriculum: every episode starts from the task's own start distribution"


def plot_training_runs(runs: dict[int, Path], title: str, path: Path, window: int = 30) -> Path:
    """Draw the ``episodes.csv`` of each seed's training run folder (``{seed: folder}``) into ``path``.

    Top: start distance R (m) and heading error phi (deg) of each episode's level; bottom:
    the success rate of the last ``window`` policy (non-demonstration) episodes.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, (ax_r, ax_s) = plt.subplots(2, 1, figsize=(8, 5.5), sharex=True)
    ax_phi = ax_r.twinx()
    levels = False
    for k, (seed, folder) in enumerate(sorted(runs.items())):
        frame = pd.read_csv(Path(folder) / "episodes.csv")
        color = plt.get_cmap("tab10")(k % 10)
        if frame["level_R"].notna().any():
            levels = True
            ax_r.step(frame["episode"], frame["level_R"], where="post", color=color, label=f"seed {seed}: R")
            ax_phi.step(frame["episode"], np.degrees(frame["level_phi"]), where="post", color=color, alpha=0.45,
                        linestyle=":")
        agent = frame[frame["demo"] == 0]
        ax_s.plot(agent["episode"], agent["success"].rolling(window, min_periods=1).mean(), color=color,
                  label=f"seed {seed}")
    if not levels:
        ax_r.text(0.5, 0.5, NO_CURRICULUM, ha="center", va="center", transform=ax_r.transAxes, color="0.4")
    ax_r.set_ylabel("R (m), solid")
    ax_phi.set_ylabel("phi (deg), dotted")
    ax_phi.set_ylim(-5, 185)
    ax_r.set_title(title)
    ax_s.set_ylabel(f"success (last {window} policy episodes)")
    ax_s.set_ylim(-0.02, 1.02)
    ax_s.set_xlabel("training episode")
    ax_s.legend(loc="lower right", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)
    plt.close(fig)
    return path
