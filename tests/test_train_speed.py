"""The fast training paths train as the plain ones: pooled rows in the replay buffer, recalled
features, the v2 layouts generated ahead in a helper process; and --device refuses what it cannot do.

No timing here: the speed is `sgbench bench train`'s."""

from __future__ import annotations

import numpy as np
import pytest
import torch


def _train(encoder: str, serve_pooled: bool, steps: int = 160, agent: str = "sac-cirl"):
    """A short seeded training on two-wall (v2: a new layout, so a new graph, every episode; the hashing
    text encoder): (policy weights, actions taken)."""
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sgbench.curriculum import Curriculum
    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.training.cirl_sac import CirlSAC
    from sgbench.training.config import TrainSettings, graph_encoder_options, resolve_hyper
    from sgbench.training.replay import SceneGraphReplayBuffer
    from sgbench.training.run import make_env

    torch.set_num_threads(1)
    settings = TrainSettings(agent=agent, task="two-wall", protocol=2, encoder=encoder, text_encoder="hashing")
    hyper, cur = resolve_hyper(settings)
    env = DummyVecEnv([lambda: make_env(settings, hyper, Curriculum(cur), prefetch=False)])
    actions = []

    class Grab(BaseCallback):
        def _on_step(self):
            actions.append(np.array(self.locals["actions"], copy=True))
            return True

    model = CirlSAC("MultiInputPolicy", env, buffer_size=5000, learning_starts=40, batch_size=64,
                    replay_buffer_class=SceneGraphReplayBuffer, seed=0, device="cpu",
                    policy_kwargs=dict(features_extractor_class=SceneGraphExtractor, net_arch=[32, 32],
                                       features_extractor_kwargs=dict(
                                           encoder=encoder, encoder_options=graph_encoder_options(settings, hyper))))
    model.bc_weight = float(hyper["bc_weight"])
    model.replay_buffer.serve_pooled = serve_pooled
    model.learn(steps, callback=Grab())
    env.close()
    return {k: v.clone() for k, v in model.policy.state_dict().items()}, np.concatenate(actions)


@pytest.mark.parametrize("encoder,agent,exact", [("target", "dagger", True), ("scene", "sac-cirl", False)])
def test_pooled_rows_train_as_the_padded_graphs(encoder, agent, exact):
    """Serving each graph's pooled row from the replay buffer gives the updates of serving the padded
    graph: bit for bit with the target encoder (it selects a node: no arithmetic), to float32
    rounding with the scene encoder (a pooled row is a weighted sum, computed once per graph at
    its full padding instead of inside each batch trimmed to its longest graph)."""
    fast, fast_actions = _train(encoder, serve_pooled=True, agent=agent)
    plain, plain_actions = _train(encoder, serve_pooled=False, agent=agent)
    assert fast.keys() == plain.keys()
    if exact:
        np.testing.assert_array_equal(fast_actions, plain_actions)
        for key in fast:
            assert torch.equal(fast[key], plain[key]), key
    else:
        np.testing.assert_allclose(fast_actions, plain_actions, atol=1e-4)
        for key in fast:
            torch.testing.assert_close(fast[key], plain[key], rtol=1e-4, atol=1e-5)


