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
