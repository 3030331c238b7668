"""The oracle (privileged planner + Pure Pursuit) and random agents in the simulator."""

import numpy as np
import pytest

from sgbench.agents import AGENTS
from sgbench.agents.greedy import run_episode
from sgbench.agents.oracle import OracleAgent
from sgbench.agents.random_agent import RandomAgent
from sgbench.planning import planner_for

SEEDS = range(30)


def test_agents_are_registered():
    assert AGENTS.get("oracle") is OracleAgent and AGENTS.get("random") is RandomAgent
    assert "privileged" in AGENTS.entry("oracle").description.lower()


@pytest.mark.parametrize("task", ["pole", "two-wall", "random-chairs"])
def test_oracle_succeeds_on_seeded_episodes(make_env, task):
    env = make_env(task)
    agent = OracleAgent(env)
    results = []
    for seed in SEEDS:
        out = run_episode(env, agent, seed=seed)
        assert agent.plan_error is None
        assert agent.planner is planner_for(env.spec_task, out["chair_config"])
        results.append(out)
    success = np.mean([r["success"] for r in results])
    assert success >= 0.9, [(s, r["collision"], r["time_out"], r["steps"]) for s, r in zip(SEEDS, results)]
    assert not any(r["collision"] for r in results)
    assert max(r["steps"] for r in results) < env.spec_task.episode.max_steps


def test_oracle_succeeds_from_far_away_facing_away(make_env):
    env = make_env("two-wall")
    agent = OracleAgent(env)
    for seed in range(4):
        out = run_episode(env, agent, seed=seed, options=dict(start_distance=3.0, heading_error=np.pi))
        assert out["success"] and not out["collision"]


def test_random_agent_is_reproducible_per_episode_seed(make_env):
    env = make_env("pole")
    agent = RandomAgent(env)
    a, b, c = (run_episode(env, agent, seed=s) for s in (5, 5, 6))
    np.testing.assert_array_equal(a["path"], b["path"])
    assert a["steps"] == b["steps"]
    assert not (a["path"].shape == c["path"].shape and np.allclose(a["path"], c["path"]))
    obs, info = env.reset(seed=5)
    agent.reset(obs, info)
    actions = np.array([agent.act(obs, info) for _ in range(200)])
    assert actions.shape == (200, 2) and actions.dtype == np.float32
    assert np.all(np.abs(actions) <= 1.0) and actions.min() < -0.9 and actions.max() > 0.9


class _LabelFollower:
    """Drives ``detour`` random steps off the expert's path, then follows the oracle's fresh-plan labels."""

    def __init__(self, env, detour: int = 12):
        self.oracle, self.random, self.detour = OracleAgent(env, speed=1.2), RandomAgent(env), detour

    def reset(self, obs, info):
        self.random.reset(obs, info)
        self.info0, self.t, self.none = info, 0, 0

    def act(self, obs, info):
        self.t += 1
        if self.t <= self.detour:
            action = self.random.act(obs, info)
            return np.array([min(action[0], 0.0), action[1]], np.float32)  # slow: wander without crashing
        label = self.oracle.label(obs, self.info0, new_episode=self.t == self.detour + 1)
        if label is None:
            self.none += 1
            return np.zeros(2, np.float32)
        return label


@pytest.mark.parametrize("task", ["pole", "random-chairs"])
def test_fresh_plan_labels_lead_to_the_target_from_states_the_expert_never_visited(make_env, task):
    env = make_env(task)
    agent = _LabelFollower(env)
    results = [run_episode(env, agent, seed=seed) for seed in range(12)]
    assert agent.none == 0
    played = [r for r in results if r["steps"] > agent.detour]  # not ended during the random detour
    assert len(played) >= 8
    assert np.mean([r["success"] for r in played]) >= 0.9, [(r["collision"], r["time_out"], r["steps"]) for r in played]


def test_labels_turn_in_place_when_the_path_is_behind_and_cache_paths_per_cell(make_env):
    env = make_env("pole")
    oracle = OracleAgent(env, speed=1.2)
    obs, info = env.reset(seed=1, options=dict(start_distance=2.5, heading_error=np.pi))
    label = oracle.label(obs, info, new_episode=True)
    assert label[0] == pytest.approx(-1.0)  # a0 = -1: no forward speed
    assert abs(label[1]) > 0.5  # turning hard
    assert len(oracle._label_paths) == 1
    oracle.label(obs, info)  # the same cell: the cached path
    assert len(oracle._label_paths) == 1
