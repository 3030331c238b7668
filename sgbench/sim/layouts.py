"""Layout generators of protocol v2: a task spec with ``[layouts]`` plus a layout id gives
one concrete scene, the same on every machine.

A *layout* is a concrete :class:`~sgbench.sim.spec.TaskSpec` (no ``layouts``; ``layout``
set to its id): which walls carry the colours, where every placed object stands, where the
target's spots lie on their carrier and, for chair tasks, its one chair configuration
(``chair_configs == [[...]]``, possibly empty). Everything downstream (the simulator's
scene, floor plans, planners, ground-truth graphs, maps) takes it like a v1 spec.

Layout ids split into disjoint ranges (:data:`LAYOUT_SPLITS`): training draws only
``train`` ids; the frozen val and test episode sets use their own ranges.

Generation (:func:`make_layout`) draws from ``numpy.random.default_rng`` seeded by
SHA-256 of (task name, ``layouts.seed``, layout id) and rejects a draw until it is
*admissible*: every footprint inside the room, placed footprints at least ``layouts.gap``
apart (the robot, 0.68 m across, passes between any two), targets on their carrier,
an admissible start pose at every distance level of every target, and every target
reachable by the grid planner from every sampled free point of the room (no pockets).
Positions are rounded to 0.1 mm, so the result does not depend on the last bits of a
platform's floating point. Units are metres and radians, map frame.
"""

from __future__ import annotations

import functools
import hashlib
import math
import threading
import warnings
from collections import OrderedDict

import numpy as np

from sgbench.sim import layout_store
from sgbench.sim.episode import DISTANCE_LEVELS, StartPoseError, sample_start_pose
from sgbench.sim.geometry import FloorPlan, Footprint
from sgbench.sim.robot import ROBOT_RADIUS
from sgbench.sim.spec import WALL_SIDES, ObjectSpec, TaskSpec

LAYOUT_SPLITS: dict[str, tuple[int, int]] = {
    "train": (0, 1_000_000),
    "val": (1_000_000, 1_100_000),
    "test": (2_000_000, 2_100_000),
}
"""Disjoint layout-id ranges ``[start, stop)`` per split."""
SPLITS = tuple(LAYOUT_SPLITS)

REACHABILITY_PROBES = 40
"""Free points of the room from which every target must be reachable."""
_ROUND = 4


class LayoutError(ValueError):
    """No admissible layout could be drawn (the spec's variation is too tight)."""


class _Rejected(Exception):
    """One draw is not admissible: draw again."""


def split_of(layout: int) -> str:
    """The split a layout id belongs to."""
    for name, (start, stop) in LAYOUT_SPLITS.items():
        if start <= layout < stop:
            return name
    raise ValueError(f"layout id {layout} lies in no split; ranges: {LAYOUT_SPLITS}")


def check_split(split: str) -> str:
    if split not in LAYOUT_SPLITS:
        raise ValueError(f"unknown split {split!r}; valid splits: {', '.join(SPLITS)}")
    return split


def layout_seed(spec: TaskSpec, layout: int) -> int:
    blob = f"{spec.name}/{spec.layouts.seed}/{int(layout)}".encode()
    return int.from_bytes(hashlib.sha256(blob).digest()[:8], "little")


def make_layout(spec: TaskSpec, layout: int) -> TaskSpec:
    """Layout ``layout`` of the protocol-v2 task ``spec`` (cached per spec content and id, in
    memory and on disk: :mod:`sgbench.sim.layout_store`).

    :raises LayoutError: when ``layouts.max_tries`` draws are all inadmissible.
    """
    if spec.layouts is None:
        raise ValueError(f"task {spec.name!r} has fixed scenes (protocol v1): it has no layouts")
    if int(layout) < 0:
        raise ValueError(f"layout id must be >= 0, got {layout}")
    key = (spec.content_hash, int(layout))
    with _CACHE_LOCK:
        if key in _CACHE:
            _CACHE.move_to_end(key)
            return _CACHE[key]
    made = layout_store.load(spec.content_hash, int(layout))  # generated already, by any process
    if made is None:
        made = _make_layout(spec, int(layout))
        layout_store.save(spec.content_hash, int(layout), made)
    with _CACHE_LOCK:
        _CACHE[key] = made
        while len(_CACHE) > _CACHE_SIZE:
            _CACHE.popitem(last=False)
    return made


_CACHE: OrderedDict[tuple, TaskSpec] = OrderedDict()
_CACHE_LOCK = threading.Lock()
_CACHE_SIZE = 2048


def clear_memory_cache() -> None:
    """Forget the layouts this process holds in memory (the disk store keeps its own)."""
    with _CACHE_LOCK:
        _CACHE.clear()


