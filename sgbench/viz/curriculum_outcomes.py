"""Where a curriculum-trained agent's episodes end, per curriculum level, over training.

Reads the ``episodes.csv`` of training runs (:data:`sgbench.training.logs.CSV_COLUMNS`) and
their sidecar's curriculum (``model.json``'s ``curriculum_config``), and draws for one
configuration (its seeds side by side):

- for each seed, the outcome shares of the policy's own episodes (demonstrations and easier
  replays left out) over a rolling window of the curriculum's length: a *free* success (a
  one-step episode that starts inside the success distance and heading: nothing to learn),
  a success, a collision, a time-out, stacked to 100 %, with the curriculum level as a step
  line;
- the start distance R (m) of those episodes against the closest distance to the target at
  which the robot's footprint still clears the table (the closest admissible start distance,
  over the task's targets and, for protocol v2, a sample of its train layouts) and the
  success distance.

:func:`level_outcomes` tabulates the same shares per level, with and without the free
episodes. ``scripts/sac_cirl_diagnosis.py`` draws the committed rows' figures.
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd

from sgbench.curriculum import CurriculumConfig

OUTCOMES = ("free", "success", "collision", "time-out")
"""How a policy episode ends; ``free``: a success in one step from a start inside the success region."""
COLOURS = {"free": "#b7e4c7", "success": "#2d6a4f", "collision": "#d62828", "time-out": "#f4a261"}
LABELS = {"free": "success in one step (start inside the success region)", "success": "success (driven)",
          "collision": "collision", "time-out": "time-out (512 steps)"}


def run_curriculum(folder: Path) -> CurriculumConfig | None:
    """The curriculum a run folder's checkpoint was trained with (``model.json``), or None."""
    sidecar = Path(folder) / "model.json"
    if not sidecar.exists():
        return None
    config = json.loads(sidecar.read_text()).get("curriculum_config")
    return CurriculumConfig(**config) if config else None


def load_episodes(folder: Path, curriculum: CurriculumConfig | None = None) -> pd.DataFrame:
    """A run's ``episodes.csv`` with ``outcome`` (:data:`OUTCOMES`), ``replay`` and ``level`` (the
    curriculum's level index, 0-based: read from the log where it has the column, else from the
    start played and the run's curriculum) added."""
    frame = pd.read_csv(Path(folder) / "episodes.csv")
    if "replay" not in frame:
        frame["replay"] = 0
    curriculum = curriculum or run_curriculum(folder)
    if "level" not in frame:
        if curriculum is None or frame["level_R"].isna().all():
            frame["level"] = -1
        else:
            c = curriculum
            phi_levels = int(math.floor((c.phi_max - c.phi_start) / c.phi_step + 1e-6))
            r_index = ((frame["level_R"] - c.r_start) / c.r_step).round().astype(int)
            phi_index = ((frame["level_phi"] - c.phi_start) / c.phi_step).round().astype(int)
            frame["level"] = r_index * (phi_levels + 1) + phi_index
    free = (frame["success"] == 1) & (frame["length"] == 1)
    frame["outcome"] = np.select([free, frame["success"] == 1, frame["collision"] == 1, frame["time_out"] == 1],
                                 list(OUTCOMES), default="other")
    return frame


def level_name(level: int, curriculum: CurriculumConfig | None) -> str:
    """``"2: 1.0 m, 60°"`` for the 0-based level index (shown 1-based)."""
    if curriculum is None or level < 0:
        return "no curriculum"
    c = curriculum
    phi_levels = int(math.floor((c.phi_max - c.phi_start) / c.phi_step + 1e-6))
    r_index, phi_index = divmod(int(level), phi_levels + 1)
    r = min(c.r_start + r_index * c.r_step, c.r_max)
    phi = math.degrees(min(c.phi_start + phi_index * c.phi_step, c.phi_max))
    return f"{level + 1}: {r:.2f} m, {phi:.0f}°"


def policy_episodes(frame: pd.DataFrame) -> pd.DataFrame:
    """The policy's own episodes at the curriculum's level: no demonstration, no easier replay."""
    return frame[(frame["demo"] == 0) & (frame["replay"] == 0)]


