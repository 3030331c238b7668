"""sac-cirl and dagger: the curriculum rule, imitation transitions, training/resume, checkpoints, evaluation.

Most tests exercise the shared machinery on dagger's recipe (labels, cloning, distillation); the
tests at the end check that the two agents have their own names, settings and checkpoints."""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
import pytest

from sgbench.curriculum import Curriculum, CurriculumConfig

TINY = dict(learning_starts=100, buffer_size=5000, checkpoint_every=150, batch_size=32, net_arch=[32, 32],
            distill_steps=40, distill_net_arch=[32, 32])


# ---------------------------------------------------------------------------- curriculum rule
def _cur(**kw):
    return Curriculum(CurriculumConfig(**{"r_start": 1.0, "r_step": 0.5, "r_max": 2.0, "phi_step": math.pi / 2,
                                          "phi_max": math.pi, **kw}))


def test_curriculum_needs_a_full_window_above_85_percent():
    c = _cur()
    for _ in range(29):
        assert not c.record(True)
    assert c.level == (1.0, 0.0)
    assert c.record(True)  # 30/30 > 85%
    assert c.level == (1.0, math.pi / 2)
    # 25/30 = 83.3% is not > 85%; 26/30 = 86.7% is
    c2 = _cur()
    for i in range(30):
        c2.record(i >= 5)
    assert c2.level == (1.0, 0.0)
    c3 = _cur()
    for i in range(30):
        c3.record(i >= 4)
    assert c3.level == (1.0, math.pi / 2)


def test_curriculum_phi_steps_then_r_steps_then_stays():
    c = _cur()
    seen = [c.level]
    for _ in range(8 * 30):
        if c.record(True):
            seen.append(c.level)
    half = math.pi / 2
    assert seen == [(1.0, 0.0), (1.0, half), (1.0, math.pi), (1.5, 0.0), (1.5, half), (1.5, math.pi),
                    (2.0, 0.0), (2.0, half), (2.0, math.pi)]
    assert c.at_max and not c.record(True)


def test_timeouts_are_failures_and_demos_are_excluded():
    c = _cur()
    for _ in range(25):
        c.record(True)
    for _ in range(5):  # time-outs are recorded as success=False
        c.record(False)
    assert c.level == (1.0, 0.0) and len(c.results) == 30
    c = _cur()
    for _ in range(100):
        assert not c.record(True, demo=True)
    assert len(c.results) == 0 and c.level == (1.0, 0.0)


def test_window_clears_on_change_or_rolls():
    c = _cur()
    for _ in range(30):
        c.record(True)
    assert len(c.results) == 0
    r = _cur(clear_on_change=False)
    for _ in range(31):
        r.record(True)
    assert r.level == (1.0, math.pi) and len(r.results) == 30


def test_curriculum_state_round_trip():
    c = _cur()
    for i in range(75):
        c.record(i % 7 != 0)
    state = json.loads(json.dumps(c.state_dict()))
    d = _cur()
    d.load_state_dict(state)
    assert (d.level, list(d.results), d.changes) == (c.level, list(c.results), c.changes)
    with pytest.raises(ValueError):
        _cur(window=10).load_state_dict(state)


# ---------------------------------------------------------------------------- imitation transitions
def test_imitation_transitions_store_the_executed_action_and_the_demo_flag():
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.train import CirlSAC, SceneGraphReplayBuffer, TrainSettings, make_env, resolve_hyper

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", imitation_share=1.0)
    hyper, cur = resolve_hyper(settings)
    env = DummyVecEnv([lambda: make_env(settings, hyper, Curriculum(cur))])
    executed = []

    class Grab(BaseCallback):
        def _on_step(self):
            executed.append(np.asarray(self.locals["infos"][0]["executed_action"]))
            return True

    model = CirlSAC("MultiInputPolicy", env, buffer_size=1000, learning_starts=10_000,
                    replay_buffer_class=SceneGraphReplayBuffer, seed=0, device="cpu",
                    policy_kwargs=dict(features_extractor_class=SceneGraphExtractor, net_arch=[16, 16],
                                       features_extractor_kwargs=dict(encoder="scene")))
    model.learn(60, callback=Grab())
    buf = model.replay_buffer
    n = buf.pos
    assert n == 60 and buf.is_demo[:n].all()
    np.testing.assert_allclose(buf.actions[:n, 0], np.stack(executed), atol=1e-6)
    # the policy (random before learning_starts) did not drive: the expert's actions are not uniform noise
    assert np.abs(buf.actions[:n, 0]).max() <= 1.0
    # the scene encoder pools each graph once: samples carry its pooled rows, without a graph mask
    sample = buf.sample(8)
    assert {"graph", "command", "pose", "velocity"} <= set(sample.observations)
    assert "graph_mask" not in sample.observations and sample.observations["graph"].shape == (8, 6 + 128 + 1)
    # and serve the padded graphs when told to
    buf.serve_pooled = False
    sample = buf.sample(8)
    assert {"graph", "graph_mask", "command", "pose", "velocity"} <= set(sample.observations)
    assert sample.observations["graph"].shape[1] <= 32
    env.close()


def test_graph_pool_survives_compaction_and_trims_padding():
    from gymnasium import spaces

    from sgbench.train import SceneGraphReplayBuffer

    space = spaces.Dict({"pose": spaces.Box(-9, 9, (3,)), "command": spaces.Box(-1, 1, (4,)),
                         "graph": spaces.Box(-9, 9, (6, 10)), "graph_mask": spaces.Box(0, 1, (6,))})
    buf = SceneGraphReplayBuffer(50, space, spaces.Box(-1, 1, (2,)), device="cpu")
    rng = np.random.default_rng(0)

    def obs(k):  # episode k: a distinct graph of 1 + k % 3 nodes
        n = 1 + k % 3
        graph = np.zeros((6, 10), np.float32)
        graph[:n] = k + rng.random((n, 10))
        mask = np.zeros(6, np.float32)
        mask[:n] = 1
        return {"pose": np.full((1, 3), k, np.float32), "command": np.full((1, 4), k % 2, np.float32),
                "graph": graph[None], "graph_mask": mask[None]}

    graphs = {}
    for step in range(400):  # 80 episodes of 5 steps in a 50-slot buffer: the pool must compact
        k = step // 5
        o = obs(k)
        graphs.setdefault(k, o)
        buf.add(graphs[k], graphs[k], np.zeros((1, 2)), np.zeros(1), np.zeros(1), [{"demo": k % 2 == 0}])
    assert buf._pool_size < 80
    s = buf.sample(200)
    pose = s.observations["pose"][:, 0].numpy().astype(int)
    n = s.observations["graph"].shape[1]
    assert n == 3  # padding beyond the last real node of the batch is cut
    for i, k in enumerate(pose):
        np.testing.assert_array_equal(s.observations["graph"][i].numpy(), graphs[k]["graph"][0, :n])
        np.testing.assert_array_equal(s.observations["graph_mask"][i].numpy(), graphs[k]["graph_mask"][0, :n])
        assert s.observations["command"][i, 0].item() == k % 2
    assert buf.is_demo.sum() == 25


