"""Graph-free reference agents: what an agent that sees no graph and no map can score.

Each sees only what the graph-free observation holds: its base velocity, its pose (map
frame: x, y in metres, yaw in radians) and the command; none reads the scene graph, the
floor plan or the target. Together with the learned ``none`` rows of the trainable agents
and ``prior-goal`` (which also knows the floor plan), they make the **floor** of protocol
v2: the best of them is the score a graph encoder must beat (``sgbench validity``).

An episode ends on success by itself (within the success distance, facing the target), so
an agent that never knows where the goal is can still win by sweeping: these agents search.

- ``spin``: turns on the spot at the full yaw rate. It wins exactly the starts that lie
  inside the success distance already, so it scores 0% on the scored episodes
  (:func:`sgbench.protocol.is_scored`);
- ``sweep``: an expanding square spiral from the start pose: drive a leg, turn a full turn
  on the spot, turn 90 degrees, the next leg (legs ``leg``, ``leg``, ``2 leg``, ``2 leg``, ...);
- ``prior-search``: the command's likely goals learned from train layouts. For every
  command, :func:`search_points` picks, over the first ``n_layouts`` train layouts, the
  standing points (a 0.1 m grid) that are free of the layout's furniture and within the
  success distance (less 0.15 m) of the most train goals of that command, greedily (each
  next point covers the most goals the earlier ones missed). The agent drives to each point
  in turn, around where things usually stand in train layouts (:func:`occupancy_prior`,
  :func:`prior_path`; ``avoid=False``: straight), and turns a full turn there.

Their few settings (``leg``; ``points`` and ``speed``) were chosen on val episodes only.
"""

from __future__ import annotations

import math

import numpy as np

from sgbench.agents import register_agent
from sgbench.sim.episode import wrap_angle
from sgbench.sim.robot import MAX_YAW_RATE, ROBOT_RADIUS, velocity_to_action

FULL_TURN = 2 * math.pi
SEARCH_LAYOUTS = 200
"""Train layouts :func:`search_points` learns from."""
SEARCH_GRID = 0.1
"""Cell side (m) of the candidate standing points."""
REACH_MARGIN = 0.15
"""A standing point covers a goal within ``success_distance - REACH_MARGIN`` metres of it."""
FREE_MARGIN = 0.05
"""A standing point is free when the robot's footprint plus this (m) touches nothing."""
MAX_POINTS = 6
"""The most standing points :func:`search_points` learns per command."""


class _Manoeuvres:
    """A queue of primitive moves driven from the pose alone.

    ``("turn", angle)``: turn on the spot by ``angle`` radians (sign: direction) at the full
    yaw rate; ``("goto", (x, y))``: turn to face the point, then drive to it at ``speed`` m/s
    with a proportional heading correction. Once the queue is empty the agent turns on the spot.
    """

    def __init__(self, speed: float, turn_gain: float = 2.0, reached: float = 0.05):
        self.speed, self.turn_gain, self.reached = float(speed), float(turn_gain), float(reached)
        self.queue: list[tuple[str, object]] = []
        self._turned = 0.0
        self._last_yaw: float | None = None

    def command(self, pose) -> tuple[float, float]:
        """(forward m/s, yaw rate rad/s) for the current pose ``(x, y, yaw)``."""
        x, y, yaw = (float(v) for v in pose)
        step = 0.0 if self._last_yaw is None else float(wrap_angle(yaw - self._last_yaw))
        self._last_yaw = yaw
        while self.queue:
            kind, arg = self.queue[0]
            if kind == "turn":
                self._turned += step
                step = 0.0
                if abs(self._turned) >= abs(arg):
                    self.queue.pop(0)
                    self._turned = 0.0
                    continue
                return 0.0, math.copysign(MAX_YAW_RATE, arg)
            tx, ty = arg
            distance = math.hypot(tx - x, ty - y)
            if distance <= self.reached:
                self.queue.pop(0)
                continue
            error = float(wrap_angle(math.atan2(ty - y, tx - x) - yaw))
            if abs(error) > 0.15:  # face the point first
                return 0.0, math.copysign(min(MAX_YAW_RATE, self.turn_gain * abs(error)), error)
            return min(self.speed, 2.0 * distance), self.turn_gain * error
        return 0.0, MAX_YAW_RATE


class _ReferenceAgent:
    """Shared ``reset``/``act`` of the reference agents: :meth:`plan` fills the queue."""

    uses_graph = False

    def __init__(self, env, seed: int = 0, speed: float = 0.6):
        self.env = env
        self.speed = float(speed)
        self.moves = _Manoeuvres(self.speed)

    def plan(self, pose: np.ndarray, info) -> list[tuple[str, object]]:
        return []

    def reset(self, obs, info) -> None:
        self.moves = _Manoeuvres(self.speed)
        self.moves.queue = self.plan(np.asarray(obs["pose"], dtype=np.float64), info)

    def act(self, obs, info) -> np.ndarray:
        return velocity_to_action(*self.moves.command(obs["pose"]))


