"""Episode videos: the robot camera beside the top-down map, as animated GIFs (Pillow)."""

from __future__ import annotations

from pathlib import Path

import numpy as np


def _frame(spec, rgb, info, pose, start, path, title):
    import matplotlib.pyplot as plt

    from sgbench.viz.topdown import scene_figure

    fig = scene_figure(spec, rgb, target_index=info["target_index"], chair_config=info["chair_config"], pose=pose,
                       start=start, path=path, command=info["command"], outcome=title)
    fig.set_size_inches(9.0, 4.2)
    fig.set_dpi(70)
    fig.canvas.draw()
    image = np.asarray(fig.canvas.buffer_rgba())[..., :3].copy()
    plt.close(fig)
    return image


def record_videos(config, episodes, out_dir: Path, every: int = 2, seed: int | None = None) -> list[Path]:
    """Replay ``episodes`` (deterministic: same seeds, same agent) and write one GIF each."""
    from PIL import Image

    from sgbench.runner import EpisodeRunner

    seed = config.seeds[0] if seed is None else seed
    runner = EpisodeRunner(config, seed, config.checkpoint)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    written = []
    try:
        for episode in episodes:
            frames, path = [], []
            start = episode.start_pose

            def on_step(env, obs, info):
                path.append(np.asarray(obs["pose"][:2]).copy())
                if (len(path) - 1) % every == 0 or info["success"] or info["collision"] or info["time_out"]:
                    status = ("SUCCESS" if info["success"] else "COLLISION" if info["collision"]
                              else "TIME-OUT" if info["time_out"] else f"step {info['elapsed_steps']}")
                    rgb = env.unwrapped.sim.camera_rgb()
                    frames.append(_frame(env.unwrapped.scene_spec, rgb, info, obs["pose"], start, np.array(path),
                                         f"{episode.id} ({config.agent}): {status}"))

            runner.run(episode, on_step=on_step)
            target = out_dir / f"{episode.id}-{config.agent}.gif"
            images = [Image.fromarray(f) for f in frames]
            images[0].save(target, save_all=True, append_images=images[1:], duration=int(1000 * every / 15), loop=0)
            written.append(target)
    finally:
        runner.close()
    return written