def test_imitation_share_is_seeded():
    from sgbench.train import ImitationWrapper
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.wrappers import SceneGraphObservation

    env = ImitationWrapper(SceneGraphObservation(NavigationGymEnv("pole", text_encoder="hashing")), share=0.3, seed=0)
    first = [env.reset(seed=s)[1]["demo"] for s in range(40)]
    again = [env.reset(seed=s)[1]["demo"] for s in range(40)]
    env.close()
    assert first == again
    assert 4 <= sum(first) <= 20


def test_demonstrations_can_start_from_the_task_distribution_while_the_policy_plays_the_level():
    from sgbench.curriculum import CurriculumWrapper
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.train import ImitationWrapper
    from sgbench.wrappers import SceneGraphObservation

    def episodes(starts):
        inner = ImitationWrapper(SceneGraphObservation(NavigationGymEnv("pole", text_encoder="hashing")), share=0.5,
                                 seed=0, starts=starts)
        env = CurriculumWrapper(inner, _cur(), seed=0)  # level (1.0 m, 0 rad)
        rows = []
        for _ in range(30):
            _, info = env.reset()
            rows.append((info["demo"], info["start_distance"], env._level[0]))
            env.episode_index += 1
        env.close()
        return rows

    level, task = episodes("level"), episodes("task")
    assert [r[0] for r in level] == [r[0] for r in task]  # the same episodes are demonstrations
    assert all(r[1] == 1.0 for r in level)
    demos = [r for r in task if r[0]]
    assert demos and all(1.2 <= r[1] <= 3.0 and r[2] == r[1] for r in demos)  # pole's start_distance [1.2, 3.0]
    assert all(r[1] == 1.0 for r in task if not r[0])  # the policy's episodes stay at the level
    with pytest.raises(ValueError, match="demonstration starts"):
        ImitationWrapper(SceneGraphObservation(NavigationGymEnv("pole", text_encoder="hashing")), starts="far")


# ---------------------------------------------------------------------------- training, resume, evaluation
@pytest.fixture(scope="module")
def trained(tmp_path_factory):
    from sgbench.train import TrainSettings, run_training

    out = tmp_path_factory.mktemp("train")
    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=300, out=str(out), hyper=dict(TINY))
    path = run_training(settings, progress=False, log=lambda m: None)
    return settings, path


def test_training_with_the_curriculum_logs_its_level_per_episode(tmp_path):
    from sgbench.train import TrainSettings, load_baseline, run_training

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=150, out=str(tmp_path), curriculum=True,
                             hyper=dict(TINY, learning_starts=50))
    run_training(settings, progress=False, log=lambda m: None)
    rows = list(csv.DictReader((settings.run_dir() / "episodes.csv").open()))
    levels = [(float(r["level_R"]), float(r["level_phi"])) for r in rows]
    assert levels[0] == (load_baseline()["curriculum"]["r_start"], 0.0)
    # starts at R = 1.0 m, phi = 0 succeed at once: the level rises, after a full window of 30 policy episodes
    first_change = next(i for i, level in enumerate(levels) if level != levels[0])
    assert sum(r["demo"] == "0" for r in rows[:first_change]) >= 30
    assert levels[first_change][1] > 0.0


def test_training_writes_checkpoint_logs_and_plots(trained):
    from sgbench.train import read_sidecar

    settings, path = trained
    run = settings.run_dir()
    meta = read_sidecar(path)
    assert meta["steps_done"] == 300 and meta["task"] == "pole" and meta["encoder"] == "scene"
    assert meta["text_encoder"] == "hashing" and meta["protocol_version"]
    for name in ("episodes.csv", "curriculum.png", "success.png", "resume/model.zip", "resume/replay.pkl",
                 "resume/state.pkl", "sb3/progress.csv"):
        assert (run / name).exists(), name
    rows = list(csv.DictReader((run / "episodes.csv").open()))
    assert rows and set(rows[0]) >= {"episode", "level_R", "level_phi", "demo", "success", "time_out", "return"}
    assert [int(r["episode"]) for r in rows] == list(range(len(rows)))
    assert not settings.curriculum and math.isnan(float(rows[0]["level_R"]))  # the standard: no curriculum level


def test_training_resumes_from_the_last_checkpoint(trained):
    from sgbench.train import TrainSettings, read_sidecar, run_training

    settings, path = trained
    before = list(csv.DictReader((settings.run_dir() / "episodes.csv").open()))
    logs = []
    more = TrainSettings(**{**settings.__dict__, "budget": 900})  # > 512 more steps: at least one more episode ends
    path2 = run_training(more, progress=False, log=logs.append)
    assert any("resuming" in m and "step 300" in m for m in logs)
    assert 900 <= read_sidecar(path2)["steps_done"] < 900 + 4  # SB3 collects whole train_freq rounds
    after = list(csv.DictReader((settings.run_dir() / "episodes.csv").open()))
    assert [int(r["episode"]) for r in after] == list(range(len(after))) and len(after) > len(before)
    # the same command once more: nothing to do
    logs.clear()
    run_training(more, progress=False, log=logs.append)
    assert any("nothing to do" in m for m in logs)
    # a finished run is not passed off as one with other hyper-parameters
    other = TrainSettings(**{**more.__dict__, "hyper": dict(settings.hyper, bc_weight=0.0)})
    with pytest.raises(ValueError, match="has hyper=.*use another --out"):
        run_training(other, progress=False, log=logs.append)


def test_an_interrupted_run_resumes_from_its_periodic_checkpoint(tmp_path, monkeypatch):
    import sgbench.train as train
    import sgbench.training.logs as training_logs

    settings = train.TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=320, out=str(tmp_path),
                                   hyper=dict(TINY), imitation=False)
    real_plot = training_logs.plot_training

    def crash(*args, **kwargs):  # the first periodic checkpoint is written, then the run "dies"
        raise KeyboardInterrupt

    monkeypatch.setattr(training_logs, "plot_training", crash)
    with pytest.raises(KeyboardInterrupt):
        train.run_training(settings, progress=False, log=lambda m: None)
    monkeypatch.setattr(training_logs, "plot_training", real_plot)
    assert not (settings.run_dir() / "model.zip").exists()
    logs = []
    path = train.run_training(settings, progress=False, log=logs.append)
    step = next(int(m.split("at step ")[1].split(",")[0]) for m in logs if "resuming" in m)
    assert 150 <= step < 320
    assert train.read_sidecar(path)["steps_done"] >= 320
    rows = list(csv.DictReader((settings.run_dir() / "episodes.csv").open()))
    assert [int(r["episode"]) for r in rows] == list(range(len(rows)))
    assert {r["demo"] for r in rows} == {"0"}


def test_checkpoint_for_another_encoder_or_task_is_refused(trained):
    from sgbench.agents.dagger import DaggerAgent
    from sgbench.evaluate import EvalConfig

    _, path = trained
    ok = EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", checkpoint=path)
    DaggerAgent.check_checkpoint(path, ok)
    for change, word in ((dict(encoder="target"), "encoder"), (dict(task="two-wall"), "task"),
                         (dict(builder="noisy"), "builder"), (dict(text_encoder="minilm"), "text_encoder"),
                         (dict(track="rgb"), "track")):
        with pytest.raises(ValueError, match=word):
            DaggerAgent.check_checkpoint(path, EvalConfig(**{**ok.__dict__, **change}))