def _make_layout(spec: TaskSpec, layout: int) -> TaskSpec:
    rng = np.random.default_rng(layout_seed(spec, layout))
    last = "no draw"
    for _ in range(spec.layouts.max_tries):
        try:
            candidate = _draw(spec, rng, layout)
            _check_admissible(candidate, rng)
            return candidate
        except _Rejected as exc:
            last = str(exc)
    raise LayoutError(f"task {spec.name!r}: no admissible layout {layout} in {spec.layouts.max_tries} draws "
                      f"(last: {last}); loosen its [layouts]")


# ---------------------------------------------------------------------------- geometry helpers
def _rot(yaw: float) -> np.ndarray:
    c, s = math.cos(yaw), math.sin(yaw)
    return np.array([[c, -s], [s, c]])


@functools.lru_cache(maxsize=4096)
def _boundary(fp: Footprint, step: float = 0.03) -> np.ndarray:
    """Points (K, 2) on a footprint's boundary, at most ``step`` metres apart (read-only: cached
    per footprint, as the placement loops measure every candidate against the same obstacles)."""
    points = _boundary_points(fp, step)
    points.setflags(write=False)
    return points


def _boundary_points(fp: Footprint, step: float) -> np.ndarray:
    if fp.kind == "circle":
        n = max(8, int(math.ceil(2 * math.pi * fp.radius / step)))
        a = np.arange(n) * 2 * math.pi / n
        return np.asarray(fp.center) + fp.radius * np.stack([np.cos(a), np.sin(a)], -1)
    hx, hy = fp.half_extent
    corners = np.array([[-hx, -hy], [hx, -hy], [hx, hy], [-hx, hy], [-hx, -hy]])
    pts = []
    for a, b in zip(corners[:-1], corners[1:]):
        n = max(1, int(math.ceil(np.linalg.norm(b - a) / step)))
        pts.append(a + np.arange(n)[:, None] / n * (b - a))
    local = np.concatenate(pts)
    return np.asarray(fp.center) + local @ _rot(fp.yaw).T


def footprint_gap(a: Footprint, b: Footprint) -> float:
    """Smallest distance (m) between two footprints; negative when they overlap."""
    if a.kind == b.kind == "circle":
        return float(np.linalg.norm(np.subtract(a.center, b.center)) - a.radius - b.radius)
    return float(min(b.signed_distance(_boundary(a)).min(), a.signed_distance(_boundary(b)).min()))


def _wall_clearance(fp: Footprint, size) -> float:
    """Smallest distance (m) from a footprint to the room's walls; negative when it pokes out."""
    pts = _boundary(fp)
    w, d = size
    return float(np.minimum.reduce([pts[:, 0], w - pts[:, 0], pts[:, 1], d - pts[:, 1]]).min())


def _circumradius(fp: Footprint) -> float:
    """Radius (m) of the smallest disc about a footprint's centre that holds it."""
    return fp.radius if fp.kind == "circle" else math.hypot(*fp.half_extent)


def _apart(a: Footprint, b: Footprint, gap: float) -> bool:
    """``footprint_gap(a, b) >= gap``, without sampling boundaries where the centres alone settle it."""
    if math.dist(a.center, b.center) - _circumradius(a) - _circumradius(b) >= gap + 1e-9:
        return True  # every boundary point of one lies farther than gap from the other
    return footprint_gap(a, b) >= gap


def _inside_room(fp: Footprint, size, margin: float) -> bool:
    """``_wall_clearance(fp, size) >= margin``, without sampling the boundary where the centre alone settles it."""
    (x, y), (w, d) = fp.center, size
    if min(x, w - x, y, d - y) - _circumradius(fp) >= margin + 1e-9:
        return True
    return _wall_clearance(fp, size) >= margin


def _with_pose(obj: ObjectSpec, center, yaw: float) -> ObjectSpec:
    return obj.model_copy(update=dict(center=[round(float(center[0]), _ROUND), round(float(center[1]), _ROUND)],
                                      yaw=round(float(yaw), _ROUND)))


