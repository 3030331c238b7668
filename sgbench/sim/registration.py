"""Registers every task with Gymnasium and with ManiSkill, cheaply: ``import sgbench`` does
it, and no id imports SAPIEN before an environment is made.

- Gymnasium: ``gym.make("sgbench/Pole-v0")`` etc. (the spec's ``env_id``) gives
  :class:`sgbench.sim.gym_env.NavigationGymEnv`, numpy and seeded the Gymnasium way;
  ``builder=...`` (with ``builder_options``, ``max_nodes``) adds the scene graph
  (:func:`sgbench.sim.entry_points.navigation_env`).
- ManiSkill: ``gym.make("SGBench-Pole-v0")`` etc. gives the batched-torch ManiSkill3 task
  :class:`sgbench.sim.env.SceneGraphNavEnv`, for ManiSkill's own tools. The Gymnasium
  entry mirrors what ManiSkill's ``register_env`` writes (its ``MSTimeLimit`` wrapper, no
  env checker) with a string entry point, so registering imports nothing of ManiSkill;
  ManiSkill's own table (``REGISTERED_ENVS``) is filled when :mod:`sgbench.sim.env` is
  imported, i.e. when the first environment is made. (No ``vector_entry_point``: with
  the time-limit wrapper, Gymnasium refuses that mode for ManiSkill's own ids too, so
  ``gym.make_vec`` of a ManiSkill id takes ``sync`` or ``async``.)
"""

from __future__ import annotations

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec

from sgbench.sim.tasks import BUILTIN_TASKS, get_task_spec


def maniskill_id(task: str, protocol: int = 1) -> str:
    """ManiSkill id of a task: ``two-wall`` -> ``SGBench-TwoWall-v0`` (protocol 2's layouts: ``-v1``)."""
    return "SGBench-" + "".join(part.capitalize() for part in task.split("-")) + f"-v{int(protocol) - 1}"


def register_gymnasium_envs() -> None:
    """The ids of both suites: ``-v0`` the paper's fixed scenes, ``-v1`` protocol 2's layouts
    (``split="train"`` by default; ``split="val"|"test"``, ``reset(options={"layout": k})``)."""
    for name in BUILTIN_TASKS:
        for protocol in (1, 2):
            _register(name, protocol)


def _register(name: str, protocol: int) -> None:
    spec = get_task_spec(name, protocol)
    kwargs = dict(task=name) if protocol == 1 else dict(task=name, protocol=2)
    if spec.env_id not in gym.registry:
        gym.register(spec.env_id, entry_point="sgbench.sim.entry_points:navigation_env",
                     kwargs=kwargs, max_episode_steps=spec.episode.max_steps)
    uid = maniskill_id(name, protocol)
    if uid not in gym.registry:
        steps = spec.episode.max_steps
        gym.register(uid, entry_point="sgbench.sim.entry_points:maniskill_env", max_episode_steps=steps,
                     disable_env_checker=True, kwargs=kwargs,
                     additional_wrappers=(WrapperSpec("MSTimeLimit", "mani_skill.utils.registration:TimeLimitWrapper",
                                                      dict(max_episode_steps=steps)),))


def register_maniskill_envs(env_cls) -> None:
    """Fill ManiSkill's table of tasks (the Gymnasium ids exist already)."""
    from mani_skill.utils.registration import REGISTERED_ENVS, register

    for name in BUILTIN_TASKS:
        for protocol in (1, 2):
            uid = maniskill_id(name, protocol)
            if uid not in REGISTERED_ENVS:
                register(uid, env_cls, max_episode_steps=get_task_spec(name, protocol).episode.max_steps,
                         default_kwargs=dict(task=name) if protocol == 1 else dict(task=name, protocol=2))
