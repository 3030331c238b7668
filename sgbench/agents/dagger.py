"""``dagger``: the planner's imitation recipe on sac-cirl's code (baselines/dagger.toml)."""

from __future__ import annotations

from sgbench.agents import register_agent
from sgbench.agents.sac_cirl import SacAgent


@register_agent("dagger")
class DaggerAgent(SacAgent):
    """DAgger from the planner: SAC whose every step is labelled by the control module, cloned, then distilled.

    The imitation recipe that grew out of sac-cirl (``baselines/dagger.toml``): SAC over
    [velocity, pose, command, graph encoder output with centres in the robot's frame], 30%
    control-module episodes, the control module's labels of every policy step (DAgger-style)
    with a behaviour-cloning step after each SAC update, no curriculum, progress shaping, and
    a fresh whitened 256 x 256 actor distilled from every label after the budget. Not the
    paper's method (that is ``sac-cirl``); the shipped checkpoints of
    ``baselines/checkpoints/dagger/`` are its.
    """

    name = "dagger"
