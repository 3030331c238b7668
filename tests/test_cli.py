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
    assert main(["bench", "train", "--agent", "dagger", "--steps", "300", "--text-encoder", "hashing", "--quiet",
                 "--json", str(path), "--hyper", "expert_labels=demos", "--hyper", "distill_steps=0"]) == 0
    r = json.loads(path.read_text())
    assert r["encoder"] == "scene" and r["steps"] == 300 and r["features"] > 6 + 128
    assert r["steps_per_s"] > 0 and r["bare_steps_per_s"] > 0
    assert r["ratio"] == pytest.approx(r["steps_per_s"] / r["bare_steps_per_s"])
    assert r["late_ratio"] > 0  # the second half of the 100-step chunks on its own
    assert set(r["share"]) == {"environment", "expert_labels", "sac_update", "bc_update", "other"}
    assert sum(r["share"].values()) == pytest.approx(1.0, abs=0.02) and r["share"]["sac_update"] > 0
    assert r["share"]["expert_labels"] == 0.0  # the paper's imitation: demonstrations only, no labels
    assert "bare SB3 SAC" in capsys.readouterr().out
    # with labels on every policy step their time is counted apart from the environment's
    assert main(["bench", "train", "--agent", "dagger", "--steps", "300", "--text-encoder", "hashing", "--quiet",
                 "--json", str(path), "--hyper", "distill_steps=0"]) == 0
    r = json.loads(path.read_text())
    assert r["share"]["expert_labels"] > 0 and r["share"]["environment"] > 0
    assert sum(r["share"].values()) == pytest.approx(1.0, abs=0.02)
    assert r["distill"] is None
    # a distillation after the budget is timed against a bare MLP fit of the same steps and shape
    assert main(["bench", "train", "--agent", "dagger", "--steps", "300", "--text-encoder", "hashing", "--json",
                 str(path), "--hyper", "distill_steps=40", "--hyper", "distill_net_arch=[64]"]) == 0
    d = json.loads(path.read_text())["distill"]
    assert d["steps"] == 40 and d["seconds"] > 0 and d["bare_steps_per_s"] > 0
    assert d["ratio"] == pytest.approx(d["steps_per_s"] / d["bare_steps_per_s"], rel=1e-6)
    out, err = capsys.readouterr()
    assert "distillation 40 steps" in out
    # standardized: the bare fit has as many inputs as the features that vary (pole: fewer than all)
    inputs = int(re.search(r"bare MLP fit: 40 Adam steps, batch \d+, (\d+) -> \[64\] -> 4", err).group(1))
    assert 0 < inputs < json.loads(path.read_text())["features"]


