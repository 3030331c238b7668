"""Standard RL tooling on the sgbench ids (issue 18): Gymnasium's make / make_vec (sync,
async), stable-baselines3's make_vec_env with SubprocVecEnv, the graph observation as an
option of the id, and ManiSkill3's tooling on the SGBench-* ids (gym.make of each id, its
obs modes, seeded resets, state restore, CPUGymWrapper, ManiSkillVectorEnv, RecordEpisode,
replay by actions and by env states), as these work for ManiSkill's own PickCube-v1."""

from __future__ import annotations

import json
import multiprocessing
import os
import subprocess
import sys
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import sgbench  # noqa: F401  (registers the ids)
from sgbench.sim.registration import SUITES, deprecated_ids, gymnasium_id, maniskill_id
from sgbench.sim.tasks import BUILTIN_TASKS

ROOT = Path(__file__).resolve().parents[1]
MS_IDS = [maniskill_id(t, p) for p in SUITES for t in BUILTIN_TASKS]
GYM_IDS = [gymnasium_id(t, p) for p in SUITES for t in BUILTIN_TASKS]
OLD_IDS = [i for p in SUITES for t in BUILTIN_TASKS for i in deprecated_ids(t, p)]
FAST = dict(text_encoder="hashing")


def _run(code: str, *args: str, env: dict | None = None, timeout: int = 300) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, *(["-c", code] if code else []), *args], capture_output=True, text=True,
                          cwd=ROOT, env={**os.environ, **(env or {})}, timeout=timeout)


def _equal_obs(a, b):
    if isinstance(a, dict):
        assert a.keys() == b.keys()
        for k in a:
            _equal_obs(a[k], b[k])
    else:
        a = a.cpu().numpy() if isinstance(a, torch.Tensor) else np.asarray(a)
        b = b.cpu().numpy() if isinstance(b, torch.Tensor) else np.asarray(b)
        np.testing.assert_array_equal(a, b)


@pytest.fixture(scope="module")
def render_context():
    """One camera env kept open: SAPIEN's render context (and its compiled shaders, about
    10 s on lavapipe) then outlives each test's own env instead of being rebuilt per test."""
    env = gym.make("SGBench-Pole-Paper-v0", obs_mode="sensor_data")
    yield env
    env.close()


# ---------------------------------------------------------------------- registration
def test_import_sgbench_registers_every_id_without_the_simulator():
    code = ("import sys, json, gymnasium as gym; import sgbench; "
            "print(json.dumps([[i for i in gym.registry if i.startswith(('sgbench/', 'SGBench-'))], "
            "sorted(m for m in ('sapien', 'mani_skill', 'torch') if m in sys.modules)]))")
    out = _run(code, env={"SGBENCH_NO_AUTOREGISTER": "1"})
    assert out.returncode == 0, out.stderr
    ids, heavy = json.loads(out.stdout.strip().splitlines()[-1])
    assert set(GYM_IDS + MS_IDS) <= set(ids)
    assert heavy == []


def test_the_ids_name_their_suites_and_make_no_deprecation_warning():
    """The paper's scenes and protocol 2's layouts are two suites at v0 each, not v0 and v1 of one task:
    making either warns of nothing (Gymnasium says "out of date" of a v0 where a v1 exists)."""
    import warnings

    assert "sgbench/TwoWall-Paper-v0" in GYM_IDS and "SGBench-TwoWall-Layouts-v0" in MS_IDS
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        for env_id in ("sgbench/Pole-Paper-v0", "sgbench/Pole-Layouts-v0"):
            gym.make(env_id, **FAST).close()
        gym.make("SGBench-Pole-Paper-v0").close()
    assert [str(w.message) for w in caught if issubclass(w.category, (DeprecationWarning, FutureWarning))] == []