def test_evaluate_a_checkpoint(trained, tmp_path):
    from sgbench.cli import main
    from sgbench.evaluate import EvalConfig, evaluate

    _, path = trained
    config = EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", checkpoint=path,
                        episodes=3, out=str(tmp_path / "eval"))
    frame = evaluate(config, progress=False, log=lambda m: None)
    assert len(frame) == 3 and set(frame["encoder"]) == {"scene"}
    # the CLI refuses a mismatching checkpoint before writing anything
    out = tmp_path / "bad"
    rc = main(["evaluate", "--task", "pole", "--agent", "dagger", "--encoder", "target", "--text-encoder",
               "hashing", "--checkpoint", path, "--episodes", "3", "--out", str(out), "--quiet"])
    assert rc == 2 and not out.exists()


def test_records_of_a_checkpoint_carry_its_seed_budget_and_settings(trained, tmp_path):
    import shutil

    from sgbench.evaluate import EvalConfig, evaluate

    _, path = trained
    other = tmp_path / "other" / "model.zip"  # the same weights, said to come from seed 5 with a distillation
    other.parent.mkdir()
    shutil.copy(path, other)
    meta = json.loads(Path(path).with_suffix(".json").read_text())
    meta["seed"], meta["hyper"]["distill_steps"] = 5, 77
    other.with_suffix(".json").write_text(json.dumps(meta))
    out = str(tmp_path / "eval")
    runs = []
    for checkpoint in (path, str(other)):
        config = EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing",
                            checkpoint=checkpoint, episodes=2, out=out)
        frame = evaluate(config, progress=False, log=lambda m: None)  # --seeds left at its default, 0
        assert len(frame) == 2 and frame["run_id"].nunique() == 1
        runs.append(frame.iloc[0])
    # the steps it trained (300, or more where the resume test extended the fixture's run), not the standard 32,000
    assert [int(r["seed"]) for r in runs] == [0, 5] and {int(r["budget"]) for r in runs} == {meta["budget"]}
    first, second = (json.loads(r["agent_options"]) for r in runs)
    assert first == TINY  # the settings in which the tiny training differs from the standard ones
    assert second == dict(first, distill_steps=77)  # another configuration: its own run and leaderboard row
    assert runs[0]["config_hash"] != runs[1]["config_hash"]
    with pytest.raises(ValueError, match="--seeds"):
        evaluate(EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", checkpoint=path,
                            seeds=(0, 1), episodes=2, out=str(tmp_path / "two")), progress=False)


def test_standard_budget_reads_the_baseline_file():
    from sgbench.agents.dagger import DaggerAgent
    from sgbench.evaluate import standard_budget

    for task in ("pole", "two-wall", "random-chairs"):
        assert DaggerAgent.standard_budget(task) > 0
    assert standard_budget("pole", "dagger") == DaggerAgent.standard_budget("pole")


def test_evaluate_without_a_checkpoint_trains_under_the_given_budget(tmp_path):
    from sgbench.evaluate import EvalConfig, evaluate

    config = EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", budget=300,
                        episodes=2, out=str(tmp_path / "ev"), hyper=dict(TINY))
    frame = evaluate(config, progress=False, log=lambda m: None)
    assert len(frame) == 2 and set(frame["encoder"]) == {"scene"} and set(frame["budget"]) == {300}
    assert (frame["standard_budget"] > 300).all()  # a non-standard budget is recorded as such
    checkpoint = frame["checkpoint"].iloc[0]
    assert checkpoint and (tmp_path / "ev" / "checkpoints").exists()


# ---------------------------------------------------------------------------- behaviour cloning, shipped checkpoints
def test_behaviour_cloning_pulls_the_actor_towards_demonstrations_the_critic_prefers():
    import torch
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.train import CirlSAC, SceneGraphReplayBuffer, TrainSettings, make_env, resolve_hyper

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", imitation_share=0.5)
    hyper, cur = resolve_hyper(settings)
    env = DummyVecEnv([lambda: make_env(settings, hyper, Curriculum(cur))])
    model = CirlSAC("MultiInputPolicy", env, buffer_size=1000, learning_starts=10_000,
                    replay_buffer_class=SceneGraphReplayBuffer, seed=0, device="cpu",
                    policy_kwargs=dict(features_extractor_class=SceneGraphExtractor, net_arch=[16, 16],
                                       features_extractor_kwargs=dict(encoder="scene")))
    model.learn(200)
    buf = model.replay_buffer
    assert buf.is_demo[: buf.size()].any() and not buf.is_demo[: buf.size()].all()
    batch = buf.sample_demonstrations(64)
    demo_rows = {tuple(r) for r in buf.actions[: buf.size(), 0][buf.is_demo[: buf.size(), 0]].round(5)}
    assert all(tuple(a) in demo_rows for a in batch.actions.numpy().round(5))  # demonstrations only

    def error():
        with torch.no_grad():
            return float(((model.actor(batch.observations, deterministic=True) - batch.actions) ** 2).mean())

    buf.sample_demonstrations = lambda n, env=None: batch  # one fixed batch, rated by a stub critic:
    model.critic.forward = lambda obs, actions: (-((actions - batch.actions) ** 2).sum(1, keepdim=True),) * 2
    before = error()
    model.bc_weight = 1.0
    for group in model.actor.optimizer.param_groups:  # a quicker learner than the default 3e-4
        group["lr"] = 3e-3
    for _ in range(100):  # the expert's actions score highest: the Q-filter keeps them all
        model._behaviour_cloning_step(64)
    assert error() < 0.5 * before
    assert model.logger.name_to_value["train/bc_kept"] == 1.0
    # a critic that rates the actor's own actions higher filters every demonstration out
    model.critic.forward = lambda obs, actions: (((actions - batch.actions) ** 2).sum(1, keepdim=True),) * 2
    model._behaviour_cloning_step(64)
    assert model.logger.name_to_value["train/bc_kept"] == 0.0 and model.logger.name_to_value["train/bc_loss"] == 0.0
    # without the Q-filter every demonstration step is cloned, whatever the critic says
    model.bc_q_filter = False
    model._behaviour_cloning_step(64)
    assert model.logger.name_to_value["train/bc_kept"] == 1.0 and model.logger.name_to_value["train/bc_loss"] > 0.0
    env.close()