def level_outcomes(frame: pd.DataFrame) -> pd.DataFrame:
    """Per level of the policy's own episodes: ``episodes``, ``free``, the outcome shares in %
    (``success``: every success, the free ones included), and the same without the free
    episodes (``*_driven``); ``last_quarter_success_driven``: the driven success share of the
    level's last quarter of driven episodes."""
    rows = []
    for level, g in policy_episodes(frame).groupby("level"):
        driven = g[g["outcome"] != "free"]
        tail = driven.iloc[len(driven) - max(len(driven) // 4, 1):] if len(driven) else driven
        pct = lambda part, whole: 100.0 * len(part) / len(whole) if len(whole) else float("nan")  # noqa: E731
        rows.append(dict(level=int(level), episodes=len(g), free=int((g["outcome"] == "free").sum()),
                         success=pct(g[g["success"] == 1], g), collision=pct(g[g["outcome"] == "collision"], g),
                         time_out=pct(g[g["outcome"] == "time-out"], g), driven=len(driven),
                         success_driven=pct(driven[driven["outcome"] == "success"], driven),
                         collision_driven=pct(driven[driven["outcome"] == "collision"], driven),
                         time_out_driven=pct(driven[driven["outcome"] == "time-out"], driven),
                         last_quarter_success_driven=pct(tail[tail["outcome"] == "success"], tail)))
    return pd.DataFrame(rows)


def run_outcomes(frame: pd.DataFrame) -> dict:
    """The outcome shares (%) of all the policy's own episodes of a run, with the free ones
    (``success``, ``collision``, ``time_out``) and without them (``*_driven``)."""
    own = policy_episodes(frame)
    driven = own[own["outcome"] != "free"]
    pct = lambda part, whole: 100.0 * len(part) / len(whole) if len(whole) else float("nan")  # noqa: E731
    return dict(episodes=len(own), free=int((own["outcome"] == "free").sum()),
                success=pct(own[own["success"] == 1], own), collision=pct(own[own["outcome"] == "collision"], own),
                time_out=pct(own[own["outcome"] == "time-out"], own), driven=len(driven),
                success_driven=pct(driven[driven["outcome"] == "success"], driven),
                collision_driven=pct(driven[driven["outcome"] == "collision"], driven),
                time_out_driven=pct(driven[driven["outcome"] == "time-out"], driven))


def closest_start_distances(task: str, protocol: int = 2, layouts: int = 20, step: float = 0.01,
                            reach: float = 1.2) -> dict:
    """The closest distance (m) from the target at which the robot's centre may stand: over every
    target of the task's scene (protocol 1) or of its first ``layouts`` train layouts (protocol 2),
    on a grid of ``step`` m within ``reach`` m of each target (each distance is exact to ``step``). ``touch``: the footprint (radius
    :data:`sgbench.sim.robot.ROBOT_RADIUS`) just touches the nearest obstacle; ``start``: with the
    start pose's extra margin (:data:`sgbench.sim.episode.START_MARGIN`), the closest admissible
    start. Each is a ``(min, median, max)`` over targets (and layouts)."""
    from sgbench.sim.episode import START_MARGIN
    from sgbench.sim.robot import ROBOT_RADIUS
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, protocol)
    if spec.has_layouts:
        from sgbench.sim.layouts import LAYOUT_SPLITS, make_layout

        first = LAYOUT_SPLITS["train"][0]
        scenes = [make_layout(spec, first + k) for k in range(layouts)]
    else:
        scenes = [spec]
    offsets = np.arange(-reach, reach + step / 2, step)
    grid = np.stack(np.meshgrid(offsets, offsets), -1).reshape(-1, 2)
    radius = np.hypot(grid[:, 0], grid[:, 1])
    touch, start = [], []
    for scene in scenes:
        for config in (range(len(scene.chair_configs)) if scene.chair_configs else [None]):
            plan = scene.floor_plan(config)
            for target in scene.targets:
                clearance = plan.clearance(grid + np.asarray(target.position[:2]))
                touch.append(float(radius[clearance >= ROBOT_RADIUS].min()))
                start.append(float(radius[clearance >= ROBOT_RADIUS + START_MARGIN].min()))
    summary = lambda v: (float(np.min(v)), float(np.median(v)), float(np.max(v)))  # noqa: E731
    return dict(touch=summary(touch), start=summary(start), scenes=len(scenes))


def plot_outcomes(runs: dict[int, Path], title: str, stem: Path, closest: dict | None = None,
                  success_distance: float = 1.1) -> list[Path]:
    """Draw the seeds' runs (``{seed: folder}``) into ``<stem>.svg`` and ``<stem>.png`` (200 dpi).

    :param closest: :func:`closest_start_distances` of the task (None: no reference band).
    :param success_distance: the task's success distance (m).
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Patch

    seeds = sorted(runs)
    fig, axes = plt.subplots(len(seeds) + 1, 1, figsize=(9.5, 2.3 * len(seeds) + 2.6), sharex=True,
                             layout="constrained", height_ratios=[1.0] * len(seeds) + [0.9])
    curricula = {seed: run_curriculum(runs[seed]) for seed in seeds}
    frames = {seed: load_episodes(runs[seed], curricula[seed]) for seed in seeds}
    ax_r = axes[-1]
    for k, seed in enumerate(seeds):
        ax, frame, cur = axes[k], frames[seed], curricula[seed]
        window = cur.window if cur else 30
        own = policy_episodes(frame)
        shares = pd.DataFrame({o: (own["outcome"] == o).astype(float) for o in OUTCOMES})
        shares = 100.0 * shares.rolling(window, min_periods=1).mean()
        ax.stackplot(own["episode"], *[shares[o] for o in OUTCOMES], colors=[COLOURS[o] for o in OUTCOMES],
                     step="post", linewidth=0, rasterized=True)
        ax.set_ylim(0, 100)
        ax.set_ylabel(f"seed {seed}\n% of last {window}\npolicy episodes")
        ax_level = ax.twinx()
        ax_level.step(frame["episode"], frame["level"] + 1, where="post", color="black", linewidth=1.4)
        reached = sorted(set(int(v) for v in frame["level"].unique() if v >= 0))
        ax_level.set_yticks([v + 1 for v in reached], [level_name(v, cur) for v in reached], fontsize=7)
        top = max(reached, default=0) + 1
        ax_level.set_ylim(0.5, top + 0.5)
        ax_level.set_ylabel("level", fontsize=8)
        ax_r.plot(own["episode"], own["level_R"], drawstyle="steps-post", linewidth=1.2,
                  color=plt.get_cmap("tab10")(k), label=f"seed {seed}: start distance R")
    if closest is not None:
        for key, colour, what in (("touch", "0.3", "the footprint touches the table"),
                                  ("start", "0.55", "closest admissible start")):
            lo, mid, hi = closest[key]
            ax_r.axhspan(lo, hi, color=colour, alpha=0.15, linewidth=0)
            ax_r.axhline(mid, color=colour, linestyle="--", linewidth=1,
                         label=f"{what}: median {mid:.2f} m (band {lo:.2f}-{hi:.2f} m)")
    ax_r.axhline(success_distance, color=COLOURS["success"], linestyle=":", linewidth=1.2,
                 label=f"success distance {success_distance:.1f} m")
    ax_r.set_ylabel("distance to\nthe target (m)")
    ax_r.set_xlabel("training episode (demonstrations included in the count)")
    handles = [Patch(color=COLOURS[o], label=f"episode ends in: {LABELS[o]}") for o in OUTCOMES]
    handles.append(plt.Line2D([], [], color="black", linewidth=1.4, label="curriculum level (right axis)"))
    handles += ax_r.get_legend_handles_labels()[0]
    fig.legend(handles=handles, loc="outside lower center", ncol=2, fontsize=7.5, frameon=False)
    fig.suptitle(title, fontsize=10)
    stem = Path(stem)
    stem.parent.mkdir(parents=True, exist_ok=True)
    written = []
    for suffix in (".svg", ".png"):
        path = stem.with_suffix(suffix)
        fig.savefig(path, dpi=200, metadata={"Date": None} if suffix == ".svg" else None)
        written.append(path)
    plt.close(fig)
    return written
