"""The grid planner and the Pure Pursuit follower (no simulator)."""

import math

import numpy as np
import pytest

from sgbench.planning import (
    GridPlanner,
    PlanningError,
    PurePursuit,
    clear_planner_cache,
    planner_for,
    polyline_length,
    sample_polyline,
)
from sgbench.sim.episode import sample_start_pose
from sgbench.sim.geometry import FloorPlan, Footprint
from sgbench.sim.robot import MAX_YAW_RATE, ROBOT_RADIUS
from sgbench.sim.tasks import get_task_spec

TASKS = ["pole", "two-wall", "random-chairs"]


def _episodes(spec, n, seed=0):
    """(start xy, target index, chair config) of ``n`` start poses drawn as the env draws them."""
    rng = np.random.RandomState(seed)
    out = []
    for _ in range(n):
        t = rng.randint(len(spec.targets))
        c = rng.randint(len(spec.chair_configs)) if spec.chair_configs else None
        start = sample_start_pose(spec.floor_plan(c), spec.targets[t].position[:2],
                                  rng.uniform(*spec.episode.start_distance), rng.uniform(0, math.pi), rng,
                                  ROBOT_RADIUS)
        out.append((np.array([start.x, start.y]), t, c))
    return out


@pytest.mark.parametrize("task", TASKS)
def test_paths_are_collision_free_and_reach_the_goal(task):
    spec = get_task_spec(task)
    for start, t, c in _episodes(spec, 60):
        planner = planner_for(spec, c)
        plan = spec.floor_plan(c)
        path = planner.path(start, t)
        np.testing.assert_allclose(path[0], start)
        along = sample_polyline(path, 0.05)
        assert np.all(np.linalg.norm(np.diff(along, axis=0), axis=1) <= 0.05 + 1e-9)
        assert plan.clearance(along).min() > ROBOT_RADIUS
        # every point after the start keeps the inflated clearance's lower bound at the cells
        assert plan.clearance(path[1:]).min() > ROBOT_RADIUS + planner.inflation - 1e-9
        target = np.array(spec.targets[t].position[:2])
        end_distance = np.linalg.norm(path[-1] - target)
        assert end_distance <= planner.goal_regions[t].radius + 1e-9 < spec.episode.success_distance
        length = planner.shortest_length(start, t)
        assert length == pytest.approx(polyline_length(path))
        assert length >= max(0.0, np.linalg.norm(start - target) - planner.goal_regions[t].radius) - 1e-9
        # never longer than the raw grid path it simplifies
        assert length <= polyline_length(planner.cell_path(start, t)) + 1e-9


def test_simplify_keeps_ends_removes_collinear_and_stays_clear():
    spec = get_task_spec("two-wall")
    planner = planner_for(spec)
    plan = spec.floor_plan()
    for start, t, _ in _episodes(spec, 30, seed=1):
        raw = planner.cell_path(start, t)
        simple = planner.simplify(raw)
        np.testing.assert_allclose(simple[0], raw[0])
        np.testing.assert_allclose(simple[-1], raw[-1])
        assert len(simple) <= len(raw)
        assert plan.clearance(sample_polyline(simple, 0.05)).min() > ROBOT_RADIUS
        for a, p, b in zip(simple[:-2], simple[1:-1], simple[2:]):  # no interior point on its neighbours' line
            u, v = p - a, b - p
            assert abs(u[0] * v[1] - u[1] * v[0]) > 1e-9 or u @ v < 0
    # straight and diagonal runs collapse; the corners stay
    pts = np.array([[0, 0], [1, 0], [2, 0], [3, 1], [4, 2], [4, 2], [4, 3]], dtype=float)
    np.testing.assert_allclose(GridPlanner.remove_collinear(pts), [[0, 0], [2, 0], [4, 2], [4, 3]])