def test_expert_labels_all_label_the_policys_own_steps_and_the_cloning_step_reads_them():
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.train import CirlSAC, SceneGraphReplayBuffer, TrainSettings, make_env, resolve_hyper

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", imitation_share=0.5,
                             hyper={"expert_labels": "all"})
    hyper, cur = resolve_hyper(settings)
    env = DummyVecEnv([lambda: make_env(settings, hyper, Curriculum(cur))])
    seen = []

    class Grab(BaseCallback):
        def _on_step(self):
            info = self.locals["infos"][0]
            seen.append((info["demo"], info.get("expert_action")))
            return True

    model = CirlSAC("MultiInputPolicy", env, buffer_size=1000, learning_starts=10_000,
                    replay_buffer_class=SceneGraphReplayBuffer, seed=0, device="cpu",
                    policy_kwargs=dict(features_extractor_class=SceneGraphExtractor, net_arch=[16, 16],
                                       features_extractor_kwargs=dict(encoder="scene")))
    model.expert_labels = "all"
    model.learn(300, callback=Grab())
    buf = model.replay_buffer
    n = buf.size()
    demo, labelled = buf.is_demo[:n, 0], buf.has_label[:n, 0]
    assert demo.any() and (~demo).any()
    assert labelled.all()  # every policy step of the pole scene has a path: every step is labelled
    policy_labels = np.stack([a for d, a in seen if not d])
    np.testing.assert_allclose(buf.expert_actions[:n, 0][~demo], policy_labels, atol=1e-6)
    np.testing.assert_array_equal(buf.expert_actions[:n, 0][demo], buf.actions[:n, 0][demo])
    # the policy (random: learning has not started) drove its steps; the labels are the expert's, not its actions
    assert not np.allclose(buf.actions[:n, 0][~demo], policy_labels, atol=0.05)
    batch = buf.sample_labelled(256)
    label_rows = {tuple(r) for r in buf.expert_actions[:n, 0].round(5)}
    assert all(tuple(a) in label_rows for a in batch.actions.numpy().round(5))
    model.bc_weight = 1.0
    model._behaviour_cloning_step(32)
    assert "train/bc_loss" in model.logger.name_to_value
    calls = []
    model._behaviour_cloning_step = lambda n: calls.append(n)
    model.bc_steps = 3
    model.train(gradient_steps=2, batch_size=32)
    assert calls == [32] * 6  # bc_steps cloning steps after each SAC gradient step
    calls.clear()
    model.bc_batch_size = 512
    model.train(gradient_steps=1, batch_size=32)
    assert calls == [512] * 3  # a cloning batch of its own size
    env.close()


def _labelled_model(encoder: str, steps: int = 300, task: str = "pole"):
    """A tiny CirlSAC on ``task`` whose replay buffer holds ``steps`` expert-labelled transitions."""
    from stable_baselines3.common.vec_env import DummyVecEnv

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.train import CirlSAC, SceneGraphReplayBuffer, TrainSettings, make_env, resolve_hyper

    settings = TrainSettings(agent="dagger", task=task, text_encoder="hashing", imitation_share=0.5, encoder=encoder,
                             hyper={"expert_labels": "all"})
    hyper, cur = resolve_hyper(settings)
    env = DummyVecEnv([lambda: make_env(settings, hyper, Curriculum(cur))])
    model = CirlSAC("MultiInputPolicy", env, buffer_size=1000, learning_starts=10_000,
                    replay_buffer_class=SceneGraphReplayBuffer, seed=0, device="cpu",
                    policy_kwargs=dict(features_extractor_class=SceneGraphExtractor, net_arch=[32, 32],
                                       features_extractor_kwargs=dict(encoder=encoder)))
    model.expert_labels = "all"
    model.learn(steps)
    return model, env


def _label_error(model) -> float:
    import torch as th

    buf = model.replay_buffer
    rows = np.flatnonzero(buf.has_label[: buf.size(), 0])
    with th.no_grad():
        obs = buf._get_samples(rows, env_indices=np.zeros(rows.size, dtype=int)).observations
        action = model.actor(obs, deterministic=True).numpy()
    return float(((action - buf.expert_actions[rows, 0]) ** 2).sum(axis=1).mean())


@pytest.mark.parametrize("encoder, fresh", [("scene", False), ("scene", True), ("attention", False)])
def test_distillation_fits_the_actor_to_the_expert_labels_and_leaves_the_critic(encoder, fresh):
    import torch as th

    model, env = _labelled_model(encoder)
    before = _label_error(model)
    critic = [p.detach().clone() for p in model.critic.parameters()]
    extractor = [p.detach().clone() for p in model.actor.features_extractor.parameters()]
    assert bool(extractor) is (encoder == "attention")
    loss = model.distill(600, batch_size=64, learning_rate=3e-3, fresh=fresh).loss
    after = _label_error(model)
    assert after < 0.5 * before, (before, after)
    assert loss == pytest.approx(after, rel=0.5, abs=0.05)  # the reported error is the fit's
    assert all(th.equal(a, b) for a, b in zip(critic, model.critic.parameters()))
    # the encoder stays as training left it (a learnable one too): only the head is fitted
    assert all(th.equal(a, b) for a, b in zip(extractor, model.actor.features_extractor.parameters()))
    env.close()


@pytest.mark.parametrize("whiten", [False, True])
def test_standardized_distillation_fits_and_folds_back_into_an_actor_of_the_raw_features(whiten):
    import torch as th

    model, env = _labelled_model("scene")
    buf = model.replay_buffer
    obs = buf._get_samples(np.arange(64), env_indices=np.zeros(64, dtype=int)).observations
    with th.no_grad():
        start = model.actor(obs, deterministic=True).clone()
    # no learning: standardizing (and whitening), leaving out the constant features and folding back is the same
    # function on the data set
    fit = model.distill(3, batch_size=16, learning_rate=1e-12, standardize=True, whiten=whiten)
    with th.no_grad():
        assert th.allclose(model.actor(obs, deterministic=True), start, atol=1e-4 if whiten else 1e-5)
    first = model.actor.latent_pi[0].weight
    assert (first == 0).all(dim=0).any()  # the pole's constant graph and command features get no weight
    varying = int((first != 0).any(dim=0).sum())
    assert fit.inputs <= varying if whiten else fit.inputs == varying
    before = _label_error(model)
    loss = model.distill(600, batch_size=64, learning_rate=3e-3, fresh=True, standardize=True, whiten=whiten).loss
    after = _label_error(model)  # through the actor on raw observations: the folded layer is the fitted one
    assert after < 0.5 * before and loss == pytest.approx(after, rel=0.5, abs=0.05), (before, after, loss)
    env.close()


def test_whitening_fits_only_the_directions_the_features_span():
    import torch as th

    # random-chairs: the graph features change with the chair configuration, hundreds of them along a few directions
    model, env = _labelled_model("scene", steps=400, task="random-chairs")
    buf = model.replay_buffer
    rows, envs = np.nonzero(buf.has_label[: buf.size()])
    with th.no_grad():
        feats = model.actor.extract_features(buf._get_samples(rows, env_indices=envs).observations,
                                             model.actor.features_extractor)
    varies = feats.std(dim=0) > 1e-5 * (1.0 + feats.mean(dim=0).abs())
    z = (feats[:, varies] - feats[:, varies].mean(dim=0)) / feats[:, varies].std(dim=0)
    rank = int(th.linalg.matrix_rank(z.double(), rtol=max(z.shape) * th.finfo(th.float32).eps))
    assert rank < int(varies.sum()), (rank, int(varies.sum()))
    assert model.distill(5, batch_size=16, standardize=True, whiten=True).inputs == rank
    with pytest.raises(ValueError, match="needs standardize"):
        model.distill(5, whiten=True)
    env.close()


def test_distillation_refuses_an_empty_data_set_or_bad_settings():
    model, env = _labelled_model("scene", steps=20)
    with pytest.raises(ValueError, match="steps, batch_size and learning_rate"):
        model.distill(0)
    model.replay_buffer.has_label[:] = False
    with pytest.raises(ValueError, match="nothing to distill"):
        model.distill(10)
    env.close()


def _widths(mlp) -> list[int]:
    return [m.out_features for m in mlp if hasattr(m, "out_features")]


