"""Agent action maps: a stop zone for the linear speed, the inverse for executed (expert) actions."""

from __future__ import annotations

import numpy as np
import pytest

from sgbench.action_maps import STOP_U0, to_agent, to_task


def test_stop_zone_stands_still_for_every_non_positive_u0_and_drives_proportionally_above():
    u = np.array([[-1.0, 0.3], [-0.2, -1.0], [0.0, 0.0], [0.5, 0.5], [1.0, -0.4]], np.float32)
    a = to_task("stop-zone", u)
    speed = (a[:, 0] + 1) / 2  # v / v_max of the task's action
    np.testing.assert_allclose(speed, [0, 0, 0, 0.5, 1.0], atol=1e-6)
    np.testing.assert_allclose(a[:, 1], u[:, 1])  # the turn rate is unchanged


def test_the_inverse_puts_a_standstill_inside_the_stop_zone_and_round_trips_driving_actions():
    a = np.array([[-1.0, 1.0], [0.0, -0.5], [1.0, 0.0]], np.float32)
    u = to_agent("stop-zone", a)
    assert u[0, 0] == STOP_U0 < 0
    np.testing.assert_allclose(to_task("stop-zone", u), a, atol=1e-6)


def test_the_paper_map_is_the_identity_and_unknown_maps_are_refused():
    a = np.array([0.2, -0.7], np.float32)
    np.testing.assert_array_equal(to_task("paper", a), a)
    np.testing.assert_array_equal(to_agent("paper", a), a)
    with pytest.raises(ValueError, match="unknown action map 'reverse'"):
        to_task("reverse", a)


def test_training_env_stores_expert_actions_in_the_agents_terms():
    from sgbench.curriculum import Curriculum, CurriculumConfig
    from sgbench.train import TrainSettings, make_env, resolve_hyper

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", imitation_share=1.0,
                             hyper=dict(action_map="stop-zone"))
    hyper, _ = resolve_hyper(settings)
    env = make_env(settings, hyper, Curriculum(CurriculumConfig(r_start=2.0, phi_start=1.5)))  # 86 deg off
    env.reset()
    stored = []
    for _ in range(10):  # a demonstration: the expert drives, whatever the policy asks
        _, _, terminated, truncated, info = env.step(np.zeros(2, np.float32))
        assert info["demo"]
        stored.append(info["executed_action"])
    env.close()
    stored = np.array(stored)
    # the expert turns in place first (task a0 = -1): stored as the middle of the stop zone, then drives
    assert stored[0, 0] == STOP_U0 and abs(stored[0, 1]) == 1.0
    assert (stored[-3:, 0] > 0).all()


def test_a_checkpoint_trained_with_the_stop_zone_acts_through_it(tmp_path):
    from sgbench.agents.dagger import DaggerAgent
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.train import TrainSettings, run_training
    from sgbench.wrappers import SceneGraphObservation

    hyper = dict(learning_starts=50, buffer_size=2000, checkpoint_every=1000, batch_size=16, net_arch=[16, 16],
                 action_map="stop-zone", distill_steps=20, distill_net_arch=[16, 16])
    path = run_training(TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=120, out=str(tmp_path),
                                      hyper=hyper), progress=False, log=lambda m: None)
    env = SceneGraphObservation(NavigationGymEnv("pole", text_encoder="hashing"))
    agent = DaggerAgent(env, checkpoint=path, encoder="scene")
    assert agent.action_map == "stop-zone"
    obs, info = env.reset(seed=3)
    for _ in range(5):
        u, _ = agent.model.predict({k: obs[k] for k in agent.model.observation_space.spaces}, deterministic=True)
        a = agent.act(obs, info)
        np.testing.assert_allclose(a, to_task("stop-zone", u.reshape(2)))
        obs, _, terminated, truncated, info = env.step(a)
        if terminated or truncated:
            break
    env.close()
