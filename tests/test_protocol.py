"""Frozen episode sets and the metrics of the protocol."""

import json
import math
from collections import Counter

import numpy as np
import pytest

from sgbench.protocol import (ProtocolError, episode_seed, generate_episode_set, load_episode_set,
                              spl, wilson_interval, write_episode_set)
from sgbench.sim.episode import START_MARGIN, errors
from sgbench.sim.robot import ROBOT_RADIUS
from sgbench.sim.tasks import get_task_spec


@pytest.mark.parametrize("task", ["pole", "two-wall", "random-chairs"])
def test_committed_episode_sets_follow_the_protocol(task):
    es = load_episode_set(task)
    spec = get_task_spec(task)
    assert len(es) >= 300 and len({e.id for e in es.episodes}) == len(es)
    assert {2.0, 2.4, 3.0} <= set(es.distance_levels) and min(es.distance_levels) >= 1.0
    by_level = Counter(e.distance for e in es.episodes)
    assert len(set(by_level.values())) == 1  # every level equally large
    for level in es.distance_levels:
        eps = [e for e in es.episodes if e.distance == level]
        pairs = Counter((e.target_index, e.chair_config) for e in eps)
        assert len(set(pairs.values())) == 1  # every (target, chairs) pair equally often per level
        assert len(pairs) == len(spec.targets) * max(1, len(spec.chair_configs))
        phis = np.sort([e.heading_error for e in eps])
        assert phis[0] < 0.2 and phis[-1] > math.pi - 0.2 and 0 <= phis[0] and phis[-1] <= math.pi
        assert np.max(np.diff(phis)) < 2 * math.pi / len(eps) * 2  # stratified: no big gaps
    for e in es.episodes:
        assert e.seed == episode_seed(e.id)
        x, y, yaw = e.start_pose
        plan = spec.floor_plan(e.chair_config)
        assert plan.clearance(np.array([x, y])) > ROBOT_RADIUS + START_MARGIN - 1e-6
        dist, ang = errors(x, y, yaw, spec.targets[e.target_index].position[:2])
        assert dist == pytest.approx(e.distance, abs=1e-5) and ang == pytest.approx(e.heading_error, abs=1e-5)


@pytest.mark.parametrize("task", ["pole", "random-chairs"])
def test_episode_set_regenerates_identically_from_its_seed(task, tmp_path):
    committed = load_episode_set(task)
    fresh = generate_episode_set(task)
    assert fresh.generator_seed == committed.generator_seed
    assert fresh.content_hash == committed.content_hash
    other = generate_episode_set(task, seed=committed.generator_seed + 1)
    assert other.content_hash != committed.content_hash


def test_stale_or_foreign_episode_sets_are_refused(tmp_path):
    es = generate_episode_set("pole")
    path = write_episode_set(es, tmp_path / "pole.episodes.json")
    data = json.loads(path.read_text())
    data["task_spec_hash"] = "0" * 16
    path.write_text(json.dumps(data))
    with pytest.raises(ProtocolError, match="another version of the task spec"):
        load_episode_set("pole", path)
    data["protocol_version"] = "0"
    path.write_text(json.dumps(data))
    with pytest.raises(ProtocolError, match="protocol version '0'"):
        load_episode_set("pole", path)
    with pytest.raises(ProtocolError, match="no episode set"):
        load_episode_set("pole", tmp_path / "missing.json")


def test_episode_seed_is_stable_and_spread():
    assert episode_seed("pole-0000") == episode_seed("pole-0000")
    seeds = {episode_seed(f"pole-{i:04d}") for i in range(1000)}
    assert len(seeds) == 1000 and all(0 <= s < 2**31 for s in seeds)


def test_wilson_interval():
    lo, hi = wilson_interval(50, 100)
    assert lo == pytest.approx(0.4038, abs=1e-3) and hi == pytest.approx(0.5962, abs=1e-3)
    assert wilson_interval(0, 10)[0] == pytest.approx(0.0, abs=1e-12)
    assert wilson_interval(10, 10)[1] == pytest.approx(1.0)
    assert wilson_interval(0, 0) == (0.0, 1.0)


def test_spl():
    assert spl(False, 2.0, 2.0) == 0.0
    assert spl(True, 2.0, 4.0) == 0.5
    assert spl(True, 2.0, 1.9) == 1.0  # shorter than the planner's path counts as optimal
