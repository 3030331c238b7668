"""The floor of protocol v2: scored episodes, the graph-free reference agents, fresh layouts, and
every graph row's verdict against the best graph-free row."""

import math

import numpy as np
import pandas as pd
import pytest

from sgbench import stats
from sgbench.agents.reference import SweepAgent, _Manoeuvres, occupancy_prior, prior_path, search_points
from sgbench.evaluate import EvalConfig, evaluate
from sgbench.leaderboard import leaderboard_tables, load_records, markdown_table
from sgbench.protocol import (SCORING_MARGIN, V2_LAYOUTS, ProtocolError, fresh_episode_set, is_scored,
                              load_episode_set)
from sgbench.sim.layouts import LAYOUT_SPLITS
from sgbench.sim.robot import MAX_YAW_RATE
from sgbench.sim.tasks import get_task_spec


def test_no_scored_episode_starts_within_the_success_distance_plus_the_margin():
    for task in ("pole", "two-wall", "random-chairs"):
        spec = get_task_spec(task, 2)
        for split in ("val", "test"):
            episodes = load_episode_set(task, protocol="2", split=split).episodes
            scored = [e for e in episodes if is_scored(e.distance, spec.episode.success_distance)]
            assert min(e.distance for e in scored) > spec.episode.success_distance + SCORING_MARGIN
            assert len(scored) == len(episodes) * 5 // 6  # every level but 1.0 m


def test_spin_wins_every_unscored_start_and_no_scored_one(tmp_path):
    frame = evaluate(EvalConfig(task="pole", agent="spin", protocol=2, split="val", episodes=6,
                                out=str(tmp_path / "spin")), progress=False)
    unscored = frame[~is_scored(frame["start_distance"], 1.1)]
    assert len(unscored) == 1 and unscored["success"].all()  # turning on the spot faces the goal
    assert not frame[is_scored(frame["start_distance"], 1.1)]["success"].any()
    assert not frame["collision"].any()


def test_a_manoeuvre_turns_a_full_turn_then_the_next_one_drives():
    moves = _Manoeuvres(speed=0.6)
    moves.queue = [("turn", 2 * math.pi), ("goto", (3.0, 0.0))]
    yaw, step = 0.0, MAX_YAW_RATE / 15
    for _ in range(200):
        forward, rate = moves.command((0.0, 0.0, yaw))
        if forward > 0:
            break
        assert forward == 0.0
        yaw = float((yaw + rate / 15 + math.pi) % (2 * math.pi) - math.pi)
    else:
        pytest.fail("never drove")
    assert len(moves.queue) == 1 and moves.queue[0][0] == "goto"


def test_a_sweep_is_an_expanding_square_spiral_with_a_full_turn_after_each_leg():
    agent = SweepAgent(env=None, leg=0.5, legs=4)
    plan = agent.plan(np.array([1.0, 1.0, 0.0]), {})
    points = [arg for kind, arg in plan if kind == "goto"]
    turns = [arg for kind, arg in plan if kind == "turn"]
    np.testing.assert_allclose(points, [(1.5, 1.0), (1.5, 1.5), (0.5, 1.5), (0.5, 0.5)], atol=1e-9)
    assert turns == [2 * math.pi] * 4
    with pytest.raises(ValueError, match="leg must be > 0"):
        SweepAgent(env=None, leg=0.0)


def test_prior_search_learns_the_commands_likely_goals_from_train_layouts():
    spec = get_task_spec("two-wall", 2)
    points = search_points(spec, n_layouts=6, points=3)
    assert set(points) == {t.command for t in spec.targets}
    w, d = spec.room.size
    for found in points.values():
        assert 1 <= len(found) <= 3
        shares = [share for _, _, share in found]
        assert shares == sorted(shares, reverse=True) and 0 < sum(shares) <= 1 + 1e-9
        assert all(0 < x < w and 0 < y < d for x, y, _ in found)
    occupancy = occupancy_prior(spec, n_layouts=6)
    assert occupancy.min() >= 0 and occupancy.max() <= 1 and occupancy[0] == 1.0  # a corner cell: the walls


