"""scripts/learning_curve.py: train with snapshots, evaluate each on val, draw SR against steps; resumable."""

from __future__ import annotations

import contextlib

import pandas as pd
import pytest

TINY = ["--hyper", "learning_starts=50", "--hyper", "net_arch=[32,32]", "--hyper", "batch_size=32",
        "--hyper", "buffer_size=5000"]


def _load(monkeypatch):
    from script_loader import load_script

    return load_script("learning_curve", monkeypatch)  # in sys.modules: its dataclass looks its module up


@pytest.fixture
def script(monkeypatch):
    """The script as a module, its sgbench commands run in this process (a subprocess each costs a start)."""
    from sgbench.cli import main

    module = _load(monkeypatch)
    calls = []

    def call(command, log):
        calls.append(command[1])
        log.parent.mkdir(parents=True, exist_ok=True)
        with log.open("a") as f, contextlib.redirect_stdout(f), contextlib.redirect_stderr(f):
            return main(command[1:])

    monkeypatch.setattr(module, "call", call)
    module.calls = calls
    return module


def test_the_curve_has_a_row_per_encoder_and_snapshot_and_a_rerun_redoes_nothing(script, tmp_path):
    board = tmp_path / "board"
    argv = ["--tasks", "two-wall:2", "--budget", "200", "--snapshots", "100,200", "--episodes", "3",
            "--text-encoder", "hashing", "--out", str(tmp_path / "runs"), "--board", str(board), "--allow-dirty",
            *TINY]
    assert script.main(argv) == 0
    assert script.calls == ["train", "evaluate", "evaluate"] * 2
    base = board / "v2" / "training" / "sac-cirl-learning-curve-two-wall"
    frame = pd.read_csv(base.with_suffix(".csv"))
    assert sorted(zip(frame["encoder"], frame["steps"])) == [("none", 100), ("none", 200), ("scene", 100),
                                                             ("scene", 200)]
    assert set(frame["episode_set"]) == {"val"} and set(frame["standard_budget"]) == {18000}
    assert set(frame["episodes"]) == {2}  # of the 3 val episodes, the 1.0 m start is not scored
    assert ((0 <= frame["SR_lo"]) & (frame["SR_lo"] <= frame["SR"]) & (frame["SR"] <= frame["SR_hi"])
            & (frame["SR_hi"] <= 100)).all()
    assert all(base.with_suffix(s).stat().st_size > 1000 for s in (".png", ".svg"))
    # the snapshots' records say their steps, on the val split
    from sgbench.leaderboard import load_records

    records = load_records([tmp_path / "runs" / "two-wall-v2" / "scene"])
    assert sorted(set(records["budget"])) == [100, 200] and set(records["split"]) == {"val"}
    # the same command again: every training and snapshot is done, nothing is redone
    script.calls.clear()
    before = base.with_suffix(".csv").read_text()
    assert script.main(argv) == 0
    assert script.calls == [] and base.with_suffix(".csv").read_text() == before
    # published: each snapshot's records and each training's log, beside the curve
    published = board / "v2" / "training" / "sac-cirl-learning-curve-runs" / "two-wall"
    for encoder in ("none", "scene"):
        assert len(load_records([published / encoder / "seed0" / "200" / "records.sqlite.gz"])) == 3
        assert (published / encoder / "seed0" / "training" / "episodes.csv").stat().st_size > 0
        assert (published / encoder / "seed0" / "training" / "model.json").exists()
    # on a machine without the runs (a fresh clone), the published snapshots are not trained or played
    # again, and the curve compiles from them alone
    import shutil

    shutil.rmtree(tmp_path / "runs")
    base.with_suffix(".csv").unlink()
    assert script.main(argv) == 0 and script.calls == []
    assert base.with_suffix(".csv").read_text() == before
    assert not (tmp_path / "runs" / "two-wall-v2" / "train").exists()


