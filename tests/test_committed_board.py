"""A user's run sits beside the committed v2 rows without retraining anything."""

from __future__ import annotations

from sgbench.cli import main
from sgbench.leaderboard import COMMITTED_RECORDS


def test_a_new_run_prints_beside_every_committed_row(tmp_path, capsys):
    assert COMMITTED_RECORDS[0].exists(), "the committed records of the board's rows ship with the repository"
    mine = tmp_path / "mine"
    assert main(["evaluate", "--task", "two-wall", "--protocol", "2", "--agent", "random", "--episodes", "12",
                 "--text-encoder", "hashing", "--out", str(mine), "--quiet"]) == 0
    capsys.readouterr()
    assert main(["leaderboard", str(mine), "--out", str(tmp_path / "board")]) == 0
    printed = capsys.readouterr().out
    table = printed.split("two-wall (state track, protocol v2)")[1].split("\n\n")[0]
    for row in ("| random |", "| dagger | ground-truth | scene |", "| dagger | ground-truth | none |", "| oracle |"):
        assert row in table, row
    assert main(["leaderboard", str(mine), "--no-committed", "--out", str(tmp_path / "alone")]) == 0
    alone = capsys.readouterr().out
    assert "| random |" in alone and "| dagger |" not in alone
