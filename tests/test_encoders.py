"""Graph encoders: the paper's pooling, the learnable encoder, validation, SB3 integration."""

import numpy as np
import pytest
import torch

from sgbench.builders import SceneView, build_graph, make_builder
from sgbench.encoders import ENCODERS, PluginError, make_encoder
from sgbench.sim.tasks import get_task_spec
from sgbench.text import make_text_encoder

TEXT = make_text_encoder("hashing")


def batch(graph, goal_text, pose=(1.0, 1.0, 0.0)):
    nodes = torch.from_numpy(graph.to_tensor())[None]
    mask = torch.ones(1, len(graph))
    goal = torch.from_numpy(TEXT.encode([goal_text]))
    return nodes, mask, goal, torch.tensor([pose])


@pytest.fixture(scope="module")
def two_wall_graph():
    v = SceneView(get_task_spec("two-wall"), 0, None)
    return build_graph(v, make_builder("ground-truth"), TEXT, cache=None)


def test_target_encoder_returns_the_most_similar_node(two_wall_graph):
    enc = make_encoder("target", TEXT.dim, frame="map")
    out = enc(*batch(two_wall_graph, "bowl"))
    bowl = two_wall_graph.tags().index("bowl")
    np.testing.assert_allclose(out[0].numpy(), two_wall_graph.to_tensor()[bowl])
    assert enc.output_dim == 6 + TEXT.dim


def test_robot_frame_gives_the_centre_relative_to_the_robot(two_wall_graph):
    row = two_wall_graph.to_tensor()[two_wall_graph.tags().index("bowl")]
    x, y, yaw = 2.0, 4.0, np.pi / 2  # facing north (+y)
    out = make_encoder("target", TEXT.dim)(*batch(two_wall_graph, "bowl", pose=(x, y, yaw)))[0].numpy()
    dx, dy = row[3] - x, row[4] - y
    np.testing.assert_allclose(out[3:6], [dy, -dx, row[5]], atol=1e-5)  # forward = north, left = west
    np.testing.assert_allclose(out[:3], row[:3])
    np.testing.assert_allclose(out[6:], row[6:])
    # scene pooling in the robot frame is the map-frame pooling seen from the robot
    nodes, mask, goal, pose = batch(two_wall_graph, "go to the bowl", pose=(x, y, yaw))
    robot = make_encoder("scene", TEXT.dim)(nodes, mask, goal, pose)[0].numpy()
    world = make_encoder("scene", TEXT.dim, frame="map")(nodes, mask, goal, pose)[0].numpy()
    np.testing.assert_allclose(robot[3:5], [world[4] - y, -(world[3] - x)], atol=1e-4)
    with pytest.raises(ValueError, match="frame"):
        make_encoder("scene", TEXT.dim, frame="camera")


def test_scene_encoder_pools_by_similarity(two_wall_graph):
    enc = make_encoder("scene", TEXT.dim, frame="map")
    nodes, mask, goal, pose = batch(two_wall_graph, "go to the bowl on the table by the yellow wall")
    out = enc(nodes, mask, goal, pose)[0].numpy()
    emb = two_wall_graph.to_tensor()[:, 6:]
    sims = np.clip(emb @ goal[0].numpy() / np.linalg.norm(emb, axis=1), 0, None)
    expected = (sims / sims.sum()) @ two_wall_graph.to_tensor()
    np.testing.assert_allclose(out, expected, rtol=1e-4, atol=1e-5)
    # nodes the command names weigh most: the yellow wall outweighs the blue one
    tags = two_wall_graph.tags()
    assert sims[tags.index("yellow wall")] > sims[tags.index("blue wall")]


def test_empty_graph_and_none():
    for name in ("target", "scene", "attention"):
        enc = make_encoder(name, TEXT.dim)
        out = enc(torch.zeros(2, 4, 6 + TEXT.dim), torch.zeros(2, 4), torch.randn(2, TEXT.dim), torch.zeros(2, 3))
        assert out.shape == (2, enc.output_dim) and torch.isfinite(out).all()
    none = make_encoder("none", TEXT.dim)
    assert none.output_dim == 0 and none(torch.zeros(3, 4, 6 + TEXT.dim), torch.ones(3, 4), torch.zeros(3, TEXT.dim), torch.zeros(3, 3)).shape == (3, 0)


def test_attention_is_robot_relative_and_trainable(two_wall_graph):
    torch.manual_seed(0)
    enc = make_encoder("attention", TEXT.dim)
    nodes, mask, goal, _ = batch(two_wall_graph, "bowl")
    a = enc(nodes, mask, goal, torch.tensor([[1.0, 1.0, 0.0]]))
    b = enc(nodes, mask, goal, torch.tensor([[5.0, 3.0, 1.5]]))
    assert not torch.allclose(a, b)  # the same graph seen from another pose
    a.sum().backward()
    assert all(p.grad is not None and torch.isfinite(p.grad).all() for p in enc.parameters() if p.requires_grad)