def test_bench_train_times_the_last_distance_level_with_start_distance(tmp_path, capsys):
    path = tmp_path / "train.json"
    args = ["bench", "train", "--agent", "sac-cirl", "--steps", "200", "--text-encoder", "hashing", "--quiet",
            "--json", str(path)]
    assert main(args) == 0
    assert json.loads(path.read_text())["distances"][0] == 1.0  # the standard curriculum starts at 1.0 m
    assert main(args + ["--start-distance", "3.0"]) == 0
    r = json.loads(path.read_text())
    assert r["distances"] == [3.0] and r["start_distance"] == 3.0 and r["ratio"] > 0
    assert "--start-distance 3" in r["command"] and "start distances played (curriculum levels): 3 m" in capsys.readouterr().out
    # beyond the curriculum's farthest level: one line, exit 2
    assert main(args + ["--start-distance", "4"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "--start-distance 4" in err[0] and "r_max" in err[0]


def test_bench_train_reports_no_start_distances_for_a_training_without_curriculum(tmp_path):
    """dagger trains on the task's own starts: its episodes.csv has no level_R values, and none is reported."""
    from sgbench.bench.train import _distances

    (tmp_path / "episodes.csv").write_text("episode,level_R,level_phi\n0,,\n1,,\n")
    assert _distances(tmp_path) == []
    (tmp_path / "episodes.csv").write_text("episode,level_R,level_phi\n0,1.0,0\n1,1.5,0\n2,1.0,0.5\n")
    assert _distances(tmp_path) == [1.0, 1.5]
    assert _distances(tmp_path / "missing") == []
    from sgbench.cli import _late_ratio_line

    assert "curriculum" not in _late_ratio_line({"distances": [], "late_ratio": 0.97})  # dagger's
    assert _late_ratio_line({"distances": [1.0, 3.0], "late_ratio": 0.97}).endswith("curriculum levels) 0.97")


# ------------------------------------------------------------------ a command line that explains itself
def _subparsers():
    import argparse

    from sgbench.cli import build_parser

    parser = build_parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    return parser, sub.choices


def test_every_flag_has_a_help_line_and_shows_its_default(capsys):
    import argparse

    parser, commands = _subparsers()
    for name, p in [("sgbench", parser), *commands.items()]:
        for action in p._actions:
            if action.help == argparse.SUPPRESS or isinstance(action, argparse._SubParsersAction):
                continue
            assert action.help, f"{name} {action.option_strings or action.dest}: no help line"
    with pytest.raises(SystemExit):
        main(["evaluate", "--help"])
    text = capsys.readouterr().out
    assert "(default: runs/eval)" in text and "(default: 0)" in text and "(default: 1)" in text


# each command writes its own files; episodes and validity cover every task; graph-quality and robustness
# study one builder (perception, noisy); the demo is protocol v2; render takes pictures and bench times steps
PER_COMMAND_DEFAULTS = {"--out", "--task", "--split", "--builder", "--protocol", "--steps", "--camera-size", "--agent"}


def test_one_flag_name_has_one_default_across_commands():
    import argparse

    _, commands = _subparsers()
    defaults: dict[str, set] = {}
    for name, p in commands.items():
        for action in p._actions:
            if action.help == argparse.SUPPRESS or action.required or not action.option_strings:
                continue
            for flag in action.option_strings:
                defaults.setdefault(flag, set()).add(repr(action.default))
    clashes = {f: d for f, d in defaults.items() if len(d) > 1 and f not in PER_COMMAND_DEFAULTS}
    assert not clashes, clashes


def test_seed_flags_mean_training_seeds_and_old_names_say_what_they_are_now(capsys):
    from sgbench.cli import build_parser

    args = build_parser().parse_args(["graph-quality", "--seeds", "4,5"])
    assert args.episode_seeds == "4,5"
    assert "--seeds is deprecated, use --episode-seeds" in capsys.readouterr().err
    assert build_parser().parse_args(["render", "--seed", "3"]).episode_seed == 3
    assert build_parser().parse_args(["demo", "--agents", "oracle,prior-goal"]).agents == [["oracle", "prior-goal"]]


@pytest.mark.parametrize("argv, hint", [
    (["evalute"], "did you mean 'evaluate'"),
    (["evaluate", "--task", "pole", "--agent", "oracle", "--sedes", "1"], "did you mean --seeds"),
    (["evaluate", "--task", "pole", "--agent", "oracle", "--split", "tset"], "did you mean 'test'"),
])
def test_mistakes_get_a_close_match_and_exit_2(argv, hint, capsys):
    with pytest.raises(SystemExit) as exit_:
        main(argv)
    assert exit_.value.code == 2 and hint in capsys.readouterr().err


def test_a_mistyped_plugin_name_gets_a_close_match(tmp_path, capsys):
    assert main(["evaluate", "--task", "pole", "--agent", "dagger", "--encoder", "scnee", "--out",
                 str(tmp_path / "x"), "--quiet"]) == 2
    assert "did you mean 'scene'" in capsys.readouterr().err and not (tmp_path / "x").exists()


def test_version(capsys):
    import sgbench

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0 and capsys.readouterr().out.strip() == f"sgbench {sgbench.__version__}"


@pytest.mark.parametrize("argv", [["--help"], ["list", "agents"], ["list", "encoders"], ["evaluate", "--help"]])
def test_list_and_help_import_no_torch_nor_sapien(argv):
    """What makes them answer in well under 2 s (`sgbench bench startup` times it)."""
    import subprocess
    import sys

    code = ("import sys; from sgbench.cli import main\ntry:\n    main(%r)\nexcept SystemExit:\n    pass\n"
            "heavy = [m for m in ('torch', 'sapien', 'mani_skill', 'stable_baselines3') if m in sys.modules]\n"
            "print('HEAVY', heavy)" % argv)
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert "HEAVY []" in out, out


def test_lazy_built_ins_are_the_registered_ones():
    """Every built-in listed without import is the class its module registers, with its description."""
    import importlib
    import pkgutil

    import sgbench.agents
    import sgbench.encoders
    from sgbench.agents import AGENTS
    from sgbench.encoders import ENCODERS

    for package, registry in ((sgbench.agents, AGENTS), (sgbench.encoders, ENCODERS)):
        listed = {name: description for name, description, _ in registry.listing()}
        for info in pkgutil.iter_modules(package.__path__):
            importlib.import_module(f"{package.__name__}.{info.name}")
        registered = {e.name: e.description for e in registry.entries() if e.source == "builtin"}
        assert registered == {n: d for n, d in listed.items() if n in registered}
        assert set(registered) <= set(listed), f"built-ins without a lazy entry: {set(registered) - set(listed)}"


def test_an_encoder_for_an_agent_that_reads_no_graph_is_one_error(tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["evaluate", "--task", "pole", "--agent", "oracle", "--encoder", "scene", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert "agent 'oracle' reads no scene graph, so --encoder would be ignored" in err
    assert len(err.strip().splitlines()) <= 2 and "Traceback" not in err and not out.exists()


def test_bench_startup_times_the_cli_against_a_bare_python(tmp_path, capsys):
    path = tmp_path / "startup.json"
    assert main(["bench", "startup", "--rounds", "1", "--json", str(path)]) == 0
    rows = json.loads(path.read_text())
    assert {r["command"] for r in rows} >= {"sgbench --help", "sgbench list encoders"}
    for r in rows:
        assert r["seconds"] > 0 and r["ratio"] == pytest.approx(r["seconds"] / r["bare_seconds"])
    assert "python -c pass" in capsys.readouterr().out


def test_demo_plays_one_shipped_seed_beside_the_committed_rows(tmp_path, capsys):
    from sgbench.leaderboard import load_records

    out = tmp_path / "demo"
    assert main(["demo", "--agents", "oracle,dagger", "--episodes", "3", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    records = load_records([out])
    dagger = records[records["agent"] == "dagger"]
    assert sorted(set(dagger["seed"])) == [1]  # the first shipped seed of pole's scene checkpoints, not all
    assert set(records["split"]) == {"test"} and set(records["protocol_version"].astype(str)) == {"2"}
    assert "| **yours** | oracle" in text and "| yours = committed | dagger | ground-truth | scene" in text
    assert "| committed | dagger | ground-truth | attention" in text


def test_evaluate_on_protocol_2_summarises_the_scored_episodes_as_the_board_does(tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["evaluate", "--task", "pole", "--protocol", "2", "--split", "val", "--agent", "spin",
                 "--episodes", "6", "--out", str(out), "--quiet"]) == 0
    text = capsys.readouterr().out
    from sgbench.leaderboard import load_records

    records = load_records([out])
    scored = records[records["start_distance"] > 1.35]
    assert 0 < len(scored) < len(records)  # the subset holds a start inside the success distance + margin
    assert f"SR of the {len(scored)} scored episodes" in text
    mean = [line for line in text.splitlines() if line.strip().startswith("mean")][0]
    assert f" {len(scored)} " in f" {mean} " and " 0.0 " in f" {mean} "  # spin wins only unscored starts
