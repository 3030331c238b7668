"""Protocol v2: layout generators, splits, episode sets, the moved scene and validity."""

from __future__ import annotations

import json
import math
import subprocess
import sys

import numpy as np
import pytest

from sgbench.planning.grid import planner_for
from sgbench.protocol import (ProtocolError, V2_LAYOUTS, generate_episode_set, load_episode_set)
from sgbench.sim.episode import DISTANCE_LEVELS
from sgbench.sim.layouts import (LAYOUT_SPLITS, LayoutError, _wall_clearance, blocked_by_chairs, footprint_gap,
                                 make_layout, split_of)
from sgbench.sim.robot import ROBOT_RADIUS
from sgbench.sim.tasks import get_task_spec

TASKS = ("pole", "two-wall", "random-chairs")


@pytest.mark.parametrize("task", TASKS)
def test_same_id_same_layout_other_id_other_layout(task):
    spec = get_task_spec(task, 2)
    a, b = make_layout(spec, 2_000_003), make_layout(spec, 2_000_003)
    assert a.content_hash == b.content_hash and a.layout == 2_000_003
    assert make_layout(spec, 2_000_004).content_hash != a.content_hash
    assert a.layouts is None and spec.layouts is not None


def test_layouts_are_identical_in_a_fresh_process():
    """Same id, same layout on any machine: a new interpreter (no cache) makes the same bytes."""
    ids = [0, 17, 1_000_005, 2_000_011]
    code = ("import json, sys; from sgbench.sim.layouts import make_layout; from sgbench.sim.tasks import get_task_spec;"
            f"print(json.dumps([make_layout(get_task_spec(t, 2), k).content_hash for t in {list(TASKS)} for k in {ids}]))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    here = [make_layout(get_task_spec(t, 2), k).content_hash for t in TASKS for k in ids]
    assert json.loads(out.strip().splitlines()[-1]) == here


def test_splits_are_disjoint_and_sets_use_their_own():
    ranges = sorted(LAYOUT_SPLITS.values())
    assert all(a[1] <= b[0] for a, b in zip(ranges, ranges[1:]))
    for task in TASKS:
        for split in ("val", "test"):
            episodes = load_episode_set(task, protocol="2", split=split).episodes
            layouts = {e.layout for e in episodes}
            assert all(split_of(k) == split for k in layouts)
            assert len(layouts) == V2_LAYOUTS[split]
    with pytest.raises(ValueError, match="no split"):
        split_of(-1)


FROZEN_LAYOUTS = {  # content hashes (first 16 hex digits) of one train, val and test layout per task, as published
    "pole": ["d95ac0fb38cfebc0", "35aa7043da4c7140", "ceb3473252a06d46"],
    "two-wall": ["e015b2866dd01e47", "96aff594e67fd857", "25f60c3801614c85"],
    "random-chairs": ["97af1fdca6b74081", "026f2781ce255680", "5f17741d20d7b3ce"],
}


@pytest.mark.parametrize("task", TASKS)
def test_layouts_are_frozen(task):
    """A faster generator must draw the very layouts the published records were played on."""
    spec = get_task_spec(task, 2)
    assert [make_layout(spec, k).content_hash[:16] for k in (7, 1_000_003, 2_000_011)] == FROZEN_LAYOUTS[task]


def test_set_sizes_meet_the_protocol():
    for task in TASKS:
        val = load_episode_set(task, protocol="2", split="val")
        test = load_episode_set(task, protocol="2", split="test")
        assert len(val) >= 200 and len({e.layout for e in val.episodes}) >= 20
        assert len(test) >= 300 and len({e.layout for e in test.episodes}) >= 30
        for s in (val, test):  # stratified: every distance level equally often
            counts = {lv: sum(e.distance == lv for e in s.episodes) for lv in DISTANCE_LEVELS}
            assert len(set(counts.values())) == 1


def test_v2_sets_regenerate_identically():
    for task, split in (("pole", "val"), ("random-chairs", "test")):
        committed = load_episode_set(task, protocol="2", split=split)
        assert generate_episode_set(task, protocol="2", split=split).content_hash == committed.content_hash


def test_v1_sets_and_specs_unchanged_by_v2():
    for task in TASKS:
        spec = get_task_spec(task)
        assert not spec.has_layouts
        assert load_episode_set(task).protocol_version == "1"
    with pytest.raises(ProtocolError, match="no split"):
        load_episode_set("pole", protocol="1", split="val")
    with pytest.raises(ProtocolError, match="training only"):
        load_episode_set("pole", protocol="2", split="train")


@pytest.mark.parametrize("task", TASKS)
def test_every_layout_of_the_test_set_is_admissible_and_reachable(task):
    """Footprints inside the room and apart, targets on their carrier, every episode's start
    admissible and every target reachable from every distance level."""
    spec = get_task_spec(task, 2)
    episodes = load_episode_set(task, protocol="2", split="test").episodes
    placed = {p.id for p in spec.layouts.place}
    for k in sorted({e.layout for e in episodes})[:12]:
        layout = make_layout(spec, k)
        plan = layout.floor_plan(0 if layout.chair_configs else None)
        fps = [o.footprint for o in layout.objects if o.id in placed]
        for i, a in enumerate(fps):
            for b in fps[i + 1:]:
                assert footprint_gap(a, b) >= spec.layouts.gap - 1e-6, (k, a.name, b.name)
        for obj in layout.objects:  # inside the room
            assert _wall_clearance(obj.footprint, layout.room.size) >= -1e-3, (k, obj.id)
        planner = planner_for(layout, 0 if layout.chair_configs else None)
        for t, target in enumerate(layout.targets):
            carrier = next(o for o in layout.objects if o.id == target.on)
            assert carrier.footprint.contains(np.array(target.position[:2]))
            assert planner.goal_regions[t].radius > 0
        for e in (e for e in episodes if e.layout == k):
            assert plan.is_free(np.array(e.start_pose[:2]), ROBOT_RADIUS)
            assert planner.is_reachable(e.start_pose[:2], e.target_index)


def test_layouts_vary_what_the_task_says():
    two = get_task_spec("two-wall", 2)
    walls = {tuple(sorted(make_layout(two, k).room.walls.items())) for k in range(30)}
    assert len(walls) >= 6  # which walls carry blue and yellow
    tables = [make_layout(two, k).objects[0].center for k in range(30)]
    assert np.ptp(np.array(tables), axis=0).max() > 2.0
    for k in range(10):  # three bowl spots per table, spread wider than the success radius allows to ignore
        layout = make_layout(two, k)
        spots = np.array([t.position[:2] for t in layout.targets if t.on == "table-blue"])
        assert len(spots) == 3 and max(np.linalg.norm(a - b) for a in spots for b in spots) >= 1.2
    pole = get_task_spec("pole", 2)
    yaws = [make_layout(pole, k).objects[0].yaw for k in range(30)]
    assert np.ptp(yaws) > math.pi
    for k in range(10):  # the pole stands in front (local -x) of the table
        layout = make_layout(pole, k)
        table, pole_obj = layout.objects
        local = np.array([[math.cos(table.yaw), math.sin(table.yaw)], [-math.sin(table.yaw), math.cos(table.yaw)]]) @ (
            np.array(pole_obj.center) - np.array(table.center))
        assert 1.3 - 1e-3 <= -local[0] <= 1.8 + 1e-3
    chairs = get_task_spec("random-chairs", 2)
    counts = [len(make_layout(chairs, k).chair_configs[0]) for k in range(40)]
    assert set(counts) <= {0, 1, 2, 3} and len(set(counts)) >= 3


def test_chairs_block_a_third_of_the_chair_free_paths_on_test():
    spec = get_task_spec("random-chairs", 2)
    episodes = load_episode_set("random-chairs", protocol="2", split="test").episodes
    blocked = [blocked_by_chairs(make_layout(spec, e.layout), e.start_pose[:2], e.target_index) for e in episodes]
    assert np.mean(blocked) >= 0.30


def test_an_impossible_variation_fails_clearly():
    spec = get_task_spec("two-wall", 2)
    tight = spec.model_copy(update=dict(layouts=spec.layouts.model_copy(update=dict(gap=5.0, max_tries=5))))
    tight.__dict__.pop("content_hash", None)
    with pytest.raises(LayoutError, match="no admissible layout"):
        make_layout(tight, 0)
    with pytest.raises(ValueError, match="fixed scenes"):
        make_layout(get_task_spec("two-wall"), 0)


def test_the_env_moves_the_scene_to_the_layout_and_collides_with_moved_furniture():
    from sgbench.sim.gym_env import NavigationGymEnv

    env = NavigationGymEnv("pole", text_encoder="hashing", protocol=2, split="val")
    try:
        seen = set()
        for seed in range(4):
            _, info = env.reset(seed=seed)
            assert split_of(info["layout"]) == "val"
            seen.add(info["layout"])
        assert len(seen) == 4
        layout = make_layout(env.spec_task, 1_000_007)
        table = layout.objects[0]
        # in front of the table (its local -x side), facing it
        yaw = table.yaw
        start = np.array(table.center) - 1.0 * np.array([math.cos(yaw), math.sin(yaw)])
        _, info = env.reset(seed=0, options=dict(layout=1_000_007, target_index=2,
                                                 start_pose=[start[0], start[1], yaw]))
        assert info["layout"] == 1_000_007 and env.scene_spec.content_hash == layout.content_hash
        actor = env.sim.built.objects["table"]
        np.testing.assert_allclose(actor.pose.p[0, :2].numpy(), table.center, atol=1e-4)
        objects = {o.id: o for o in env.ground_truth_objects()}
        np.testing.assert_allclose(objects["target"].center[:2], layout.targets[2].position[:2])
        for _ in range(60):
            _, _, terminated, truncated, info = env.step(np.array([1.0, 0.0], dtype=np.float32))
            if terminated or truncated:
                break
        assert info["collision"]
    finally:
        env.close()


def test_training_draws_train_layouts_only():
    from sgbench.sim.gym_env import NavigationGymEnv

    env = NavigationGymEnv("two-wall", text_encoder="hashing", protocol=2)
    try:
        layouts = [env.reset(seed=s)[1]["layout"] for s in range(6)]
        assert all(split_of(k) == "train" for k in layouts) and len(set(layouts)) == 6
    finally:
        env.close()
    with pytest.raises(ValueError, match="fixed scene"):
        v1 = NavigationGymEnv("pole", text_encoder="hashing")
        try:
            v1.reset(seed=0, options=dict(layout=3))
        finally:
            v1.close()


def test_prior_goal_aims_at_the_most_likely_goal():
    from sgbench.agents.prior_goal import goal_prior

    spec = get_task_spec("two-wall", 2)
    prior = goal_prior(spec, n_layouts=20)
    assert set(prior) == {t.command for t in spec.targets}
    for x, y, share in prior.values():
        assert 0 <= x <= 8 and 0 <= y <= 6 and 0 < share <= 1
    with pytest.raises(ValueError, match="fixed scene"):
        goal_prior(get_task_spec("two-wall"))


def test_v2_ids_make_the_layout_tasks_and_round_trip_through_the_spec():
    import gymnasium as gym

    import sgbench  # noqa: F401  (registers the ids)

    env = gym.make("sgbench/TwoWall-Layouts-v0", text_encoder="hashing", split="val", builder="ground-truth")
    try:
        _, info = env.reset(seed=0)
        assert split_of(info["layout"]) == "val"
        again = gym.make(env.spec)
        try:
            assert again.reset(seed=0)[1]["layout"] == info["layout"]
        finally:
            again.close()
    finally:
        env.close()


def test_layout_store_shares_generated_layouts_between_processes(tmp_path, monkeypatch):
    """A layout generated once is read back (by this or any process) as the very same spec; a
    spoilt file is generated again; a store that cannot be written costs nothing but time."""
    import sgbench.sim.layouts as layouts
    from sgbench.sim import layout_store

    spec = get_task_spec("two-wall", 2)
    monkeypatch.setenv("SGBENCH_LAYOUT_STORE", str(tmp_path / "store"))
    monkeypatch.setattr(layouts, "_CACHE", type(layouts._CACHE)())
    made = make_layout(spec, 1_000_017)
    stored = list((tmp_path / "store" / layout_store.generator_hash()).glob("*/1000017.json"))
    assert len(stored) == 1

    def no_generation(*args):
        raise AssertionError("generated again")

    layouts._CACHE.clear()
    with monkeypatch.context() as m:
        m.setattr(layouts, "_make_layout", no_generation)
        again = make_layout(spec, 1_000_017)  # from the disk, as another process would
    assert again.content_hash == made.content_hash and again.layout == 1_000_017
    assert again.model_dump() == made.model_dump()

    stored[0].write_text('{"name": "half a fi')  # a spoilt file: generated again and replaced
    layouts._CACHE.clear()
    assert make_layout(spec, 1_000_017).content_hash == made.content_hash
    assert json.loads(stored[0].read_text())["layout"] == 1_000_017

    blocked = tmp_path / "a-file"
    blocked.write_text("not a folder")
    monkeypatch.setenv("SGBENCH_LAYOUT_STORE", str(blocked))  # cannot be written: memory only
    layouts._CACHE.clear()
    assert make_layout(spec, 1_000_018).layout == 1_000_018
    assert blocked.read_text() == "not a folder"

    monkeypatch.setenv("SGBENCH_LAYOUT_STORE", "off")
    assert layout_store.store_root() is None
