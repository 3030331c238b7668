"""scripts/speed_table.py --only: the rows it does not measure stay in docs/speed.md."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    from script_loader import load_script

    return load_script("speed_table")


def test_a_part_keeps_its_rows_with_options_and_only_its_own():
    rows = ["`bench env` (state track) | a | b | c | 0.49 |",
            "`bench env --protocol 2` | a reset | 118.8 ms | 2.4 ms | 49.5 |",
            "`bench eval` (oracle) | x | y | z | 1.0 |",
            "`bench train` (sac-cirl, pole, v1) | x | y | z | 0.96 |"]
    script = _script()
    assert script.rows_of(rows, "env") == rows[:2]
    assert script.rows_of(rows, "eval") == rows[2:3]
    assert script.rows_of(rows, "train") == rows[3:]


def test_the_committed_table_has_every_part():
    script = _script()
    text = (ROOT / "docs" / "speed.md").read_text().split(script.START, 1)[1].split(script.END, 1)[0]
    rows = [line[2:] for line in text.splitlines() if line.startswith("| `bench ")]
    for part in script.PARTS:
        assert script.rows_of(rows, part), f"docs/speed.md has no `bench {part}` row"
    assert any(r.startswith("`bench env --protocol 2`") for r in rows)
