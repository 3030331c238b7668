"""Issue 17's plugin flow: representative subsets, the board's partial-set rows, agents in
processes of their own, training options through evaluate, quiet training, safe folder names."""

from __future__ import annotations

import importlib
import sqlite3
import sys
from collections import Counter
from dataclasses import dataclass

import pytest

from sgbench.cli import main
from sgbench.protocol import load_episode_set, representative_subset


def test_subsets_are_stratified_deterministic_and_nested():
    episodes = load_episode_set("two-wall").episodes
    sub = representative_subset(episodes, 30)
    assert len(sub) == 30 and sub == representative_subset(episodes, 30)
    assert set(Counter(e.distance for e in sub).values()) == {5}  # the first 30 all start at 1.0 m
    assert set(Counter(e.target_index for e in sub).values()) == {5}
    headings = sorted(e.heading_error for e in sub)
    assert headings[3] < 0.6 and headings[-4] > 2.5  # spread over [0, pi]
    ids = {e.id for e in sub}
    assert ids <= {e.id for e in representative_subset(episodes, 100)}
    assert [e.id for e in sub] == [e.id for e in episodes if e.id in ids]  # in the set's order
    assert representative_subset(episodes, len(episodes)) == list(episodes)


def test_subsets_stratify_layouts_where_episodes_have_them():
    @dataclass(frozen=True)
    class LayoutEpisode:
        id: str
        target_index: int
        chair_config: int | None
        distance: float
        heading_error: float
        layout: int

    episodes = [LayoutEpisode(f"e{i:03d}", i % 2, None, (1.0, 2.0, 3.0)[i % 3], (i * 0.37) % 3.14, i % 4)
                for i in range(120)]
    sub = representative_subset(episodes, 24)
    assert set(Counter(e.distance for e in sub).values()) == {8}
    assert set(Counter(e.layout for e in sub).values()) == {6}
    assert set(Counter((e.distance, e.layout) for e in sub).values()) == {2}


def test_evaluate_episodes_k_covers_every_distance(tmp_path):
    from sgbench.evaluate import EvalConfig, evaluate

    frame = evaluate(EvalConfig(task="two-wall", agent="random", text_encoder="hashing", episodes=12,
                                out=str(tmp_path)), progress=False, log=lambda m: None)
    assert sorted(Counter(frame["start_distance"]).values()) == [2] * 6
    assert set(frame["set_size"]) == {324}


def test_leaderboard_marks_partial_sets_and_ranks_them_apart(tmp_path):
    from sgbench.leaderboard import leaderboard_tables, load_records, markdown_table
    from sgbench.records import EpisodeRecord, RecordStore, RunInfo

    def run(agent, set_size):
        return RunInfo(task="pole", task_spec_hash="h", episode_set_hash="e", track="state", builder="-",
                       builder_options={}, encoder="-", encoder_options={}, text_encoder="hashing", agent=agent,
                       agent_options={}, seed=0, budget=0, standard_budget=0, checkpoint=None, code_version="t",
                       set_size=set_size)

    full, partial = run("full-agent", 10), run("smoke-agent", 10)
    with RecordStore(tmp_path / "records.sqlite") as store:
        for r, n, wins in ((full, 10, 6), (partial, 4, 4)):
            store.ensure_run(r)
            for i in range(n):
                store.add(r.run_id, EpisodeRecord(f"pole-{i:04d}", 0, None, 2.0, 0.1, i < wins, False, False,
                                                  0.5, 2.0, 2.0, 0.5, 0.1, 50, 0.01))
    table = next(iter(leaderboard_tables(load_records([tmp_path])).values()))
    assert list(table["agent"]) == ["full-agent", "smoke-agent"]  # 60% full set above 100% of 4 episodes
    assert list(table["partial"]) == [False, True] and list(table["episodes"]) == [10, 4]
    text = markdown_table(table)
    assert "| episodes |" in text and "| 4 of 10 ‡ |" in text and "| 10 |" in text