def test_the_prior_path_goes_around_where_things_usually_stand():
    spec = get_task_spec("pole", 2)
    w, d = spec.room.size
    nx, ny = int(round(w / 0.1)), int(round(d / 0.1))
    occupancy = np.zeros((nx, ny))
    occupancy[38:42, :45] = 0.9  # a wall across the room at x = 4 m with a gap at y > 4.5 m
    path = prior_path(spec, occupancy.ravel(), (2.0, 1.0), (6.0, 1.0))
    assert path[-1] == (6.0, 1.0)
    crossing = [y for x, y in path if 3.8 < x < 4.2]  # on the wall's cells
    assert crossing and min(crossing) > 4.4  # through the gap, not through the wall


def test_fresh_layouts_lie_in_the_test_range_outside_the_frozen_set_and_are_seeded():
    a = fresh_episode_set("pole", 3, seed=0)
    start, stop = LAYOUT_SPLITS["test"]
    layouts = {e.layout for e in a.episodes}
    assert len(layouts) == 3 and all(start + V2_LAYOUTS["test"] <= k < stop for k in layouts)
    assert len(a) == 18 and a.split == "test-fresh3-seed0"
    assert fresh_episode_set("pole", 3, seed=0).content_hash == a.content_hash
    assert {e.layout for e in fresh_episode_set("pole", 3, seed=1).episodes} != layouts
    with pytest.raises(ProtocolError, match="at least 1"):
        fresh_episode_set("pole", 0)


def test_fresh_layout_records_never_join_the_frozen_board(tmp_path):
    out = str(tmp_path / "spin")
    evaluate(EvalConfig(task="pole", agent="spin", protocol=2, split="test", episodes=6, out=out), progress=False)
    evaluate(EvalConfig(task="pole", agent="spin", protocol=2, split="test", fresh_layouts=1, out=out),
             progress=False)
    frame = load_records([out])
    assert set(frame["split"]) == {"test", "test-fresh1-seed0"}
    table = leaderboard_tables(frame)[("2", "state", "pole")]
    assert sorted(table["split"]) == ["test", "test-fresh1-seed0"]
    assert list(table["episodes"]) == [5, 5]  # scored episodes only: each set's 1.0 m start left out


def board_row(agent, encoder, sr, lo, hi, builder="ground-truth", split="test", partial=False):
    return dict(agent=agent, agent_base=agent, builder=builder, encoder=encoder, SR=sr, SR_seed_lo=lo,
                SR_seed_hi=hi, split=split, partial=partial)


def test_the_floor_is_the_best_target_blind_graph_free_row_and_verdicts_need_apart_intervals():
    table = pd.DataFrame([
        board_row("oracle", "-", 1.0, 1.0, 1.0, builder="-"),                  # reads the target: never the floor
        board_row("prior-search (points=2)", "-", 0.30, 0.22, 0.38, builder="-"),
        board_row("dagger", "none", 0.20, 0.15, 0.26),
        board_row("dagger", "scene", 0.45, 0.40, 0.50),
        board_row("dagger", "target", 0.36, 0.30, 0.42),
        board_row("dagger", "attention", 0.10, 0.05, 0.15),
        board_row("spin", "-", 0.9, 0.8, 1.0, builder="-", partial=True),     # a partial set: not a floor
        board_row("dagger", "none", 0.50, 0.45, 0.55, split="val"),
    ])
    floor = stats.floor_columns(table)
    assert floor.loc[3, "floor"] == "prior-search (points=2) / - / -" and floor.loc[3, "floor_SR"] == 0.30
    assert list(floor["vs_floor"]) == ["", "", "", "above", "not apart", "below", "", ""]
    assert floor.loc[7, "floor"] == "dagger / ground-truth / none"  # each split its own floor


