"""Seed-aware statistics (sgbench.stats): intervals that widen when training seeds disagree,
IQM over seeds, the probability of improvement over `none`, and their place on the leaderboard."""

import numpy as np
import pandas as pd
import pytest

from sgbench import stats
from sgbench.leaderboard import leaderboard_tables, markdown_table, write_leaderboard
from sgbench.protocol import wilson_interval

LEVELS = (1.0, 1.5, 2.0, 2.4, 2.7, 3.0)


def records(per_seed_sr, config="cfg", encoder="scene", builder="ground-truth", agent="sac-cirl", per_bin=50,
            split=None, layout_seed=0):
    """Per-episode records of one configuration: seed s succeeds in exactly round(sr * per_bin)
    episodes of every distance bin, which ones drawn at random (seeded)."""
    rng = np.random.default_rng(layout_seed)
    rows = []
    for seed, sr in enumerate(per_seed_sr):
        for b, level in enumerate(LEVELS):
            wins = set(rng.choice(per_bin, int(round(sr * per_bin)), replace=False).tolist())
            for k in range(per_bin):
                rows.append(dict(run_id=f"{config}-s{seed}", episode_id=f"pole-{b * per_bin + k:04d}", seed=seed,
                                 start_distance=level, heading_error=0.5, success=int(k in wins), spl=0.7 * (k in wins),
                                 collision=int(k not in wins), time_out=0, steps=100, agent=agent, builder=builder,
                                 encoder=encoder, budget=1000, standard_budget=1000, protocol_version="1",
                                 track="state", task="pole", config_hash=config, split=split))
    return pd.DataFrame(rows)


def wilson_width(frame):
    lo, hi = wilson_interval(int(frame["success"].sum()), len(frame))
    return hi - lo


def test_seeds_that_disagree_widen_the_interval_far_beyond_wilsons():
    frame = records([0.9, 0.5])
    r = stats.seed_aware(frame)
    assert r.SR == pytest.approx(0.7) and r.seeds == 2 and r.basis.startswith("seeds x episodes")
    assert (r.SR_hi - r.SR_lo) > 4 * wilson_width(frame)  # the pooled 600 episodes claim about +-3.7 points
    assert r.SR_lo < 0.56 and r.SR_hi > 0.84  # the replicates that draw one seed twice reach either seed's SR


def test_seeds_that_agree_give_about_the_episode_level_width():
    frame = records([0.8, 0.8, 0.8])
    r = stats.seed_aware(frame)
    assert 0.6 < (r.SR_hi - r.SR_lo) / wilson_width(frame) < 1.3
    assert r.SR_lo < 0.8 < r.SR_hi


def test_one_seed_is_episodes_only_and_says_so():
    frame = records([0.6])
    r = stats.seed_aware(frame)
    assert r.one_seed and r.basis.startswith("episodes only (1 seed)")
    assert 0.6 < (r.SR_hi - r.SR_lo) / wilson_width(frame) < 1.3  # 300 Bernoulli trials either way


def test_the_interval_is_rliables_stratified_bootstrap_over_seeds_and_episodes():
    from rliable.library import get_interval_estimates

    frame = records([0.9, 0.6, 0.75])
    arr = stats.score_array(frame)
    assert arr.scores.shape == (50, 3, 6) and arr.levels == LEVELS and arr.seeds == (0, 1, 2)
    assert arr.scores[:, 1, :].mean() == pytest.approx(0.6)  # axis 1 is the seed
    r = stats.seed_aware(frame, seed=7, reps=300)
    np.random.seed(7)  # rliable 1.2.0 draws from numpy's global generator
    _, ci = get_interval_estimates({"x": arr.scores}, lambda s: np.array([s.mean()]), task_bootstrap=True, reps=300)
    assert (r.SR_lo, r.SR_hi) == pytest.approx(tuple(ci["x"].ravel()))


