"""Registers every task with Gymnasium and with ManiSkill, cheaply: ``import sgbench`` does
it, and no id imports SAPIEN before an environment is made.

Each task has two suites, named for what they are, each at version ``v0``: ``Paper`` (protocol
1, the paper's fixed scenes) and ``Layouts`` (protocol 2, layouts that vary, with splits).
Neither is a newer version of the other.

- Gymnasium: ``gym.make("sgbench/Pole-Paper-v0")``, ``gym.make("sgbench/Pole-Layouts-v0")``
  etc. give :class:`sgbench.sim.gym_env.NavigationGymEnv`, numpy and seeded the Gymnasium
  way; ``builder=...`` (with ``builder_options``, ``max_nodes``) adds the scene graph
  (:func:`sgbench.sim.entry_points.navigation_env`).
- ManiSkill: ``gym.make("SGBench-Pole-Paper-v0")`` etc. gives the batched-torch ManiSkill3 task
  :class:`sgbench.sim.env.SceneGraphNavEnv`, for ManiSkill's own tools. The Gymnasium
  entry mirrors what ManiSkill's ``register_env`` writes (its ``MSTimeLimit`` wrapper, no
  env checker) with a string entry point, so registering imports nothing of ManiSkill;
  ManiSkill's own table (``REGISTERED_ENVS``) is filled when :mod:`sgbench.sim.env` is
  imported, i.e. when the first environment is made. (No ``vector_entry_point``: with
  the time-limit wrapper, Gymnasium refuses that mode for ManiSkill's own ids too, so
  ``gym.make_vec`` of a ManiSkill id takes ``sync`` or ``async``.)
- The earlier ids (``sgbench/Pole-v0`` and ``SGBench-Pole-v0`` for the paper's scenes,
  ``-v1`` for the layouts, which read as an outdated and a newer version of one task) still
  make the same environments; the first ``gym.make`` of each warns once with its new name
  (:class:`DeprecatedId`).
"""

from __future__ import annotations

import warnings

import gymnasium as gym
from gymnasium.envs.registration import WrapperSpec

from sgbench.sim.tasks import BUILTIN_TASKS, get_task_spec

SUITES = {1: "Paper", 2: "Layouts"}
"""The name of each protocol's suite in the ids."""

NAVIGATION_METADATA = {"render_modes": ["rgb_array"], "render_fps": 15}
"""What ``gym.make`` reads of the Gymnasium ids' entry point (:class:`sgbench.sim.gym_env.NavigationGymEnv`'s)."""

_WARNED: set[str] = set()


class DeprecatedId:
    """The entry point of an earlier id: makes what ``entry_point`` (``module:attr``) makes and, the
    first time in a process, warns (``FutureWarning``) that ``old`` is now ``new``. Picklable
    (vector-env workers)."""

    def __init__(self, old: str, new: str, entry_point: str, metadata: dict | None = None):
        self.old, self.new, self.entry_point = old, new, entry_point
        if metadata is not None:
            self.metadata = metadata  # what gym.make reads for render modes

    def __call__(self, **kwargs):
        import importlib

        if self.old not in _WARNED:
            _WARNED.add(self.old)
            warnings.warn(f"the id {self.old!r} is deprecated: use {self.new!r} (the same environment; the paper's "
                          f"scenes are the -Paper-v0 ids, protocol 2's layouts the -Layouts-v0 ids)",
                          FutureWarning, stacklevel=3)
        module, _, attr = self.entry_point.partition(":")
        return getattr(importlib.import_module(module), attr)(**kwargs)


def _camel(task: str) -> str:
    return "".join(part.capitalize() for part in task.split("-"))


def gymnasium_id(task: str, protocol: int = 1) -> str:
    """Gymnasium id of a task: ``two-wall`` -> ``sgbench/TwoWall-Paper-v0`` (protocol 2: ``-Layouts-v0``)."""
    return f"sgbench/{_camel(task)}-{SUITES[int(protocol)]}-v0"


def maniskill_id(task: str, protocol: int = 1) -> str:
    """ManiSkill id of a task: ``two-wall`` -> ``SGBench-TwoWall-Paper-v0`` (protocol 2: ``-Layouts-v0``)."""
    return f"SGBench-{_camel(task)}-{SUITES[int(protocol)]}-v0"


def deprecated_ids(task: str, protocol: int = 1) -> tuple[str, str]:
    """The earlier (Gymnasium, ManiSkill) ids of a task's suite: ``sgbench/Pole-v0``, ``SGBench-Pole-v0``
    (protocol 2: ``-v1``)."""
    version = int(protocol) - 1
    return f"sgbench/{_camel(task)}-v{version}", f"SGBench-{_camel(task)}-v{version}"


def every_maniskill_id() -> list[str]:
    """Every ManiSkill id of the shipped tasks, both suites (not the deprecated ones)."""
    return [maniskill_id(t, p) for p in SUITES for t in BUILTIN_TASKS]


def register_gymnasium_envs() -> None:
    """The ids of both suites: ``-Paper-v0`` the paper's fixed scenes, ``-Layouts-v0`` protocol 2's
    layouts (``split="train"`` by default; ``split="val"|"test"``, ``reset(options={"layout": k})``),
    and the deprecated aliases."""
    for name in BUILTIN_TASKS:
        for protocol in SUITES:
            _register(name, protocol)
    # the aliases' own warning names the new id; Gymnasium's "out of date ... upgrade to v1" of an old
    # -v0 alias would send a user of the paper's scenes to the layouts' alias
    warnings.filterwarnings("ignore", message=r".*The environment (sgbench/|SGBench-)[A-Za-z]+-v0 is out of date",
                            category=DeprecationWarning)


def _register(name: str, protocol: int) -> None:
    spec = get_task_spec(name, protocol)
    kwargs = dict(task=name) if protocol == 1 else dict(task=name, protocol=2)
    steps = spec.episode.max_steps
    old_gym, old_ms = deprecated_ids(name, protocol)
    navigation = "sgbench.sim.entry_points:navigation_env"
    for env_id, entry_point in ((gymnasium_id(name, protocol), navigation),
                                (old_gym, DeprecatedId(old_gym, gymnasium_id(name, protocol), navigation,
                                                       NAVIGATION_METADATA))):
        if env_id not in gym.registry:
            gym.register(env_id, entry_point=entry_point, kwargs=kwargs, max_episode_steps=steps)
    maniskill = "sgbench.sim.entry_points:maniskill_env"
    for uid, entry_point in ((maniskill_id(name, protocol), maniskill),
                             (old_ms, DeprecatedId(old_ms, maniskill_id(name, protocol), maniskill))):
        if uid not in gym.registry:
            gym.register(uid, entry_point=entry_point, max_episode_steps=steps, disable_env_checker=True,
                         kwargs=kwargs,
                         additional_wrappers=(WrapperSpec("MSTimeLimit", "mani_skill.utils.registration:TimeLimitWrapper",
                                                          dict(max_episode_steps=steps)),))


def register_maniskill_envs(env_cls) -> None:
    """Fill ManiSkill's table of tasks (the Gymnasium ids exist already), the deprecated ids too."""
    from mani_skill.utils.registration import REGISTERED_ENVS, register

    for name in BUILTIN_TASKS:
        for protocol in SUITES:
            for uid in (maniskill_id(name, protocol), deprecated_ids(name, protocol)[1]):
                if uid not in REGISTERED_ENVS:
                    register(uid, env_cls, max_episode_steps=get_task_spec(name, protocol).episode.max_steps,
                             default_kwargs=dict(task=name) if protocol == 1 else dict(task=name, protocol=2))
