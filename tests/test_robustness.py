"""Issue 19: the noisy builder's level and per-layout mode, per-episode graph quality in the records,
`sgbench robustness` (a sweep that resumes) and the leaderboard's robustness board."""

from __future__ import annotations

import hashlib
import json
import os
import sqlite3
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pandas as pd
import pytest

from sgbench.records import GRAPH_QUALITY_COLUMNS

TINY = dict(learning_starts=100, buffer_size=5000, checkpoint_every=150, batch_size=32, net_arch=[32, 32],
            distill_steps=40, distill_net_arch=[32, 32])


# ---------------------------------------------------------------------------- helpers
def _view(task="two-wall", layout=2_000_000, target=0, protocol=2):
    from sgbench.builders import SceneView
    from sgbench.sim.layouts import make_layout
    from sgbench.sim.tasks import get_task_spec

    spec = get_task_spec(task, protocol)
    if spec.has_layouts:
        spec = make_layout(spec, layout)
    return SceneView(spec, target, 0 if spec.chair_configs else None)


def _graph(view, seed=0, **options):
    from sgbench.builders import build_graph, make_builder
    from sgbench.text import make_text_encoder

    return build_graph(view, make_builder("noisy", **options), make_text_encoder("hashing"), "hashing", seed=seed,
                       cache=None)


def _digest(graph) -> str:
    rows = [[n.tag, n.object_id, n.center.tolist(), n.extent.tolist(), float(n.confidence)] for n in graph.nodes]
    return hashlib.sha256(json.dumps(rows).encode()).hexdigest()


def _nodes(graph) -> dict:
    return {n.object_id: (n.tag, n.center.tolist(), n.extent.tolist()) for n in graph.nodes if n.object_id}


@pytest.fixture
def graph_goal(scratch_registries):
    """A fast graph agent: the oracle's planner aimed at the graph's most confident node tagged as
    the target (so its SR falls as the graph misses or mislabels the target), else at the room's
    centre; with encoder none it ignores the graph (always the room's centre): graph-free."""
    from sgbench.agents import register_agent
    from sgbench.agents.oracle import OracleAgent
    from sgbench.planning import planner_for

    @register_agent("graph-goal-test")
    class GraphGoal(OracleAgent):
        uses_graph = True

        def __init__(self, env, seed=0, encoder="none", encoder_options=None):
            super().__init__(env, seed=seed)
            self.graph_env, self.graph_free = env, encoder == "none"

        def _episode(self, info):
            scene = self.env.unwrapped.scene_spec
            nodes = [n for n in self.graph_env.observed_graph.nodes if n.tag == scene.target_object.tag]
            if self.graph_free or not nodes:
                x, y = (v / 2 for v in scene.room.size)
            else:
                x, y = (float(v) for v in max(nodes, key=lambda n: n.confidence).center[:2])
            guess = scene.targets[0].model_copy(update=dict(position=[x, y, scene.targets[0].position[2]]))
            spec = scene.model_copy(update=dict(targets=[guess], layout=None))
            spec.__dict__.pop("content_hash", None)
            with warnings.catch_warnings():  # a guess on a table: plan to the nearest free cell
                warnings.simplefilter("ignore", RuntimeWarning)
                self.planner = planner_for(spec, info.get("chair_config"), goal_margin=self.goal_margin)
            self._label_paths, self._target_index, self._target_xy = {}, 0, np.array([x, y])

    return "graph-goal-test"


def _records(db) -> pd.DataFrame:
    conn = sqlite3.connect(db)
    try:
        return pd.read_sql_query("SELECT * FROM episodes JOIN runs USING (run_id) ORDER BY run_id, episode_id", conn)
    finally:
        conn.close()