def test_distillation_into_an_actor_of_other_widths_replaces_it_and_saves_with_it(tmp_path):
    import torch as th

    from sgbench.train import CirlSAC

    model, env = _labelled_model("scene")
    critic = [p.detach().clone() for p in model.critic.parameters()]
    with pytest.raises(ValueError, match="fresh"):
        model.distill(10, net_arch=[48, 24])
    assert _widths(model.actor.latent_pi) == [32, 32]  # refused before anything changed
    before = _label_error(model)
    extractor = model.actor.features_extractor
    model.distill(600, batch_size=64, learning_rate=3e-3, fresh=True, net_arch=[48, 24])
    assert _widths(model.actor.latent_pi) == [48, 24] and model.policy.actor is model.actor
    assert model.actor.features_extractor is extractor  # the new head sits on the trained extractor
    assert _label_error(model) < 0.5 * before  # the new actor is the one fitted, and the one that acts
    assert all(th.equal(a, b) for a, b in zip(critic, model.critic.parameters()))
    model.save(tmp_path / "m.zip")
    loaded = CirlSAC.load(tmp_path / "m.zip", device="cpu")
    assert _widths(loaded.actor.latent_pi) == [48, 24] and _widths(loaded.critic.qf0) == [32, 32, 1]
    obs = model.replay_buffer._get_samples(np.arange(8), env_indices=np.zeros(8, dtype=int)).observations
    with th.no_grad():
        assert th.allclose(loaded.actor(obs, deterministic=True), model.actor(obs, deterministic=True))
    env.close()


def test_training_distills_into_a_student_of_its_own_widths(tmp_path):
    from sgbench.agents.dagger import DaggerAgent
    from sgbench.train import CirlSAC, TrainSettings, run_training

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=300, out=str(tmp_path),
                             hyper=dict(TINY, expert_labels="all", distill_steps=50, distill_fresh=True,
                                        distill_net_arch=[40]))
    path = run_training(settings, progress=False, log=lambda m: None)
    assert _widths(CirlSAC.load(path, device="cpu").actor.latent_pi) == [40]
    # the SAC actor that collected the data kept the trained widths (the resume checkpoint's)
    assert _widths(CirlSAC.load(settings.run_dir() / "resume" / "model.zip", device="cpu").actor.latent_pi) == [32, 32]
    assert DaggerAgent.checkpoint_run(path)[2]["distill_net_arch"] == [40]


def test_training_distills_into_a_wider_actor_after_the_budget(tmp_path):
    import torch as th

    from sgbench.train import TrainSettings, read_sidecar, run_training

    logs = []
    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=300, out=str(tmp_path),
                             hyper=dict(TINY, expert_labels="all", distill_steps=50, distill_fresh=True,
                                        actor_net_arch=[48], distill_net_arch=[]))
    path = run_training(settings, progress=False, log=logs.append)
    meta = read_sidecar(path)
    assert meta["steps_done"] == 300 and meta["distill_loss"] >= 0 and meta["distill_s"] > 0
    assert any(m.startswith("distilled the actor: 50 steps") for m in logs)
    from sgbench.train import CirlSAC

    model = CirlSAC.load(path, device="cpu")
    assert [m.out_features for m in model.actor.latent_pi if hasattr(m, "out_features")] == [48]
    assert [m.out_features for m in model.critic.qf0 if hasattr(m, "out_features")] == [32, 32, 1]
    # the resume checkpoint is the one before distilling: an interrupted distillation starts again from it
    resumed = CirlSAC.load(settings.run_dir() / "resume" / "model.zip", device="cpu")
    assert not all(np.allclose(a.detach(), b.detach())
                   for a, b in zip(model.actor.parameters(), resumed.actor.parameters()))
    # killed while distilling (no final model yet): the rerun distills again from there, with no new step,
    # into the same actor as the uninterrupted run (the random state is the resume checkpoint's)
    Path(path).unlink()
    logs.clear()
    path = run_training(settings, progress=False, log=logs.append)
    meta = read_sidecar(path)
    assert meta["steps_done"] == 300 and "distill_loss" in meta
    again = CirlSAC.load(path, device="cpu")
    assert all(th.equal(a, b) for a, b in zip(model.actor.parameters(), again.actor.parameters()))
    assert any(m.startswith("resuming") for m in logs) and any(m.startswith("distilled the actor") for m in logs)
    speed = meta["steps_per_s"]
    assert speed > 0  # the training's speed, from the resume checkpoint
    # other distillation settings: the finished run is refused, with the way to distil again
    other = TrainSettings(**{**settings.__dict__, "hyper": dict(settings.hyper, distill_steps=30)})
    with pytest.raises(ValueError, match="other distill_\\* settings.*delete model.zip"):
        run_training(other, progress=False, log=logs.append)
    Path(path).unlink()
    logs.clear()
    path = run_training(other, progress=False, log=logs.append)  # the resume checkpoint is the one before distilling
    meta = read_sidecar(path)
    assert any("distilling only" in m for m in logs) and any(m.startswith("distilled the actor: 30 steps") for m in logs)
    assert meta["steps_done"] == 300 and meta["hyper"]["distill_steps"] == 30 and meta["steps_per_s"] == speed
    # other settings of the training itself still need another --out
    Path(path).unlink()
    with pytest.raises(ValueError, match="resume checkpoint .* has hyper="):
        run_training(TrainSettings(**{**settings.__dict__, "hyper": dict(settings.hyper, bc_weight=0.5)}),
                     progress=False, log=logs.append)


def test_replay_buffers_pickled_before_expert_labels_treat_demonstrations_as_labelled():
    import pickle

    from gymnasium import spaces

    from sgbench.train import SceneGraphReplayBuffer

    space = spaces.Dict({"pose": spaces.Box(-9, 9, (3,)), "graph": spaces.Box(-9, 9, (4, 5)),
                         "graph_mask": spaces.Box(0, 1, (4,))})
    buf = SceneGraphReplayBuffer(20, space, spaces.Box(-1, 1, (2,)), device="cpu")
    o = {"pose": np.zeros((1, 3), np.float32), "graph": np.ones((1, 4, 5), np.float32),
         "graph_mask": np.ones((1, 4), np.float32)}
    for k in range(6):
        buf.add(o, o, np.full((1, 2), k / 10), np.zeros(1), np.zeros(1), [{"demo": k % 2 == 0}])
    state = dict(buf.__dict__)
    del state["has_label"], state["expert_actions"]  # what an older run's replay.pkl holds
    old = SceneGraphReplayBuffer.__new__(SceneGraphReplayBuffer)
    old.__setstate__(pickle.loads(pickle.dumps(state)))
    np.testing.assert_array_equal(old.has_label, buf.is_demo)
    np.testing.assert_allclose(old.expert_actions[:6, 0][::2], buf.actions[:6, 0][::2])
    assert old.sample_labelled(8).actions.shape == (8, 2)