def test_a_quick_seed_of_a_full_configuration_is_a_row_of_its_own(tmp_path):
    """A user's new seed of a committed configuration, run on 4 of the 10 episodes, must not pool into
    (and widen) the full row: it is a ‡ row beside it, with the full row's numbers unchanged."""
    from sgbench.leaderboard import leaderboard_tables, load_records
    from sgbench.records import EpisodeRecord, RecordStore, RunInfo

    def run(seed):
        return RunInfo(task="pole", task_spec_hash="h", episode_set_hash="e", track="state", builder="-",
                       builder_options={}, encoder="-", encoder_options={}, text_encoder="hashing", agent="a",
                       agent_options={}, seed=seed, budget=0, standard_budget=0, checkpoint=None, code_version="t",
                       set_size=10)

    with RecordStore(tmp_path / "records.sqlite") as store:
        for r, n, wins in ((run(0), 10, 6), (run(1), 10, 8), (run(7), 4, 0)):
            store.ensure_run(r)
            for i in range(n):
                store.add(r.run_id, EpisodeRecord(f"pole-{i:04d}", 0, None, 2.0, 0.1, i < wins, False, False,
                                                  0.5, 2.0, 2.0, 0.5, 0.1, 50, 0.01))
    table = next(iter(leaderboard_tables(load_records([tmp_path])).values()))
    assert list(table["partial"]) == [False, True]
    assert list(table["seeds"]) == [2, 1] and list(table["episodes"]) == [20, 4]
    assert table["SR"].tolist() == [0.7, 0.0]


def test_an_agent_may_run_a_process_of_its_own_in_each_worker(tmp_path, monkeypatch):
    folder = tmp_path / "plugins"
    folder.mkdir()
    (folder / "served_agent.py").write_text('''
import multiprocessing as mp

import numpy as np


def serve(conn):
    while (msg := conn.recv()) is not None:
        conn.send(np.array([1.0, 0.0], dtype=np.float32))


class Served:
    """Acts through a policy server in a process of its own."""

    def __init__(self, env, seed=0):
        self.conn, child = mp.get_context("spawn").Pipe()
        self.proc = mp.get_context("spawn").Process(target=serve, args=(child,), daemon=True)
        self.proc.start()

    def reset(self, obs, info):
        pass

    def act(self, obs, info):
        self.conn.send(obs["pose"])
        return self.conn.recv()
''')
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.chdir(folder)
    importlib.invalidate_caches()
    out = tmp_path / "out"
    assert main(["evaluate", "--task", "pole", "--agent", "served_agent:Served", "--workers", "2", "--episodes",
                 "4", "--text-encoder", "hashing", "--out", str(out), "--quiet"]) == 0
    assert sqlite3.connect(out / "records.sqlite").execute("SELECT COUNT(*) FROM episodes").fetchone()[0] == 4


def test_evaluate_passes_training_options_and_stays_quiet(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["evaluate", "--task", "pole", "--agent", "dagger", "--encoder", "scene", "--budget", "120",
                 "--hyper", "learning_starts=40", "--hyper", "distill_steps=30", "--hyper", "distill_net_arch=[16]",
                 "--episodes", "2", "--text-encoder", "hashing", "--out", str(out), "--quiet"]) == 0
    err = capsys.readouterr().err
    assert "step/s" not in err and "it/s" not in err and "%|" not in err, err  # no training or distillation bar
    options = sqlite3.connect(out / "records.sqlite").execute("SELECT agent_options, budget FROM runs").fetchone()
    assert '"distill_steps": 30' in options[0] and '"learning_starts": 40' in options[0] and options[1] == 120
    sidecar = next((out / "checkpoints").glob("*/model.json")).read_text()
    assert '"distill_steps": 30' in sidecar