def test_the_bootstrap_is_seeded_and_leaves_numpys_global_generator_alone():
    frame = records([0.9, 0.5, 0.7])
    np.random.seed(123)
    before = np.random.get_state()[1].copy()
    a, b = stats.seed_aware(frame, reps=300), stats.seed_aware(frame, reps=300)
    assert np.array_equal(np.random.get_state()[1], before)
    assert (a.SR_lo, a.SR_hi, a.IQM_lo, a.IQM_hi) == (b.SR_lo, b.SR_hi, b.IQM_lo, b.IQM_hi)
    assert np.array_equal(a.replicates, b.replicates)


def test_record_order_changes_no_number():
    frame = pd.concat([records([0.9, 0.5, 0.7], config="a"), records([0.3, 0.35, 0.2], config="n", encoder="none"),
                       records([1.0], config="o", agent="oracle", encoder="-", builder="-")], ignore_index=True)
    shuffled = frame.sample(frac=1.0, random_state=3).reset_index(drop=True)
    cols = ["SR", "SR_lo", "SR_hi", "SR_seed_lo", "SR_seed_hi", "IQM", "IQM_lo", "IQM_hi", "P_gt_none",
            "P_gt_none_lo", "P_gt_none_hi", "config_hash"]
    pd.testing.assert_frame_equal(leaderboard_tables(frame)[("1", "state", "pole")][cols],
                                  leaderboard_tables(shuffled)[("1", "state", "pole")][cols])


def test_iqm_trims_a_stray_seed():
    r = stats.seed_aware(records([0.1, 0.8, 0.8, 0.8, 0.8]), reps=300)
    assert r.SR == pytest.approx(0.66) and r.IQM == pytest.approx(0.8)
    assert stats.seed_aware(records([0.5, 0.7, 0.9]), reps=300).IQM == pytest.approx(0.7)  # below 4 seeds: the mean


def test_identical_agents_are_a_coin_flip():
    x = stats.seed_aware(records([0.8, 0.7, 0.75]), seed=1)
    y = stats.seed_aware(records([0.8, 0.7, 0.75]), seed=2)
    p, lo, hi = stats.probability_of_improvement(x, y)
    assert p == 0.5 and lo < 0.35 and hi > 0.65
    assert np.mean([lo, hi]) == pytest.approx(0.5, abs=0.15)


def test_a_clearly_better_agent_almost_surely_improves():
    better = stats.seed_aware(records([0.95, 0.92, 0.9]), seed=1)
    worse = stats.seed_aware(records([0.3, 0.35, 0.25]), seed=2)
    assert stats.probability_of_improvement(better, worse) == pytest.approx((1.0, 1.0, 1.0))
    assert stats.probability_of_improvement(worse, better) == pytest.approx((0.0, 0.0, 0.0))


def test_one_seed_each_leaves_the_comparison_open_when_close():
    x = stats.seed_aware(records([0.72]), seed=1)
    y = stats.seed_aware(records([0.70]), seed=2)
    p, lo, hi = stats.probability_of_improvement(x, y)
    assert p == 1.0 and (lo, hi) == (0.0, 1.0)  # the episodes alone cannot tell 72% from 70%


def test_partial_seeds_use_the_episodes_every_seed_played():
    full, half = records([0.8], config="c"), records([0.4], config="c").assign(seed=1, run_id="c-s1")
    half = half[half["episode_id"] < "pole-0150"]  # bins 1.0, 1.5, 2.0 only
    r = stats.seed_aware(pd.concat([full, half]), reps=300)
    assert "on the 150 episodes every seed played (150 records left out)" in r.basis
    assert stats.score_array(pd.concat([full, half])).scores.shape == (50, 2, 3)


def test_none_reference_is_builder_independent_and_per_split():
    table = pd.DataFrame(dict(
        agent=["sac-cirl"] * 5 + ["oracle"], budget=[1000] * 6,
        builder=["ground-truth", "noisy", "-", "ground-truth", "-", "-"],
        encoder=["scene", "target", "none", "scene", "none", "-"],
        split=["test", "test", "test", "val", "val", "test"]))
    assert stats.graph_free_reference(table, 0) == 2 and stats.graph_free_reference(table, 1) == 2
    assert stats.graph_free_reference(table, 3) == 4  # the val row against val's none, never test's
    assert stats.graph_free_reference(table, 2) is None and stats.graph_free_reference(table, 5) is None
    table.loc[2, "builder"] = "ground-truth"  # v1: the none row recorded a builder; it is still the only one
    assert stats.graph_free_reference(table, 1) == 2