def test_an_encoder_run_in_another_session_joins_the_published_curve(script, tmp_path):
    board = tmp_path / "board"
    common = ["--tasks", "pole:1", "--budget", "100", "--snapshots", "100", "--episodes", "2", "--text-encoder",
              "hashing", "--board", str(board), "--allow-dirty", *TINY]
    board_csv = board / "v1" / "pole-state-v1.csv"  # the board the curve is read against
    board_csv.parent.mkdir(parents=True)
    pd.DataFrame([dict(agent="dagger", builder="ground-truth", encoder="none", SR=0.3, SR_seed_lo=0.2, SR_seed_hi=0.4,
                       seeds=3, budget=1000, floor="dagger / ground-truth / none", floor_SR=0.3, floor_lo=0.2,
                       floor_hi=0.4),
                  dict(agent="sac-cirl", builder="ground-truth", encoder="scene", SR=0.19, SR_seed_lo=0.15,
                       SR_seed_hi=0.24, seeds=3, budget=18000, floor="dagger / ground-truth / none", floor_SR=0.3,
                       floor_lo=0.2, floor_hi=0.4)]).to_csv(board_csv, index=False)
    assert script.main(["--encoders", "scene", "--out", str(tmp_path / "session1"), *common]) == 0
    assert script.main(["--encoders", "none", "--out", str(tmp_path / "session2"), *common]) == 0
    assert script.calls == ["train", "evaluate"] * 2
    frame = pd.read_csv(board / "v1" / "training" / "sac-cirl-learning-curve-pole.csv")
    assert sorted(frame["encoder"]) == ["none", "scene"]  # the first session's line kept, from its published records
    assert set(frame["floor"]) == {"dagger / ground-truth / none"} and set(frame["floor_SR"]) == {30.0}
    scene = frame[frame["encoder"] == "scene"].iloc[0]
    assert (scene["board_SR"], scene["board_lo"], scene["board_hi"], scene["board_seeds"]) == (19.0, 15.0, 24.0, 3)
    assert frame.loc[frame["encoder"] == "none", "board_SR"].isna().all()  # no sac-cirl none row on this board


def test_records_of_uncommitted_code_are_not_published(script, tmp_path, monkeypatch, capsys):
    board = tmp_path / "board"
    monkeypatch.setattr(script, "code_versions", lambda db: ["0.4.0+g1234567.dirty"])
    argv = ["--tasks", "pole:1", "--encoders", "none", "--budget", "100", "--snapshots", "100", "--episodes", "2",
            "--text-encoder", "hashing", "--out", str(tmp_path / "runs"), "--board", str(board), *TINY]
    assert script.main(argv) == 0
    assert not (board / "v1" / "training" / "sac-cirl-learning-curve-runs" / "pole" / "none" / "seed0" / "100").exists()
    assert "uncommitted code" in capsys.readouterr().out
    # the curve still draws this invocation's own (unpublished) snapshot
    assert list(pd.read_csv(board / "v1" / "training" / "sac-cirl-learning-curve-pole.csv")["steps"]) == [100]


def test_a_rerun_evaluates_the_written_snapshots_and_summary_draws_only_what_finished(script, tmp_path, capsys):
    board, runs = tmp_path / "board", tmp_path / "runs"
    argv = ["--tasks", "pole:1", "--encoders", "none", "--budget", "200", "--snapshots", "100,200", "--episodes", "3",
            "--text-encoder", "hashing", "--out", str(runs), "--board", str(board), *TINY]
    real = script.call

    def no_evaluation(command, log):  # the training runs, each evaluation "fails"
        return real(command, log) if command[1] == "train" else 1

    script.call = no_evaluation
    assert script.main(argv) == 1
    csv = board / "v1" / "training" / "sac-cirl-learning-curve-pole.csv"
    assert not csv.exists()  # nothing evaluated: no curve
    script.call = real
    script.calls.clear()
    assert script.main(argv + ["--summary"]) == 0 and script.calls == [] and not csv.exists()
    assert script.main(argv) == 0
    assert script.calls == ["evaluate", "evaluate"]  # trained already: its snapshots only
    frame = pd.read_csv(csv)
    assert list(frame["steps"]) == [100, 200] and set(frame["episode_set"]) == {"v1 fixed set (no val split)"}
    assert set(frame["episodes"]) == {3}  # v1: every episode counts
    assert "no val split" in capsys.readouterr().out