@pytest.mark.parametrize("forward, message", [
    (lambda self, n, m, g, p: torch.zeros(n.shape[0], 3), r"expected output shape \(3, 8\).*got \(3, 3\)"),
    (lambda self, n, m, g, p: torch.full((n.shape[0], 8), float("nan")), "NaN/inf"),
    (lambda self, n, m, g, p: torch.zeros(n.shape[0], 8, dtype=torch.float64), "expected float32 output, got torch.float64"),
    (lambda self, n, m, g, p: n[:, :, :8].numpy(), "must return a torch.Tensor"),
])
def test_encoder_output_is_validated(forward, message, scratch_registries):
    cls = type("BadEncoder", (torch.nn.Module,), {
        "__init__": lambda self, text_dim: (torch.nn.Module.__init__(self), setattr(self, "output_dim", 8))[0],
        "forward": forward, "__doc__": "A broken encoder."})
    ENCODERS.register("bad-test-encoder", cls, override=True)
    with pytest.raises(PluginError, match="graph encoder 'bad-test-encoder': .*" + message):
        make_encoder("bad-test-encoder", TEXT.dim)


def test_encoder_must_be_a_module_with_output_dim(scratch_registries):
    class NotModule:
        """Not a module."""
        def __init__(self, text_dim):
            self.output_dim = 4

    ENCODERS.register("not-module-test", NotModule, override=True)
    with pytest.raises(PluginError, match="must be a torch.nn.Module"):
        make_encoder("not-module-test", TEXT.dim)
    with pytest.raises(ValueError, match="bad options"):
        make_encoder("scene", TEXT.dim, width=3)


def test_learnable_encoder_trains_inside_sac(make_env):
    from stable_baselines3 import SAC

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.wrappers import SceneGraphObservation

    env = SceneGraphObservation(make_env("two-wall"), builder="noisy")
    model = SAC("MultiInputPolicy", env, learning_starts=40, batch_size=16, seed=0, verbose=0,
                policy_kwargs=dict(features_extractor_class=SceneGraphExtractor,
                                   features_extractor_kwargs=dict(encoder="attention"), net_arch=[32, 32]))
    encoder = model.critic.features_extractor.graph_encoder
    before = [p.detach().clone() for p in encoder.parameters()]
    model.learn(80)
    assert any(not torch.equal(a, b) for a, b in zip(before, encoder.parameters()))


def test_extractor_reuses_a_parameter_free_encoding_only_for_the_same_tensors(make_env, monkeypatch):
    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.wrappers import SceneGraphObservation

    env = SceneGraphObservation(make_env("pole"))
    obs, _ = env.reset(seed=0)
    calls = []
    for name, static in (("scene", True), ("attention", False)):
        ext = SceneGraphExtractor(env.observation_space, encoder=name)
        real = ext.graph_encoder.forward
        monkeypatch.setattr(ext.graph_encoder, "forward", lambda *a, real=real: calls.append(1) or real(*a))
        batch = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
        first = ext(batch)
        calls.clear()
        again = ext(batch)
        assert len(calls) == (0 if static else 1)
        torch.testing.assert_close(first, again)
        other = {k: v.clone() for k, v in batch.items()}
        other["pose"][0, 2] += 1.0  # another batch: encoded anew, and the output follows it
        calls.clear()
        moved = ext(other)
        assert len(calls) == 1 and not torch.allclose(moved, first)
        batch["pose"].add_(0.5)  # changed in place: not reused
        calls.clear()
        ext(batch)
        assert len(calls) == 1


def test_extractors_of_one_parameter_free_encoder_share_its_encodings(make_env, monkeypatch):
    """The actor's and the critics' extractors encode a batch once between them; an encoder with
    other buffers (another function) or another name never takes their result."""
    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.wrappers import SceneGraphObservation

    env = SceneGraphObservation(make_env("pole"))
    obs, _ = env.reset(seed=0)
    batch = {k: torch.as_tensor(v)[None] for k, v in obs.items()}
    actor, critic, target = (SceneGraphExtractor(env.observation_space, encoder=n) for n in ("scene", "scene", "target"))
    calls = []
    for ext in (actor, critic, target):
        real = ext.graph_encoder.forward
        monkeypatch.setattr(ext.graph_encoder, "forward", lambda *a, real=real: calls.append(1) or real(*a))
    first = actor(batch)
    calls.clear()
    torch.testing.assert_close(critic(batch), first, rtol=0, atol=0)
    assert calls == []  # the critic's extractor recalled the actor's encoding
    target(batch)
    assert calls == [1]  # another encoder: its own
    # the same class and name but another buffer is another function
    from sgbench.encoders.extractor import _encoder_identity

    other = SceneGraphExtractor(env.observation_space, encoder="scene").graph_encoder
    other.register_buffer("shift", torch.ones(1))
    assert _encoder_identity(other, "scene", None) != _encoder_identity(actor.graph_encoder, "scene", None)
