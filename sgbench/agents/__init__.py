"""Agents: anything that maps an observation to an action.

Registered in :data:`AGENTS` (entry-point group ``sgbench.agents``). An agent class is
built with the Gymnasium env it will drive and the run's seed (``Agent(env, seed=0,
**options)``) and has ``reset(obs, info)`` and ``act(obs, info) -> np.ndarray`` (shape
(2,), in [-1, 1]).

Class attributes the protocol reads (all optional):

- ``uses_graph`` (default False): the env is wrapped in
  :class:`sgbench.wrappers.SceneGraphObservation` and the agent is built with
  ``encoder=`` and ``encoder_options=``;
- ``trainable`` (default False): then also ``standard_budget(task) -> int`` (environment
  steps), ``train(config, seed, budget, out_dir) -> checkpoint path``,
  ``check_checkpoint(path, config)`` (raises a clear error for a checkpoint trained for
  another task, builder or encoder) and a ``checkpoint=`` constructor argument.
"""

from __future__ import annotations

from sgbench.registry import Registry

AGENTS: Registry = Registry("agent", group="sgbench.agents")


def register_agent(name: str, **kwargs):
    return AGENTS.register(name, **kwargs)


# The built-ins, listed without importing their modules (torch, SAPIEN): each is imported when first
# asked for, and its decorator registers the class (tests/test_registry.py checks the descriptions).
for _name, _target, _text in (
    ("dagger", "sgbench.agents.dagger:DaggerAgent",
     "DAgger from the planner: SAC whose every step is labelled by the control module, cloned, then distilled."),
    ("greedy", "sgbench.agents.greedy:GreedyAgent",
     "Scripted: turns to face the target, drives straight at it, stops 1.0 m short (no obstacle avoidance)."),
    ("oracle", "sgbench.agents.oracle:OracleAgent",
     "Privileged: plans on the true map (task spec, chair configuration, target position) and follows with Pure "
     "Pursuit."),
    ("prior-goal", "sgbench.agents.prior_goal:PriorGoalAgent",
     "graph-free reference (v2): the planner to the command's most likely goal over train layouts"),
    ("prior-search", "sgbench.agents.reference:PriorSearchAgent",
     "graph-free reference (v2): visits the command's likely goals learned from train layouts, a full turn at each"),
    ("random", "sgbench.agents.random_agent:RandomAgent",
     'Uniform random actions in [-1, 1]^2, reproducible per episode (seeded from ``info["episode_seed"]``).'),
    ("sac-cirl", "sgbench.agents.sac_cirl:SacCirlAgent",
     "SGN-CIRL, the paper's method: SB3 SAC with the (R, phi) curriculum and 30% control-module episodes."),
    ("spin", "sgbench.agents.reference:SpinAgent", "graph-free reference: turns on the spot at the full yaw rate"),
    ("sweep", "sgbench.agents.reference:SweepAgent",
     "graph-free reference: an expanding square spiral, a full turn after each leg"),
):
    AGENTS.register_lazy(_name, _target, _text)
