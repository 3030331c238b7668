"""How much of the target's position survives in an encoder's pooled row: ground-truth vs noisy graphs.

For each builder and the ``target`` / ``scene`` encoders (map frame, so that the robot's
pose plays no part), the pooled centre (x, y, m) of N training-distribution episodes
(seeds 1000..1000+N-1, not the test set) predicts the episode's target position by a
leave-one-out 5-nearest-neighbour vote among the other episodes. Chance is 1 / (number of
target positions). ``target`` also reports how far its chosen node is from the true target.

    .venv/bin/python scripts/target_in_graph.py --task pole --episodes 300
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from sgbench.encoders.pooling import ScenePooling, TargetNode
from sgbench.sim.gym_env import NavigationGymEnv
from sgbench.text import DEFAULT_TEXT_ENCODER
from sgbench.wrappers import SceneGraphObservation


def knn_accuracy(points: np.ndarray, labels: np.ndarray, k: int = 5) -> float:
    """Leave-one-out k-NN accuracy (majority vote, ties to the nearest)."""
    d = np.linalg.norm(points[:, None] - points[None], axis=-1)
    np.fill_diagonal(d, np.inf)
    right = 0
    for i in range(len(points)):
        near = np.argsort(d[i])[:k]
        votes = np.bincount(labels[near], minlength=labels.max() + 1)
        best = np.flatnonzero(votes == votes.max())
        right += int(labels[near[np.isin(labels[near], best)][0]] == labels[i])
    return right / len(points)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="pole")
    parser.add_argument("--episodes", type=int, default=300)
    args = parser.parse_args()
    for builder in ("ground-truth", "noisy"):
        env = SceneGraphObservation(NavigationGymEnv(task=args.task, track="state", text_encoder=DEFAULT_TEXT_ENCODER),
                                    builder=builder)
        targets = np.array([t.position[:2] for t in env.unwrapped.scene_spec.targets])
        goal_dim = env.observation_space["command"].shape[0]
        encoders = {"target": TargetNode(goal_dim, frame="map"), "scene": ScenePooling(goal_dim, frame="map")}
        centres = {name: [] for name in encoders}
        labels = []
        for i in range(args.episodes):
            obs, info = env.reset(seed=1000 + i)
            nodes, mask = torch.tensor(obs["graph"])[None], torch.tensor(obs["graph_mask"])[None]
            goal = torch.tensor(obs["command"])[None]
            for name, encoder in encoders.items():
                row = encoder(nodes, mask, goal, torch.zeros(1, 3))
                centres[name].append(row[0, 3:5].numpy())
            labels.append(info["target_index"])
        env.close()
        labels = np.array(labels)
        for name, c in centres.items():
            c = np.array(c)
            line = (f"{args.task} {builder:12s} {name:6s}: target position from the pooled centre "
                    f"{knn_accuracy(c, labels):6.1%} (chance {1 / len(targets):.0%})")
            if name == "target":
                off = np.linalg.norm(c - targets[labels], axis=1)
                line += f"; chosen node to the true target: median {np.median(off):.2f} m, p90 {np.quantile(off, .9):.2f} m"
            print(line, flush=True)


if __name__ == "__main__":
    main()