def test_val_and_test_rows_never_pool_rank_or_compare(monkeypatch):
    monkeypatch.setattr(stats, "REPS", 300)
    frame = pd.concat([records([0.9, 0.85], config="a", split="test"), records([0.3, 0.2], config="n", encoder="none",
                                                                               builder="-", split="test"),
                       records([0.5, 0.4], config="a", split="val", layout_seed=1),
                       records([0.9, 0.95], config="n", encoder="none", builder="-", split="val", layout_seed=1)],
                      ignore_index=True)
    table = leaderboard_tables(frame)[("1", "state", "pole")]
    assert list(table["split"]) == ["test", "test", "val", "val"]  # test first, each split ranked on its own
    assert list(table["episodes"]) == [600] * 4
    test_scene, val_scene = table.iloc[0], table[(table["split"] == "val") & (table["encoder"] == "scene")].iloc[0]
    assert test_scene["P_gt_none"] == 1.0 and val_scene["P_gt_none"] == 0.0
    assert "| split |" in markdown_table(table) and "| val |" in markdown_table(table)
    v1 = leaderboard_tables(frame[frame["split"] == "test"].assign(split=None))[("1", "state", "pole")]  # v1: NULL
    assert "split" not in v1 and len(v1) == 2


def test_leaderboard_tables_and_files_carry_the_seed_aware_columns(tmp_path, monkeypatch):
    monkeypatch.setattr(stats, "REPS", 300)
    frame = pd.concat([records([0.95, 0.9, 0.93], config="a"), records([0.3, 0.35, 0.25], config="n", encoder="none"),
                       records([0.5], config="o", agent="random", encoder="-", builder="-")],
                      ignore_index=True).drop(columns="split")
    write_leaderboard(frame, tmp_path / "board")
    csv = pd.read_csv(tmp_path / "board" / "pole-state-v1.csv").set_index("encoder")
    for col in ("SR_lo", "SR_hi", "SR_seed_lo", "SR_seed_hi", "seed_aware_basis", "IQM", "IQM_lo", "IQM_hi",
                "P_gt_none", "P_gt_none_lo", "P_gt_none_hi", "none_config_hash", "config_hash"):
        assert col in csv.columns, col
    assert "split" not in csv.columns  # v1 records: no split column
    assert csv.loc["scene", "P_gt_none"] == 1.0 and csv.loc["scene", "none_config_hash"] == "n"
    assert pd.isna(csv.loc["none", "P_gt_none"]) and pd.isna(csv.loc["-", "P_gt_none"])
    assert csv.loc["scene", "SR_seed_lo"] <= csv.loc["scene", "SR"] <= csv.loc["scene", "SR_seed_hi"]
    md = (tmp_path / "board" / "pole-state-v1.md").read_text()
    header = md.splitlines()[0]
    assert "| SR (95% CI) | SR [seed-aware 95%] | IQM | P(> none) |" in header
    scene = next(line for line in md.splitlines() if "| scene |" in line)
    cells = [c.strip() for c in scene.split("|")[1:-1]]
    at = header.split("|")[1:-1]
    assert cells[[h.strip() for h in at].index("P(> none)")] == "1.00 [1.00, 1.00]"
    assert "§" in next(line for line in md.splitlines() if "| random |" in line)  # one seed: episodes only
    readme = (tmp_path / "board" / "README.md").read_text()
    assert "seed-aware 95%" in readme and "probability of improvement" in readme


