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
  next point covers the most goals the earlier ones missed). The agent drives straight to
  each point in turn and turns a full turn there.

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


def _learn_search_points(spec, n_layouts: int, points: int) -> dict[str, list[tuple[float, float, float]]]:
    from sgbench.sim.layouts import LAYOUT_SPLITS, make_layout

    w, d = spec.room.size
    xs, ys = np.meshgrid(np.arange(SEARCH_GRID / 2, w, SEARCH_GRID), np.arange(SEARCH_GRID / 2, d, SEARCH_GRID),
                         indexing="ij")
    cells = np.stack([xs.ravel(), ys.ravel()], -1)
    reach = spec.episode.success_distance - REACH_MARGIN
    covers: dict[str, list[np.ndarray]] = {}  # command -> per (layout, target): the cells that cover it
    first = LAYOUT_SPLITS["train"][0]
    for k in range(n_layouts):
        layout = make_layout(spec, first + k)
        free = layout.floor_plan(0 if layout.chair_configs else None).is_free(cells, ROBOT_RADIUS + FREE_MARGIN)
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
    return out


def search_points(spec, n_layouts: int = SEARCH_LAYOUTS, points: int = 3) -> dict[str, list[tuple[float, float, float]]]:
    """Per command of a protocol-v2 task, up to ``points`` standing points learned from its first
    ``n_layouts`` train layouts (see the module docstring).

    :returns: command -> [(x, y, share), ...] in visiting order: map frame, metres; ``share`` is the
        fraction of that command's train goals the point newly covers.
    """
    if not spec.has_layouts:
        raise ValueError(f"task {spec.name!r} has one fixed scene (protocol v1): no train layouts to learn from")
    key = (spec.content_hash, int(n_layouts), int(points))
    if key not in _SEARCH_POINTS:
        _SEARCH_POINTS[key] = _learn_search_points(spec, int(n_layouts), int(points))
    return _SEARCH_POINTS[key]


@register_agent("prior-search", description="graph-free reference (v2): visits the command's likely goals learned "
                                            "from train layouts, a full turn at each")
class PriorSearchAgent(_ReferenceAgent):
    """Drives straight to each of the command's :func:`search_points` in turn (no map: it may drive
    into things) and turns a full turn at each; protocol-v2 tasks only.

    :param points: how many standing points to visit.
    :param speed: forward speed between points, m/s.
    :param n_layouts: train layouts the points are learned from.
    """

    def __init__(self, env, seed: int = 0, points: int = 3, speed: float = 0.6, n_layouts: int = SEARCH_LAYOUTS):
        super().__init__(env, seed=seed, speed=speed)
        if points < 1 or n_layouts < 1:
            raise ValueError(f"prior-search: points and n_layouts must be >= 1, got {points}, {n_layouts}")
        self.points, self.n_layouts = int(points), int(n_layouts)

    def plan(self, pose, info):
        task = self.env.unwrapped.spec_task
        found = search_points(task, self.n_layouts, self.points).get(info["command"], [])
        return [move for x, y, _ in found for move in (("goto", (x, y)), ("turn", FULL_TURN))]
