"""The Gymnasium environment: API contract, seeding, episode rules, observations."""

import math

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import sgbench  # noqa: F401  (registers the Gymnasium ids)
from sgbench.sim.episode import REWARD_DISTANCE_ONLY, REWARD_FAILURE, REWARD_NOTHING, REWARD_SUCCESS
from sgbench.sim.robot import MAX_FORWARD_SPEED, ROBOT_RADIUS

STOP, FORWARD = np.array([-1.0, 0.0], np.float32), np.array([1.0, 0.0], np.float32)


@pytest.mark.parametrize("task", ["pole", "two-wall", "random-chairs"])
@pytest.mark.parametrize("track", ["state", "rgb"])
def test_check_env_passes(make_env, task, track):
    env = make_env(task, track)
    check_env(env, skip_render_check=True)
    obs, _ = env.reset(seed=1)
    assert env.observation_space.contains(obs)
    if track == "rgb":
        assert obs["rgb"].shape == (64, 64, 3) and obs["rgb"].dtype == np.uint8 and obs["rgb"].std() > 0


def test_gym_make_ids_and_time_limit():
    env = gym.make("sgbench/TwoWall-Paper-v0")
    try:
        assert env.spec.max_episode_steps == 512
        obs, info = env.reset(seed=0)
        assert set(obs) == {"velocity", "pose", "command"}
        assert "wall" in info["command"]
    finally:
        env.close()


def test_same_seed_same_episode(make_env):
    env = make_env("random-chairs")
    rng = np.random.default_rng(0)
    actions = rng.uniform(-1, 1, size=(40, 2)).astype(np.float32)

    def rollout(seed):
        obs, info = env.reset(seed=seed)
        poses = [obs["pose"]]
        for a in actions:
            obs, _, term, trunc, info = env.step(a)
            poses.append(obs["pose"])
            if term or trunc:
                break
        return info["target_index"], info["chair_config"], np.array(poses)

    a, b, c = rollout(7), rollout(7), rollout(8)
    assert a[0] == b[0] and a[1] == b[1]
    np.testing.assert_array_equal(a[2], b[2])
    assert not (len(a[2]) == len(c[2]) and np.allclose(a[2], c[2]))
    # unseeded resets move on and differ from each other
    starts = {tuple(env.reset()[0]["pose"]) for _ in range(3)}
    assert len(starts) == 3


def _face(env, x, y, towards):
    yaw = math.atan2(towards[1] - y, towards[0] - x)
    return env.reset(seed=0, options=dict(start_pose=[x, y, yaw], target_index=2))


def test_drive_to_target_succeeds(make_env):
    env = make_env("pole")
    tx, ty = 7.5, 3.0  # target 2 of the pole task, pole at (6.0, 3.0): start beside the pole
    obs, info = _face(env, 6.3, 3.55, (tx, ty))
    assert info["distance_error"] > 1.1 and not info["success"]
    rewards = []
    for _ in range(100):
        obs, r, term, trunc, info = env.step(np.array([-0.8, 0.0], np.float32))
        rewards.append(r)
        if term or trunc:
            break
    assert term and not trunc and info["success"] and not info["collision"]
    assert rewards[-1] == REWARD_SUCCESS and set(rewards[:-1]) == {REWARD_NOTHING}
    assert info["distance_error"] <= 1.1 and info["angle_error"] <= math.radians(13)


def test_distance_without_angle_gets_the_middle_reward(make_env):
    env = make_env("pole")
    # 1.0 m from the target (7.5, 3.0) but facing away from it: distance met, angle not
    env.reset(seed=0, options=dict(start_pose=[6.6, 3.45, math.pi], target_index=2))
    obs, r, term, trunc, info = env.step(STOP)
    assert info["distance_error"] <= 1.1 and info["angle_error"] > math.radians(13)
    assert r == REWARD_DISTANCE_ONLY and not term


def test_collision_ends_the_episode(make_env):
    env = make_env("pole")
    obs, info = _face(env, 5.2, 3.0, (6.0, 3.0))  # straight at the red pole
    for _ in range(60):
        obs, r, term, trunc, info = env.step(FORWARD)
        if term or trunc:
            break
    assert term and info["collision"] and not info["success"] and r == REWARD_FAILURE
    # stopped at the pole: centre about robot radius + pole radius from it
    assert math.hypot(obs["pose"][0] - 6.0, obs["pose"][1] - 3.0) < ROBOT_RADIUS + 0.1 + 0.05