def test_a_swept_row_is_compared_with_the_none_of_the_agent_it_is(monkeypatch):
    """A robustness level (dagger trained on ground truth, playing noisy graphs) gets P(> none)
    against the same agent's ordinary `none` row: what it was trained on does not make it another agent."""
    monkeypatch.setattr(stats, "REPS", 300)
    swept = records([0.9, 0.8], config="s", agent="dagger", builder="noisy", split="test").assign(
        agent_options='{"train_builder": "ground-truth"}', builder_options='{"level": 1.0}')
    none = records([0.3, 0.2], config="n", agent="dagger", encoder="none", split="test").assign(
        agent_options="", builder_options="")
    other = records([0.95, 0.9], config="o", agent="dagger", encoder="none", split="test").assign(
        agent_options='{"bc_weight": 0.0}', builder_options="")  # another configuration of the agent: never the reference
    table = leaderboard_tables(pd.concat([swept, none, other], ignore_index=True))[("1", "state", "pole")]
    row = table[table["config_hash"] == "s"].iloc[0]
    assert row["agent"] == 'dagger (train_builder="ground-truth")' and row["none_config_hash"] == "n"
    assert row["P_gt_none"] == 1.0


def test_the_v1_board_sets_the_papers_tables_beside_its_rows(tmp_path, monkeypatch):
    """`paper-tables.md`: each Table II/III row beside the standard v1 ground-truth row of each agent
    at the same distance, with a seed-aware interval; a row the board lacks says 'not run'; a
    non-standard configuration (agent options) or other graphs never stand in for it."""
    from sgbench.paper import paper_comparison

    monkeypatch.setattr(stats, "REPS", 300)
    scene = records([0.8, 0.6], config="s", agent="sac-cirl")
    none = records([0.4, 0.5], config="n", agent="sac-cirl", encoder="none")
    dagger = records([0.9, 0.9, 0.9], config="d", agent="dagger")
    tuned = records([0.1, 0.1], config="t", agent="dagger", encoder="none").assign(agent_options='{"bc_weight": 0}')
    noisy = records([0.0, 0.0], config="y", agent="dagger", encoder="none", builder="noisy")
    frame = pd.concat([scene, none, dagger, tuned, noisy], ignore_index=True).drop(columns="split")
    frame["agent_options"] = frame["agent_options"].fillna("{}")
    table = paper_comparison(frame)
    pole = table[table["task"] == "pole"].set_index(["encoder", "distance"])
    assert list(pole.index) == [("scene", 2.0), ("scene", 2.4), ("none", 2.0), ("none", 2.4)]
    assert pole.loc[("scene", 2.0), "paper"] == 0.75 and pole.loc[("none", 2.4), "paper"] == 0.52
    assert pole.loc[("scene", 2.0), "sac-cirl"] == pytest.approx(0.7) and pole.loc[("scene", 2.0), "sac-cirl_seeds"] == 2
    lo, hi = pole.loc[("scene", 2.0), ["sac-cirl_lo", "sac-cirl_hi"]]
    assert lo < 0.7 < hi and hi - lo > 0.1  # the seeds disagree (0.8 vs 0.6): wider than the episodes alone
    assert pole.loc[("scene", 2.4), "dagger"] == pytest.approx(0.9) and pole.loc[("scene", 2.4), "dagger_seeds"] == 3
    assert pole.loc[("none", 2.0), "dagger_seeds"] == 0  # only a tuned and a noisy dagger `none`: not the row
    assert (table[table["task"] != "pole"][["sac-cirl_seeds", "dagger_seeds"]] == 0).all().all()
    write_leaderboard(frame, tmp_path / "board")
    md = (tmp_path / "board" / "paper-tables.md").read_text()
    assert "| II | simple stage, without the control module | RL with scene graph | `pole` | `scene` | 2 | 75 | 70.0 [" in md
    assert "| SGN-CIRL (ground truth graphs) | `random-chairs` | `scene` | 3 | 82 | not run | not run |" in md
    assert "Beside the paper's Tables II and III" in (tmp_path / "board" / "README.md").read_text()
    write_leaderboard(frame.assign(protocol_version="2", split="test"), tmp_path / "v2")  # v2 records: no such table
    assert not (tmp_path / "v2" / "paper-tables.md").exists()
    write_leaderboard(pd.DataFrame(), tmp_path / "empty")  # no records at all (an empty folder): a board that says so
    assert "No records yet." in (tmp_path / "empty" / "README.md").read_text()
