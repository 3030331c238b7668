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


from sgbench.agents import greedy, oracle, prior_goal, random_agent  # noqa: E402,F401  (registers the built-ins)

# the SAC-based agents train and load through sgbench.training, which uses this registry (the oracle is
# its expert): named here, imported at first use, so the registry imports nothing of training
AGENTS.register_lazy("sac-cirl", "sgbench.agents.sac_cirl:SacCirlAgent")
AGENTS.register_lazy("dagger", "sgbench.agents.dagger:DaggerAgent")