def test_zig_zags_are_removed_in_open_space():
    planner = GridPlanner(FloorPlan((8.0, 6.0), ()), [((7.0, 3.0), 0.5)], wall_rings=0, ring_cost=())
    raw = planner.cell_path((1.0, 1.0), 0)
    assert len(GridPlanner.remove_collinear(raw)) > 3  # the 8-connected path is a staircase...
    simple = planner.simplify(raw)
    assert len(simple) == 2  # ... the simplified one a straight line
    assert polyline_length(simple) == pytest.approx(np.linalg.norm(simple[-1] - [1.0, 1.0]))


def test_simplify_does_not_shortcut_through_obstacles():
    plan = FloorPlan((8.0, 6.0), (Footprint("box", (4.0, 2.5), half_extent=(0.1, 2.5)),))
    planner = GridPlanner(plan, [((7.0, 1.0), 0.5)])
    path = planner.path((1.0, 1.0), 0)
    assert len(path) >= 3 and path[:, 1].max() > 5.0 + 0.44 - 1e-6  # around the wall's north end
    assert plan.clearance(sample_polyline(path, 0.05)).min() > ROBOT_RADIUS


def test_finish_in_sight_drives_straight_at_the_target_where_the_line_is_clear():
    plan = FloorPlan((8.0, 6.0), (Footprint("box", (4.0, 2.5), half_extent=(0.1, 2.5)),))
    planner = GridPlanner(plan, [((7.0, 1.0), 0.5)])
    # open space: one straight segment that ends on the goal circle, on the line to the target
    open_path = planner.path((6.0, 4.0), 0)
    direct = planner.finish_in_sight(open_path, 0)
    assert len(direct) == 2 and np.allclose(direct[0], (6.0, 4.0))
    assert np.linalg.norm(direct[1] - (7.0, 1.0)) == pytest.approx(0.5)
    heading = np.subtract((7.0, 1.0), (6.0, 4.0))
    assert abs(np.cross(direct[1] - direct[0], heading)) < 1e-9  # collinear with the target
    # behind the wall: the path goes round it first and is cut at the first waypoint that sees the goal
    around = planner.path((1.0, 1.0), 0)
    cut = planner.finish_in_sight(around, 0)
    assert 2 <= len(cut) <= len(around) + 1 and polyline_length(cut) <= polyline_length(around) + 1e-9
    np.testing.assert_allclose(cut[:-1], around[: len(cut) - 1])
    assert plan.clearance(sample_polyline(cut, 0.05)).min() >= ROBOT_RADIUS + 0.05 - 1e-6
    assert np.linalg.norm(cut[-1] - (7.0, 1.0)) <= 0.5 + 1e-9


def test_wall_rings_cost_extra():
    planner = GridPlanner(FloorPlan((4.0, 4.0), ()), [((2.0, 2.0), 0.3)])
    assert planner.ring[planner.free].min() == 0 and planner.ring.max() == 3
    i, j = planner.cell_of((2.0, 2.0))
    first = planner.cell_of((0.45, 2.0))  # the first free column next to the west wall (centre x = 0.45 m)
    assert planner.ring[first] == 1 and planner.cost_factor[first] == pytest.approx(2.0)
    assert planner.ring[i, j] == 0 and planner.cost_factor[i, j] == 1.0
    # clearance of the free cells: > robot radius + inflation
    assert planner.clearance[planner.free].min() > ROBOT_RADIUS + 0.1


def test_planner_cache_returns_the_same_planner():
    clear_planner_cache()
    spec = get_task_spec("random-chairs")
    a = planner_for(spec, 3)
    assert planner_for(spec, 3) is a
    assert planner_for(spec, 4) is not a
    assert planner_for(spec, 3, inflation=0.05) is not a
    pole = get_task_spec("pole")
    assert planner_for(pole, None) is planner_for(pole, 5)  # a task without chairs ignores the configuration