@register_agent("spin", description="graph-free reference: turns on the spot at the full yaw rate")
class SpinAgent(_ReferenceAgent):
    """Turns on the spot at the full yaw rate (0.4 pi rad/s), forever."""


@register_agent("sweep", description="graph-free reference: an expanding square spiral, a full turn after each leg")
class SweepAgent(_ReferenceAgent):
    """An expanding square spiral from the start pose (no map: it may drive into things).

    :param leg: the first leg's length (m); legs are ``leg, leg, 2 leg, 2 leg, 3 leg, ...``.
    :param legs: how many legs before it only turns on the spot.
    :param speed: forward speed on a leg, m/s.
    """

    def __init__(self, env, seed: int = 0, leg: float = 1.0, legs: int = 8, speed: float = 0.6):
        super().__init__(env, seed=seed, speed=speed)
        if leg <= 0 or legs < 1:
            raise ValueError(f"sweep: leg must be > 0 m and legs >= 1, got leg={leg}, legs={legs}")
        self.leg, self.legs = float(leg), int(legs)

    def plan(self, pose, info):
        x, y, heading = pose
        moves: list[tuple[str, object]] = []
        for i in range(self.legs):
            length = self.leg * (i // 2 + 1)
            x, y = x + length * math.cos(heading), y + length * math.sin(heading)
            moves += [("goto", (x, y)), ("turn", FULL_TURN)]
            heading += math.pi / 2
        return moves


_SEARCH_POINTS: dict[tuple, dict] = {}


def _grid(spec) -> tuple[np.ndarray, tuple[int, int]]:
    """Cell centres (N, 2) of the room's 0.1 m grid (x major) and the grid's shape."""
    w, d = spec.room.size
    xs, ys = np.meshgrid(np.arange(SEARCH_GRID / 2, w, SEARCH_GRID), np.arange(SEARCH_GRID / 2, d, SEARCH_GRID),
                         indexing="ij")
    return np.stack([xs.ravel(), ys.ravel()], -1), xs.shape


def _learn(spec, n_layouts: int, points: int) -> tuple[dict[str, list[tuple[float, float, float]]], np.ndarray]:
    """(:func:`search_points`' points, the occupancy prior per cell: the share of train layouts in which
    the robot's footprint there touches something)."""
    from sgbench.sim.layouts import LAYOUT_SPLITS, make_layout

    cells, _ = _grid(spec)
    reach = spec.episode.success_distance - REACH_MARGIN
    covers: dict[str, list[np.ndarray]] = {}  # command -> per (layout, target): the cells that cover it
    occupied = np.zeros(len(cells))
    first = LAYOUT_SPLITS["train"][0]
    for k in range(n_layouts):
        layout = make_layout(spec, first + k)
        free = layout.floor_plan(0 if layout.chair_configs else None).is_free(cells, ROBOT_RADIUS + FREE_MARGIN)
        occupied += ~free
        for target in layout.targets:
            near = np.linalg.norm(cells - np.asarray(target.position[:2]), axis=-1) <= reach
            covers.setdefault(target.command, []).append(free & near)
    out = {}
    for command, hits in sorted(covers.items()):
        hits = np.stack(hits)  # (goals, cells)
        left = np.ones(len(hits), dtype=bool)
        chosen = []
        for _ in range(points):
            counts = hits[left].sum(axis=0)
            best = int(np.argmax(counts))  # ties: the first cell (x, then y ascending)
            if counts[best] == 0:
                break
            chosen.append((float(cells[best, 0]), float(cells[best, 1]), float(counts[best] / len(hits))))
            left &= ~hits[:, best]
        out[command] = chosen
    return out, occupied / n_layouts


def search_points(spec, n_layouts: int = SEARCH_LAYOUTS, points: int = 2) -> dict[str, list[tuple[float, float, float]]]:
    """Per command of a protocol-v2 task, up to ``points`` standing points learned from its first
    ``n_layouts`` train layouts (see the module docstring).

    :returns: command -> [(x, y, share), ...] in visiting order: map frame, metres; ``share`` is the
        fraction of that command's train goals the point newly covers.
    """
    if not spec.has_layouts:
        raise ValueError(f"task {spec.name!r} has one fixed scene (protocol v1): no train layouts to learn from")
    if points > MAX_POINTS:
        raise ValueError(f"prior-search: at most {MAX_POINTS} points, got {points}")
    return {command: found[:points] for command, found in _learned(spec, n_layouts)[0].items()}


def occupancy_prior(spec, n_layouts: int = SEARCH_LAYOUTS) -> np.ndarray:
    """Per cell of the room's 0.1 m grid (x major), the share of its first ``n_layouts`` train layouts in
    which the robot's footprint there touches furniture, an obstacle, a chair or a wall: what a
    graph-free agent can know of where things usually stand."""
    return _learned(spec, n_layouts)[1]


def _learned(spec, n_layouts: int):
    if not spec.has_layouts:
        raise ValueError(f"task {spec.name!r} has one fixed scene (protocol v1): no train layouts to learn from")
    key = (spec.content_hash, int(n_layouts))
    if key not in _SEARCH_POINTS:
        _SEARCH_POINTS[key] = _learn(spec, int(n_layouts), MAX_POINTS)
    return _SEARCH_POINTS[key]


def prior_path(spec, occupancy: np.ndarray, start, goal, blocked: float = 0.5) -> list[tuple[float, float]]:
    """Waypoints (map frame, m) from ``start`` to ``goal`` on the room's 0.1 m grid, avoiding where things
    usually stand: Dijkstra over 8-connected cells, each step costing its length times
    ``1 + 10 p / (1 - p)`` for the occupancy prior ``p`` of the cell entered, cells with ``p > blocked``
    left out (but for the start's and the goal's); the straight segment where no path exists."""
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import dijkstra

    cells, (nx, ny) = _grid(spec)
    index = lambda xy: int(np.clip(round(xy[0] / SEARCH_GRID - 0.5), 0, nx - 1) * ny  # noqa: E731
                           + np.clip(round(xy[1] / SEARCH_GRID - 0.5), 0, ny - 1))
    a, b = index(start), index(goal)
    p = np.clip(occupancy, 0.0, 0.99)
    open_ = p <= blocked
    open_[[a, b]] = True
    ix, iy = np.divmod(np.arange(nx * ny), ny)
    rows, cols, weights = [], [], []
    for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
        ok = (ix + dx >= 0) & (ix + dx < nx) & (iy + dy >= 0) & (iy + dy < ny)
        u = np.flatnonzero(ok)
        v = (ix[u] + dx) * ny + iy[u] + dy
        keep = open_[u] & open_[v]
        u, v = u[keep], v[keep]
        length = SEARCH_GRID * np.hypot(dx, dy)
        rows += [u, v]
        cols += [v, u]
        weights += [length * (1 + 10 * p[v] / (1 - p[v])), length * (1 + 10 * p[u] / (1 - p[u]))]
    graph = coo_matrix((np.concatenate(weights), (np.concatenate(rows), np.concatenate(cols))),
                       shape=(nx * ny, nx * ny)).tocsr()
    _, previous = dijkstra(graph, indices=a, return_predecessors=True)
    if previous[b] < 0 and a != b:
        return [tuple(goal)]
    path, at = [], b
    while at != a and at >= 0:
        path.append(at)
        at = previous[at]
    waypoints = [tuple(cells[i]) for i in reversed(path)][2::3]  # every 0.3 m
    return waypoints + [tuple(goal)]


@register_agent("prior-search", description="graph-free reference (v2): visits the command's likely goals learned "
                                            "from train layouts, a full turn at each")
class PriorSearchAgent(_ReferenceAgent):
    """Drives to each of the command's :func:`search_points` in turn, around where things usually
    stand in train layouts (it has no map of this one: it may still drive into things), and turns
    a full turn at each; protocol-v2 tasks only.

    :param points: how many standing points to visit.
    :param speed: forward speed between points, m/s.
    :param n_layouts: train layouts the points and the occupancy prior are learned from.
    :param avoid: plan around the occupancy prior (else drive straight).
    """

    def __init__(self, env, seed: int = 0, points: int = 2, speed: float = 0.6, n_layouts: int = SEARCH_LAYOUTS,
                 avoid: bool = True):
        super().__init__(env, seed=seed, speed=speed)
        if not 1 <= points <= MAX_POINTS or n_layouts < 1:
            raise ValueError(f"prior-search: points must be 1 to {MAX_POINTS} and n_layouts >= 1, got {points}, "
                             f"{n_layouts}")
        self.points, self.n_layouts, self.avoid = int(points), int(n_layouts), bool(avoid)

    def plan(self, pose, info):
        task = self.env.unwrapped.spec_task
        found = search_points(task, self.n_layouts, self.points).get(info["command"], [])
        occupancy = occupancy_prior(task, self.n_layouts) if self.avoid else None
        moves, at = [], (float(pose[0]), float(pose[1]))
        for x, y, _ in found:
            legs = prior_path(task, occupancy, at, (x, y)) if self.avoid else [(x, y)]
            moves += [("goto", xy) for xy in legs] + [("turn", FULL_TURN)]
            at = (x, y)
        return moves