def test_walls_count_as_collisions(make_env):
    env = make_env("two-wall")
    env.reset(seed=0, options=dict(start_pose=[4.0, 1.0, -math.pi / 2]))  # facing the south wall
    for _ in range(60):
        obs, r, term, trunc, info = env.step(FORWARD)
        if term:
            break
    assert info["collision"] and obs["pose"][1] < ROBOT_RADIUS + 0.05


def test_time_out_after_512_steps(make_env):
    env = make_env("pole")
    env.reset(seed=0, options=dict(start_pose=[2.0, 3.0, math.pi], target_index=2))
    for step in range(1, 513):
        obs, r, term, trunc, info = env.step(np.array([-1.0, 0.3], np.float32))  # spin in place
        if term or trunc:
            break
    assert step == 512 and trunc and not term
    assert info["time_out"] and not info["success"] and not info["collision"] and r == REWARD_FAILURE


def test_observation_comes_after_the_action(make_env):
    env = make_env("pole")
    obs0, _ = env.reset(seed=0, options=dict(start_pose=[2.0, 3.0, 0.0], target_index=2))
    obs1, *_ = env.step(FORWARD)
    # the pose and velocity returned are the simulator's state after this step
    pose, velocity = env.sim.base_state()
    np.testing.assert_allclose(obs1["pose"], pose, atol=1e-6)
    np.testing.assert_allclose(obs1["velocity"], velocity, atol=1e-6)
    assert obs1["pose"][0] > obs0["pose"][0] + 0.05  # moved forward within the same step
    assert obs1["velocity"][0] == pytest.approx(MAX_FORWARD_SPEED, rel=0.05)
    obs2, *_ = env.step(np.array([-1.0, 1.0], np.float32))  # stop and turn left at full rate
    assert obs2["velocity"][0] == pytest.approx(0.0, abs=0.05)
    assert obs2["velocity"][1] == pytest.approx(0.4 * math.pi, rel=0.05)


def test_no_reverse_and_clipped_actions(make_env):
    env = make_env("pole")
    env.reset(seed=0, options=dict(start_pose=[2.0, 3.0, 0.0], target_index=2))
    obs, *_ = env.step(np.array([-5.0, 0.0], np.float32))  # below -1: clipped to "stop", never reverse
    assert obs["pose"][0] == pytest.approx(2.0, abs=1e-3)
    with pytest.raises(ValueError, match="shape"):
        env.step(np.zeros(3, np.float32))
    with pytest.raises(ValueError, match="finite"):
        env.step(np.array([np.nan, 0.0], np.float32))


def test_info_and_ground_truth_objects(make_env):
    env = make_env("random-chairs")
    for config in (0, 8):
        _, info = env.reset(seed=3, options=dict(chair_config=config, target_index=4))
        objs = env.ground_truth_objects()
        tags = [o.tag for o in objs]
        assert tags.count("chair") == len(env.spec_task.chair_configs[config])
        assert "blue wall" in tags and "yellow wall" in tags and tags.count("table") == 2
        target = next(o for o in objs if o.id == "target")
        assert target.tag == "bowl"
        np.testing.assert_allclose(target.center[:2], env.spec_task.targets[4].position[:2])
        assert info["chair_config"] == config and info["target_index"] == 4
        assert set(info) >= {"success", "collision", "time_out", "distance_error", "angle_error"}


def test_bad_options_are_rejected(make_env):
    env = make_env("pole")
    with pytest.raises(ValueError, match="target_index 9 out of range"):
        env.reset(seed=0, options=dict(target_index=9))
    with pytest.raises(ValueError, match="start_pose .* collides"):
        env.reset(seed=0, options=dict(start_pose=[6.0, 3.0, 0.0]))
    env.reset(seed=0)  # still usable


def test_render_rgb_array(make_env):
    env = make_env("two-wall", render_mode="rgb_array")
    env.reset(seed=0)
    frame = env.render()
    assert frame.ndim == 3 and frame.shape[2] == 3 and frame.dtype == np.uint8 and frame.std() > 0
