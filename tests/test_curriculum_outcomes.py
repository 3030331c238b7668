"""The diagnosis of curriculum training logs: outcome shares per level, free episodes apart."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from dataclasses import asdict
from pathlib import Path

import pandas as pd
import pytest

from sgbench.curriculum import CurriculumConfig
from sgbench.viz.curriculum_outcomes import level_name, level_outcomes, load_episodes, plot_outcomes, run_outcomes

CONFIG = CurriculumConfig(r_start=1.0, r_step=0.5, r_max=3.0, phi_step=math.pi / 3, phi_max=math.pi)
OLD_COLUMNS = ["episode", "steps", "length", "level_R", "level_phi", "demo", "success", "collision", "time_out", "return"]


def _run(folder: Path, rows: list[tuple], columns=OLD_COLUMNS) -> Path:
    folder.mkdir(parents=True)
    pd.DataFrame(rows, columns=columns).to_csv(folder / "episodes.csv", index=False)
    (folder / "model.json").write_text(json.dumps(dict(curriculum_config=asdict(CONFIG), seed=0)))
    return folder


def _row(k, length, R, phi, demo=0, outcome="success"):
    return (k, k * 10, length, R, phi, demo, int(outcome == "success"), int(outcome == "collision"),
            int(outcome == "time-out"), 0.0)


@pytest.fixture
def old_log(tmp_path):
    rows = [_row(k, 1, 1.0, 0.0) for k in range(4)]  # 4 free successes at level 1
    rows += [_row(4, 9, 1.0, 0.0, demo=1)]  # a demonstration: not counted
    rows += [_row(5 + k, 12, 1.0, math.pi / 3, outcome=o)
             for k, o in enumerate(["collision"] * 6 + ["success", "time-out"])]
    rows += [_row(13, 7, 1.5, 0.0, outcome="collision")]
    return _run(tmp_path / "run", rows)


def test_an_old_log_gets_its_levels_from_the_starts_and_free_episodes_are_told_apart(old_log):
    frame = load_episodes(old_log)
    assert list(frame["level"]) == [0] * 5 + [1] * 8 + [4]
    assert (frame["outcome"] == "free").sum() == 4
    table = level_outcomes(frame).set_index("level")
    assert table.loc[0, "episodes"] == 4 and table.loc[0, "free"] == 4 and table.loc[0, "success"] == 100.0
    assert table.loc[0, "driven"] == 0 and math.isnan(table.loc[0, "success_driven"])
    assert table.loc[1, "episodes"] == 8 and table.loc[1, "collision"] == 75.0
    assert table.loc[1, "success"] == 12.5 and table.loc[1, "time_out"] == 12.5
    assert table.loc[4, "collision"] == 100.0
    total = run_outcomes(frame)
    assert total["episodes"] == 13 and total["success"] == pytest.approx(100 * 5 / 13)
    assert total["success_driven"] == pytest.approx(100 * 1 / 9)
    assert level_name(1, CONFIG) == "2: 1.00 m, 60°" and level_name(4, CONFIG) == "5: 1.50 m, 0°"


def test_a_new_log_reads_its_level_column_and_leaves_replays_out(tmp_path):
    columns = OLD_COLUMNS + ["replay", "level"]
    rows = [(*_row(0, 12, 1.7, 0.4, outcome="collision"), 0, 5), (*_row(1, 3, 1.2, 0.1), 1, 5)]
    frame = load_episodes(_run(tmp_path / "new", rows, columns))
    assert list(frame["level"]) == [5, 5]
    table = level_outcomes(frame)
    assert list(table["episodes"]) == [1] and list(table["collision"]) == [100.0]  # the replay is not counted


def test_the_figure_is_written_as_svg_and_png(old_log, tmp_path):
    closest = dict(touch=(0.5, 0.7, 0.84), start=(0.55, 0.75, 0.89))
    written = plot_outcomes({0: old_log, 1: old_log}, "t", tmp_path / "fig" / "x-outcomes", closest=closest)
    assert [p.suffix for p in written] == [".svg", ".png"] and all(p.stat().st_size > 1000 for p in written)


def test_the_diagnosis_script_refuses_a_folder_without_a_log_in_one_line(tmp_path):
    script = Path(__file__).resolve().parents[1] / "scripts" / "sac_cirl_diagnosis.py"
    out = subprocess.run([sys.executable, str(script), "--out", str(tmp_path), "--note", str(tmp_path / "n.md"),
                          str(tmp_path / "nothing")], capture_output=True, text=True)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1 and "episodes.csv" in out.stderr
    assert not (tmp_path / "n.md").exists()
