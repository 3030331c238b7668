"""A user's run sits beside the committed v2 rows without retraining anything."""

from __future__ import annotations

from pathlib import Path

from sgbench.cli import main
from sgbench.leaderboard import COMMITTED_RECORDS


def test_a_new_run_prints_beside_every_committed_row(tmp_path, capsys, monkeypatch):
    from sgbench import stats

    monkeypatch.setattr(stats, "REPS", 200)  # which rows print, not their intervals' last digit
    assert COMMITTED_RECORDS[-1].exists(), "the committed records of the v2 board's rows ship with the repository"
    mine = tmp_path / "mine"
    assert main(["evaluate", "--task", "two-wall", "--protocol", "2", "--agent", "random", "--episodes", "12",
                 "--text-encoder", "hashing", "--out", str(mine), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["leaderboard", str(mine), "--out", str(tmp_path / "board")]) == 0
    printed = capsys.readouterr().out
    table = printed.split("two-wall (state track, protocol v2)")[1].split("\n\n")[0]
    for row in ("| random |", "| dagger | ground-truth | scene |", "| dagger | ground-truth | none |", "| oracle |"):
        assert row in table, row
    assert table.strip().splitlines()[0].endswith("| P(> committed) |")  # the user's row against each committed one
    mine_row = next(line for line in table.splitlines() if line.startswith("| **yours** | random |"))
    assert "dagger scene " in mine_row and "spin " in mine_row and "oracle" not in mine_row.split("|")[-2]
    assert main(["leaderboard", str(mine), "--no-committed", "--out", str(tmp_path / "alone")]) == 0
    alone = capsys.readouterr().out
    assert "| random |" in alone and "| dagger |" not in alone


def test_committed_rows_name_the_shipped_checkpoints_by_their_hash():
    """A committed row that names a file in baselines/checkpoints/ carries that file's SHA-256,
    so a user's `sgbench evaluate` of the shipped checkpoint is the committed run, not a clash."""
    from sgbench.leaderboard import open_records
    from sgbench.records import checkpoint_sha256

    root = Path(__file__).resolve().parents[1]
    checked = 0
    boards = [root / "leaderboard" / board / "records" for board in ("v1", "v2")]
    for db in sorted(db for board in boards for db in board.glob("*/*/records.sqlite.gz")):
        with open_records(db) as con:
            for path, sha in con.execute("SELECT checkpoint, checkpoint_sha256 FROM runs WHERE checkpoint IS NOT NULL"):
                if path.startswith("baselines/checkpoints/"):
                    assert (root / path).exists(), f"{db}: names {path}, which is not shipped"
                    assert checkpoint_sha256(root / path) == sha, f"{db}: {path} is not the file it was played with"
                    checked += 1
    assert checked >= 20


def test_shipped_checkpoints_stay_under_the_40_mb_cap():
    root = Path(__file__).resolve().parents[1] / "baselines" / "checkpoints"
    files = [p for p in root.rglob("*") if p.is_file()]
    assert len([p for p in files if p.name == "model.zip"]) >= 40
    assert sum(p.stat().st_size for p in files) < 40e6, "baselines/checkpoints/ is over the issue's 40 MB cap"


def test_a_compressed_records_file_reads_as_its_database_and_a_spoilt_one_is_refused(tmp_path, capsys):
    import gzip

    import pandas as pd

    from sgbench.leaderboard import load_records

    packed = next(COMMITTED_RECORDS[-1].glob("two-wall/dagger-ground-truth-target-seed1/records.sqlite.gz"))
    plain = tmp_path / "plain" / "records.sqlite"
    plain.parent.mkdir()
    plain.write_bytes(gzip.decompress(packed.read_bytes()))
    a, b = load_records([packed]).drop(columns="source"), load_records([tmp_path / "plain"]).drop(columns="source")
    assert len(a) == 540
    pd.testing.assert_frame_equal(a, b)
    spoilt = tmp_path / "spoilt" / "records.sqlite.gz"
    spoilt.parent.mkdir()
    spoilt.write_bytes(packed.read_bytes()[:100])
    assert main(["leaderboard", str(tmp_path / "spoilt"), "--no-committed", "--out", str(tmp_path / "board")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "records.sqlite.gz" in err[0] and "leave it out" in err[0]
    assert not (tmp_path / "board").exists()


def test_a_shipped_checkpoint_reproduces_its_committed_records_outcomes(tmp_path):
    """'Reproduces' means outcomes: the shipped checkpoint of a published v2 row, evaluated again,
    gives each episode the success, collision and time-out its committed record holds (the
    trajectories may differ by a step or two: physics on another machine is not bit-identical)."""
    from sgbench.evaluate import EvalConfig, evaluate
    from sgbench.leaderboard import load_records

    root = Path(__file__).resolve().parents[1]
    run = "pole/dagger-ground-truth-target-seed1"
    committed = load_records([root / "leaderboard" / "v2" / "records" / run])
    committed = committed[committed["split"] == "test"].set_index("episode_id")
    checkpoint = committed["checkpoint"].iloc[0]
    assert checkpoint.startswith("baselines/checkpoints/") and (root / checkpoint).exists()
    again = evaluate(EvalConfig(task="pole", agent="dagger", encoder="target", protocol=2, split="test",
                                checkpoint=str(root / checkpoint), episodes=6, out=str(tmp_path / "again")),
                     progress=False).set_index("episode_id")
    assert len(again) == 6
    for column in ("success", "collision", "time_out"):
        assert (again[column].astype(bool) == committed.loc[again.index, column].astype(bool)).all(), column
