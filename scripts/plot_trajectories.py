"""Where a trained agent fails: its paths on the frozen test episodes, drawn on the task's map.

    .venv/bin/python scripts/plot_trajectories.py --task pole --out leaderboard/trajectories.png \
        baselines/checkpoints/dagger/pole-ground-truth-scene-state-seed0/model.zip [more checkpoints ...]

One panel per checkpoint: every ``--every``-th episode of the task's frozen set (the
protocol's), played deterministically as ``sgbench evaluate`` plays it; paths in green
(success), red (collision, a cross where it ended) or blue (time-out). Map frame, metres.
The panel title gives the success rate over the drawn episodes.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np


def play(task: str, checkpoint: str, every: int):
    from sgbench.evaluate import EpisodeRunner, EvalConfig
    from sgbench.protocol import load_episode_set
    from sgbench.training.checkpoints import checkpoint_agent, read_sidecar

    meta = read_sidecar(checkpoint)
    config = EvalConfig(task=task, agent=checkpoint_agent(meta), builder=meta["builder"],
                        builder_options=dict(meta.get("builder_options") or {}), encoder=meta["encoder"],
                        encoder_options=dict(meta.get("encoder_options") or {}),
                        text_encoder=meta["text_encoder"], track=meta["track"])
    runner = EpisodeRunner(config, int(meta["seed"]), checkpoint)
    episodes = load_episode_set(task).episodes[::every]
    played = []
    try:
        for episode in episodes:
            path = []
            record = runner.run(episode, on_step=lambda env, obs, info: path.append(np.array(obs["pose"][:2])))
            played.append((record, np.asarray(path)))
    finally:
        runner.close()
    return played


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("checkpoints", nargs="+")
    parser.add_argument("--task", default="pole")
    parser.add_argument("--every", type=int, default=3, help="draw every k-th episode of the set")
    parser.add_argument("--title", action="append", dest="titles",
                        help="a panel title, once per checkpoint in their order (default: the run names)")
    parser.add_argument("--out", required=True)
    args = parser.parse_args(argv)
    if args.titles and len(args.titles) != len(args.checkpoints):
        parser.error(f"--title needs giving once per checkpoint ({len(args.checkpoints)}), got {len(args.titles)}")

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from sgbench.sim.tasks import get_task_spec
    from sgbench.viz.topdown import draw_map

    spec = get_task_spec(args.task)
    n = len(args.checkpoints)
    fig, axes = plt.subplots(1, n, figsize=(6.5 * n, 5.5), squeeze=False)
    for k, (ax, checkpoint) in enumerate(zip(axes[0], args.checkpoints)):
        played = play(args.task, checkpoint, args.every)
        draw_map(ax, spec)
        for record, path in played:
            colour = "tab:green" if record.success else ("tab:red" if record.collision else "tab:blue")
            ax.plot(path[:, 0], path[:, 1], color=colour, lw=0.8, alpha=0.75)
            ax.plot(*path[0], "o", color=colour, ms=2.5)
            if record.collision:
                ax.plot(*path[-1], "x", color="black", ms=5)
        rate = 100.0 * np.mean([r.success for r, _ in played])
        name = args.titles[k] if args.titles else Path(checkpoint).parent.name
        ax.set_title(f"{name}\n{rate:.0f}% of {len(played)} episodes (green success, red collision x, blue time-out)",
                     fontsize=9)
        print(f"{checkpoint}: {rate:.1f}% of {len(played)} episodes")
    fig.tight_layout()
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=100)
    print(f"wrote {args.out}")


if __name__ == "__main__":
    main()
