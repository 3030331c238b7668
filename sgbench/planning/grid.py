"""Grid planner after the SGN-CIRL authors' control module.

Everything is in the map frame of :mod:`sgbench.sim.geometry` (origin at the room's
south-west inner corner, x east, y north); lengths are metres.

- **Grid.** Square cells of ``resolution`` (0.1 m) tile the room; cell ``(i, j)`` is
  centred at ``((i + 0.5) * resolution, (j + 0.5) * resolution)``. A cell is *free*
  (admissible) when its centre's clearance to every wall and obstacle exceeds
  ``robot_radius + inflation`` (0.34 + 0.1 m): obstacles are inflated by the robot's
  radius plus a 0.1 m safety margin.
- **Graph.** Free cells are 8-connected; a diagonal move needs both cells it passes
  between free as well (no corner cutting). An edge weighs its Euclidean length times
  the mean cost factor of its two cells. Cells in the ``wall_rings`` (3) rings next to
  blocked cells cost extra (factor ``1 + ring_cost[k - 1]`` in ring ``k``), which keeps
  paths away from walls and obstacles where there is room.
- **Goal regions.** A target's goal is a disc: all free cells within ``radius`` of the
  target's (x, y) (by default ``success_distance - goal_margin`` = 1.1 - 0.1 = 1.0 m; see
  :func:`planner_for`). Planning to the region rather than to the target point itself
  (which lies on a table, inside blocked space) makes every path end where the episode
  can succeed, at the region's near boundary, and it is what the paper's "plan to the
  target position" amounts to for a robot that cannot reach the target itself. If a
  disc holds no free cell, the free cells nearest the target are its goal (with a
  warning).
- **Dijkstra.** One multi-source ``scipy.sparse.csgraph.dijkstra`` per target, from the
  goal region backwards (the graph is undirected), computed once when the planner is
  built: a cost-to-go field and a successor ("predecessor" in the tree rooted at the
  goal) for every cell, so that any start is answered by walking successors. A start
  joins the grid by a straight move to a free cell within ``max_snap`` (0.5 m) that
  reaches the goal, chosen by move length plus cost-to-go (usually the nearest one).
- **Simplification.** Zig-zags (the staircases an 8-connected grid path makes along
  any direction that is not a multiple of 45 degrees, which Dijkstra orders
  arbitrarily) are removed by greedy straight shortcuts that stay clear of the inflated
  obstacles and cost no more in the planner's metric (wall rings included) than the
  stretch they replace; then points collinear with their neighbours (straight or
  diagonal runs) are dropped. See :meth:`GridPlanner.simplify`.

:func:`planner_for` builds a planner once per (task spec content, chair configuration,
settings) and caches it.
"""

from __future__ import annotations

import math
import threading
import warnings
from dataclasses import dataclass
from typing import Iterable, Sequence

import numpy as np
from scipy import ndimage
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import dijkstra

from sgbench.sim.episode import START_MARGIN
from sgbench.sim.geometry import FloorPlan
from sgbench.sim.robot import ROBOT_RADIUS

DEFAULT_RING_COST = (1.0, 0.5, 0.25)
"""Extra cost factor of the 1st, 2nd and 3rd ring of cells next to blocked cells."""
DEFAULT_GOAL_MARGIN = 0.1
"""How far (metres) inside the success distance the goal region ends (see :func:`planner_for`)."""

_NO_PREDECESSOR = -9999  # scipy's marker


class PlanningError(RuntimeError):
    """No path: the start is not admissible or not connected to the goal region."""


@dataclass(frozen=True)
class GoalRegion:
    """A target's goal: the free cells within ``radius`` metres of ``center`` (x, y), map frame."""

    center: tuple[float, float]
    radius: float


def polyline_length(points: np.ndarray) -> float:
    """Length (metres) of the polyline through ``points`` (K, 2); 0 for K < 2."""
    points = np.asarray(points, dtype=np.float64)
    if len(points) < 2:
        return 0.0
    return float(np.linalg.norm(np.diff(points, axis=0), axis=1).sum())


