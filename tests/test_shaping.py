"""Training-only progress shaping: it telescopes, rewards progress and keeps the paper's reward."""


import numpy as np
import pytest

from sgbench.planning import planner_for
from sgbench.shaping import ProgressShaping
from sgbench.sim.tasks import get_task_spec


def test_geodesic_distance_goes_round_obstacles_and_is_continuous():
    spec = get_task_spec("pole")
    planner = planner_for(spec, None, inflation=0.0, wall_rings=0)
    target = np.array(spec.targets[2].position[:2])  # (7.5, 3.0): the pole (6.0, 3.0) stands in front of it
    radius = planner.goal_regions[2].radius
    behind = np.array([5.2, 3.0])  # the straight line to the target runs through the pole
    beside = np.array([5.2, 4.4])
    straight = np.linalg.norm(target - behind) - radius
    assert planner.distance_to_goal(behind, 2) > straight + 0.05
    # in open space: the straight distance, within the 8-connected grid's metric error (<= 8 %)
    assert planner.distance_to_goal(beside, 2) == pytest.approx(np.linalg.norm(target - beside) - radius, rel=0.08)
    steps = [planner.distance_to_goal(beside + [0.01 * k, 0.0], 2) for k in range(20)]
    assert np.abs(np.diff(steps)).max() < 0.02  # no 0.1 m jumps from the grid
    assert planner.distance_to_goal(target + [-1.0, 0.0], 2) < 0.1  # at the goal region


def test_shaping_telescopes_rewards_progress_and_keeps_the_task_reward(make_env):
    env = ProgressShaping(make_env("pole"), distance_weight=2.0, angle_weight=0.5)
    obs, info = env.reset(seed=3, options=dict(start_distance=2.5, heading_error=0.0))
    start = env._potential
    total_shaping, total_task, rewards = 0.0, 0.0, []
    for _ in range(6):  # drive straight at the target at full speed
        obs, reward, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
        total_shaping += reward - info["task_reward"]
        total_task += info["task_reward"]
        rewards.append((reward, info["task_reward"]))
        if terminated or truncated:
            break
    assert total_shaping == pytest.approx(env._potential - start, abs=1e-6)
    assert all(r > t for r, t in rewards)  # progress pays on every step
    assert all(t == pytest.approx(-0.2) for _, t in rewards)  # the paper's reward is untouched
    # turning away from the target costs
    env.reset(seed=3, options=dict(start_distance=2.5, heading_error=0.0))
    _, reward, _, _, info = env.step(np.array([-1.0, 1.0], dtype=np.float32))
    assert reward < info["task_reward"]
    with pytest.raises(ValueError, match="shaping weights"):
        ProgressShaping(make_env("pole"), distance_weight=-1.0)
