"""The start-pose sampler P(R, phi, alpha): admissible, bounded, with a clear error."""

import math

import numpy as np
import pytest

from sgbench.sim.episode import START_MARGIN, StartPoseError, errors, sample_start_pose
from sgbench.sim.robot import ROBOT_RADIUS
from sgbench.sim.tasks import get_task_spec


@pytest.mark.parametrize("task", ["pole", "two-wall", "random-chairs"])
def test_sampler_never_returns_a_colliding_pose(task):
    spec = get_task_spec(task)
    rng = np.random.RandomState(0)
    checked = 0
    for config in range(spec.num_chair_configs):
        plan = spec.floor_plan(config if spec.chair_configs else None)
        for target in spec.targets:
            for _ in range(40):
                distance, phi = rng.uniform(1.2, 3.0), rng.uniform(0, math.pi)
                try:
                    pose = sample_start_pose(plan, target.position[:2], distance, phi, rng, ROBOT_RADIUS)
                except StartPoseError:
                    continue
                assert plan.clearance(np.array([pose.x, pose.y])) > ROBOT_RADIUS + START_MARGIN
                dist, angle = errors(pose.x, pose.y, pose.yaw, target.position[:2])
                assert dist == pytest.approx(distance) and angle == pytest.approx(phi, abs=1e-9)
                checked += 1
    assert checked > 100


def test_sampled_poses_do_not_touch_anything_in_physics(make_env):
    env = make_env("random-chairs")
    for seed in range(25):
        _, info = env.reset(seed=seed)
        _, _, term, _, info = env.step(np.array([-1.0, 0.0], np.float32))  # stand still for one step
        assert not info["collision"], f"seed {seed}: start pose {env.sim.episode.start} touches something"


def test_no_admissible_pose_is_a_clear_error():
    spec = get_task_spec("pole")
    rng = np.random.RandomState(0)
    # 0.3 m from a bowl in the middle of the table: the whole circle lies on the table
    with pytest.raises(StartPoseError, match=r"no admissible start pose at R=0.30 m.*after 50 tries"):
        sample_start_pose(spec.floor_plan(), spec.targets[2].position[:2], 0.3, 0.0, rng, ROBOT_RADIUS, max_tries=50)


def test_env_reports_an_impossible_request(make_env):
    env = make_env("pole")
    with pytest.raises(StartPoseError):
        env.reset(seed=0, options=dict(start_distance=0.3, target_index=2))
