"""sgbench evaluate: records, resume after kill -9, worker-count invariance, Ray, bad input."""

import os
import signal
import sqlite3
import subprocess
import sys
import time
from dataclasses import replace

import pytest

from sgbench.evaluate import EvalConfig, evaluate, summarize
from sgbench.protocol import ProtocolError

KEYS = ["episode_id", "success", "collision", "time_out", "steps", "final_distance_error", "path_length", "spl"]
BASE = EvalConfig(task="random-chairs", agent="random", text_encoder="hashing", episodes=12, out="unused")


def records(frame):
    return frame.sort_values("episode_id")[KEYS].reset_index(drop=True)


def test_oracle_records_every_field(tmp_path):
    config = replace(BASE, agent="oracle", out=str(tmp_path), episodes=8)
    frame = evaluate(config, progress=False, log=lambda m: None)
    assert len(frame) == 8 and frame["success"].all() and (frame["spl"] > 0.5).all()
    row = frame.iloc[0]
    for field in ("protocol_version", "task_spec_hash", "episode_set_hash", "builder", "encoder", "agent",
                  "config_hash", "seed", "code_version", "wall_time", "shortest_path", "final_angle_error"):
        assert field in frame.columns and row[field] is not None
    assert row["builder"] == "-"  # the oracle reads no graph
    table = summarize(frame)
    assert list(table["seed"]) == ["0", "mean", "std"] and table.iloc[0]["SR"] == 1.0


def test_results_do_not_depend_on_worker_count(tmp_path):
    one = evaluate(replace(BASE, out=str(tmp_path / "w1"), workers=1), progress=False, log=lambda m: None)
    two = evaluate(replace(BASE, out=str(tmp_path / "w2"), workers=2), progress=False, log=lambda m: None)
    assert records(one).equals(records(two))
    assert 0 < one["steps"].sum()


def test_ray_backend_writes_the_same_records(tmp_path):
    pytest.importorskip("ray")
    local = evaluate(replace(BASE, out=str(tmp_path / "local"), episodes=6), progress=False, log=lambda m: None)
    remote = evaluate(replace(BASE, out=str(tmp_path / "ray"), episodes=6, workers=2, backend="ray"),
                      progress=False, log=lambda m: None)
    assert records(local).equals(records(remote))


def test_kill_minus_nine_then_resume(tmp_path):
    out = tmp_path / "killed"
    cmd = [sys.executable, "-m", "sgbench.cli", "evaluate", "--task", "pole", "--agent", "random", "--episodes", "30",
           "--text-encoder", "hashing", "--out", str(out), "--quiet"]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    db = out / "records.sqlite"
    deadline = time.time() + 120
    count = 0
    while time.time() < deadline and proc.poll() is None:
        time.sleep(0.2)
        if db.exists():
            try:
                count = sqlite3.connect(db).execute("SELECT COUNT(*) FROM episodes").fetchone()[0]
            except sqlite3.Error:
                continue
            if count >= 3:
                break
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert 3 <= count < 30, f"the run was not caught mid-way ({count} records)"
    rc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert rc.returncode == 0, rc.stderr
    resumed = sqlite3.connect(db).execute("SELECT episode_id, success, steps FROM episodes ORDER BY episode_id").fetchall()
    assert len(resumed) == 30 and len({r[0] for r in resumed}) == 30
    clean = evaluate(EvalConfig(task="pole", agent="random", text_encoder="hashing", episodes=30,
                                out=str(tmp_path / "clean")), progress=False, log=lambda m: None)
    assert [tuple(r) for r in clean.sort_values("episode_id")[["episode_id", "success", "steps"]].values] == \
        [(a, b, c) for a, b, c in resumed]


@pytest.mark.parametrize("change, message", [
    (dict(task="nope"), "unknown task 'nope'; valid tasks: pole"),
    (dict(builder="nope"), "unknown graph builder 'nope'; valid graph builders: ground-truth"),
    (dict(encoder="nope"), "unknown graph encoder 'nope'; valid graph encoders: attention"),
    (dict(agent="nope"), "unknown agent 'nope'; valid agents: dagger, greedy"),
    (dict(checkpoint="x.zip"), "agent 'random' is not trainable"),
    (dict(workers=0), "--workers must be >= 1"),
])
def test_bad_input_is_refused_before_anything_is_written(tmp_path, change, message):
    out = tmp_path / "out"
    with pytest.raises((ValueError, KeyError)) as err:
        evaluate(replace(BASE, out=str(out), **change), progress=False)
    assert message in str(err.value)
    assert not out.exists()


def test_foreign_protocol_database_is_refused(tmp_path):
    out = tmp_path / "old"
    evaluate(replace(BASE, out=str(out), episodes=1), progress=False, log=lambda m: None)
    conn = sqlite3.connect(out / "records.sqlite")
    conn.execute("UPDATE meta SET value='0'")
    conn.commit()
    conn.close()
    with pytest.raises(ProtocolError, match="protocol version '0'"):
        evaluate(replace(BASE, out=str(out), episodes=2), progress=False)
    assert sqlite3.connect(out / "records.sqlite").execute("SELECT COUNT(*) FROM episodes").fetchone()[0] == 1


def test_videos_and_leaderboard_from_the_cli(tmp_path, capsys):
    from sgbench.cli import main

    out = tmp_path / "run"
    assert main(["evaluate", "--task", "pole", "--agent", "oracle", "--episodes", "2", "--video", "1",
                 "--text-encoder", "hashing", "--out", str(out), "--quiet"]) == 0
    gif = next((out / "videos").glob("*.gif"))
    assert gif.read_bytes()[:6] == b"GIF89a" and gif.stat().st_size > 10_000
    text = capsys.readouterr().out
    assert "SR_lo" in text and "oracle" in text
    board = tmp_path / "board"
    assert main(["leaderboard", str(tmp_path), "--no-committed", "--out", str(board)]) == 0
    readme = (board / "README.md").read_text()
    assert "| oracle | - | - |" in readme and (board / "pole-state-v1.png").exists()


def test_leaderboard_rows_name_non_default_options():
    from sgbench.leaderboard import _with_options

    assert _with_options("sac-cirl", '{"curriculum": false}') == "sac-cirl (curriculum=false)"
    assert _with_options("noisy", {"miss_prob": 0.3, "jitter": 0.1}) == "noisy (jitter=0.1, miss_prob=0.3)"
    assert _with_options("scene", "{}") == "scene" and _with_options("-", None) == "-"


def test_code_version_is_dirty_for_code_changes_not_for_results_or_docs(tmp_path):
    from sgbench.evaluate import code_version

    git = lambda *a: subprocess.run(["git", "-C", str(tmp_path), *a], check=True, capture_output=True)  # noqa: E731
    git("init", "-q")
    for name in ("sgbench/agent.py", "leaderboard/v2/board.csv", "docs/index.md"):
        (tmp_path / name).parent.mkdir(parents=True, exist_ok=True)
        (tmp_path / name).write_text("a\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "first")
    clean = code_version(tmp_path)
    assert "+" in clean and not clean.endswith(".dirty")
    (tmp_path / "leaderboard/v2/board.csv").write_text("b\n")  # a board compiled again
    (tmp_path / "docs/index.md").write_text("b\n")
    (tmp_path / "notes.txt").write_text("untracked\n")
    assert code_version(tmp_path) == clean
    (tmp_path / "sgbench/agent.py").write_text("b\n")  # the code that evaluates changed
    assert code_version(tmp_path) == clean + ".dirty"