def test_records_refuse_another_checkpoint_file_of_the_same_run(trained, tmp_path, capsys):
    from sgbench.cli import main
    from sgbench.records import RecordStore
    from sgbench.train import export_checkpoint

    _, path = trained
    shipped = export_checkpoint(path, tmp_path / "shipped")  # the same settings and seed, another file
    out = tmp_path / "eval"

    def evaluate(checkpoint, episodes=2):
        return main(["evaluate", "--task", "pole", "--agent", "dagger", "--encoder", "scene", "--text-encoder",
                     "hashing", "--episodes", str(episodes), "--out", str(out), "--quiet", "--checkpoint", checkpoint])

    assert evaluate(path) == 0
    capsys.readouterr()
    assert evaluate(str(shipped)) == 2  # refused: its episodes would join the first file's run
    assert "would mix two agents" in capsys.readouterr().err
    with RecordStore(out / "records.sqlite") as store:
        assert len(store.episodes_frame()) == 2
        assert store.conn.execute("SELECT checkpoint FROM runs").fetchall() == [(path,)]
    assert evaluate(path, episodes=4) == 0  # the first file goes on
    with RecordStore(out / "records.sqlite") as store:
        assert len(store.episodes_frame()) == 4


def test_exported_checkpoint_is_smaller_and_acts_the_same(trained, tmp_path):
    from sgbench.train import CirlSAC, export_checkpoint, read_sidecar

    settings, path = trained
    out = export_checkpoint(path, tmp_path / "shipped")
    assert out.stat().st_size < 0.3 * (settings.run_dir() / "model.zip").stat().st_size
    import zipfile

    with zipfile.ZipFile(out) as z:  # deflated (SB3 stores its members uncompressed)
        assert {i.compress_type for i in z.infolist()} == {zipfile.ZIP_DEFLATED} and z.testzip() is None
    assert read_sidecar(out)["steps_done"] == read_sidecar(path)["steps_done"]
    assert (tmp_path / "shipped" / "episodes.csv").exists() and not list((tmp_path / "shipped").glob("*.png"))
    a, b = CirlSAC.load(path, device="cpu"), CirlSAC.load(out, device="cpu")
    obs = {k: np.stack([s.sample() for _ in range(5)]) for k, s in a.observation_space.spaces.items()}
    np.testing.assert_array_equal(a.predict(obs, deterministic=True)[0], b.predict(obs, deterministic=True)[0])


def test_evaluate_uses_a_shipped_checkpoint_only_for_its_own_configuration(trained, tmp_path, monkeypatch):
    import sgbench.train as train
    import sgbench.training.checkpoints as checkpoints
    import sgbench.training.config as config
    from sgbench.evaluate import EvalConfig, evaluate

    settings, path = trained
    monkeypatch.setattr(checkpoints, "SHIPPED_DIR", tmp_path / "shipped")
    shipped = train.export_checkpoint(path, tmp_path / "shipped" / "dagger" / settings.run_name())
    steps = train.read_sidecar(shipped)["steps_done"]  # 300, or more once the resume test has extended the run
    assert train.shipped_checkpoint(settings, steps) == shipped
    # trained with other hyper-parameters than baselines/dagger.toml's: not used for the toml's settings
    assert train.shipped_checkpoint(train.TrainSettings(**{**settings.__dict__, "hyper": {}}), steps) is None
    real = config.load_baseline
    monkeypatch.setattr(config, "load_baseline", lambda *a: {**real(*a), "hyper": {**real(*a)["hyper"], **TINY}})
    assert train.shipped_checkpoint(settings, steps + 100) is None  # another budget
    assert train.shipped_checkpoint(train.TrainSettings(**{**settings.__dict__, "seed": 1}), steps) is None
    assert train.shipped_checkpoint(train.TrainSettings(**{**settings.__dict__, "imitation": False}), steps) is None
    config = EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", budget=steps,
                        episodes=2, out=str(tmp_path / "ev"))
    frame = evaluate(config, progress=False, log=lambda m: None)
    assert set(frame["checkpoint"]) == {str(shipped)} and not (tmp_path / "ev" / "checkpoints").exists()


def test_demo_evaluates_shipped_checkpoints_and_never_trains(tmp_path, monkeypatch, capsys):
    import sgbench.train as train
    import sgbench.training.checkpoints as checkpoints
    from sgbench.cli import build_parser, main

    monkeypatch.setattr(checkpoints, "SHIPPED_DIR", tmp_path / "nothing-shipped")
    assert train.shipped_seeds("pole", agent="dagger") == []
    out = tmp_path / "demo"
    assert main(["demo", "--agents", "oracle", "dagger", "sac-cirl", "--episodes", "2", "--workers", "1", "--out",
                 str(out), "--quiet"]) == 0
    printed = capsys.readouterr().out
    for agent in ("dagger", "sac-cirl"):
        assert f"{agent}: no checkpoint shipped for 'pole' in baselines/checkpoints/{agent}/" in printed
        assert not (out / agent).exists()
    assert "skipped" in printed and (out / "oracle" / "records.sqlite").exists()
    assert build_parser().parse_args(["demo"]).agents == ["oracle", "prior-search", "dagger"]


def test_leaderboard_draws_the_training_curves_of_evaluated_checkpoints(trained, tmp_path):
    from sgbench.evaluate import EvalConfig, evaluate
    from sgbench.leaderboard import load_records, write_leaderboard

    _, path = trained
    evaluate(EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", checkpoint=path,
                        episodes=2, out=str(tmp_path / "ev")), progress=False, log=lambda m: None)
    written = write_leaderboard(load_records([tmp_path / "ev"]), tmp_path / "board")
    figure = tmp_path / "board" / "training" / "pole-state-dagger-ground-truth-scene.png"
    assert figure in written and figure.stat().st_size > 10_000
    assert "training/pole-state-dagger-ground-truth-scene.png" in (tmp_path / "board" / "README.md").read_text()


@pytest.mark.parametrize("bad, word", [({"bc_steps": 0}, "bc_steps"), ({"bc_batch_size": -1}, "bc_batch_size"),
                                       ({"expert_labels": "some"}, "expert_labels"),
                                       ({"distill_steps": -1}, "distill_steps"),
                                       ({"distill_batch_size": 0}, "distill_batch_size"),
                                       ({"distill_learning_rate": 0}, "distill_learning_rate"),
                                       ({"actor_net_arch": [64, 0]}, "actor_net_arch"),
                                       ({"actor_net_arch": 256}, "actor_net_arch"),
                                       ({"distill_net_arch": [0]}, "distill_net_arch"),
                                       ({"distill_steps": 10, "distill_net_arch": [64], "distill_fresh": False},
                                        "distill_fresh"),
                                       ({"distill_whiten": True, "distill_standardize": False}, "distill_whiten")])
def test_bad_cloning_settings_are_refused_before_anything_is_written(tmp_path, bad, word):
    from sgbench.train import TrainSettings, run_training

    settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=50, out=str(tmp_path), hyper=bad)
    with pytest.raises(ValueError, match=word):
        run_training(settings, progress=False, log=lambda m: None)
    assert not any(tmp_path.iterdir())


