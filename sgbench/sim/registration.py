"""Registers every task with Gymnasium and with ManiSkill.

- Gymnasium: ``gym.make("sgbench/Pole-v0")`` etc. (the spec's ``env_id``) gives
  :class:`sgbench.sim.gym_env.NavigationGymEnv`, numpy and seeded the Gymnasium way.
- ManiSkill: ``gym.make("SGBench-Pole-v0")`` etc. gives the batched-torch ManiSkill3 task
  :class:`sgbench.sim.env.SceneGraphNavEnv`, for ManiSkill's own tools.

Gymnasium ids are registered on ``import sgbench`` (cheap: the entry point is a string);
ManiSkill ids when :mod:`sgbench.sim.env` is imported.
"""

from __future__ import annotations

import gymnasium as gym

from sgbench.sim.tasks import BUILTIN_TASKS, get_task_spec


def maniskill_id(task: str) -> str:
    """ManiSkill id of a task: ``two-wall`` -> ``SGBench-TwoWall-v0``."""
    return "SGBench-" + "".join(part.capitalize() for part in task.split("-")) + "-v0"


def register_gymnasium_envs() -> None:
    for name in BUILTIN_TASKS:
        spec = get_task_spec(name)
        if spec.env_id not in gym.registry:
            gym.register(spec.env_id, entry_point="sgbench.sim.gym_env:NavigationGymEnv",
                         kwargs=dict(task=name), max_episode_steps=spec.episode.max_steps)


def register_maniskill_envs(env_cls) -> None:
    from mani_skill.utils.registration import REGISTERED_ENVS, register_env

    for name in BUILTIN_TASKS:
        uid = maniskill_id(name)
        if uid not in REGISTERED_ENVS:
            register_env(uid, max_episode_steps=get_task_spec(name).episode.max_steps, task=name)(env_cls)