def test_the_earlier_ids_still_work_and_warn_once_with_their_new_name():
    code = ("import gymnasium as gym, sgbench; "
            "[gym.make(i, text_encoder='hashing').close() for i in ('sgbench/Pole-v0', 'sgbench/Pole-v0', 'sgbench/Pole-v1')]; "
            "env = gym.make('SGBench-Pole-v1'); print(env.unwrapped.task_spec.has_layouts); env.close()")
    out = _run(code, env={"SGBENCH_NO_AUTOREGISTER": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-1] == "True"
    warned = [line for line in out.stderr.splitlines() if "Warning" in line]
    assert len(warned) == 3 and not any("out of date" in line for line in warned), warned
    assert "FutureWarning: the id 'sgbench/Pole-v0' is deprecated: use 'sgbench/Pole-Paper-v0'" in warned[0]
    assert "'sgbench/Pole-v1' is deprecated: use 'sgbench/Pole-Layouts-v0'" in warned[1]
    assert "'SGBench-Pole-v1' is deprecated: use 'SGBench-Pole-Layouts-v0'" in warned[2]
    assert set(OLD_IDS) <= set(gym.registry)


def test_gymnasiums_module_syntax_reaches_the_ids_from_fresh_interpreters_without_the_hook():
    """``gym.make("sgbench:<id>")`` imports sgbench first: a fresh interpreter, and stable-baselines3's
    spawned SubprocVecEnv workers, find the ids with the startup hook off."""
    code = ("import gymnasium as gym; gym.make('sgbench:SGBench-Pole-Paper-v0').close(); "
            "from stable_baselines3.common.env_util import make_vec_env; "
            "from stable_baselines3.common.vec_env import SubprocVecEnv; "
            "venv = make_vec_env('sgbench:sgbench/Pole-Layouts-v0', n_envs=2, vec_env_cls=SubprocVecEnv, "
            "vec_env_kwargs=dict(start_method='spawn'), env_kwargs=dict(text_encoder='hashing')); "
            "print(venv.reset()['pose'].shape); venv.close()")
    out = _run(code, env={"SGBENCH_NO_AUTOREGISTER": "1"})
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.split()[-2:] == ["(2,", "3)"]


def test_the_startup_hook_registers_the_ids_where_gymnasium_is_imported(tmp_path):
    """The .pth hook (sgbench.autoregister) in a site folder of its own: a process that never
    imports sgbench finds the ids once it imports gymnasium, and imports nothing before."""
    from sgbench import autoregister

    autoregister.install(str(tmp_path))
    assert autoregister.status(str(tmp_path)) == (str(tmp_path / autoregister.PTH_NAME), True, True)
    code = ("import site, sys; site.addsitedir(sys.argv[1]); before = 'sgbench' in sys.modules; "
            "import gymnasium as gym; print(before, 'SGBench-Pole-Paper-v0' in gym.registry, 'sgbench/Pole-Paper-v0' in gym.registry)")
    out = _run(code, str(tmp_path), env={"SGBENCH_NO_AUTOREGISTER": "0"})
    assert out.returncode == 0, out.stderr
    assert out.stdout.split() == ["False", "True", "True"]
    off = _run(code, str(tmp_path), env={"SGBENCH_NO_AUTOREGISTER": "1"})
    assert off.stdout.split() == ["False", "False", "False"], off.stderr
    assert autoregister.remove(str(tmp_path)) is not None and autoregister.remove(str(tmp_path)) is None


def test_the_setup_installed_the_startup_hook():
    from sgbench import autoregister

    path, exists, current = autoregister.status()
    assert exists and current, f"{path} missing or stale: run scripts/setup.sh (or python -m sgbench.tooling hook install)"


# ---------------------------------------------------------------------- Gymnasium ids
def test_graph_option_is_the_wrappers_observation_and_round_trips_through_spec():
    from sgbench.wrappers import SceneGraphObservation

    opts = dict(builder="noisy", builder_options={"miss_prob": 0.3}, max_nodes=16)
    env = gym.make("sgbench/TwoWall-Paper-v0", **opts, **FAST)
    assert env.spec.kwargs == {"task": "two-wall", **opts, **FAST} and env.spec.additional_wrappers == ()
    by_hand = SceneGraphObservation(gym.make("sgbench/TwoWall-Paper-v0", **FAST), **opts)
    remade = gym.make(env.spec)
    remade_by_hand = gym.make(by_hand.spec)  # the wrapper records its arguments too
    try:
        assert env.observation_space == by_hand.observation_space == remade.observation_space
        assert env.observation_space["graph"].shape == (16, 6 + 128)
        for e in (env, by_hand, remade, remade_by_hand):
            e.action_space.seed(0)
        obs = [e.reset(seed=7)[0] for e in (env, by_hand, remade, remade_by_hand)]
        for o in obs[1:]:
            _equal_obs(obs[0], o)
        assert obs[0]["graph_mask"].sum() > 0
        action = np.array([0.2, 0.1], np.float32)
        steps = [e.step(action) for e in (env, by_hand, remade)]
        for s in steps[1:]:
            _equal_obs(steps[0][0], s[0])
            assert s[1:4] == steps[0][1:4]
    finally:
        for e in (env, by_hand, remade, remade_by_hand):
            e.close()


def test_graph_option_passes_gymnasium_and_sb3_checks():
    from gymnasium.utils.env_checker import check_env
    from stable_baselines3.common.env_checker import check_env as sb3_check_env

    env = gym.make("sgbench/Pole-Paper-v0", builder="ground-truth", **FAST)
    try:
        check_env(env.unwrapped)
        check_env(env, skip_render_check=True)
        sb3_check_env(env, warn=True)
    finally:
        env.close()


def test_graph_option_bad_input_is_one_clear_error():
    with pytest.raises(ValueError, match="without builder="):
        gym.make("sgbench/Pole-Paper-v0", max_nodes=8, **FAST)
    with pytest.raises(ValueError, match="max_nodes must be a positive integer"):
        gym.make("sgbench/Pole-Paper-v0", builder="noisy", max_nodes=0, **FAST)
    with pytest.raises(Exception, match="no-such-builder"):
        gym.make("sgbench/Pole-Paper-v0", builder="no-such-builder", **FAST)


def test_make_vec_async_two_envs_out_of_the_box():
    """No vector_kwargs: the parent builds an env first (Gymnasium's dummy env and one of
    ours), and the workers still start (forkserver chosen by sgbench.sim.vector)."""
    parent = gym.make("sgbench/Pole-Paper-v0", **FAST)
    parent.reset(seed=0)
    envs = gym.make_vec("sgbench/Pole-Paper-v0", num_envs=2, vectorization_mode="async", builder="ground-truth", **FAST)
    try:
        assert multiprocessing.get_start_method() in ("forkserver", "spawn")
        obs, info = envs.reset(seed=[3, 4])
        assert obs["graph"].shape == (2, 32, 134) and obs["pose"].shape == (2, 3)
        assert info["episode_seed"][0] != info["episode_seed"][1]
        for _ in range(3):
            obs, reward, terminated, truncated, info = envs.step(np.array([[-1.0, 0.0]] * 2, np.float32))  # stand still
        assert reward.shape == (2,) and set(reward) <= {-0.2, -0.1} and not terminated.any()
        assert envs.spec.kwargs["builder"] == "ground-truth"
    finally:
        envs.close()
        parent.close()


def test_make_vec_sync_rgb_matches_single_envs(render_context):
    envs = gym.make_vec("sgbench/TwoWall-Paper-v0", num_envs=2, vectorization_mode="sync", track="rgb", **FAST)
    single = gym.make("sgbench/TwoWall-Paper-v0", track="rgb", **FAST)
    try:
        obs, _ = envs.reset(seed=[5, 6])
        one, _ = single.reset(seed=6)
        assert obs["rgb"].shape == (2, 64, 64, 3) and obs["rgb"].dtype == np.uint8
        _equal_obs({k: v[1] for k, v in obs.items()}, one)
        envs.step(np.zeros((2, 2), np.float32))
    finally:
        envs.close()
        single.close()


def test_make_vec_async_of_a_maniskill_id_through_cpu_gym_wrapper():
    """As for PickCube-v1: ManiSkill envs are batched torch, CPUGymWrapper makes them numpy."""
    from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

    envs = gym.make_vec("SGBench-TwoWall-Paper-v0", num_envs=2, vectorization_mode="async", wrappers=[CPUGymWrapper])
    try:
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (2, 11) and obs.dtype == np.float32
        obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert reward.shape == (2,) and terminated.dtype == bool
    finally:
        envs.close()


def test_sb3_make_vec_env_with_subproc_vec_env():
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import SubprocVecEnv

    venv = make_vec_env("sgbench/RandomChairs-Paper-v0", n_envs=2, seed=0, vec_env_cls=SubprocVecEnv,
                        env_kwargs=dict(builder="ground-truth", **FAST))
    try:
        obs = venv.reset()
        assert obs["graph"].shape[0] == 2 and obs["command"].shape == (2, 128)
        obs, reward, done, info = venv.step(np.zeros((2, 2), np.float32))
        assert reward.shape == (2,) and "success" in info[0]
    finally:
        venv.close()


def _build_env_in_forked_child(queue):
    try:
        from sgbench.sim.gym_env import NavigationGymEnv

        NavigationGymEnv("pole", text_encoder="hashing").close()
        queue.put("built")
    except Exception as exc:
        queue.put(f"{type(exc).__name__}: {exc}")


def test_a_forked_child_of_a_simulator_fails_clearly_instead_of_hanging():
    from sgbench.sim.vector import FORK_MESSAGE

    env = gym.make("sgbench/Pole-Paper-v0", **FAST)  # this process has a render context now
    try:
        ctx = multiprocessing.get_context("fork")
        queue = ctx.Queue()
        child = ctx.Process(target=_build_env_in_forked_child, args=(queue,))
        child.start()
        message = queue.get(timeout=120)
        child.join(60)
        assert message == f"ForkedRendererError: {FORK_MESSAGE}"
    finally:
        env.close()


FORKED_VECTOR_ENV = """
import gymnasium as gym
import sgbench

env = gym.make("sgbench:sgbench/Pole-Paper-v0", text_encoder="hashing")
env.reset(seed=0)  # this process renders now: a forked worker cannot build a simulator
try:
    if "{tool}" == "gymnasium":
        envs = gym.make_vec("sgbench/Pole-Paper-v0", num_envs=2, vectorization_mode="async",
                            vector_kwargs=dict(context="fork"), text_encoder="hashing")
    else:
        from stable_baselines3.common.env_util import make_vec_env
        from stable_baselines3.common.vec_env import SubprocVecEnv

        envs = make_vec_env("sgbench/Pole-Paper-v0", n_envs=2, vec_env_cls=SubprocVecEnv,
                            vec_env_kwargs=dict(start_method="fork"), env_kwargs=dict(text_encoder="hashing"))
    envs.reset()
    print("no error")
except Exception as exc:
    print("caller sees", type(exc).__name__, exc)
"""


@pytest.mark.parametrize("tool", ["gymnasium", "stable-baselines3"])
def test_the_caller_of_forked_vector_env_workers_sees_the_forked_renderer_error(tool):
    """Workers forked (as asked) from a process that renders fail at once, and the caller gets the one clear
    error, not the broken pipe (ConnectionResetError / EOFError) of a worker that died."""
    from sgbench.sim.vector import FORK_MESSAGE

    out = _run(FORKED_VECTOR_ENV.format(tool=tool), timeout=240)
    assert out.returncode == 0, out.stderr[-2000:]
    assert out.stdout.strip().splitlines()[-1] == f"caller sees ForkedRendererError {FORK_MESSAGE}"


# ---------------------------------------------------------------------- ManiSkill ids
@pytest.mark.parametrize("task", list(BUILTIN_TASKS))
def test_each_maniskill_id_makes_resets_and_steps(task):
    from mani_skill.utils.registration import REGISTERED_ENVS

    env_id = maniskill_id(task)
    env = gym.make(env_id)
    try:
        assert env_id in REGISTERED_ENVS and env.unwrapped.spec.id == env_id
        obs, info = env.reset(seed=0)
        assert isinstance(obs, torch.Tensor) and obs.shape == (1, 11)
        for _ in range(3):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
        assert reward.shape == (1,) and terminated.dtype == torch.bool and truncated.dtype == torch.bool
        assert {"success", "fail", "collision", "distance_error"} <= set(info)
        assert env.unwrapped.task_spec.name == task
    finally:
        env.close()


@pytest.mark.parametrize("obs_mode", ["none", "state", "state_dict", "sensor_data", "rgb", "rgbd",
                                      "depth+segmentation", "pointcloud"])
def test_maniskill_obs_modes_through_cpu_gym_wrapper(obs_mode, render_context):
    from mani_skill.utils.wrappers.gymnasium import CPUGymWrapper

    env = CPUGymWrapper(gym.make("SGBench-Pole-Paper-v0", obs_mode=obs_mode))
    try:
        obs, _ = env.reset(seed=1)
        for _ in range(2):
            obs, reward, terminated, truncated, info = env.step(env.action_space.sample())
            assert isinstance(reward, float) and isinstance(terminated, bool) and isinstance(truncated, bool)
        leaves = list(_leaves(obs))
        assert all(isinstance(x, np.ndarray) for x in leaves)
        if obs_mode == "state":
            assert obs.shape == (11,)
        if obs_mode in ("rgb", "rgbd"):
            assert obs["sensor_data"]["camera"]["rgb"].shape == (64, 64, 3)
        if obs_mode == "pointcloud":
            assert obs["pointcloud"]["xyzw"].shape[1] == 4
    finally:
        env.close()


def _leaves(x):
    if isinstance(x, dict):
        for v in x.values():
            yield from _leaves(v)
    else:
        yield x


def test_maniskill_seeded_reset():
    env = gym.make("SGBench-TwoWall-Paper-v0")
    try:
        obs, _ = env.reset(seed=2000)
        for _ in range(5):
            env.step(env.action_space.sample())
        _equal_obs(obs, env.reset(seed=2000)[0])
        env.reset()
        _equal_obs(obs, env.reset(seed=2000)[0])
    finally:
        env.close()


def _evaluation(env):
    info = env.unwrapped.evaluate()
    return {k: v.clone() for k, v in info.items()}


def test_set_state_dict_refreshes_observation_reward_and_success():
    """ManiSkill's test_states, plus what a reward and success read: restore a state of
    another episode (another target) after 50 more steps, and everything is as it was."""
    env = gym.make("SGBench-TwoWall-Paper-v0", obs_mode="state_dict")
    base = env.unwrapped
    try:
        env.reset(seed=1000, options=dict(target_index=1))
        for _ in range(5):
            env.step(torch.tensor([[0.0, 0.3]]))
        state, obs, info, command = base.get_state_dict(), base.get_obs(), _evaluation(env), base.command
        assert state["task"].shape == (1, 5)
        env.reset(seed=7, options=dict(target_index=4))
        for _ in range(50):
            env.step(env.action_space.sample())
        assert base.command != command
        base.set_state_dict(state)
        _equal_obs(obs, base.get_obs())
        _equal_obs(info, _evaluation(env))
        assert base.command == command and int(base.elapsed_steps[0]) == 5
        # and the next step continues the restored episode
        a = env.step(torch.tensor([[0.5, 0.0]]))
        base.set_state_dict(state)
        b = env.step(torch.tensor([[0.5, 0.0]]))
        _equal_obs(a[0], b[0])
        _equal_obs(a[1], b[1])
        # a flat state vector (set_state) restores the physics and reads the target from the bowl
        flat = base.get_state()
        env.step(env.action_space.sample())
        base.set_state(flat)
        _equal_obs(b[0], base.get_obs())
    finally:
        env.close()


@pytest.mark.parametrize("graph", [{}, dict(builder="noisy")], ids=["plain", "noisy-graph"])
def test_gymnasium_ids_get_and_set_their_state_as_the_maniskill_ids_do(graph):
    """A state taken mid-episode and restored after another episode (another target and episode seed):
    the next steps are those that followed it the first time, graph and reward included."""
    env = gym.make("sgbench/TwoWall-Paper-v0", **graph, **FAST)
    get_state, set_state = env.get_wrapper_attr("get_state_dict"), env.get_wrapper_attr("set_state_dict")
    try:
        env.reset(seed=11, options=dict(target_index=1))
        for _ in range(4):
            env.step(np.array([0.6, 0.2], np.float32))
        state = get_state()
        assert state["task"].shape == (1, 5) and "actors" in state and "episode_seed" in state
        first = [env.step(np.array([0.5, -0.3], np.float32)) for _ in range(6)]
        env.reset(seed=12, options=dict(target_index=4))
        for _ in range(3):
            env.step(np.array([1.0, 1.0], np.float32))
        set_state(state)
        again = [env.step(np.array([0.5, -0.3], np.float32)) for _ in range(6)]
        for a, b in zip(first, again):
            _equal_obs(a[0], b[0])
            assert a[1:4] == b[1:4] and a[4]["episode_seed"] == b[4]["episode_seed"]
            assert a[4]["target_index"] == b[4]["target_index"] == 1
    finally:
        env.close()


def test_set_state_dict_restores_a_protocol_v2_layout():
    from sgbench.sim.env import SceneGraphNavEnv

    env = SceneGraphNavEnv(task="two-wall", protocol=2, obs_mode="state_dict")
    try:
        env.reset(seed=0, options=dict(layout=3))
        state, obs, scene = env.get_state_dict(), env.get_obs(), env.scene_spec
        objects = env.ground_truth_objects()
        env.reset(seed=1, options=dict(layout=11))
        assert env.scene_spec != scene
        env.set_state_dict(state)
        assert env.episode.layout == 3 and env.scene_spec == scene and env.ground_truth_objects() == objects
        _equal_obs(obs, env.get_obs())
    finally:
        env.close()


def test_gymnasium_env_reads_the_restored_state():
    """The numpy env reads the same cached pose and velocity: 5 of 11 values were stale."""
    env = gym.make("sgbench/Pole-Paper-v0", **FAST)
    sim = env.unwrapped.sim
    try:
        env.reset(seed=3)
        for _ in range(4):
            obs, *_ = env.step(np.array([0.0, 0.5], np.float32))
        state = sim.get_state_dict()
        for _ in range(20):
            env.step(np.array([0.5, -0.5], np.float32))
        sim.set_state_dict(state)
        _equal_obs(obs, env.unwrapped._observation())
    finally:
        env.close()


def test_maniskill_vector_env_cpu_backend():
    from mani_skill.vector.wrappers.gymnasium import ManiSkillVectorEnv

    envs = ManiSkillVectorEnv(gym.make("SGBench-Pole-Paper-v0", num_envs=1), auto_reset=True, ignore_terminations=False)
    try:
        obs, _ = envs.reset(seed=0)
        assert obs.shape == (1, 11) and envs.num_envs == 1
        for _ in range(3):
            obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
        assert reward.shape == (1,)
    finally:
        envs.close()


def _record(out: Path):
    """A short successful episode on pole, recorded as ManiSkill records (mp4 + h5 + json)."""
    from mani_skill.utils.wrappers.record import RecordEpisode

    env = RecordEpisode(gym.make("SGBench-Pole-Paper-v0", obs_mode="state", render_mode="rgb_array"), output_dir=str(out),
                        save_video=True, save_trajectory=True, trajectory_name="traj", info_on_video=False)
    try:
        env.reset(seed=1, options=dict(start_distance=1.5, heading_error=0.0))
        for _ in range(40):  # 0.3 m/s straight at the target: about 20 steps to success
            _, _, terminated, _, info = env.step(torch.tensor([[-0.5, 0.0]]))
            if terminated.any():
                break
        assert bool(info["success"])
    finally:
        env.close()


@pytest.fixture(scope="module")
def recording(tmp_path_factory, render_context):
    out = tmp_path_factory.mktemp("record")
    _record(out)
    return out


def test_record_episode_writes_mp4_and_h5(recording):
    import h5py

    assert (recording / "0.mp4").stat().st_size > 0
    meta = json.loads((recording / "traj.json").read_text())
    assert meta["env_info"]["env_id"] == "SGBench-Pole-Paper-v0"
    with h5py.File(recording / "traj.h5") as f:
        traj = f["traj_0"]
        assert bool(traj["success"][-1]) and set(traj["env_states"]) >= {"actors", "articulations", "task"}


def _compare_replay(recording: Path, replayed: Path):
    import h5py

    with h5py.File(recording / "traj.h5") as a, h5py.File(replayed) as b:
        for key in ("obs", "actions", "success", "terminated"):
            np.testing.assert_allclose(np.asarray(a["traj_0"][key], float), np.asarray(b["traj_0"][key], float),
                                       atol=1e-5, err_msg=key)


def test_replay_by_actions(recording, tmp_path):
    from mani_skill.trajectory import replay_trajectory

    traj = tmp_path / "traj.h5"
    for name in ("traj.h5", "traj.json"):
        (tmp_path / name).write_bytes((recording / name).read_bytes())
    replay_trajectory.main(replay_trajectory.parse_args(["--traj-path", str(traj), "--save-traj", "-o", "state"]))
    _compare_replay(recording, tmp_path / "traj.state.base_forward_vel.physx_cpu.h5")


def test_replay_by_env_states_with_maniskills_own_command(recording, tmp_path):
    """The literal ``python -m mani_skill.trajectory.replay_trajectory``: a fresh process
    that never imports sgbench finds the id (the startup hook) and replays by env states."""
    from sgbench import autoregister

    if not autoregister.status()[2]:
        pytest.fail("the startup hook is not installed: run scripts/setup.sh (or python -m sgbench.tooling hook install)")
    for name in ("traj.h5", "traj.json"):
        (tmp_path / name).write_bytes((recording / name).read_bytes())
    out = _run("", "-m", "mani_skill.trajectory.replay_trajectory", "--traj-path", str(tmp_path / "traj.h5"),
               "--use-env-states", "--save-traj", "-o", "state")
    assert out.returncode == 0, out.stderr[-2000:]
    assert "1/1=100.00% demos saved" in out.stdout
    _compare_replay(recording, tmp_path / "traj.state.base_forward_vel.physx_cpu.h5")


# ---------------------------------------------------------------------- backends
def test_physx_cuda_is_one_clear_error(capsys):
    """Without a GPU (here) it says so; with one, that the tasks run on PhysX's CPU backend."""
    from sgbench.sim.backend import SimBackendError
    from sgbench.tooling import main

    why = "needs an NVIDIA GPU with CUDA, and none is available" if not torch.cuda.is_available() else "CPU backend only"
    with pytest.raises(SimBackendError, match=why):
        gym.make("SGBench-Pole-Paper-v0", sim_backend="physx_cuda")
    with pytest.raises(SimBackendError, match=why):
        gym.make("sgbench/Pole-Paper-v0", sim_options=dict(sim_backend="gpu"), **FAST)
    with pytest.raises(SimBackendError, match="one environment per process"):
        gym.make("SGBench-Pole-Paper-v0", num_envs=4)
    with pytest.raises(SimBackendError, match="unknown sim_backend 'tpu'"):
        gym.make("SGBench-Pole-Paper-v0", sim_backend="tpu")
    assert main(["check", "--sim-backend", "physx_cuda"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and why in err[0]
    assert main(["check", "--ids", "SGBench-Nope-v0"]) == 2
    err = capsys.readouterr().err
    assert "unknown id 'SGBench-Nope-v0'" in err and all(env_id in err for env_id in MS_IDS)


def test_tooling_check_makes_each_id(capsys):
    from sgbench.tooling import main

    assert main(["check", "--steps", "2"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert [line.split(":")[0] for line in lines] == MS_IDS and all("ok (physx_cpu" in line for line in lines)


# ---------------------------------------------------------------------- the README's examples
def _readme_block(marker: str) -> str:
    """The example after ``marker``, the same in README.md and the docs pages that have it (tests/doc_examples.py)."""
    from doc_examples import example_block

    return example_block(marker)


def test_readme_gym_graph_option_example_runs():
    scope: dict = {"__name__": "__main__"}
    exec(compile(_readme_block("<!-- example: gym-graph-option"), "README.md", "exec"), scope)
    assert scope["obs"]["graph"].shape == (2, 32, 134)
    assert scope["again"].spec.kwargs == scope["env"].spec.kwargs
    scope["env"].close()
    scope["again"].close()


def test_readme_maniskill_record_example_runs(tmp_path, monkeypatch, render_context):
    monkeypatch.chdir(tmp_path)
    scope: dict = {}
    exec(compile(_readme_block("<!-- example: maniskill-record"), "README.md", "exec"), scope)
    assert bool(scope["info"]["success"])
    assert {p.name for p in (tmp_path / "runs" / "record").iterdir()} >= {"0.mp4", "traj.h5", "traj.json"}
