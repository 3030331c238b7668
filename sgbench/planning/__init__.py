"""Privileged planning and control: the SGN-CIRL authors' control module.

- :mod:`sgbench.planning.grid`: an inflated, cost-weighted 8-connected grid with
  Dijkstra cost-to-go fields towards each target's goal region, path simplification and
  a per-scene cache (:func:`planner_for`).
- :mod:`sgbench.planning.pure_pursuit`: a Pure Pursuit path follower for the
  differential-drive base (turn in place, pursue, turn to face the target).

Both work in the map frame of :mod:`sgbench.sim.geometry`, in metres and radians.
"""

from sgbench.planning.grid import (
    DEFAULT_GOAL_MARGIN,
    DEFAULT_RING_COST,
    GoalRegion,
    GridPlanner,
    PlanningError,
    clear_planner_cache,
    goal_regions_for,
    planner_for,
    polyline_length,
    sample_polyline,
)
from sgbench.planning.pure_pursuit import PurePursuit

__all__ = [
    "DEFAULT_GOAL_MARGIN", "DEFAULT_RING_COST", "GoalRegion", "GridPlanner", "PlanningError", "PurePursuit",
    "clear_planner_cache", "goal_regions_for", "planner_for", "polyline_length", "sample_polyline",
]