def test_folder_names_stay_filesystem_safe():
    from sgbench.training.config import TrainSettings, safe_name

    name = TrainSettings(task="pole", encoder="my_encoders:NearestNode").run_dir().name
    assert ":" not in name and name.startswith("sac-cirl-pole-ground-truth-my_encoders_NearestNode-state-seed0-")
    assert safe_name("a:b") != safe_name("a_b")
    assert TrainSettings(task="pole", encoder="scene").run_dir().name == "sac-cirl-pole-ground-truth-scene-state-seed0"


def test_graph_quality_writes_outside_the_committed_leaderboard_by_default():
    from sgbench.cli import build_parser

    args = build_parser().parse_args(["graph-quality"])
    assert args.out == "out/graph-quality"


@pytest.mark.parametrize("kind", ["encoders", "agents"])
def test_list_shows_no_broken_plugins_here(kind, capsys):
    assert main(["list", kind]) == 0
    assert "BROKEN" not in capsys.readouterr().out


ENCODER_FILE = '''
import torch

from sgbench.encoders import register_encoder


@register_encoder("nearest-node")
class NearestNode(torch.nn.Module):
    """The node nearest the robot: its centre relative to the robot (2 numbers)."""

    output_dim = 2

    def __init__(self, text_dim):
        super().__init__()

    def forward(self, nodes, mask, goal, pose):
        rel = nodes[..., 3:5] - pose[:, None, :2]
        dist = rel.norm(dim=-1) + (1 - mask) * 1e6
        return rel[torch.arange(len(rel)), dist.argmin(dim=1)] * mask.amax(dim=1, keepdim=True)
'''


def test_the_researchers_day(tmp_path, monkeypatch, capsys):
    """A decorator encoder in the user's own file: listed, trained and evaluated on every v2 task (val and
    test), then on the leaderboard beside the committed rows."""
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("SGBENCH_PLUGINS", raising=False)
    (tmp_path / "my_enc.py").write_text(ENCODER_FILE)
    assert main(["--plugin", "my_enc.py", "list", "encoders"]) == 0
    assert "nearest-node  The node nearest the robot" in capsys.readouterr().out
    day = ["evaluate", "--protocol", "2", "--task", "all", "--agent", "dagger", "--encoder", "my_enc.py:NearestNode",
           "--seeds", "0", "--budget", "60", "--hyper", "learning_starts=20", "--hyper", "distill_steps=5",
           "--hyper", "distill_net_arch=[8]", "--episodes", "2", "--text-encoder", "hashing", "--out", "runs/mine"]
    assert main(day) == 0
    err = capsys.readouterr().err
    first = err.splitlines()[:2]
    assert "sgbench evaluate: agent dagger on pole, random-chairs, two-wall" in first[0] and "ETA" in first[1]
    assert "what will run:" in err and "trains 60 steps" in err and "[6/6] two-wall (test)" in err
    frame = sqlite3.connect(tmp_path / "runs" / "mine" / "records.sqlite").execute(
        "SELECT DISTINCT task, split, encoder FROM runs").fetchall()
    assert {(t, s) for t, s, _ in frame} == {(t, s) for t in ("pole", "random-chairs", "two-wall")
                                               for s in ("val", "test")}
    assert {e for _, _, e in frame} == {"my_enc.py:NearestNode"}
    assert main(day) == 0  # resumable: a second run plays and trains nothing
    assert "no training" in capsys.readouterr().err
    assert main(["leaderboard", "runs/mine", "--out", "board"]) == 0
    out = capsys.readouterr().out
    for task in ("pole", "random-chairs", "two-wall"):
        table = out.split(f"\n{task} (state track, protocol v2)\n")[1].split("\n\n")[0]
        rows = [line for line in table.splitlines() if line.startswith("| ")]
        assert any(r.startswith("| **yours** | dagger (") and "| ground-truth | my_enc.py:NearestNode |" in r
                   for r in rows), table
        assert any(r.startswith("| committed | dagger | ground-truth | scene |") for r in rows)
