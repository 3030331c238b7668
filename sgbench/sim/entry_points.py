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
- :class:`DeprecatedId`: the earlier ids (``sgbench/Pole-v0``, ``SGBench-Pole-v1`` ...), which
  make what their new ids make and warn once with the new name.
"""

from __future__ import annotations

import importlib
import warnings

NAVIGATION_METADATA = {"render_modes": ["rgb_array"], "render_fps": 15}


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


_WARNED: set[str] = set()


class DeprecatedId:
    """The entry point of an earlier id: makes what ``entry_point`` makes and, the first time in a
    process, warns (``FutureWarning``) that ``old`` is now ``new``. Picklable (vector-env workers)."""

    def __init__(self, old: str, new: str, entry_point: str, metadata: dict | None = None):
        self.old, self.new, self.entry_point = old, new, entry_point
        if metadata is not None:
            self.metadata = metadata  # what gym.make reads for render modes

    def __call__(self, **kwargs):
        if self.old not in _WARNED:
            _WARNED.add(self.old)
            warnings.warn(f"the id {self.old!r} is deprecated: use {self.new!r} (the same environment; the paper's "
                          f"scenes are the -Paper-v0 ids, protocol 2's layouts the -Layouts-v0 ids)",
                          FutureWarning, stacklevel=3)
        module, _, attr = self.entry_point.partition(":")
        return getattr(importlib.import_module(module), attr)(**kwargs)