def sample_polyline(points: np.ndarray, step: float = 0.05) -> np.ndarray:
    """Points (M, 2) along the polyline ``points`` (K, 2), at most ``step`` metres apart,
    both ends and every vertex included."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 2)
    if len(points) < 2:
        return points.copy()
    out = [points[:1]]
    for a, b in zip(points[:-1], points[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        t = np.arange(1, n + 1)[:, None] / n
        out.append(a + t * (b - a))
    return np.concatenate(out)


class GridPlanner:
    """Shortest paths on an inflated, cost-weighted 8-connected grid to per-target goal regions.

    :param plan: the floor plan (room size and obstacle footprints), map frame, metres.
    :param goal_regions: one goal per target index: :class:`GoalRegion` or
        ``((x, y), radius)`` pairs, metres.
    :param robot_radius: footprint radius, metres.
    :param resolution: cell side, metres.
    :param inflation: safety margin beyond ``robot_radius``, metres: a cell is free when
        its clearance exceeds ``robot_radius + inflation``.
    :param wall_rings: how many rings of free cells next to blocked cells cost extra.
    :param ring_cost: extra cost factor per ring, innermost first (length >= ``wall_rings``).
    :param max_snap: how far (metres) a start may be from the free cell it is snapped to.
    """

    def __init__(self, plan: FloorPlan, goal_regions: Iterable[GoalRegion | tuple], robot_radius: float = ROBOT_RADIUS,
                 resolution: float = 0.1, inflation: float = 0.1, wall_rings: int = 3,
                 ring_cost: Sequence[float] = DEFAULT_RING_COST, max_snap: float = 0.5):
        if resolution <= 0 or robot_radius < 0 or inflation < 0 or wall_rings < 0 or max_snap < 0:
            raise ValueError("need resolution > 0 and robot_radius, inflation, wall_rings, max_snap >= 0")
        ring_cost = tuple(float(c) for c in ring_cost)
        if len(ring_cost) < wall_rings or any(c < 0 for c in ring_cost):
            raise ValueError(f"ring_cost needs {wall_rings} non-negative factors, got {ring_cost}")
        self.plan = plan
        self.goal_regions = tuple(g if isinstance(g, GoalRegion) else GoalRegion(tuple(map(float, g[0][:2])), float(g[1]))
                                  for g in goal_regions)
        if not self.goal_regions:
            raise ValueError("need at least one goal region")
        self.robot_radius = float(robot_radius)
        self.resolution = float(resolution)
        self.inflation = float(inflation)
        self.wall_rings = int(wall_rings)
        self.ring_cost = ring_cost[:wall_rings]
        self.max_snap = float(max_snap)
        self.min_clearance = self.robot_radius + self.inflation
        """Clearance (metres) a free cell's centre exceeds."""

        w, d = plan.size
        self.shape = (int(math.ceil(w / resolution - 1e-9)), int(math.ceil(d / resolution - 1e-9)))
        nx, ny = self.shape
        xs, ys = (np.arange(nx) + 0.5) * resolution, (np.arange(ny) + 0.5) * resolution
        self.centers = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1)
        """(nx, ny, 2) cell centres, map frame, metres; index [i, j] is x-major."""
        self.clearance = plan.clearance(self.centers)
        """(nx, ny) clearance of each cell centre, metres."""
        self.free = self.clearance > self.min_clearance
        """(nx, ny) admissible cells."""
        self.ring = self._rings()
        """(nx, ny) ring index of each free cell (1 = next to a blocked cell), 0 beyond the rings or blocked."""
        factor = np.ones(self.shape)
        for k, c in enumerate(self.ring_cost, start=1):
            factor[self.ring == k] = 1.0 + c
        self.cost_factor = factor
        """(nx, ny) edge cost multiplier of each cell."""
        self._factor_grid = np.where(self.free, factor, 1.0 + (max(self.ring_cost) if self.ring_cost else 0.0))
        self._graph = self._build_graph()
        self._flat_centers = self.centers.reshape(-1, 2)
        self._free_flat = np.flatnonzero(self.free.ravel())
        self._dist, self._next, self.goal_cells = [], [], []
        for t, goal in enumerate(self.goal_regions):
            cells = self._goal_cells(t, goal)
            dist, pred, _ = dijkstra(self._graph, directed=False, indices=cells, min_only=True,
                                     return_predecessors=True)
            self.goal_cells.append(cells)
            self._dist.append(dist)
            self._next.append(pred)

    # ------------------------------------------------------------------ construction
    def _rings(self) -> np.ndarray:
        ring = np.zeros(self.shape, dtype=np.int16)
        reached = ~self.free
        structure = np.ones((3, 3), dtype=bool)
        for k in range(1, self.wall_rings + 1):
            grown = ndimage.binary_dilation(reached, structure=structure, border_value=1)
            ring[grown & ~reached] = k
            reached = grown
        return ring

    def _build_graph(self):
        nx, ny = self.shape
        index = np.arange(nx * ny).reshape(self.shape)
        free, factor = self.free, self.cost_factor
        rows, cols, weights = [], [], []
        for dx, dy in ((1, 0), (0, 1), (1, 1), (1, -1)):
            # source cells a = [i, j], neighbours b = [i + dx, j + dy]
            ia = slice(0, nx - dx)
            ib = slice(dx, nx)
            ja = slice(max(0, -dy), ny - max(0, dy))
            jb = slice(max(0, dy), ny - max(0, -dy))
            ok = free[ia, ja] & free[ib, jb]
            if dx and dy:  # no corner cutting: both cells the diagonal passes between are free too
                ok &= free[ib, ja] & free[ia, jb]
            length = self.resolution * math.hypot(dx, dy)
            w = length * 0.5 * (factor[ia, ja] + factor[ib, jb])
            rows.append(index[ia, ja][ok])
            cols.append(index[ib, jb][ok])
            weights.append(w[ok])
        rows, cols, weights = (np.concatenate(a) for a in (rows, cols, weights))
        return coo_matrix((weights, (rows, cols)), shape=(nx * ny, nx * ny)).tocsr()

    def _goal_cells(self, t: int, goal: GoalRegion) -> np.ndarray:
        free = self._free_flat
        if free.size == 0:
            raise PlanningError("the floor plan has no free cell: the room is too small or too full for the robot")
        d = np.linalg.norm(self._flat_centers[free] - np.asarray(goal.center), axis=1)
        inside = free[d <= goal.radius]
        if inside.size:
            return inside
        nearest = free[d <= d.min() + 1e-9]
        warnings.warn(f"goal region of target {t} (within {goal.radius:.2f} m of {goal.center}) holds no free cell; "
                      f"planning to the nearest free cell, {d.min():.2f} m away", RuntimeWarning, stacklevel=3)
        return nearest

    # ------------------------------------------------------------------ queries
    @property
    def num_targets(self) -> int:
        return len(self.goal_regions)

    def cost_to_go(self, target_index: int) -> np.ndarray:
        """(nx, ny) cost-weighted distance (metres times cost factors) from each cell to
        the target's goal region; ``inf`` where blocked or unreachable."""
        return self._dist[self._check_target(target_index)].reshape(self.shape)

    def distance_to_goal(self, xy, target_index: int) -> float:
        """Cost-to-go (metres times cost factors; plain metres with ``wall_rings=0``) from the
        point ``xy`` to the target's goal region: the least, over the 5 x 5 cells around ``xy``,
        of the cell's cost-to-go plus the straight distance to its centre. Continuous as the
        point moves (unlike a cell lookup) and defined next to obstacles, where the point's own
        cell may be blocked; ``inf`` if no cell around is reachable."""
        t = self._check_target(target_index)
        i, j = self.cell_of(xy)
        i0, i1 = max(i - 2, 0), min(i + 3, self.shape[0])
        j0, j1 = max(j - 2, 0), min(j + 3, self.shape[1])
        field = self._dist[t].reshape(self.shape)[i0:i1, j0:j1]
        centers = self.centers[i0:i1, j0:j1]
        return float(np.min(field + np.linalg.norm(centers - np.asarray(xy, dtype=np.float64)[:2], axis=-1)))

    def cell_of(self, xy) -> tuple[int, int]:
        """The (i, j) of the cell containing ``xy`` (clipped to the grid)."""
        i = int(np.clip(math.floor(xy[0] / self.resolution), 0, self.shape[0] - 1))
        j = int(np.clip(math.floor(xy[1] / self.resolution), 0, self.shape[1] - 1))
        return i, j

    def is_reachable(self, start_xy, target_index: int) -> bool:
        """Whether :meth:`path` would find a path from ``start_xy`` (metres, map frame)."""
        try:
            self._snap(np.asarray(start_xy, dtype=np.float64)[:2], self._check_target(target_index))
        except PlanningError:
            return False
        return True

    def cell_path(self, start_xy, target_index: int) -> np.ndarray:
        """The unsimplified path: ``start_xy`` then the centres of the grid cells from the
        snapped start cell to the goal region, (K, 2) metres, map frame.

        :raises PlanningError: the start is not admissible or cannot reach the goal.
        """
        t = self._check_target(target_index)
        start = np.asarray(start_xy, dtype=np.float64).reshape(-1)[:2]
        cell = self._snap(start, t)
        nxt = self._next[t]
        cells = [cell]
        while nxt[cells[-1]] != _NO_PREDECESSOR:
            cells.append(int(nxt[cells[-1]]))
        points = self._flat_centers[cells]
        if np.linalg.norm(points[0] - start) > 1e-9:
            points = np.vstack([start, points])
        return points

    def path(self, start_xy, target_index: int, simplify: bool = True) -> np.ndarray:
        """Waypoints (K, 2), map frame, metres, from ``start_xy`` to the goal region of
        ``target_index``: the start itself, then (after a straight move to a nearby free
        cell, see :meth:`_snap`) the planned cells, simplified
        unless ``simplify`` is false. The last point lies in the goal region.

        :raises PlanningError: the start is not admissible or cannot reach the goal.
        """
        points = self.cell_path(start_xy, target_index)
        return self.simplify(points) if simplify else points

    def shortest_length(self, start_xy, target_index: int) -> float:
        """Geometric length (metres) of :meth:`path` from ``start_xy`` to the goal region.

        This is SPL's shortest-path length: the length of the path the planner (and the
        oracle agent) would take, from the actual start to the first point within
        ``goal_regions[target_index].radius`` of the target. It is not the unconstrained
        geodesic: it keeps ``robot_radius + inflation`` off obstacles, prefers to keep out
        of the costed wall rings, and its vertices are cell centres; so it is an upper
        bound of the true shortest collision-free distance to the goal region, within a
        few percent of it in open space. Build time is paid once per scene (about 10 ms);
        a query takes a few milliseconds.

        :raises PlanningError: the start is not admissible or cannot reach the goal.
        """
        return polyline_length(self.path(start_xy, target_index))

    def finish_in_sight(self, path: np.ndarray, target_index: int, clearance: float | None = None) -> np.ndarray:
        """``path`` cut at its first waypoint that can drive straight at the target into the goal region.

        From each waypoint in order, the straight line towards the target's centre enters
        the goal disc at ``radius`` from the centre; the first waypoint whose segment to
        that entry point keeps ``clearance`` (default ``robot_radius`` + 0.05 m, the start
        poses' margin) off every obstacle ends the path, followed by the entry point. A
        robot that drives that last segment arrives facing the target, so the episode
        succeeds on arrival without a final turn in place; the grid's own goal cell is
        the nearest one, often beside the line of sight. The result is never longer
        than ``path``: at worst ``path`` itself (its last point is inside the region).

        :param path: (K, 2) waypoints from :meth:`path`, metres, map frame.
        :returns: (K', 2) waypoints, K' <= K + 1.
        """
        t = self._check_target(target_index)
        goal = self.goal_regions[t]
        center = np.asarray(goal.center, dtype=np.float64)
        need = self.robot_radius + START_MARGIN if clearance is None else float(clearance)
        pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        for i, p in enumerate(pts):
            d = float(np.linalg.norm(center - p))
            if d <= goal.radius:
                return pts[: i + 1]
            entry = center + (p - center) * (goal.radius / d)
            if self.segment_clearance(p, entry) >= need:
                return np.vstack([pts[: i + 1], entry])
        return pts

    # ------------------------------------------------------------------ simplification
    def segment_clearance(self, a, b, step: float | None = None) -> float:
        """The smallest clearance (metres) along the straight segment from ``a`` to ``b``."""
        pts = sample_polyline(np.array([a, b], dtype=np.float64), step or self.resolution / 4)
        return float(self.plan.clearance(pts).min())

    def path_cost(self, points: np.ndarray) -> float:
        """Cost (metres times cost factors) of the polyline ``points`` (K, 2) in the
        planner's metric, integrated every quarter cell; blocked cells count as the
        innermost ring."""
        return float(self._segment_costs(np.asarray(points, dtype=np.float64).reshape(-1, 2)).sum())

    def _segment_costs(self, pts: np.ndarray) -> np.ndarray:
        """Cost of each segment of the polyline ``pts`` (K, 2): (K - 1,)."""
        if len(pts) < 2:
            return np.zeros(0)
        step = self.resolution / 4
        seg = np.diff(pts, axis=0)
        lengths = np.linalg.norm(seg, axis=1)
        counts = np.maximum(1, np.ceil(lengths / step).astype(int))
        owner = np.repeat(np.arange(len(seg)), counts)
        k = np.arange(owner.size) - np.repeat(np.cumsum(counts) - counts, counts)
        t = (k + 0.5) / counts[owner]
        mids = pts[owner] + t[:, None] * seg[owner]
        ds = (lengths / counts)[owner]
        return np.bincount(owner, weights=self._factor_at(mids) * ds, minlength=len(seg))

    def _factor_at(self, xy: np.ndarray) -> np.ndarray:
        i = np.clip(np.floor(xy[:, 0] / self.resolution).astype(int), 0, self.shape[0] - 1)
        j = np.clip(np.floor(xy[:, 1] / self.resolution).astype(int), 0, self.shape[1] - 1)
        return self._factor_grid[i, j]

    def simplify(self, path: np.ndarray) -> np.ndarray:
        """Remove zig-zags, then points collinear with their neighbours; the ends stay.

        Zig-zag removal: the staircases of an 8-connected grid path (and any other detour)
        are replaced by straight shortcuts, greedily from the start: each kept point is
        joined to the farthest later point such that the straight segment (a) keeps a
        clearance of at least ``robot_radius + inflation`` (or the smaller clearance of
        its own ends: the start pose may lie closer to an obstacle than a free cell) and
        (b) costs no more, in the planner's metric with the wall-ring factors
        (:meth:`path_cost`), than the stretch of path it replaces; so shortcuts never
        cut into the rings next to obstacles unless that is cheaper anyway. Collinear
        removal then drops points on the straight line between their neighbours (straight
        and diagonal grid runs in particular) and repeated points.

        :param path: (K, 2) waypoints, metres, map frame.
        :returns: (K', 2) waypoints, K' <= K, a subset of ``path`` in order.
        """
        pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(pts) <= 2:
            return self.remove_collinear(pts)
        cum = np.concatenate([[0.0], np.cumsum(self._segment_costs(pts))])
        point_clearance = self.plan.clearance(pts)
        keep = [0]
        i, last = 0, len(pts) - 1
        while i < last:
            nxt = i + 1
            for j in range(last, i + 1, -1):
                chord = pts[[i, j]]
                if self.path_cost(chord) > cum[j] - cum[i] + 1e-9:
                    continue
                needed = min(self.min_clearance, point_clearance[i], point_clearance[j])
                if self.segment_clearance(pts[i], pts[j]) >= needed - 1e-9:
                    nxt = j
                    break
            keep.append(nxt)
            i = nxt
        return self.remove_collinear(pts[keep])

    @staticmethod
    def remove_collinear(path: np.ndarray, tolerance: float = 1e-6) -> np.ndarray:
        """Drop repeated points and points on the segment between their neighbours
        (perpendicular offset below ``tolerance`` metres, no reversal); the ends stay."""
        pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            return pts.copy()
        out = [pts[0]]
        for p in pts[1:]:
            if np.linalg.norm(p - out[-1]) > 1e-9:
                out.append(p)
        if len(out) == 1 and len(pts) > 1:
            out.append(pts[-1])
        result = [out[0]]
        for k in range(1, len(out) - 1):
            a, p, b = result[-1], out[k], out[k + 1]
            u, v = p - a, b - p
            cross = abs(u[0] * v[1] - u[1] * v[0]) / max(np.linalg.norm(b - a), 1e-12)
            if cross <= tolerance and float(u @ v) > 0:
                continue
            result.append(p)
        if len(out) > 1:
            result.append(out[-1])
        return np.asarray(result)

    # ------------------------------------------------------------------ helpers
    def _check_target(self, target_index: int) -> int:
        t = int(target_index)
        if not 0 <= t < self.num_targets:
            raise IndexError(f"target_index {target_index} out of range: the planner has {self.num_targets} targets")
        return t

    def _free_cells_near(self, xy: np.ndarray) -> np.ndarray:
        """Flat indices (ascending) of the free cells in the square of cells that holds every
        cell centre within ``max_snap`` of ``xy``."""
        reach = self.max_snap / self.resolution
        fx, fy = xy[0] / self.resolution - 0.5, xy[1] / self.resolution - 0.5  # in cell-centre units
        i0, i1 = max(0, math.floor(fx - reach) - 1), min(self.shape[0], math.ceil(fx + reach) + 2)
        j0, j1 = max(0, math.floor(fy - reach) - 1), min(self.shape[1], math.ceil(fy + reach) + 2)
        if i0 >= i1 or j0 >= j1:
            return self._free_flat[:0]
        block = self.free[i0:i1, j0:j1]
        ii, jj = np.nonzero(block)  # row-major: ascending flat index, as the grid is x-major
        return (ii + i0) * self.shape[1] + (jj + j0)

    def _snap(self, start: np.ndarray, t: int) -> int:
        """The flat index of the free cell where a path from ``start`` joins the grid.

        Among the free cells within ``max_snap`` that reach the goal region and that the
        robot can drive to in a straight line without coming closer to an obstacle than
        it is at the start (or than ``robot_radius + inflation``, if the start is farther),
        the one with the least straight-move length (times the cell's cost factor) plus
        cost-to-go; in practice the nearest free cell or a neighbour of it towards the goal.
        """
        if not np.all(np.isfinite(start)):
            raise PlanningError(f"start {start.tolist()} is not finite")
        free = self._free_cells_near(start)  # ascending, as in _free_flat: the stable sort below sees the same order
        d = np.linalg.norm(self._flat_centers[free] - start, axis=1)
        near = d <= self.max_snap
        clearance = float(self.plan.clearance(start))
        if not near.any():
            free = self._free_flat  # for the message: the nearest free cell anywhere
            d = np.linalg.norm(self._flat_centers[free] - start, axis=1)
            nearest = f"{d.min():.2f} m" if d.size else "none"
            raise PlanningError(
                f"start ({start[0]:.3f}, {start[1]:.3f}) is not admissible: clearance {clearance:.3f} m, no free cell "
                f"(clearance > {self.min_clearance:.2f} m) within {self.max_snap} m (nearest: {nearest})")
        reachable = near & np.isfinite(self._dist[t][free])
        if not reachable.any():
            raise PlanningError(
                f"start ({start[0]:.3f}, {start[1]:.3f}) cannot reach target {t}: its free space is not connected to "
                f"the goal region within {self.goal_regions[t].radius:.2f} m of {self.goal_regions[t].center} "
                f"(with obstacles inflated by {self.min_clearance:.2f} m)")
        cells = free[reachable]
        total = d[reachable] * self.cost_factor.ravel()[cells] + self._dist[t][cells]
        needed = min(self.min_clearance, clearance)
        for cell in cells[np.argsort(total, kind="stable")]:
            if self.segment_clearance(start, self._flat_centers[cell]) >= needed - 1e-9:
                return int(cell)
        raise PlanningError(
            f"start ({start[0]:.3f}, {start[1]:.3f}) cannot reach target {t}: no free cell connected to the goal "
            f"within {self.max_snap} m can be driven to in a straight line without touching an obstacle")


