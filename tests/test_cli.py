"""The command line as a user runs it."""

import json
import re

import pytest

from sgbench.cli import main


def test_tasks_lists_every_task(capsys):
    assert main(["tasks"]) == 0
    out = capsys.readouterr().out
    for name, env_id in [("pole", "sgbench/Pole-Paper-v0"), ("two-wall", "sgbench/TwoWall-Paper-v0"),
                         ("random-chairs", "sgbench/RandomChairs-Paper-v0")]:
        assert name in out and env_id in out


def test_render_writes_a_picture(tmp_path, capsys):
    out = tmp_path / "scene.png"
    assert main(["render", "--task", "two-wall", "--out", str(out), "--steps", "5", "--camera-size", "64"]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and out.stat().st_size > 20_000
    assert "wrote" in capsys.readouterr().out


def test_unknown_task_is_a_clear_error(tmp_path, capsys):
    assert main(["render", "--task", "nope", "--out", str(tmp_path / "x.png")]) == 2
    err = capsys.readouterr().err
    assert "unknown task 'nope'" in err and "pole" in err
    assert not (tmp_path / "x.png").exists()


def test_bench_env_reports_both_tracks(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "env", "--steps", "500", "--rounds", "1", "--quiet", "--json", str(path)]) == 0
    rows = json.loads(path.read_text())
    assert [r["track"] for r in rows] == ["state", "rgb"]
    for r in rows:
        assert r["env_steps_per_s"] > 0 and r["bare_steps_per_s"] > 0
        assert r["ratio"] == pytest.approx(r["env_steps_per_s"] / r["bare_steps_per_s"])
    assert "bare SAPIEN" in capsys.readouterr().out


def test_bench_env_times_v2_resets_against_cached_layout_resets(tmp_path, capsys):
    path = tmp_path / "bench.json"
    assert main(["bench", "env", "--task", "two-wall", "--protocol", "2", "--steps", "200", "--rounds", "1",
                 "--quiet", "--json", str(path)]) == 0
    for r in json.loads(path.read_text()):
        assert r["protocol"] == 2 and r["reset_ms"] > 0 and r["reset_cached_ms"] > 0
    assert "cached-layout reset ms" in capsys.readouterr().out


def test_bench_eval_plays_the_v2_test_set_and_splits_its_time(tmp_path, capsys):
    path = tmp_path / "eval.json"
    assert main(["bench", "eval", "--task", "pole", "--protocol", "2", "--episodes", "3", "--json", str(path)]) == 0
    r = json.loads(path.read_text())
    assert (r["protocol"], r["split"], r["episodes"]) == ("2", "test", 3) and r["steps"] > 0
    assert sum(r["share"].values()) == pytest.approx(1.0, abs=0.02)
    assert "protocol v2, test set" in capsys.readouterr().out


def test_bench_train_compares_sac_cirl_with_a_bare_sb3_sac(tmp_path, capsys):
    path = tmp_path / "train.json"
    assert main(["bench", "train", "--steps", "300", "--text-encoder", "hashing", "--quiet", "--json", str(path),
                 "--hyper", "expert_labels=demos", "--hyper", "distill_steps=0"]) == 0
    r = json.loads(path.read_text())
    assert r["encoder"] == "scene" and r["steps"] == 300 and r["features"] > 6 + 128
    assert r["steps_per_s"] > 0 and r["bare_steps_per_s"] > 0
    assert r["ratio"] == pytest.approx(r["steps_per_s"] / r["bare_steps_per_s"])
    assert set(r["share"]) == {"environment", "expert_labels", "sac_update", "bc_update", "other"}
    assert sum(r["share"].values()) == pytest.approx(1.0, abs=0.02) and r["share"]["sac_update"] > 0
    assert r["share"]["expert_labels"] == 0.0  # the paper's imitation: demonstrations only, no labels
    assert "bare SB3 SAC" in capsys.readouterr().out
    # with labels on every policy step their time is counted apart from the environment's
    assert main(["bench", "train", "--steps", "300", "--text-encoder", "hashing", "--quiet", "--json", str(path),
                 "--hyper", "distill_steps=0"]) == 0
    r = json.loads(path.read_text())
    assert r["share"]["expert_labels"] > 0 and r["share"]["environment"] > 0
    assert sum(r["share"].values()) == pytest.approx(1.0, abs=0.02)
    assert r["distill"] is None
    # a distillation after the budget is timed against a bare MLP fit of the same steps and shape
    assert main(["bench", "train", "--steps", "300", "--text-encoder", "hashing", "--json", str(path),
                 "--hyper", "distill_steps=40", "--hyper", "distill_net_arch=[64]"]) == 0
    d = json.loads(path.read_text())["distill"]
    assert d["steps"] == 40 and d["seconds"] > 0 and d["bare_steps_per_s"] > 0
    assert d["ratio"] == pytest.approx(d["steps_per_s"] / d["bare_steps_per_s"], rel=1e-6)
    out, err = capsys.readouterr()
    assert "distillation 40 steps" in out
    # standardized: the bare fit has as many inputs as the features that vary (pole: fewer than all)
    inputs = int(re.search(r"bare MLP fit: 40 Adam steps, batch \d+, (\d+) -> \[64\] -> 4", err).group(1))
    assert 0 < inputs < json.loads(path.read_text())["features"]