def test_v2_boards_count_scored_episodes_and_show_the_verdict():
    rows = []
    for config, encoder, agent, wins_far in (("g", "scene", "dagger", 1), ("s", "-", "spin", 0)):
        for layout in range(20):
            for level in (1.0, 1.5, 2.0):
                ok = 1 if level == 1.0 else int(wins_far and layout % 4 != 0)
                rows.append(dict(run_id=f"{config}-s0", episode_id=f"e{layout}-{level}", seed=0, layout=layout,
                                 start_distance=level, heading_error=0.3, success=ok, spl=0.5 * ok,
                                 collision=0, time_out=1 - ok, steps=100, agent=agent,
                                 builder="ground-truth" if encoder != "-" else "-", encoder=encoder,
                                 budget=1000 if agent == "dagger" else 0, standard_budget=1000 if agent == "dagger" else 0,
                                 protocol_version="2", track="state", task="pole", config_hash=config, split="test"))
    table = leaderboard_tables(pd.DataFrame(rows))[("2", "state", "pole")].set_index("config_hash")
    assert table.loc["s", "SR"] == 0.0 and table.loc["g", "SR"] == pytest.approx(0.75)  # the 1.0 m wins do not count
    assert table.loc["g", "vs_floor"] == "above" and table.loc["g", "floor"] == "spin / - / -"
    assert "| vs floor |" in markdown_table(table.reset_index())


def test_validity_lists_the_reference_family_and_takes_the_floor_as_their_best(tmp_path, monkeypatch):
    from sgbench.agents import prior_goal
    from sgbench.validity import measure_validity, write_validity

    monkeypatch.setattr(prior_goal, "PRIOR_LAYOUTS", 3)  # a cheap prior: which rows appear, not their SR
    settings = {"sweep": {"leg": 0.5}, "prior-search": {"points": 2, "n_layouts": 3}}
    summary, family = measure_validity("pole", split="val", records=tmp_path / "records", workers=1, progress=False,
                                       settings=settings, episodes=6)
    names = [a["agent"] for a in family]
    assert names[:5] == ["spin", "sweep", "prior-search", "prior-goal", "oracle"]
    assert "dagger none" in names and "sac-cirl none" in names  # the learned none rows of the committed records
    spin = family[0]
    assert spin["SR"] == 0.0 and spin["seeds"] == 1  # only the scored episodes count
    floor = [a for a in family if a["floor"]]
    assert len(floor) == 1 and floor[0]["agent"] != "oracle"
    assert floor[0]["SR"] == max(a["SR"] for a in family if a["agent"] != "oracle") == summary["floor_SR"]
    assert summary["scored"] == 5 and summary["episodes"] == 6
    md, = [p for p in write_validity([summary], family, tmp_path / "out") if p.suffix == ".md"]
    text = md.read_text()
    assert f"**{floor[0]['agent']}** (floor)" in text and "| pole | val | 5 (6) |" in text


def test_rows_recorded_from_uncommitted_code_are_marked():
    from sgbench.leaderboard import markdown_table

    rows = []
    for config, version in (("a", "0.1.0+abc1234"), ("b", "0.1.0+abc1234.dirty")):
        for e in range(4):
            rows.append(dict(run_id=f"{config}-s0", episode_id=f"e{e}", seed=0, layout=e, start_distance=2.0,
                             heading_error=0.3, success=e % 2, spl=0.5, collision=0, time_out=0, steps=100,
                             agent="random", builder="-", encoder="-", budget=0, standard_budget=0,
                             protocol_version="2", track="state", task="pole", config_hash=config, split="test",
                             code_version=version))
    table = leaderboard_tables(pd.DataFrame(rows))[("2", "state", "pole")].set_index("config_hash")
    assert not table.loc["a", "uncommitted"] and table.loc["b", "uncommitted"]
    lines = markdown_table(table.reset_index()).splitlines()[2:]
    assert sum("| 1 ◊ |" in line for line in lines) == 1