# ---------------------------------------------------------------------------- one draw
def _draw(spec: TaskSpec, rng: np.random.Generator, layout: int) -> TaskSpec:
    lay = spec.layouts
    size = tuple(spec.room.size)
    sides = [str(s) for s in rng.permutation(np.array(WALL_SIDES))[: len(lay.wall_colors)]]
    walls = dict(zip(sides, lay.wall_colors))
    side_of = {colour: side for side, colour in walls.items()}

    objects = {o.id: o for o in spec.objects}
    placed_ids = {rule.id for rule in lay.place}
    fixed = [o.footprint for o in spec.objects if o.id not in placed_ids]
    footprints: list[Footprint] = list(fixed)
    for rule in lay.place:
        obj = objects[rule.id]
        for _ in range(50):
            cand = _place(rule, obj, objects, side_of, size, rng)
            fp = cand.footprint
            if not _inside_room(fp, size, rule.margin - 1e-3):
                continue
            if all(_apart(fp, other, lay.gap) for other in footprints):
                break
        else:
            raise _Rejected(f"no place for {rule.id!r}")
        objects[rule.id] = cand
        footprints.append(cand.footprint)

    targets = _targets(spec, objects, rng)
    chairs = _chairs(spec, objects, targets, footprints, rng) if lay.chairs else None
    data = spec.model_dump(mode="json")
    data["room"]["walls"] = walls
    data["objects"] = [objects[o.id].model_dump(mode="json") for o in spec.objects]
    data["targets"] = targets
    data["chair_configs"] = [chairs] if chairs is not None else []
    data["layouts"] = None
    data["layout"] = int(layout)
    try:
        return TaskSpec.model_validate(data)
    except ValueError as exc:  # e.g. a target inside an obstacle
        raise _Rejected(f"invalid spec: {str(exc).splitlines()[-1]}") from None


def _place(rule, obj: ObjectSpec, objects: dict, side_of: dict, size, rng) -> ObjectSpec:
    w, d = size
    ex, ey, _ = obj.box_extent
    if rule.rule == "free":
        yaw = rng.uniform(*rule.yaw) if rule.yaw is not None else obj.yaw
        return _with_pose(obj, (rng.uniform(0.0, w), rng.uniform(0.0, d)), yaw)
    if rule.rule == "against-wall":
        side = side_of[rule.wall]
        # back (local +x) to the wall, length (local y) along it
        yaw = {"east": 0.0, "north": math.pi / 2, "west": math.pi, "south": -math.pi / 2}[side]
        length = w if side in ("north", "south") else d
        along = rng.uniform(ey / 2, length - ey / 2)
        if side == "east":
            xy = (w - ex / 2, along)
        elif side == "west":
            xy = (ex / 2, along)
        elif side == "north":
            xy = (along, d - ex / 2)
        else:
            xy = (along, ex / 2)
        return _with_pose(obj, xy, yaw)
    other = objects[rule.of]
    ahead, side = rng.uniform(*rule.distance), rng.uniform(*rule.lateral)
    xy = np.asarray(other.center) + _rot(other.yaw) @ np.array([-ahead, side])
    yaw = rng.uniform(*rule.yaw) if rule.yaw is not None else other.yaw
    return _with_pose(obj, xy, yaw)


def _targets(spec: TaskSpec, objects: dict, rng) -> list[dict]:
    """The targets moved with their carriers, or redrawn over them (``layouts.spots``)."""
    old = {o.id: o for o in spec.objects}
    spots = spec.layouts.spots
    out, drawn = [], {}
    for target in spec.targets:
        pos = list(target.position)
        if target.on is not None:
            before, after = old[target.on], objects[target.on]
            if spots is None:
                local = _rot(before.yaw).T @ (np.asarray(pos[:2]) - np.asarray(before.center))
            else:
                taken = drawn.setdefault(target.on, [])
                for _ in range(200):
                    local = np.array([rng.uniform(*spots.x), rng.uniform(*spots.y)])
                    if all(np.linalg.norm(local - t) >= spots.min_separation for t in taken):
                        break
                else:
                    raise _Rejected(f"no spot {len(taken)} on {target.on!r} {spots.min_separation} m from the others")
                taken.append(local)
            xy = np.asarray(after.center) + _rot(after.yaw) @ local
            pos = [round(float(xy[0]), _ROUND), round(float(xy[1]), _ROUND), pos[2]]
        out.append(dict(target.model_dump(mode="json"), position=pos))
    return out


def _chair_footprint(spec: TaskSpec, center, yaw: float) -> Footprint:
    ex, ey, _ = spec.chair.extent
    return Footprint("box", (float(center[0]), float(center[1])), half_extent=(ex / 2, ey / 2), yaw=float(yaw))


