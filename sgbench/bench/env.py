"""``sgbench bench env``: steps/s of the Gymnasium env per track against bare SAPIEN.

Both sides drive the same scene with the same action sequence. The bare side is the
env's own SAPIEN scene stepped with SAPIEN calls only: three joint velocity targets,
four ``Scene.step()`` per action, the base's qpos/qvel read back, and on the rgb track
``update_render`` + ``take_picture`` + ``get_picture("Color")``. The ratio env / bare is
what the env's Python layers cost.

The actions turn the robot in place (random yaw rate, zero forward speed), so no episode
ends inside a timed window; episodes are reset between windows, and resets are timed apart.
On protocol v2 (``protocol=2``, train layouts) every window's first reset draws a new layout,
which is generated then (:func:`sgbench.sim.layouts.make_layout`); the second reset, onto the
same layout (generated already, cached), is the bare reset beside it: the difference is what
generating a layout costs each training episode.
"""

from __future__ import annotations

import math
import statistics
import time
from dataclasses import asdict, dataclass

import numpy as np

from sgbench.sim.gym_env import NavigationGymEnv
from sgbench.sim.robot import action_to_velocity


@dataclass
class EnvBenchResult:
    task: str
    track: str
    camera_size: int
    env_steps_per_s: float
    bare_steps_per_s: float
    reset_ms: float
    """Median reset, ms: on v2 onto a new layout (generating it)."""
    reset_cached_ms: float
    """Median reset onto a layout generated already (on v1: the same as ``reset_ms``)."""
    protocol: int = 1

    @property
    def ratio(self) -> float:
        return self.env_steps_per_s / self.bare_steps_per_s

    def as_dict(self) -> dict:
        return dict(asdict(self), ratio=self.ratio)


def _actions(n: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    return np.stack([-np.ones(n), rng.uniform(-1, 1, n)], axis=1).astype(np.float32)


def _time_env(env: NavigationGymEnv, actions: np.ndarray) -> float:
    start = time.perf_counter()
    for a in actions:
        env.step(a)
    return time.perf_counter() - start


def _time_bare(env: NavigationGymEnv, actions: np.ndarray, render: bool) -> float:
    sim = env.sim
    scene = sim.scene.sub_scenes[0]
    art = sim.agent.robot._objs[0]
    joints = art.get_active_joints()
    camera = sim._sensors["camera"].camera._render_cameras[0] if render else None
    substeps = sim._sim_steps_per_control
    start = time.perf_counter()
    for a in actions:
        v, w = action_to_velocity(a)
        yaw = art.qpos[2]
        for joint, target in zip(joints, (v * math.cos(yaw), v * math.sin(yaw), w)):
            joint.set_drive_velocity_target(float(target))
        for _ in range(substeps):
            scene.step()
        art.qpos, art.qvel  # noqa: B018  (read the state back, as an observation would)
        if render:
            scene.update_render()
            camera.take_picture()
            camera.get_picture("Color")
    return time.perf_counter() - start


def bench_env(task: str = "pole", tracks=("state", "rgb"), camera_size: int = 64, steps: int = 2000,
              rounds: int = 3, seed: int = 0, progress=None, protocol: int = 1) -> list[EnvBenchResult]:
    """Median steps/s of env and bare SAPIEN over ``rounds`` interleaved windows per track."""
    results = []
    window = 500
    for k, track in enumerate(tracks):
        episodes = seed + 100_000 * k  # each track its own episodes (on v2: layouts not generated, cached, already)
        env = NavigationGymEnv(task=task, track=track, camera_size=camera_size, protocol=protocol, split="train")
        env.reset(seed=episodes)
        for a in _actions(50, seed):  # warm-up: shader compile, caches
            env.step(a)
        env_rates, bare_rates, reset_times, cached_times = [], [], [], []
        for r in range(rounds):
            actions = _actions(steps, seed + r)
            env_time = bare_time = 0.0
            for i in range(0, steps, window):
                t0 = time.perf_counter()
                env.reset(seed=episodes + r * 1000 + i)
                reset_times.append(time.perf_counter() - t0)
                env_time += _time_env(env, actions[i:i + window])
                t0 = time.perf_counter()
                env.reset(seed=episodes + r * 1000 + i)  # the same episode again: its layout is cached
                cached_times.append(time.perf_counter() - t0)
                bare_time += _time_bare(env, actions[i:i + window], render=track == "rgb")
            env_rates.append(steps / env_time)
            bare_rates.append(steps / bare_time)
            if progress:
                progress(f"{track}: round {r + 1}/{rounds}: env {env_rates[-1]:.0f} steps/s, bare {bare_rates[-1]:.0f} steps/s")
        env.close()
        results.append(EnvBenchResult(task, track, camera_size, statistics.median(env_rates),
                                      statistics.median(bare_rates), 1000 * statistics.median(reset_times),
                                      1000 * statistics.median(cached_times), protocol))
    return results
