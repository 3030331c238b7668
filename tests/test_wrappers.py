"""The scene-graph observation wrapper."""

import numpy as np
from gymnasium.utils.env_checker import check_env

from sgbench.wrappers import SceneGraphObservation


def test_graph_in_the_observation(make_env):
    env = SceneGraphObservation(make_env("random-chairs"), builder="ground-truth", max_nodes=24)
    check_env(env.unwrapped, skip_render_check=True)
    obs, info = env.reset(seed=0, options=dict(chair_config=8))
    assert env.observation_space.contains(obs)
    n = len(env.unwrapped.ground_truth_objects())
    assert obs["graph_mask"].sum() == n and obs["graph"].shape == (24, 6 + env.text_encoder.dim)
    assert not obs["graph"][n:].any()
    obs2, *_ = env.step(np.array([-1.0, 0.0], np.float32))
    np.testing.assert_array_equal(obs2["graph"], obs["graph"])  # fixed within an episode


def test_noisy_graph_follows_the_episode_seed(make_env):
    env = SceneGraphObservation(make_env("two-wall"), builder="noisy", builder_options=dict(center_std=0.3))
    a, _ = env.reset(seed=11)
    b, _ = env.reset(seed=11)
    c, _ = env.reset(seed=12)
    np.testing.assert_array_equal(a["graph"], b["graph"])
    assert not np.array_equal(a["graph"], c["graph"])


def test_truncation_keeps_the_most_confident_nodes(make_env):
    env = SceneGraphObservation(make_env("two-wall"), builder="noisy",
                                builder_options=dict(false_positives=20, miss_prob=0), max_nodes=8)
    obs, _ = env.reset(seed=0)
    assert obs["graph_mask"].sum() == 8
    kept = sorted(n.confidence for n in env.graph.nodes)[-8:]
    assert min(kept) >= 0.6  # false positives have confidence < 0.6, true detections >= 0.6
