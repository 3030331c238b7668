"""What the registered ids make (``gym.make`` loads these by name, so ``import sgbench``
registers every id without importing SAPIEN).

- :func:`navigation_env`: the Gymnasium ids (``sgbench/Pole-Paper-v0`` ...), with the scene
  graph as an option: ``gym.make(id, builder="noisy", builder_options={...}, max_nodes=32)``
  gives the observation of :class:`sgbench.wrappers.SceneGraphObservation`, and since the
  option is part of the id's kwargs, ``gym.make(env.spec)``, ``gym.make_vec`` and
  stable-baselines3's ``make_vec_env(id, env_kwargs=...)`` ask for it by keyword.
- :func:`maniskill_env`: the ManiSkill ids (``SGBench-Pole-Paper-v0`` ...), the batched-torch
  :class:`sgbench.sim.env.SceneGraphNavEnv`, registered as ManiSkill's ``register_env``
  registers its own tasks (ManiSkill's time-limit wrapper, no env checker).
- The earlier ids (``sgbench/Pole-v0``, ``SGBench-Pole-v1`` ...) make what their new ids make,
  through :class:`sgbench.sim.registration.DeprecatedId`.
"""

from __future__ import annotations

from sgbench.sim.registration import NAVIGATION_METADATA


def navigation_env(builder: str | None = None, builder_options: dict | None = None, max_nodes: int | None = None,
                   **kwargs):
    """A :class:`sgbench.sim.gym_env.NavigationGymEnv` of ``kwargs``; with ``builder``, wrapped
    in :class:`sgbench.wrappers.SceneGraphObservation` (``graph``, ``graph_mask`` keys)."""
    if builder is None and (builder_options is not None or max_nodes is not None):
        given = ", ".join(k for k, v in (("builder_options", builder_options), ("max_nodes", max_nodes)) if v is not None)
        raise ValueError(f"{given} given without builder=...: the graph observation needs a builder "
                         f"(sgbench list builders), e.g. builder='ground-truth'")
    from sgbench.sim.gym_env import NavigationGymEnv

    env = NavigationGymEnv(**kwargs)
    if builder is None:
        return env
    from sgbench.wrappers import SceneGraphObservation

    try:
        wrapped = SceneGraphObservation(env, builder=builder, builder_options=builder_options,
                                        max_nodes=32 if max_nodes is None else max_nodes)
    except BaseException:
        env.close()
        raise
    wrapped._in_spec_kwargs = True
    return wrapped


navigation_env.metadata = NAVIGATION_METADATA  # what gym.make reads for render modes (NavigationGymEnv.metadata)


def maniskill_env(**kwargs):
    """A :class:`sgbench.sim.env.SceneGraphNavEnv` of ``kwargs`` (importing it also fills
    ManiSkill's own table of tasks, ``mani_skill.utils.registration.REGISTERED_ENVS``)."""
    from sgbench.sim.env import SceneGraphNavEnv

    return SceneGraphNavEnv(**kwargs)

