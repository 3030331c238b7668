"""Records and the leaderboard: durable, never double-counted, never mixing versions."""

import sqlite3

import pandas as pd
import pytest

from sgbench.leaderboard import leaderboard_tables, load_records, write_leaderboard
from sgbench.protocol import ProtocolError
from sgbench.records import EpisodeRecord, RecordStore, RunInfo


def run(agent="oracle", seed=0, track="state", budget=0, standard=0, encoder="-"):
    return RunInfo(task="pole", task_spec_hash="h", episode_set_hash="e", track=track, builder="-", builder_options={},
                   encoder=encoder, encoder_options={}, text_encoder="hashing", agent=agent, agent_options={},
                   seed=seed, budget=budget, standard_budget=standard, checkpoint=None, code_version="test")


def rec(i, success, distance=2.0):
    return EpisodeRecord(f"pole-{i:04d}", 0, None, distance, 0.5, success, not success, False, 0.8 * success,
                         2.0, 2.5, 1.0, 0.1, 100, 0.05)


def test_records_are_unique_and_resumable(tmp_path):
    db = tmp_path / "records.sqlite"
    r = run()
    with RecordStore(db) as store:
        store.ensure_run(r)
        assert store.add(r.run_id, rec(0, True)) and store.add(r.run_id, rec(1, False))
        assert not store.add(r.run_id, rec(1, True))  # never counted twice
    with RecordStore(db) as store:  # reopened: everything is still there
        assert store.done_episode_ids(r.run_id) == {"pole-0000", "pole-0001"}
        frame = store.episodes_frame([r.run_id])
        assert list(frame["success"]) == [1, 0]
    assert sqlite3.connect(db).execute("PRAGMA journal_mode").fetchone()[0] == "wal"


def test_run_id_depends_on_what_defines_a_run():
    assert run().run_id == run().run_id
    assert run(seed=1).run_id != run().run_id and run(seed=1).config_hash == run().config_hash
    assert run(encoder="scene").config_hash != run().config_hash


def test_foreign_protocol_version_is_refused_without_writing(tmp_path):
    db = tmp_path / "records.sqlite"
    with RecordStore(db):
        pass
    conn = sqlite3.connect(db)
    conn.execute("UPDATE meta SET value='0' WHERE key='protocol_version'")
    conn.commit()
    conn.close()
    before = db.read_bytes()
    with pytest.raises(ProtocolError, match="protocol version '0'.*nothing was written"):
        RecordStore(db)
    assert db.read_bytes() == before


def test_leaderboard_never_mixes_tracks_and_marks_budgets(tmp_path):
    with RecordStore(tmp_path / "a" / "records.sqlite") as store:
        for seed in (0, 1):
            r = run(agent="sac-cirl", seed=seed, budget=1000, standard=2000, encoder="scene")
            store.ensure_run(r)
            for i in range(10):
                store.add(r.run_id, rec(i, i < 6 + seed, distance=2.0 if i < 5 else 2.4))
        r = run(track="rgb")
        store.ensure_run(r)
        store.add(r.run_id, rec(0, True))
    frame = load_records([tmp_path])
    tables = leaderboard_tables(frame)
    assert set(tables) == {("1", "state", "pole"), ("1", "rgb", "pole")}
    row = tables[("1", "state", "pole")].iloc[0]
    assert row["seeds"] == 2 and row["episodes"] == 20 and row["SR"] == pytest.approx(13 / 20)
    assert row["SR@2"] == pytest.approx(1.0) and row["SR@2.4"] == pytest.approx(0.3)
    assert row["nonstandard_budget"]
    written = write_leaderboard(frame, tmp_path / "board")
    names = {p.name for p in written}
    assert {"pole-state-v1.md", "pole-state-v1.csv", "pole-state-v1.png", "pole-rgb-v1.md", "README.md",
            "records-summary.csv"} <= names
    md = (tmp_path / "board" / "pole-state-v1.md").read_text()
    assert "1,000 †" in md and "sac-cirl" in md
    assert pd.read_csv(tmp_path / "board" / "pole-state-v1.csv").shape[0] == 1
    # the same database found twice counts once
    assert len(load_records([tmp_path, tmp_path / "a" / "records.sqlite"])) == len(frame)