def _chairs(spec: TaskSpec, objects: dict, targets: list[dict], footprints: list[Footprint], rng) -> list[dict]:
    """0-3 chairs, each where it blocks the most chair-free planner paths among candidates."""
    from sgbench.planning.grid import DEFAULT_GOAL_MARGIN, GoalRegion, GridPlanner, PlanningError, sample_polyline

    rule = spec.layouts.chairs
    counts = np.arange(rule.count[0], rule.count[1] + 1)
    weights = np.ones(len(counts)) if rule.count_weights is None else np.asarray(rule.count_weights, dtype=float)
    count = int(counts[int(np.searchsorted(np.cumsum(weights) / weights.sum(), rng.uniform(), side="right"))])
    if count == 0:
        return []
    size = tuple(spec.room.size)
    plan = FloorPlan(size, tuple(o.footprint for o in objects.values()))
    radius = spec.episode.success_distance - DEFAULT_GOAL_MARGIN  # as planner_for's goal regions
    goals = [GoalRegion((float(t["position"][0]), float(t["position"][1])), radius) for t in targets]
    with warnings.catch_warnings():  # an unreachable goal region is rejected by the admissibility check later
        warnings.simplefilter("ignore", RuntimeWarning)
        planner = GridPlanner(plan, goals)
    far = [level for level in DISTANCE_LEVELS if level >= 2.0]  # nearer starts are (almost) in the goal region
    paths = []
    for _ in range(rule.candidate_paths):
        t = int(rng.integers(len(targets)))
        state = np.random.RandomState(int(rng.integers(2**31 - 1)))
        try:
            start = sample_start_pose(plan, targets[t]["position"][:2], far[int(rng.integers(len(far)))], 0.0, state,
                                      ROBOT_RADIUS)
            paths.append(sample_polyline(planner.path((start.x, start.y), t), 0.05))
        except (StartPoseError, PlanningError):
            continue
    if not paths:
        raise _Rejected("no chair-free path to block")
    # every path's points in one array: a candidate is scored by one signed-distance call
    points = np.concatenate(paths)
    first = np.cumsum([0] + [len(p) for p in paths[:-1]])  # where each path starts in ``points``
    chairs, taken = [], list(footprints)
    for _ in range(count):
        best, best_score = None, -1
        for _ in range(rule.candidate_spots):
            path = paths[int(rng.integers(len(paths)))]
            lengths = np.concatenate([[0.0], np.cumsum(np.linalg.norm(np.diff(path, axis=0), axis=1))])
            at = max(0.0, lengths[-1] - rng.uniform(*rule.before_goal))  # where paths converge on a target
            centre = np.array([np.interp(at, lengths, path[:, 0]), np.interp(at, lengths, path[:, 1])])
            yaw, colour = rng.uniform(-math.pi, math.pi), rule.colors[int(rng.integers(len(rule.colors)))]
            fp = _chair_footprint(spec, centre, yaw)
            if not _inside_room(fp, size, 0.0) or not all(_apart(fp, o, spec.layouts.gap) for o in taken):
                continue
            score = int(np.logical_or.reduceat(fp.signed_distance(points) < ROBOT_RADIUS, first).sum())  # paths it meets
            if score > best_score:
                best, best_score = (centre, yaw, colour, fp), score
        if best is None:
            continue
        centre, yaw, colour, fp = best
        taken.append(fp)
        chairs.append(dict(center=[round(float(centre[0]), _ROUND), round(float(centre[1]), _ROUND)],
                           yaw=round(float(yaw), _ROUND), color=colour))
    return chairs


# ---------------------------------------------------------------------------- admissibility
def _check_admissible(layout: TaskSpec, rng: np.random.Generator) -> None:
    from sgbench.planning.grid import GridPlanner, goal_regions_for

    plan = layout.floor_plan(0 if layout.chair_configs else None)
    with warnings.catch_warnings():
        warnings.simplefilter("error", RuntimeWarning)  # a goal region without a free cell
        try:
            planner = GridPlanner(plan, goal_regions_for(layout))
        except RuntimeWarning as exc:
            raise _Rejected(str(exc)) from None
    for t, target in enumerate(layout.targets):
        for level in DISTANCE_LEVELS:
            state = np.random.RandomState(int(rng.integers(2**31 - 1)))
            try:
                start = sample_start_pose(plan, target.position[:2], level, 0.0, state, ROBOT_RADIUS)
            except StartPoseError:
                raise _Rejected(f"no start pose at {level} m from target {t}") from None
            if not planner.is_reachable((start.x, start.y), t):
                raise _Rejected(f"target {t} unreachable from {level} m")
    w, d = layout.room.size
    probes = 0
    for _ in range(20 * REACHABILITY_PROBES):
        xy = np.array([rng.uniform(0, w), rng.uniform(0, d)])
        if not plan.is_free(xy, ROBOT_RADIUS + 0.05):
            continue
        for t in range(len(layout.targets)):
            if not planner.is_reachable(xy, t):
                raise _Rejected(f"a pocket at ({xy[0]:.2f}, {xy[1]:.2f}) cannot reach target {t}")
        probes += 1
        if probes == REACHABILITY_PROBES:
            return


def blocked_by_chairs(layout: TaskSpec, start_xy, target_index: int) -> bool:
    """Whether the chair-free planner path from ``start_xy`` to the target meets a chair
    (passes within the robot's radius of a chair's footprint)."""
    from sgbench.planning.grid import planner_for, sample_polyline

    if not layout.chair_configs or not layout.chair_configs[0]:
        return False
    planner = planner_for(layout, None)
    path = sample_polyline(planner.path(start_xy, target_index), 0.05)
    return any(bool((layout.chair_footprint(c).signed_distance(path) < ROBOT_RADIUS).any())
               for c in layout.chair_configs[0])