def test_the_curriculum_default_is_the_baseline_files_and_the_flags_override_it(monkeypatch, tmp_path):
    import sgbench.train as train
    import sgbench.training.config as config
    from sgbench.agents.dagger import DaggerAgent
    from sgbench.cli import build_parser

    real = config.load_baseline
    for standard in (True, False):
        monkeypatch.setattr(config, "load_baseline", lambda *a, s=standard: {**real(*a), "train": {"curriculum": s}})
        assert train.TrainSettings(agent="dagger", task="pole").curriculum is standard
        for flags, want in (([], standard), (["--curriculum"], True), (["--no-curriculum"], False)):
            args = build_parser().parse_args(["train", "--task", "pole", *flags])
            assert args.curriculum in (None, True, False)
            assert train.TrainSettings(agent="dagger", task="pole", curriculum=args.curriculum).curriculum is want, flags
        # a checkpoint's records name its curriculum only where it is not the standard one
        meta = {"seed": 0, "budget": 10, "curriculum": True, "imitation": True, "shaping": True, "hyper": {}}
        (tmp_path / "m.zip").write_bytes(b"")
        (tmp_path / "m.json").write_text(__import__("json").dumps(meta))
        settings = DaggerAgent.checkpoint_run(tmp_path / "m.zip")[2]
        assert ("curriculum" in settings) is (not standard) and settings.get("curriculum", True) is True
    with pytest.raises(ValueError, match="curriculm"):
        bad = tmp_path / "bad.toml"
        bad.write_text("[train]\ncurriculm = false\n")
        real(bad)
    with pytest.raises(SystemExit):  # both at once is refused by the parser
        build_parser().parse_args(["train", "--task", "pole", "--curriculum", "--no-curriculum"])


def test_the_shipped_checkpoints_fit_todays_standard_and_load():
    from sgbench.train import CirlSAC, SceneGraphReplayBuffer, TrainSettings, shipped_checkpoint, shipped_seeds, standard_budget

    # a change of baselines/dagger.toml that the shipped checkpoints were not trained under makes the demo skip them
    assert {task: shipped_seeds(task, agent="dagger") for task in ("pole", "two-wall", "random-chairs")} == \
        {"pole": [0, 1, 2], "two-wall": [0, 1, 2], "random-chairs": [0, 1, 2]}
    path = shipped_checkpoint(TrainSettings(agent="dagger", task="pole", seed=0), standard_budget("pole", "dagger"))
    assert path.parent.parent.name == "dagger"  # baselines/checkpoints/dagger/<run>/model.zip
    model = CirlSAC.load(path, device="cpu")  # its pickles name the classes where they lived when it was written
    assert model.replay_buffer_class is SceneGraphReplayBuffer and model.actor is not None


# ---------------------------------------------------------------------------- two agents: sac-cirl and dagger
SMALL = ["--hyper", "learning_starts=50", "--hyper", "net_arch=[32,32]", "--hyper", "batch_size=32",
         "--hyper", "buffer_size=5000"]
"""A tiny training of either agent (sac-cirl's SB3-default networks and batch are slow for a test)."""
DAGGER_SMALL = SMALL + ["--hyper", "distill_steps=40", "--hyper", "distill_net_arch=[32,32]"]


@pytest.fixture(scope="module")
def both_trained(tmp_path_factory):
    """One tiny training of each agent by ``sgbench train``, in one --out folder: {agent: checkpoint}."""
    from sgbench.cli import main

    out = tmp_path_factory.mktemp("both")
    paths = {}
    for agent, extra in (("sac-cirl", SMALL), ("dagger", DAGGER_SMALL)):
        assert main(["train", "--agent", agent, "--task", "pole", "--text-encoder", "hashing", "--budget", "200",
                     "--out", str(out), "--quiet", *extra]) == 0
        paths[agent] = out / f"{agent}-pole-ground-truth-scene-state-seed0" / "model.zip"
        assert paths[agent].exists()
    return paths


def test_list_agents_shows_sac_cirl_and_dagger(capsys):
    from sgbench.cli import main

    assert main(["list", "agents"]) == 0
    rows = {line.split()[0]: line for line in capsys.readouterr().out.splitlines() if line.strip()}
    assert "paper's method" in rows["sac-cirl"] and "DAgger" in rows["dagger"]


def test_sac_cirl_resolves_to_the_papers_settings_and_dagger_to_its_recipe():
    import inspect

    from stable_baselines3 import SAC

    from sgbench.cli import build_parser
    from sgbench.training.config import TrainSettings, graph_encoder_options, resolve_hyper

    args = build_parser().parse_args(["train", "--task", "pole"])
    assert args.agent == "sac-cirl"  # the default of sgbench train: the paper's method
    paper = TrainSettings(task="pole", curriculum=args.curriculum, imitation=args.imitation, shaping=args.shaping)
    hyper, _ = resolve_hyper(paper)
    assert (paper.agent, paper.curriculum, paper.imitation, paper.shaping) == ("sac-cirl", True, True, False)
    assert hyper["bc_weight"] == 0 and hyper["distill_steps"] == 0 and hyper["expert_labels"] == "demos"
    assert hyper["imitation_share"] == 0.3 and hyper["demo_starts"] == "level" and hyper["action_map"] == "paper"
    assert hyper["graph_frame"] == "map" and hyper["actor_net_arch"] == []
    # where the paper is silent: stable-baselines3's own SAC defaults (the paper gives no gamma either)
    defaults = {k: p.default for k, p in inspect.signature(SAC.__init__).parameters.items()}
    for key in ("learning_rate", "buffer_size", "learning_starts", "batch_size", "tau", "gamma", "train_freq",
                "gradient_steps", "ent_coef", "target_entropy"):
        assert hyper[key] == defaults[key], key
    assert hyper["net_arch"] == [256, 256]  # SB3's SAC policy default
    for encoder, frame in (("scene", "map"), ("target", "map"), ("none", None), ("attention", None)):
        options = graph_encoder_options(TrainSettings(task="pole", encoder=encoder), hyper)
        assert options.get("frame") == frame, encoder
    assert graph_encoder_options(TrainSettings(task="pole", encoder_options={"frame": "robot"}), hyper) == \
        {"frame": "robot"}  # an explicit option wins
    # dagger: the recipe that carried the name sac-cirl until 2026-12-16
    dagger = TrainSettings(task="pole", agent="dagger")
    hyper, _ = resolve_hyper(dagger)
    assert (dagger.curriculum, dagger.imitation, dagger.shaping) == (False, True, True)
    assert hyper["bc_weight"] == 1.0 and hyper["expert_labels"] == "all" and hyper["distill_steps"] == 20000
    assert hyper["distill_whiten"] and hyper["gamma"] == 0.95 and hyper["graph_frame"] == "robot"
    # both files have the same keys: each switch is an ablation of either agent
    assert set(resolve_hyper(paper)[0]) == set(hyper)
    with pytest.raises(ValueError, match="unknown trained agent"):
        TrainSettings(task="pole", agent="sac")


