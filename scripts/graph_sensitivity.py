"""How strongly trained policies steer by the graph: the gradient of the action with respect to
the graph's node centres, beside the one with respect to the robot's pose, on val layouts.

For each checkpoint and each of N episode starts of the v2 val split (ground-truth graphs,
seeds 0..N-1), the actor's action mean before its tanh squash (forward speed, yaw rate) is
differentiated with respect to every node's centre (x, y; map frame, m) and the robot's pose
(x, y). Printed per checkpoint: the median norm of d(action)/d(node centres), summed over the
nodes (for ``target`` only the chosen node has one), and of d(action)/d(pose). A policy cloned
on jittered graphs that has learnt to lean less on the nodes shows a smaller graph gradient on
the same observations (errors-in-variables attenuation).

    .venv/bin/python scripts/graph_sensitivity.py --task two-wall --encoder target \\
        baselines/checkpoints/dagger/two-wall-ground-truth-target-state-v2-seed1/model.zip \\
        runs/v2-grid/two-wall/dagger-noisy-target-seed1/checkpoints/dagger-two-wall-noisy-target-state-v2-seed1/model.zip
"""

from __future__ import annotations

import argparse

import numpy as np
import torch

from sgbench.agents.sac_cirl import batch_shapes, observation_batch
from sgbench.sim.gym_env import NavigationGymEnv
from sgbench.text import DEFAULT_TEXT_ENCODER
from sgbench.training.cirl_sac import CirlSAC
from sgbench.wrappers import SceneGraphObservation

CENTRE = slice(3, 5)  # a node row: extent (3), centre (3), text embedding (sgbench.graph)


def gradients(model: CirlSAC, observations: list[dict]) -> tuple[np.ndarray, np.ndarray]:
    """(graph, pose): per observation, the Frobenius norm of d(pre-squash action mean) with respect
    to all node centres (x, y) and to the pose (x, y)."""
    actor = model.policy.actor
    shapes = batch_shapes(model.observation_space)
    graph_norm, pose_norm = [], []
    for obs in observations:
        tensors = observation_batch(obs, shapes)
        for key in ("graph", "pose"):
            tensors[key].requires_grad_(True)
        mean, _, _ = actor.get_action_dist_params(tensors)
        rows = []
        for j in range(mean.shape[1]):
            g_graph, g_pose = torch.autograd.grad(mean[0, j], (tensors["graph"], tensors["pose"]), retain_graph=True)
            rows.append((g_graph[0, :, CENTRE].reshape(-1), g_pose[0, :2]))
        graph_norm.append(float(torch.stack([r[0] for r in rows]).norm()))
        pose_norm.append(float(torch.stack([r[1] for r in rows]).norm()))
    return np.array(graph_norm), np.array(pose_norm)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--task", default="two-wall")
    parser.add_argument("--encoder", default="target", help="the checkpoints' encoder (for the printout)")
    parser.add_argument("--episodes", type=int, default=200)
    parser.add_argument("checkpoints", nargs="+", help="model.zip files of the same task and encoder")
    args = parser.parse_args()
    env = SceneGraphObservation(NavigationGymEnv(task=args.task, track="state", text_encoder=DEFAULT_TEXT_ENCODER,
                                                 protocol=2, split="val"), builder="ground-truth")
    observations = [env.reset(seed=i)[0] for i in range(args.episodes)]
    env.close()
    for path in args.checkpoints:
        graph, pose = gradients(CirlSAC.load(path, device="cpu"), observations)
        print(f"{args.task} {args.encoder}: {path}\n    |d action / d node centres| median {np.median(graph):.3f} "
              f"(p25 {np.quantile(graph, .25):.3f}, p75 {np.quantile(graph, .75):.3f}) per m; "
              f"|d action / d pose| median {np.median(pose):.3f} per m", flush=True)


if __name__ == "__main__":
    main()