def test_unreachable_and_inadmissible_starts_fail_clearly():
    wall = Footprint("box", (4.0, 3.0), half_extent=(0.1, 3.0))  # splits the room in two
    planner = GridPlanner(FloorPlan((8.0, 6.0), (wall,)), [((7.0, 3.0), 1.0)])
    with pytest.raises(PlanningError, match="cannot reach target 0"):
        planner.path((1.0, 3.0), 0)
    assert not planner.is_reachable((1.0, 3.0), 0) and planner.is_reachable((6.0, 3.0), 0)
    with pytest.raises(PlanningError, match="not admissible"):
        planner.path((4.0, 3.0), 0)  # inside the wall
    with pytest.raises(IndexError):
        planner.path((6.0, 3.0), 1)


def test_goal_region_without_free_cells_falls_back_to_the_nearest_cell():
    with pytest.warns(RuntimeWarning, match="holds no free cell"):
        planner = GridPlanner(FloorPlan((4.0, 4.0), ()), [((0.1, 0.1), 0.2)])
    path = planner.path((3.0, 3.0), 0)
    assert np.linalg.norm(path[-1] - [0.45, 0.45]) < 0.1


def _drive(follower, pose, steps=600, dt=1 / 15):
    """Integrate the unicycle (v, w) at 15 Hz; returns the poses."""
    poses = [np.array(pose, dtype=float)]
    for _ in range(steps):
        v, w = follower.command(poses[-1])
        x, y, yaw = poses[-1]
        poses.append(np.array([x + v * math.cos(yaw) * dt, y + v * math.sin(yaw) * dt, yaw + w * dt]))
        if follower.done:
            break
    return np.array(poses)


def test_pure_pursuit_turns_first_follows_and_faces_the_target():
    path = np.array([[0.0, 0.0], [2.0, 0.0], [2.0, 2.0]])
    target = np.array([3.0, 2.5])
    follower = PurePursuit(path, lookahead=0.35, speed=0.3, face_point=target)
    v, w = follower.command((0.0, 0.0, math.pi))  # facing away: turn in place first
    assert v == 0.0 and abs(w) == pytest.approx(MAX_YAW_RATE)
    poses = _drive(PurePursuit(path, lookahead=0.35, speed=0.3, face_point=target), (0.0, 0.0, math.pi))
    moving = np.linalg.norm(np.diff(poses[:, :2], axis=0), axis=1) > 1e-12
    first_move = int(np.argmax(moving))
    heading = 0.0  # the lookahead point lies straight ahead along +x
    assert abs((poses[first_move, 2] - heading + math.pi) % (2 * math.pi) - math.pi) < math.pi / 80
    # stays near the polyline (Pure Pursuit cuts the corner by a few cm only)
    d = np.min(np.linalg.norm(poses[:, None, :2] - sample_polyline(path, 0.01)[None], axis=-1), axis=1)
    assert d.max() < 0.12
    x, y, yaw = poses[-1]
    assert np.linalg.norm([x - 2.0, y - 2.0]) < 0.06
    assert abs((math.atan2(target[1] - y, target[0] - x) - yaw + math.pi) % (2 * math.pi) - math.pi) < math.pi / 80


def test_pure_pursuit_respects_limits_and_reports_done():
    follower = PurePursuit(np.array([[0.0, 0.0], [1.0, 1.0], [0.0, 2.0]]), lookahead=0.35, speed=0.8,
                           final_yaw=math.pi)
    poses = _drive(follower, (0.0, 0.0, math.pi / 4))
    assert follower.done
    assert follower.command(poses[-1]) == (0.0, 0.0)
    assert abs((poses[-1, 2] - math.pi + math.pi) % (2 * math.pi) - math.pi) < math.pi / 80
    f = PurePursuit(np.array([[0.0, 0.0], [0.3, 0.3]]), speed=0.8)
    for pose in [(0.0, 0.0, 0.7), (0.1, 0.0, 0.2), (0.0, 0.1, 1.4)]:
        v, w = f.command(pose)
        assert 0.0 <= v <= 0.8 and abs(w) <= MAX_YAW_RATE + 1e-12
    assert PurePursuit(np.array([[1.0, 1.0]])).command((1.0, 1.0, 0.0)) == (0.0, 0.0)  # already there, no heading
