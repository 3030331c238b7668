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
    assert r.one_seed and r.basis.startswith("episodes only (1 seed;")
    assert 0.6 < (r.SR_hi - r.SR_lo) / wilson_width(frame) < 1.3  # 300 Bernoulli trials either way


def reference_replicates(arr, reps, seed):
    """The two-way bootstrap written plainly, one replicate and one seed slot at a time, from the
    same random draws as :func:`stats.bootstrap_per_seed_rates` (the test's reference)."""
    rng_clusters = np.random.default_rng(stats.cluster_seed(arr.clusters, arr.strata))
    weights = np.zeros((reps, arr.n_clusters))
    for h in np.unique(arr.strata):
        members = np.flatnonzero(arr.strata == h)
        weights[:, members] = rng_clusters.multinomial(len(members), [1 / len(members)] * len(members), size=reps)
    slots = np.random.default_rng(seed).integers(0, len(arr.seeds), size=(reps, len(arr.seeds)))
    out = np.zeros((reps, len(arr.seeds)))
    for r in range(reps):
        for j, s in enumerate(slots[r]):
            per_stratum = []
            for h in np.unique(arr.strata):
                wins = total = 0.0
                for e in range(arr.scores.shape[1]):
                    if arr.strata[arr.clusters[e]] == h:
                        wins += weights[r, arr.clusters[e]] * arr.scores[s, e]
                        total += weights[r, arr.clusters[e]]
                per_stratum.append(wins / total)
            out[r, j] = np.mean(per_stratum)
    return out


def layout_records(per_seed_sr, layout_sr, config="cfg", encoder="scene", agent="dagger", per_layout=5, seed=0,
                   split="test"):
    """v2-like records: every seed plays the same ``per_layout`` episodes on each layout; episode e of
    layout l succeeds with probability per_seed_sr[s] * layout_sr[l] / mean(layout_sr) (clipped)."""
    rng = np.random.default_rng(seed)
    layout_sr = np.asarray(layout_sr, dtype=float)
    rows = []
    for s, sr in enumerate(per_seed_sr):
        for li, lsr in enumerate(layout_sr):
            p = float(np.clip(sr * lsr / layout_sr.mean(), 0, 1))
            for k in range(per_layout):
                ok = int(rng.uniform() < p)
                rows.append(dict(run_id=f"{config}-s{s}", episode_id=f"t-{li:03d}-{k}", seed=s, layout=1000 + li,
                                 start_distance=LEVELS[1 + k % 5], heading_error=0.5, success=ok, spl=0.5 * ok,
                                 collision=1 - ok, time_out=0, steps=100, agent=agent, builder="ground-truth",
                                 encoder=encoder, budget=1000, standard_budget=1000, protocol_version="2",
                                 track="state", task="pole", config_hash=config, split=split))
    return pd.DataFrame(rows)


def test_the_two_way_bootstrap_equals_its_plain_reference():
    v2 = layout_records([0.6, 0.4, 0.7], [0.2, 0.9, 0.5, 0.7, 0.1, 0.6, 0.8, 0.3])
    arr = stats.score_array(v2)
    assert arr.by_layout and arr.scores.shape == (3, 40) and arr.n_clusters == 8
    np.testing.assert_allclose(stats.bootstrap_per_seed_rates(arr, 60, seed=5), reference_replicates(arr, 60, 5))
    v1 = records([0.9, 0.6], per_bin=6)  # no layouts: each episode its own cluster, strata the distance bins
    arr = stats.score_array(v1)
    assert not arr.by_layout and arr.levels == LEVELS and arr.n_clusters == 36
    np.testing.assert_allclose(stats.bootstrap_per_seed_rates(arr, 40, seed=3), reference_replicates(arr, 40, 3))


def test_the_interval_matches_the_known_variance_of_a_crossed_design():
    """Synthetic data with a known answer: x[s, l] = mu + a_s + b_l + e (one value per seed and layout,
    a, b, e normal). The variance of the grand mean is var_a / S + var_b / L + var_e / (S L); the
    two-way bootstrap's spread of SR* estimates it (Owen 2007: within its mild upward bias)."""
    rng = np.random.default_rng(0)
    S, L, sd_a, sd_b, sd_e = 30, 60, 0.10, 0.10, 0.02
    truth = np.sqrt(sd_a**2 / S + sd_b**2 / L + sd_e**2 / (S * L))
    ratios = []
    for rep in range(20):
        x = 0.5 + rng.normal(0, sd_a, (S, 1)) + rng.normal(0, sd_b, (1, L)) + rng.normal(0, sd_e, (S, L))
        frame = pd.DataFrame([dict(seed=s, episode_id=f"e{l:03d}", layout=l, start_distance=2.0, success=x[s, l])
                              for s in range(S) for l in range(L)])
        r = stats.seed_aware(frame, seed=rep, reps=1000)
        ratios.append(r.replicates.mean(axis=1).std() / truth)
    assert 0.85 < np.median(ratios) < 1.2


def test_layouts_that_differ_widen_the_interval_beyond_the_episode_bootstrap():
    frame = layout_records([0.6, 0.6, 0.6], np.linspace(0.05, 0.95, 40))
    by_layout = stats.seed_aware(frame, reps=1000)
    by_episode = stats.seed_aware(frame.drop(columns="layout"), reps=1000)
    assert by_layout.basis == "seeds x layouts (40 layouts)"
    assert (by_layout.SR_hi - by_layout.SR_lo) > 1.2 * (by_episode.SR_hi - by_episode.SR_lo)
    one = stats.seed_aware(frame[frame["seed"] == 0], reps=300)
    assert one.one_seed and one.basis == "layouts only (1 seed; 40 layouts)"


def test_rows_on_the_same_episodes_share_their_layout_draws():
    x = stats.score_array(layout_records([0.8, 0.7], np.linspace(0.1, 0.9, 10), config="x", seed=1))
    y = stats.score_array(layout_records([0.3, 0.2, 0.4], np.linspace(0.1, 0.9, 10), config="y", seed=2))
    assert stats.cluster_seed(x.clusters, x.strata) == stats.cluster_seed(y.clusters, y.strata)


def test_the_vectorised_iqm_and_improvement_are_rliables():
    from rliable import metrics

    reps = np.random.default_rng(0).uniform(size=(50, 5))
    other = np.random.default_rng(1).uniform(size=(50, 3)).round(1)
    np.testing.assert_allclose(stats._iqm_rows(reps), [metrics.aggregate_iqm(r[:, None]) for r in reps])
    np.testing.assert_allclose(stats._improvement_rows(reps.round(1), other),
                               [metrics.probability_of_improvement(a[:, None], b[:, None])
                                for a, b in zip(reps.round(1), other)])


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
    assert stats.score_array(pd.concat([full, half])).scores.shape == (2, 150)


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