# ---------------------------------------------------------------------- cache
_CACHE: dict[tuple, GridPlanner] = {}
_CACHE_LOCK = threading.Lock()


def goal_regions_for(spec, goal_margin: float = DEFAULT_GOAL_MARGIN) -> list[GoalRegion]:
    """One goal region per target of a :class:`~sgbench.sim.spec.TaskSpec`: the disc of
    radius ``success_distance - goal_margin`` (metres) around the target's (x, y)."""
    radius = spec.episode.success_distance - goal_margin
    if radius <= 0:
        raise ValueError(f"goal_margin {goal_margin} m leaves no goal region (success distance "
                         f"{spec.episode.success_distance} m)")
    return [GoalRegion((float(t.position[0]), float(t.position[1])), radius) for t in spec.targets]


def planner_for(spec, chair_config: int | None = None, *, goal_margin: float = DEFAULT_GOAL_MARGIN,
                **settings) -> GridPlanner:
    """The (cached) planner of a task spec's scene with chair configuration ``chair_config``.

    Built once per (spec content hash, chair configuration, ``goal_margin``, planner
    settings): the goal regions are the discs of radius ``success_distance - goal_margin``
    (1.1 - 0.1 = 1.0 m by default) around the targets, so that a path's end is inside the
    success distance with ``goal_margin`` to spare for tracking errors. The margin cannot
    be much larger: the shipped targets lie 0.5 m inside a table's edge, and a free cell
    keeps 0.44 m off it, so the nearest free cells are about 0.95 m from such a target (a
    0.9 m region would be empty).

    :param spec: a :class:`~sgbench.sim.spec.TaskSpec`.
    :param chair_config: index into ``spec.chair_configs``; ignored by tasks without chairs.
    :param goal_margin: metres.
    :param settings: keyword arguments of :class:`GridPlanner` (``resolution``,
        ``inflation``, ``robot_radius``, ``wall_rings``, ``ring_cost``, ...).
    """
    if not spec.chair_configs:
        chair_config = None
    elif chair_config is not None:
        chair_config = int(chair_config)
    if "ring_cost" in settings:
        settings["ring_cost"] = tuple(float(c) for c in settings["ring_cost"])
    key = (spec.content_hash, chair_config, float(goal_margin), tuple(sorted(settings.items())))
    with _CACHE_LOCK:
        planner = _CACHE.get(key)
        if planner is None:
            planner = GridPlanner(spec.floor_plan(chair_config), goal_regions_for(spec, goal_margin), **settings)
            _CACHE[key] = planner
        return planner


def clear_planner_cache() -> None:
    """Forget every cached planner."""
    with _CACHE_LOCK:
        _CACHE.clear()
