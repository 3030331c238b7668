"""sgbench: a benchmark suite for scene-graph-based robot navigation (SAPIEN / ManiSkill3).

``import sgbench`` registers the Gymnasium ids of the shipped tasks
(``gym.make("sgbench/Pole-Paper-v0")``, ``builder=...`` for the scene-graph observation) and
their ManiSkill ids (``gym.make("SGBench-Pole-Paper-v0")``); the simulator is imported only
when an environment is made.
"""

__version__ = "0.1.0"

from sgbench.sim.registration import register_gymnasium_envs as _register
from sgbench.sim.vector import add_forkserver_preload as _preload

_register()
_preload("sgbench")  # forkserver workers (SB3's SubprocVecEnv) know the ids too