def test_pooled_rows_finish_as_the_paper_pooling():
    """from_pooled(pool(graph)) of the paper's fixed encoders against the pooling written out: the
    most similar node (target) or the similarity-weighted mean of the nodes (scene), its centre
    relative to the robot in the robot frame; an empty graph gives zeros."""
    from sgbench.encoders import make_encoder, poolable

    gen = torch.Generator().manual_seed(1)
    nodes = torch.randn(5, 7, 6 + 16, generator=gen)
    mask = torch.ones(5, 7)
    mask[0] = 0.0  # an empty graph
    mask[2, 4:] = 0.0
    goal = torch.nn.functional.normalize(torch.randn(5, 16, generator=gen), dim=-1)
    pose = torch.randn(5, 3, generator=gen)
    n, m, g, p = (t.double().numpy() for t in (nodes, mask, goal, pose))
    for name in ("target", "scene"):
        for frame in ("map", "robot"):
            encoder = make_encoder(name, 16, frame=frame)
            assert poolable(encoder)
            got = encoder.from_pooled(encoder.pool(nodes, mask, goal), pose).double().numpy()
            for b in range(5):
                real = np.flatnonzero(m[b])
                if not len(real):
                    np.testing.assert_array_equal(got[b], 0.0)
                    continue
                emb = n[b, real, 6:] / np.linalg.norm(n[b, real, 6:], axis=1, keepdims=True)
                sim = emb @ (g[b] / np.linalg.norm(g[b]))
                if name == "target":
                    row = n[b, real[np.argmax(sim)]].copy()
                else:
                    w = np.clip(sim, 0, None)
                    w = w / w.sum() if w.sum() > 1e-8 else np.full(len(real), 1 / len(real))
                    row = w @ n[b, real]
                if frame == "robot":
                    dx, dy = row[3] - p[b, 0], row[4] - p[b, 1]
                    c, s_ = np.cos(p[b, 2]), np.sin(p[b, 2])
                    row[3], row[4] = c * dx + s_ * dy, -s_ * dx + c * dy
                np.testing.assert_allclose(got[b], row, atol=1e-5)
    none = make_encoder("none", 16)
    assert poolable(none) and none.from_pooled(none.pool(nodes, mask, goal), pose).shape == (5, 0)
    assert not poolable(make_encoder("attention", 16))


def test_a_buffer_pools_graphs_once_and_keeps_its_rows_through_a_pickle(tmp_path):
    import pickle

    from gymnasium import spaces

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.training.replay import SceneGraphReplayBuffer

    space = spaces.Dict({"velocity": spaces.Box(-9, 9, (2,)), "pose": spaces.Box(-9, 9, (3,)),
                         "command": spaces.Box(-1, 1, (4,)), "graph": spaces.Box(-9, 9, (5, 10)),
                         "graph_mask": spaces.Box(0, 1, (5,))})
    extractor = SceneGraphExtractor(space, encoder="scene")
    buf = SceneGraphReplayBuffer(30, space, spaces.Box(-1, 1, (2,)), device="cpu")
    buf.set_pooling(extractor.pool_rows)
    rng = np.random.default_rng(0)
    graphs = []
    for k in range(40):  # 40 distinct graphs through a 30-slot buffer: the pool grows and compacts
        graph = np.zeros((1, 5, 10), np.float32)
        graph[0, :1 + k % 4] = rng.random((1 + k % 4, 10))
        mask = (np.arange(5) < 1 + k % 4).astype(np.float32)[None]
        obs = {"velocity": np.zeros((1, 2), np.float32), "pose": np.full((1, 3), k, np.float32),
               "command": np.full((1, 4), 0.5, np.float32), "graph": graph, "graph_mask": mask}
        graphs.append(obs)
        buf.add(obs, obs, np.zeros((1, 2)), np.zeros(1), np.zeros(1), [{}])
    restored = pickle.loads(pickle.dumps(buf))
    assert restored._pool_fn is None  # the encoder's method is not pickled: set again after a load
    restored.set_pooling(extractor.pool_rows)
    for b in (buf, restored):
        s = b.sample(64)
        assert "graph_mask" not in s.observations
        for i, k in enumerate(s.observations["pose"][:, 0].numpy().astype(int)):
            t = {key: torch.as_tensor(v) for key, v in graphs[k].items()}
            want = extractor.graph_encoder(t["graph"], t["graph_mask"], t["command"], t["pose"])[0]
            got = extractor.graph_encoder.from_pooled(s.observations["graph"][i:i + 1], s.observations["pose"][i:i + 1])
            torch.testing.assert_close(got[0], want, rtol=0, atol=1e-6)


