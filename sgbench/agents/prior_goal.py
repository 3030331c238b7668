"""The graph-free reference agent of protocol v2: everything but this layout.

It knows the task's distribution of layouts (the ``train`` split), the command, its own
pose and, generously, this scene's floor plan for driving around obstacles; what it does
not know is where this layout puts the goal. It drives the oracle's planner to the *most
likely goal* of the command over train layouts (:func:`goal_prior`). Its success rate is
the floor a graph encoder must beat: a task on which it comes close to the oracle's 100%
does not need the graph (``sgbench validity``).
"""

from __future__ import annotations

import warnings

import numpy as np

from sgbench.agents import register_agent
from sgbench.agents.oracle import OracleAgent
from sgbench.planning import planner_for

PRIOR_LAYOUTS = 200
"""Train layouts the goal prior is counted over."""
GRID = 0.1
"""Cell side (m) of the candidate goal points."""


_PRIORS: dict[tuple, dict] = {}


def _prior(spec, n_layouts: int) -> dict[str, tuple[float, float, float]]:
    from sgbench.sim.layouts import LAYOUT_SPLITS, make_layout

    first = LAYOUT_SPLITS["train"][0]
    goals: dict[str, list] = {}
    for k in range(n_layouts):
        layout = make_layout(spec, first + k)
        for target in layout.targets:
            goals.setdefault(target.command, []).append(target.position[:2])
    w, d = spec.room.size
    xs, ys = np.meshgrid(np.arange(GRID / 2, w, GRID), np.arange(GRID / 2, d, GRID), indexing="ij")
    cells = np.stack([xs.ravel(), ys.ravel()], -1)
    radius = spec.episode.success_distance
    out = {}
    for command, points in sorted(goals.items()):
        points = np.asarray(points)
        hits = (np.linalg.norm(cells[:, None, :] - points[None], axis=-1) <= radius).sum(axis=1)
        best = int(np.argmax(hits))  # ties: the first cell (x, then y ascending)
        out[command] = (float(cells[best, 0]), float(cells[best, 1]), float(hits[best] / len(points)))
    return out


def goal_prior(spec, n_layouts: int | None = None) -> dict[str, tuple[float, float, float]]:
    """Per command of a v2 task: the most likely goal over its first ``n_layouts`` train layouts
    (default :data:`PRIOR_LAYOUTS`).

    :returns: command -> (x, y, share): the point (map frame, m; a 0.1 m grid) within
        ``success_distance`` of the most train goals of that command, and that share.
    """
    if not spec.has_layouts:
        raise ValueError(f"task {spec.name!r} has one fixed scene (protocol v1): no layouts to count a prior over")
    n_layouts = PRIOR_LAYOUTS if n_layouts is None else n_layouts
    key = (spec.content_hash, int(n_layouts))
    if key not in _PRIORS:
        _PRIORS[key] = _prior(spec, int(n_layouts))
    return _PRIORS[key]


@register_agent("prior-goal", description="graph-free reference (v2): the planner to the command's most likely "
                                          "goal over train layouts")
class PriorGoalAgent(OracleAgent):
    """The oracle's planner and follower, aimed at :func:`goal_prior`'s point for the command
    instead of the true target (protocol-v2 tasks only)."""

    def _episode(self, info) -> None:
        scene = self.env.unwrapped.scene_spec
        task = self.env.unwrapped.spec_task
        x, y, _ = goal_prior(task)[info["command"]]
        guess = scene.targets[0].model_copy(update=dict(position=[x, y, scene.targets[0].position[2]]))
        spec = scene.model_copy(update=dict(targets=[guess], layout=None))
        spec.__dict__.pop("content_hash", None)  # model_copy copies the cached hash of the scene it came from
        with warnings.catch_warnings():  # a guess on a table: plan to the nearest free cell
            warnings.simplefilter("ignore", RuntimeWarning)
            planner = planner_for(spec, info.get("chair_config"), goal_margin=self.goal_margin, **self.planner_options)
        if planner is not self.planner:
            self._label_paths = {}
        self.planner = planner
        self._target_index = 0
        self._target_xy = np.array([x, y])