def test_no_train_evaluates_the_snapshots_written_and_trains_nothing(script, tmp_path):
    argv = ["--tasks", "pole:1", "--encoders", "none", "--budget", "200", "--snapshots", "100,200", "--episodes", "2",
            "--text-encoder", "hashing", "--board", str(tmp_path / "board"), *TINY]
    nothing = ["--out", str(tmp_path / "empty"), "--no-train"]
    assert script.main(argv + nothing) == 0 and script.calls == []  # no training there: nothing to do
    assert not (tmp_path / "board" / "v1" / "training" / "sac-cirl-learning-curve-pole.csv").exists()
    real = script.call
    script.call = lambda command, log: real(command, log) if command[1] == "train" else 1  # a training, elsewhere
    assert script.main(argv + ["--out", str(tmp_path / "runs")]) == 1
    script.call = real
    script.calls.clear()
    assert script.main(argv + ["--out", str(tmp_path / "runs"), "--no-train"]) == 0
    assert script.calls == ["evaluate", "evaluate"]  # its snapshots, and no training


def test_no_train_publishes_snapshots_evaluated_elsewhere_while_the_training_runs(script, tmp_path):
    board, runs = tmp_path / "board", tmp_path / "runs"
    argv = ["--tasks", "pole:1", "--encoders", "none", "--budget", "200", "--snapshots", "100,200", "--episodes", "2",
            "--text-encoder", "hashing", "--out", str(runs), "--board", str(board), "--allow-dirty", *TINY]
    assert script.main(argv) == 0
    published = board / "v1" / "training" / "sac-cirl-learning-curve-runs" / "pole" / "none" / "seed0"
    import shutil

    shutil.rmtree(published)  # evaluated by another process (another board), not published here yet
    job = script.Job("pole", 1, "none", 0)
    curve = script.Curve(runs, board, 200, (100, 200), "hashing", 2, TINY[1::2], "sgbench")
    (curve.settings(job).run_dir() / "model.zip").unlink()  # and the training still running
    script.calls.clear()
    assert script.main(argv + ["--no-train"]) == 0
    assert script.calls == []  # nothing left to play
    from sgbench.leaderboard import load_records

    assert all(len(load_records([published / s / "records.sqlite.gz"])) == 2 for s in ("100", "200"))
    assert not (published / "training").exists()  # the log is published once the training is done


@pytest.mark.parametrize("extra, word", [(["--tasks", "pole:3"], "TASK:PROTOCOL"),
                                         (["--snapshots", "100,900"], "outside 1..200"),
                                         (["--jobs", "0"], "--jobs"),
                                         (["--tasks", "nowhere:1"], "unknown task 'nowhere'"),
                                         (["--encoders", "scene", "bogus"], "unknown graph encoder 'bogus'")])
def test_bad_arguments_are_refused_in_one_line(script, tmp_path, capsys, extra, word):
    out = tmp_path / "runs"
    assert script.main(["--budget", "200", "--out", str(out), "--board", str(tmp_path / "b"), *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0] and not out.exists()
    assert script.calls == []


def test_the_default_snapshots_start_at_the_standard_budget(monkeypatch):
    module = _load(monkeypatch)
    assert module.default_snapshots("two-wall", 180_000) == (10_000, 18_000, 50_000, 100_000, 180_000)
    assert module.default_snapshots("pole", 60_000) == (10_000, 18_000, 50_000, 60_000)
    assert module.default_snapshots("pole", 15_000) == (10_000, 15_000)