def test_a_batch_is_extracted_once_for_actor_critic_and_target():
    """A parameter-free encoder's extractors recall the features of the same input tensors."""
    from gymnasium import spaces

    from sgbench.encoders.extractor import SceneGraphExtractor

    space = spaces.Dict({"velocity": spaces.Box(-9, 9, (2,)), "pose": spaces.Box(-9, 9, (3,)),
                         "command": spaces.Box(-1, 1, (4,)), "graph": spaces.Box(-9, 9, (5, 10)),
                         "graph_mask": spaces.Box(0, 1, (5,))})
    actor, critic = SceneGraphExtractor(space, encoder="scene"), SceneGraphExtractor(space, encoder="scene")
    obs = {k: torch.rand(3, *s.shape) for k, s in space.spaces.items()}
    first = actor(obs)
    assert critic(obs) is first  # recalled, not recomputed
    obs["pose"].add_(1.0)  # changed in place: computed again
    again = critic(obs)
    assert again is not first and not torch.equal(again, first)


def test_episode_layout_is_the_layout_training_draws():
    from sgbench.curriculum import Curriculum
    from sgbench.sim.layout_prefetch import episode_layout
    from sgbench.training.config import TrainSettings, resolve_hyper
    from sgbench.training.run import make_env

    settings = TrainSettings(task="two-wall", protocol=2, text_encoder="hashing", seed=3)
    hyper, cur = resolve_hyper(settings)
    env = make_env(settings, hyper, Curriculum(cur), episode_index=5, prefetch=False)
    drawn, predicted = [], []
    for i in range(5, 9):
        _, info = env.reset()
        drawn.append(info["layout"])
        predicted.append(episode_layout(3, i))
        env.set_wrapper_attr("episode_index", i + 1)  # the next episode, as an episode's end moves it on
    env.close()
    assert drawn == predicted and len(set(drawn)) == 4


def test_the_helper_generates_the_coming_layouts_into_the_store(tmp_path, monkeypatch):
    import time

    from sgbench.sim import layout_store
    from sgbench.sim.layout_prefetch import LayoutPrefetcher, episode_layout
    from sgbench.sim.layouts import _make_layout
    from sgbench.sim.tasks import get_task_spec

    monkeypatch.setenv("SGBENCH_LAYOUT_STORE", str(tmp_path))
    spec = get_task_spec("pole", 2)
    helper = LayoutPrefetcher("pole", 2, seed=7, episode_index=0, lead=2)
    try:
        helper.reached(10)  # the training is at episode 10: the helper skips to 11 and 12
        wanted = [episode_layout(7, i) for i in (11, 12)]
        deadline = time.monotonic() + 120
        while time.monotonic() < deadline and any(layout_store.load(spec.content_hash, k) is None for k in wanted):
            time.sleep(0.2)
    finally:
        helper.close()
    for k in wanted:
        assert layout_store.load(spec.content_hash, k) == _make_layout(spec, k)  # the very same layouts
    assert layout_store.load(spec.content_hash, episode_layout(7, 13)) is None  # no further than its lead


@pytest.mark.skipif(torch.cuda.is_available(), reason="this machine has a CUDA device")
def test_device_cuda_without_one_is_one_clear_line(tmp_path, capsys):
    from sgbench.cli import main

    out = tmp_path / "runs"
    assert main(["train", "--task", "pole", "--budget", "10", "--out", str(out), "--device", "cuda", "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "no CUDA device" in err and "--device cpu" in err
    assert not out.exists()  # nothing written
    assert main(["train", "--task", "pole", "--budget", "10", "--out", str(out), "--device", "gpu", "--quiet"]) == 2
    assert "unknown device 'gpu'" in capsys.readouterr().err
    assert main(["bench", "train", "--task", "pole", "--device", "cuda", "--quiet"]) == 2
    assert "no CUDA device" in capsys.readouterr().err
