"""Agents: anything that maps an observation to an action.

Registered in :data:`AGENTS` (entry-point group ``sgbench.agents``). An agent class is
built with the Gymnasium env it will drive (``Agent(env, **options)``) and has
``reset(obs, info)`` and ``act(obs, info) -> np.ndarray`` (shape (2,), in [-1, 1]).
"""

from __future__ import annotations

from sgbench.registry import Registry

AGENTS: Registry = Registry("agent", group="sgbench.agents")


def register_agent(name: str, **kwargs):
    return AGENTS.register(name, **kwargs)


from sgbench.agents import greedy  # noqa: E402,F401  (registers the built-ins)