# ---------------------------------------------------------------------------- the noisy builder
def test_level_scales_every_kind_of_noise_and_level_0_is_the_ground_truth():
    from sgbench.builders import build_graph, make_builder
    from sgbench.text import make_text_encoder

    b = make_builder("noisy", level=2)
    assert (b.center_std, b.extent_std, b.miss_prob, b.false_positives, b.label_confusion) == \
        pytest.approx((0.2, 0.3, 0.2, 1.0, 0.1))
    assert make_builder("noisy", level=20, miss_prob=0.1).miss_prob == 1.0  # probabilities stop at 1
    view = _view()
    truth = build_graph(view, make_builder("ground-truth"), make_text_encoder("hashing"), "hashing", cache=None)
    for noise in ("per-episode", "per-layout"):
        zero = _graph(view, seed=3, level=0, noise=noise)
        assert _nodes(zero) == _nodes(truth) and len(zero.nodes) == len(truth.nodes)
    for bad in (dict(level=-1), dict(level="high"), dict(level=float("nan")), dict(level=True), dict(noise="often")):
        with pytest.raises(ValueError, match="noisy builder"):
            make_builder("noisy", **bad)


def test_per_episode_mode_is_todays_builder_and_varies_by_episode():
    from sgbench.builders import GraphCache, make_builder

    view = _view()
    assert make_builder("noisy").stochastic and make_builder("noisy", noise="per-episode").stochastic
    for seed in range(5):  # the default options, level 1 and per-episode spelled out: the same draws
        assert _digest(_graph(view, seed)) == _digest(_graph(view, seed, level=1.0, noise="per-episode"))
    assert len({_digest(_graph(view, seed)) for seed in range(5)}) == 5
    per_layout = make_builder("noisy", noise="per-layout")
    assert not per_layout.stochastic  # the cache (and graph-quality) see one graph per scene
    assert GraphCache.key(view, per_layout, "hashing", 1) == GraphCache.key(view, per_layout, "hashing", 2)