def test_a_tiny_training_of_each_agent_evaluates_under_its_own_name(both_trained, tmp_path):
    from sgbench.cli import main
    from sgbench.leaderboard import load_records
    from sgbench.train import CirlSAC, read_sidecar

    sac, dagger = both_trained["sac-cirl"], both_trained["dagger"]
    assert sac.parent != dagger.parent  # one configuration, two agents: two folders
    meta = read_sidecar(sac)
    assert meta["agent"] == "sac-cirl" and meta["curriculum"] and not meta["shaping"] and meta["imitation"]
    assert meta["hyper"]["bc_weight"] == 0 and meta["hyper"]["distill_steps"] == 0 and "distill_s" not in meta
    assert meta["hyper"]["graph_frame"] == "map" and meta["encoder_options"] == {}
    assert CirlSAC.load(sac, device="cpu").actor.features_extractor.graph_encoder.frame == "map"
    rows = list(csv.DictReader((sac.parent / "episodes.csv").open()))
    assert rows and all(r["level_R"] not in ("", "nan") for r in rows)  # the curriculum's level, every episode
    meta = read_sidecar(dagger)
    assert meta["agent"] == "dagger" and not meta["curriculum"] and meta["shaping"] and "distill_s" in meta
    assert CirlSAC.load(dagger, device="cpu").actor.features_extractor.graph_encoder.frame == "robot"
    out = tmp_path / "eval"
    for agent, path in both_trained.items():
        assert main(["evaluate", "--task", "pole", "--agent", agent, "--encoder", "scene", "--text-encoder",
                     "hashing", "--checkpoint", str(path), "--episodes", "2", "--out", str(out), "--quiet"]) == 0
    frame = load_records([out])
    assert sorted(frame["agent"].unique()) == ["dagger", "sac-cirl"]
    options = {agent: json.loads(g["agent_options"].iloc[0]) for agent, g in frame.groupby("agent")}
    # the settings that differ from each agent's own standard: the tiny sizes only, no switch
    assert set(options["sac-cirl"]) == {"learning_starts", "net_arch", "batch_size", "buffer_size"}
    assert set(options["dagger"]) == set(options["sac-cirl"]) | {"distill_steps", "distill_net_arch"}


def test_a_checkpoint_of_one_agent_is_refused_as_the_others(both_trained, tmp_path, capsys):
    import shutil

    from sgbench.agents.dagger import DaggerAgent
    from sgbench.agents.sac_cirl import SacCirlAgent
    from sgbench.cli import main
    from sgbench.evaluate import EvalConfig
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.wrappers import SceneGraphObservation

    for agent, other in (("sac-cirl", "dagger"), ("dagger", "sac-cirl")):
        out = tmp_path / f"as-{other}"
        assert main(["evaluate", "--task", "pole", "--agent", other, "--encoder", "scene", "--text-encoder", "hashing",
                     "--checkpoint", str(both_trained[agent]), "--episodes", "2", "--out", str(out), "--quiet"]) == 2
        err = capsys.readouterr().err
        assert f"trained by agent {agent!r}, not {other!r}" in err and f"--agent {agent}" in err
        assert not out.exists()
    env = SceneGraphObservation(NavigationGymEnv("pole", text_encoder="hashing"))
    with pytest.raises(ValueError, match="trained by agent 'dagger'"):
        SacCirlAgent(env, checkpoint=str(both_trained["dagger"]), encoder="scene")
    with pytest.raises(ValueError, match="trained by agent 'sac-cirl'"):
        DaggerAgent(env, checkpoint=str(both_trained["sac-cirl"]), encoder="scene")
    env.close()
    # a sidecar from before the split says "sac-cirl" and predates graph_frame: dagger's code trained it
    legacy = tmp_path / "legacy" / "model.zip"
    legacy.parent.mkdir()
    shutil.copy(both_trained["dagger"], legacy)
    meta = json.loads(both_trained["dagger"].with_suffix(".json").read_text())
    meta["agent"] = "sac-cirl"
    del meta["hyper"]["graph_frame"]
    legacy.with_suffix(".json").write_text(json.dumps(meta))
    config = EvalConfig(task="pole", agent="dagger", encoder="scene", text_encoder="hashing", checkpoint=str(legacy))
    DaggerAgent.check_checkpoint(legacy, config)
    assert DaggerAgent.checkpoint_run(legacy)[2] == DaggerAgent.checkpoint_run(both_trained["dagger"])[2]
    with pytest.raises(ValueError, match="trained by agent 'dagger'"):
        SacCirlAgent.check_checkpoint(legacy, EvalConfig(**{**config.__dict__, "agent": "sac-cirl"}))


def test_the_shipped_checkpoints_are_daggers_only():
    from sgbench.train import shipped_seeds

    assert shipped_seeds("pole", agent="dagger") == [0, 1, 2]
    assert shipped_seeds("pole", agent="sac-cirl") == []  # none ships for the paper's method yet


@pytest.mark.parametrize("agent, task, extra", [("dagger", "two-wall", DAGGER_SMALL), ("sac-cirl", "pole", SMALL)])
def test_both_agents_train_on_protocol_2_layouts(tmp_path, agent, task, extra):
    from sgbench.cli import main
    from sgbench.train import read_sidecar

    out = tmp_path / "v2"
    assert main(["train", "--agent", agent, "--task", task, "--protocol", "2", "--text-encoder", "hashing",
                 "--budget", "120", "--out", str(out), "--quiet", *extra]) == 0
    path = out / f"{agent}-{task}-ground-truth-scene-state-v2-seed0" / "model.zip"
    meta = read_sidecar(path)
    assert meta["agent"] == agent and meta["protocol"] == "2" and meta["protocol_version"] == "2"
    assert main(["evaluate", "--task", task, "--agent", agent, "--protocol", "2", "--split", "val", "--encoder",
                 "scene", "--text-encoder", "hashing", "--checkpoint", str(path), "--episodes", "2", "--out",
                 str(tmp_path / "eval"), "--quiet"]) == 0
    # a v2 checkpoint is not one of the paper's scenes
    assert main(["evaluate", "--task", task, "--agent", agent, "--encoder", "scene", "--text-encoder", "hashing",
                 "--checkpoint", str(path), "--episodes", "2", "--out", str(tmp_path / "v1"), "--quiet"]) == 2


@pytest.mark.parametrize("encoder", ["target", "attention"])
def test_an_agent_acts_exactly_as_sb3_predict_does(encoder, tmp_path):
    """The agents' lean deterministic path gives SB3's ``predict`` actions bit for bit (the published
    records were played with ``predict``): a shipped v2 checkpoint (parameter-free ``target``, MiniLM
    commands) and a tiny trained ``attention`` one, on observations drawn from their spaces."""
    from types import SimpleNamespace

    from sgbench.action_maps import to_task
    from sgbench.agents.dagger import DaggerAgent
    from sgbench.train import TrainSettings, run_training

    if encoder == "target":
        path = str(Path(__file__).resolve().parents[1] / "baselines/checkpoints/dagger/two-wall-ground-truth-target-state-v2-seed1/model.zip")
    else:
        settings = TrainSettings(agent="dagger", task="pole", text_encoder="hashing", budget=120, out=str(tmp_path),
                                 encoder="attention", hyper=dict(TINY))
        path = run_training(settings, progress=False, log=lambda m: None)
    from sgbench.train import CirlSAC

    space = CirlSAC.load(path, device="cpu").observation_space
    agent = DaggerAgent(SimpleNamespace(observation_space=space), checkpoint=path, encoder=encoder)
    space.seed(0)
    for _ in range(20):
        obs = space.sample()
        obs["graph_mask"][:] = obs["graph_mask"] > 0.5
        u, _ = agent.model.predict(obs, deterministic=True)
        np.testing.assert_array_equal(agent.act(obs, {}), to_task(agent.action_map, u.reshape(2)))