def test_per_layout_mode_one_graph_per_layout_in_any_episode_and_process():
    view = _view(layout=2_000_003, target=1)
    graphs = [_graph(view, seed, noise="per-layout") for seed in (0, 1, 12345)]
    assert len({_digest(g) for g in graphs}) == 1  # the episode seed plays no part
    # another process (another hash seed, fresh caches): the same graph
    code = (f"import sys; sys.path.insert(0, {str(Path(__file__).parent)!r}); "
            "from test_robustness import _view, _graph, _digest; "
            "print(_digest(_graph(_view(layout=2_000_003, target=1), 99, noise='per-layout')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                         env=dict(os.environ, PYTHONHASHSEED="7"))
    assert out.stdout.strip().splitlines()[-1] == _digest(graphs[0])
    # other layouts: other graphs
    others = {_digest(_graph(_view(layout=2_000_000 + k), 0, noise="per-layout")) for k in range(4)}
    assert len(others) == 4
    # one detector run per layout: the walls and furniture keep their boxes whichever target an episode has
    a, b = (_nodes(_graph(_view(layout=2_000_003, target=t), 0, noise="per-layout")) for t in (0, 2))
    shared = set(a) & set(b) - {"target"}
    assert shared and all(a[k] == b[k] for k in shared)


def test_per_layout_levels_degrade_one_graph_monotonically():
    view = _view(task="random-chairs", layout=2_000_005)
    found = [set(_nodes(_graph(view, 0, noise="per-layout", level=lv))) for lv in (0, 1, 2, 4)]
    assert all(later <= earlier for earlier, later in zip(found, found[1:]))  # a miss stays a miss
    assert found[-1] < found[0]
    fps = [sum(n.object_id is None for n in _graph(view, 0, noise="per-layout", level=lv).nodes)
           for lv in (0, 1, 2, 4, 8)]
    assert fps[0] == 0 and fps == sorted(fps)


# ---------------------------------------------------------------------------- per-episode graph quality
def test_episode_records_carry_the_quality_of_their_graph(tmp_path, graph_goal):
    from sgbench.evaluate import EvalConfig, evaluate

    common = dict(task="two-wall", protocol=2, split="test", text_encoder="hashing", episodes=3, out=str(tmp_path))
    evaluate(EvalConfig(agent=graph_goal, encoder="scene", **common), progress=False, log=lambda m: None)
    evaluate(EvalConfig(agent=graph_goal, encoder="scene", builder="noisy", builder_options=dict(level=1.5),
                        **common), progress=False, log=lambda m: None)
    evaluate(EvalConfig(agent="oracle", **common), progress=False, log=lambda m: None)
    frame = _records(tmp_path / "records.sqlite")
    truth, noisy, oracle = (frame[frame["builder"] == b] for b in ("ground-truth", "noisy", "-"))
    assert len(truth) == len(noisy) == len(oracle) == 3
    for column in GRAPH_QUALITY_COLUMNS:
        assert (truth[column] == 1.0).all(), column  # ground truth scores exactly 1
        assert noisy[column].between(0, 1).all() and noisy[column].notna().all(), column
        assert oracle[column].isna().all(), column  # no graph: NULL
    assert (noisy["graph_node_recall"] < 1).any() and (noisy["graph_miou"] < 1).any()


def test_episode_quality_is_what_graph_quality_scores_and_is_computed_once(monkeypatch):
    import sgbench.quality as quality

    view = _view(layout=2_000_009)
    graph = _graph(view, 4)
    expected = quality.score_graph(graph, view)
    calls = []
    real = quality.score_graph
    monkeypatch.setattr(quality, "score_graph", lambda *a, **k: calls.append(1) or real(*a, **k))
    key = "test-key-" + _digest(graph)
    first = quality.episode_graph_quality(graph, view, key)
    again = quality.episode_graph_quality(graph, view, key)
    assert first == again and len(calls) == 1
    assert first == {c: pytest.approx(expected[m]) for c, m in quality.EPISODE_METRICS.items()}


def test_an_old_database_adopts_the_quality_columns(tmp_path):
    from sgbench.records import SCHEMA, RecordStore

    old = "\n".join(line for line in SCHEMA.splitlines() if not line.strip().startswith("graph_"))
    db = tmp_path / "records.sqlite"
    conn = sqlite3.connect(db)
    conn.executescript(old)
    conn.execute("INSERT INTO meta VALUES ('protocol_version', '2')")
    conn.commit()
    conn.close()
    with RecordStore(db, "2") as store:
        columns = {r[1] for r in store.conn.execute("PRAGMA table_info(episodes)")}
    assert set(GRAPH_QUALITY_COLUMNS) <= columns
    RecordStore(db, "2").close()  # opened again: nothing to add


# ---------------------------------------------------------------------------- sgbench robustness
def test_robustness_sweeps_the_levels_and_resumes(tmp_path, graph_goal, capsys):
    from sgbench.cli import main

    out = tmp_path / "rob"
    args = ["robustness", "--task", "two-wall", "--agent", graph_goal, "--encoder", "scene", "--levels", "0,2",
            "--text-encoder", "hashing", "--out", str(out), "--quiet"]
    assert main(args + ["--episodes", "2"]) == 0
    first = _records(out / "records.sqlite")
    assert len(first) == 4
    assert main(args + ["--episodes", "3"]) == 0  # resumed: only the episode each level lacks is played
    frame = _records(out / "records.sqlite")
    assert len(frame) == 6 and frame["run_id"].nunique() == 2
    kept = frame.merge(first[["run_id", "episode_id", "recorded_at"]], on=["run_id", "episode_id"])
    assert (kept["recorded_at_x"] == kept["recorded_at_y"]).all()
    options = sorted(json.loads(o)["level"] for o in frame.drop_duplicates("run_id")["builder_options"])
    assert options == [0.0, 2.0]
    assert {json.loads(o)["noise"] for o in frame["builder_options"]} == {"per-layout"}
    assert set(frame["protocol_version"]) == {"2"} and set(frame["split"]) == {"test"}
    by_level = frame.assign(level=frame["builder_options"].map(lambda o: json.loads(o)["level"]))
    assert (by_level[by_level["level"] == 0]["graph_node_recall"] == 1.0).all()
    assert by_level[by_level["level"] == 2]["graph_node_recall"].mean() < 0.6
    text = capsys.readouterr().out
    assert "graph_node_recall" in text and "level" in text


@pytest.mark.parametrize("change, message", [
    (["--levels", "0,x"], "--levels"), (["--levels", "1"], "at least two"), (["--levels", "0,-1"], ">= 0"),
    (["--levels", "1,1"], "repeated"), (["--agent", "oracle"], "reads no scene graph"),
    (["--builder", "ground-truth"], "bad options"), (["--builder-opt", "level=1"], "--levels"),
    (["--encoder", "nope"], "nope"), (["--noise", "sometimes"], None)])
def test_robustness_refuses_bad_input_before_writing(tmp_path, graph_goal, capsys, change, message):
    from sgbench.cli import main

    out = tmp_path / "rob"
    args = ["robustness", "--task", "two-wall", "--agent", graph_goal, "--encoder", "scene", "--text-encoder",
            "hashing", "--out", str(out), "--quiet"]
    for i in range(0, len(change), 2):
        if change[i] in args:
            args[args.index(change[i]) + 1] = change[i + 1]
        else:
            args += change[i:i + 2]
    if message is None:  # argparse's own refusal
        with pytest.raises(SystemExit) as exc:
            main(args)
        assert exc.value.code == 2
    else:
        assert main(args) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and message in err[0] and err[0].startswith("sgbench robustness: error:")
    assert not out.exists()


def test_robustness_trains_once_and_plays_that_checkpoint_at_every_level(tmp_path):
    from sgbench.evaluate import EvalConfig
    from sgbench.robustness import robustness, sweep_base

    config = EvalConfig(task="two-wall", agent="dagger", encoder="scene", builder="noisy", text_encoder="hashing",
                        budget=300, hyper=dict(TINY), episodes=2, out=str(tmp_path / "rob"))
    base = sweep_base(config)
    assert base.train_builder == "ground-truth" and (base.protocol, base.split) == (2, "test")
    table = robustness(base, (0.0, 1.0), progress=False, log=lambda m: None)
    frame = _records(tmp_path / "rob" / "records.sqlite")
    scored = frame[frame["start_distance"] > 1.1 + 0.25]  # two-wall's success distance + the scoring margin
    assert len(frame) == 4 and 0 < len(scored) < len(frame)
    assert list(table["level"]) == [0.0, 1.0] and (table["episodes"] == len(scored) // 2).all()  # as the board
    assert frame["checkpoint"].nunique() == 1 and frame["run_id"].nunique() == 2
    assert len(list((tmp_path / "rob" / "checkpoints").iterdir())) == 1  # one training run
    options = json.loads(frame["agent_options"].iloc[0])
    assert options["train_builder"] == "ground-truth"  # trained on ground truth, evaluated on noisy graphs
    assert set(frame["builder"]) == {"noisy"}
    # its checkpoint swept again: the sidecar says what it was trained on
    again = sweep_base(EvalConfig(task="two-wall", agent="dagger", encoder="scene", builder="noisy",
                                  text_encoder="hashing", checkpoint=frame["checkpoint"].iloc[0], episodes=2,
                                  out=str(tmp_path / "rob")))
    assert again.train_builder == "ground-truth" and again.train_builder_options == {}
    table = robustness(again, (0.0, 1.0), progress=False, log=lambda m: None)
    assert len(_records(tmp_path / "rob" / "records.sqlite")) == 4  # the same runs: nothing new to play


# ---------------------------------------------------------------------------- the board
def _synthetic(curves: dict, none_sr: float | None, seeds=(0, 1), n=200, task="two-wall") -> pd.DataFrame:
    """Records of ``curves`` ({encoder: [(level, SR, node recall, mIoU), ...]}) and a ``none`` row."""
    rows = []

    def add(encoder, builder, options, sr, recall, miou):
        config = hashlib.sha256(json.dumps([encoder, builder, options]).encode()).hexdigest()[:16]
        k = int(round(sr * n))
        for seed in seeds:
            for i in range(n):
                rows.append(dict(run_id=f"{config}-s{seed}", episode_id=f"{task}-test-{i:04d}", config_hash=config,
                                 protocol_version="2", track="state", task=task, split="test", agent="dagger",
                                 agent_options=json.dumps({"train_builder": "ground-truth"} if builder == "noisy"
                                                          else {}),
                                 builder=builder, builder_options=json.dumps(options), encoder=encoder,
                                 encoder_options="{}", text_encoder="minilm", seed=seed, budget=1000,
                                 standard_budget=1000, checkpoint=f"ck{seed}.zip", start_distance=[1.0, 2.0][i % 2],
                                 success=int(i < k), spl=0.5, collision=int(i >= k), time_out=0, steps=100, set_size=n,
                                 graph_node_precision=recall, graph_node_recall=recall, graph_box_iou=recall,
                                 graph_miou=miou))

    for encoder, points in curves.items():
        for level, sr, recall, miou in points:
            add(encoder, "noisy", {"level": level, "noise": "per-layout"}, sr, recall, miou)
    if none_sr is not None:
        add("none", "ground-truth", {}, none_sr, 1.0, 1.0)
    return pd.DataFrame(rows)


def test_falls_below_none_finds_the_level_and_the_quality_of_the_crossing(monkeypatch):
    from sgbench import stats
    from sgbench.robustness import falls_below_none, robustness_curves

    monkeypatch.setattr(stats, "REPS", 500)

    frame = _synthetic({"scene": [(0.0, 0.8, 1.0, 1.0), (1.0, 0.6, 0.6, 0.7), (2.0, 0.3, 0.3, 0.4)],
                        "target": [(0.0, 0.9, 1.0, 1.0), (2.0, 0.7, 0.3, 0.4)],
                        "attention": [(0.0, 0.3, 1.0, 1.0), (1.0, 0.2, 0.6, 0.7)]}, none_sr=0.5)
    curves = robustness_curves(frame)
    assert set(curves["encoder"]) == {"scene", "target", "attention"} and (curves["none_SR"] == 0.5).all()
    assert set(curves["trained_on"]) == {"ground-truth"}
    # how the other episodes end: here every failure is a collision
    assert np.allclose(curves["collision"], 1 - curves["SR"]) and (curves["time_out"] == 0).all()
    verdicts = falls_below_none(curves).set_index("encoder")
    scene = verdicts.loc["scene"]
    assert scene["below_level"] == 2.0 and scene["below_node_recall"] == pytest.approx(0.3)
    assert scene["cross_level"] == pytest.approx(1 + 0.1 / 0.3)  # 0.6 at level 1, 0.3 at level 2, none 0.5
    assert scene["cross_node_recall"] == pytest.approx(0.6 - 0.3 / 3)
    assert scene["cross_miou"] == pytest.approx(0.7 - 0.3 / 3)
    # 200 episodes a point, played by both seeds: the intervals (about +-0.07: the seeds share their episodes,
    # so the episodes' spread does not average out over seeds) meet none's at scene's 0.6 on level 1
    assert scene["stops_level"] == 1.0 and scene["stops_node_recall"] == pytest.approx(0.6)
    assert scene["verdict"] == "beats none up to level 0; falls under none between levels 1 and 2"
    assert np.isnan(verdicts.loc["target", "below_level"]) and np.isnan(verdicts.loc["target", "stops_level"])
    assert verdicts.loc["target", "verdict"] == "beats none at every level (up to 2)"
    assert verdicts.loc["attention", "below_level"] == 0.0 and "from the first level" in \
        verdicts.loc["attention", "verdict"]
    assert verdicts.loc["attention", "stops_level"] == 0.0 and "never beats none" in verdicts.loc["attention", "verdict"]
    # the intervals are apart only at 0.2 or more below none's 0.5
    assert scene["apart_level"] == 2.0 and verdicts.loc["attention", "apart_level"] == 0.0
    no_ref = falls_below_none(robustness_curves(_synthetic({"scene": [(0.0, 0.8, 1, 1), (1.0, 0.6, .6, .7)]}, None)))
    assert "no `none` records" in no_ref["verdict"].iloc[0]
    assert robustness_curves(_synthetic({"scene": [(1.0, 0.8, 1, 1)]}, 0.5)).empty  # one level: no curve


def test_one_noise_source_at_a_time_gives_a_curve_of_its_own(monkeypatch):
    """A grid of noise sources: a sweep with `--builder-opt miss_prob=0 --builder-opt false_positives=0`
    (jitter and confusion alone) beside the default one is a curve of its own, named by its options,
    against the same `none` reference; the default sweep's points are not mixed into it."""
    from sgbench import stats
    from sgbench.robustness import falls_below_none, robustness_curves

    monkeypatch.setattr(stats, "REPS", 200)
    every = _synthetic({"target": [(0.0, 0.9, 1.0, 1.0), (1.0, 0.4, 0.6, 0.7)]}, none_sr=0.5)
    alone = _synthetic({"target": [(0.0, 0.9, 1.0, 1.0), (1.0, 0.8, 0.9, 0.9)]}, none_sr=None)
    alone["builder_options"] = [json.dumps(dict(json.loads(o), miss_prob=0.0, false_positives=0.0))
                                for o in alone["builder_options"]]
    alone["config_hash"] += "-jitter"
    alone["run_id"] += "-jitter"
    curves = robustness_curves(pd.concat([every, alone], ignore_index=True))
    assert curves["curve"].nunique() == 2 and (curves["none_SR"] == 0.5).all()
    by_builder = {b: g.set_index("level")["SR"].to_dict() for b, g in curves.groupby("builder")}
    assert by_builder == {'noisy (noise="per-layout")': {0.0: 0.9, 1.0: 0.4},
                          'noisy (false_positives=0.0, miss_prob=0.0, noise="per-layout")': {0.0: 0.9, 1.0: 0.8}}
    verdicts = falls_below_none(curves).set_index("builder")
    assert verdicts.loc['noisy (noise="per-layout")', "below_level"] == 1.0
    assert np.isnan(verdicts.loc['noisy (false_positives=0.0, miss_prob=0.0, noise="per-layout")', "below_level"])


def test_leaderboard_writes_the_robustness_board(tmp_path, monkeypatch):
    from sgbench import stats
    from sgbench.leaderboard import write_leaderboard

    monkeypatch.setattr(stats, "REPS", 300)  # the board's shape, not its intervals' last digit

    frame = _synthetic({"scene": [(0.0, 0.8, 1.0, 1.0), (1.0, 0.6, 0.6, 0.7), (2.0, 0.3, 0.3, 0.4)],
                        "target": [(0.0, 0.9, 1.0, 1.0), (2.0, 0.7, 0.3, 0.4)]}, none_sr=0.5)
    written = write_leaderboard(frame, tmp_path / "board")
    names = {p.name for p in written}
    assert {"robustness.md", "robustness.png", "robustness.csv"} <= names
    md = (tmp_path / "board" / "robustness.md").read_text()
    table = [line for line in md.splitlines() if line.startswith("| two-wall | test | dagger | ground-truth | scene")]
    assert table and "falls under none between levels 1 and 2" in table[0] and "1.33 (0.500, 0.600)" in table[0]
    assert "beats none at every level (up to 2)" in md and "| 2 (0.300, 0.400) |" in table[0]  # stops beating at 2
    readme = (tmp_path / "board" / "README.md").read_text()
    assert "## Robustness" in readme and "falls under none between levels 1 and 2" in readme
    assert (tmp_path / "board" / "robustness.png").stat().st_size > 1000
    # a board without swept levels writes none of it
    plain = write_leaderboard(frame[frame["encoder"] == "none"], tmp_path / "plain")
    assert not {"robustness.md", "robustness.png"} & {p.name for p in plain}


def test_evaluate_plays_a_checkpoint_on_other_graphs_than_it_was_trained_on(tmp_path, capsys):
    """`sgbench evaluate --builder noisy --train-builder ground-truth`: the shipped ground-truth-trained
    checkpoint, played on noisy graphs, in a row that says what it was trained on; a
    --train-builder-opt alone is refused in one line, before anything is written."""
    from sgbench.cli import main

    out = tmp_path / "eval"
    args = ["evaluate", "--task", "two-wall", "--protocol", "2", "--split", "test", "--agent", "dagger",
            "--encoder", "target", "--builder", "noisy", "--seeds", "1", "--episodes", "2", "--out", str(out), "--quiet"]
    assert main(args + ["--train-builder-opt", "level=1"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--train-builder-opt needs --train-builder" in err[0] and not out.exists()
    assert main(args + ["--train-builder", "ground-truth"]) == 0
    frame = _records(out / "records.sqlite")
    assert len(frame) == 2 and set(frame["builder"]) == {"noisy"}
    assert json.loads(frame["agent_options"].iloc[0])["train_builder"] == "ground-truth"
    assert frame["checkpoint"].iloc[0].endswith("dagger/two-wall-ground-truth-target-state-v2-seed1/model.zip")
    assert (frame["graph_node_recall"] < 1).any()  # noisy graphs: the episodes' quality says so


def test_a_swept_checkpoints_training_curve_is_named_after_the_graphs_it_was_trained_on(tmp_path):
    import shutil

    from sgbench.leaderboard import write_training_figures

    run = tmp_path / "ckpt"
    run.mkdir()
    shipped = Path(__file__).resolve().parents[1] / "baselines/checkpoints/dagger/two-wall-ground-truth-target-state-v2-seed1"
    shutil.copy(shipped / "episodes.csv", run / "episodes.csv")
    frame = pd.DataFrame([dict(run_id=f"r{level}", task="two-wall", track="state", agent="dagger", builder="noisy",
                               encoder="target", seed=1, checkpoint=str(run / "model.zip"),
                               agent_options=json.dumps({"train_builder": "ground-truth"})) for level in (0, 1)])
    written = write_training_figures(frame, tmp_path / "training")
    assert [p.name for p in written] == ["two-wall-state-dagger-ground-truth-target.png"]


def test_a_v2_curve_counts_the_scored_episodes_only_as_the_ordinary_board_does(monkeypatch):
    """Protocol v2 scores only the starts beyond the success distance + 0.25 m (two-wall: 1.1 m, so
    the 1.0 m starts of ``_synthetic`` are not scored): a curve's SR, episodes and reference are
    those of the ordinary board's rows, not of every episode played."""
    from sgbench import stats
    from sgbench.leaderboard import leaderboard_tables
    from sgbench.robustness import robustness_curves

    monkeypatch.setattr(stats, "REPS", 200)
    frame = _synthetic({"target": [(0.0, 0.5, 1.0, 1.0), (1.0, 0.5, 0.6, 0.7)]}, none_sr=0.5)
    near = frame["start_distance"] == 1.0
    frame.loc[near, "success"] = 1  # won on the spot: not scored
    frame.loc[~near & (frame["encoder"] == "none"), "success"] = 0
    curves = robustness_curves(frame)
    assert (curves["episodes"] == 2 * 100).all()  # two seeds, the 100 scored starts of each
    assert curves["SR"].tolist() == pytest.approx([0.5, 0.5]) and (curves["none_SR"] == 0.0).all()
    board = next(iter(leaderboard_tables(frame).values()))
    row = board[(board["encoder"] == "target") & board["builder"].str.contains("level=1.0")].iloc[0]
    assert row["SR"] == pytest.approx(curves.set_index("level").loc[1.0, "SR"])
