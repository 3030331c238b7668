"""Records and the leaderboard: durable, never double-counted, never mixing versions."""

import sqlite3

import pandas as pd
import pytest

from sgbench.leaderboard import leaderboard_tables, load_records, write_leaderboard
from sgbench.protocol import PROTOCOL_VERSION, ProtocolError
from sgbench.records import (SCHEMA, EpisodeRecord, RecordStore, RunInfo, checkpoint_sha256, pack_records,
                             recorded_episodes)


def run(agent="oracle", seed=0, track="state", budget=0, standard=0, encoder="-", checkpoint=None):
    return RunInfo(task="pole", task_spec_hash="h", episode_set_hash="e", track=track, builder="-", builder_options={},
                   encoder=encoder, encoder_options={}, text_encoder="hashing", agent=agent, agent_options={},
                   seed=seed, budget=budget, standard_budget=standard, checkpoint=None if checkpoint is None else
                   str(checkpoint), code_version="test",
                   checkpoint_sha256=None if checkpoint is None else checkpoint_sha256(checkpoint))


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


def test_a_packed_copy_holds_every_record_even_from_the_write_ahead_log_and_is_byte_stable(tmp_path):
    db, r = tmp_path / "records.sqlite", run()
    store = RecordStore(db).__enter__()  # still open: its last rows may sit in the write-ahead log
    store.ensure_run(r)
    for i in range(5):
        store.add(r.run_id, rec(i, i % 2 == 0))
    first, second = tmp_path / "a" / "records.sqlite.gz", tmp_path / "b" / "records.sqlite.gz"
    pack_records(db, first)
    pack_records(db, second)
    store.__exit__(None, None, None)
    assert list(load_records([first])["success"].astype(int)) == [1, 0, 1, 0, 1]
    assert first.read_bytes() == second.read_bytes()  # no name or time in the gzip header
    assert sorted(p.name for p in first.parent.iterdir()) == ["records.sqlite.gz"]  # no temporary left
    assert recorded_episodes(first) == 5 == recorded_episodes(db)  # counted in either form
    cut = tmp_path / "cut" / "records.sqlite.gz"
    cut.parent.mkdir()
    cut.write_bytes(first.read_bytes()[:40])  # a copy cut short reads as nothing recorded
    assert recorded_episodes(cut) == 0


def test_run_id_depends_on_what_defines_a_run():
    assert run().run_id == run().run_id
    assert run(seed=1).run_id != run().run_id and run(seed=1).config_hash == run().config_hash
    assert run(encoder="scene").config_hash != run().config_hash


def test_records_of_another_checkpoint_file_never_join_a_run(tmp_path):
    old, new, copy = (tmp_path / f"{name}.zip" for name in ("old", "new", "copy"))
    old.write_bytes(b"weights of the first training")
    new.write_bytes(b"weights of a retraining with the same settings")
    copy.write_bytes(old.read_bytes())
    first, retrained = run(agent="sac-cirl", checkpoint=old), run(agent="sac-cirl", checkpoint=new)
    assert retrained.run_id == first.run_id  # same settings and seed: the id alone cannot tell them apart
    db = tmp_path / "records.sqlite"
    with RecordStore(db) as store:
        store.ensure_run(retrained)  # killed before its first episode: the run takes the next file
        store.ensure_run(first)
        store.add(first.run_id, rec(0, True))
        with pytest.raises(ProtocolError, match=r"1 episode records of checkpoint .*old.zip.*new.zip.*nothing was written"):
            store.ensure_run(retrained)
        store.ensure_run(run(agent="sac-cirl", checkpoint=copy))  # the same bytes elsewhere: the same agent goes on
        assert store.done_episode_ids(first.run_id) == {"pole-0000"}
        assert store.conn.execute("SELECT checkpoint FROM runs").fetchall() == [(str(old),)]


def test_leaderboard_refuses_one_run_id_from_two_checkpoint_files(tmp_path):
    for name in ("old", "new"):
        model = tmp_path / f"{name}.zip"
        model.write_bytes(name.encode())
        r = run(agent="sac-cirl", checkpoint=model)
        with RecordStore(tmp_path / name / "records.sqlite") as store:
            store.ensure_run(r)
            store.add(r.run_id, rec(0, name == "old"))
    with pytest.raises(ProtocolError, match=r"different checkpoint files in .*new.*old.*leave one of these databases out"):
        load_records([tmp_path])
    assert len(load_records([tmp_path / "old", tmp_path / "old" / "records.sqlite"])) == 1  # one file twice: once


def test_runs_recorded_before_the_checkpoint_hash_adopt_their_next_checkpoint(tmp_path):
    db = tmp_path / "records.sqlite"
    conn = sqlite3.connect(db)  # a database of the schema before the hash column
    conn.executescript(SCHEMA.replace(",\n    checkpoint_sha256 TEXT,\n    plugins TEXT,\n    set_size INTEGER", ""))
    conn.execute("INSERT INTO meta VALUES ('protocol_version', ?)", (PROTOCOL_VERSION,))
    conn.commit()
    assert "checkpoint_sha256" not in {c[1] for c in conn.execute("PRAGMA table_info(runs)")}
    model = tmp_path / "model.zip"
    model.write_bytes(b"the weights the old records came from")
    r = run(agent="sac-cirl", checkpoint=model)
    values = dict(r.__dict__, run_id=r.run_id, config_hash=r.config_hash, created_at=0.0,
                  builder_options="{}", encoder_options="{}", agent_options="{}")
    for key in ("checkpoint_sha256", "plugins", "set_size"):  # columns added since
        values.pop(key)
    conn.execute(f"INSERT INTO runs ({', '.join(values)}) VALUES ({', '.join(':' + k for k in values)})", values)
    episode = dict(rec(0, True).__dict__, run_id=r.run_id, recorded_at=0.0)
    episode.pop("extra")
    conn.execute(f"INSERT INTO episodes ({', '.join(episode)}) VALUES ({', '.join(':' + k for k in episode)})", episode)
    conn.commit()
    conn.close()
    with RecordStore(db) as store:
        store.ensure_run(r)
        assert store.conn.execute("SELECT checkpoint_sha256 FROM runs").fetchone()[0] == checkpoint_sha256(model)
        model.write_bytes(b"a retraining")
        with pytest.raises(ProtocolError, match="1 episode records of .*mix two agents"):
            store.ensure_run(run(agent="sac-cirl", checkpoint=model))


def test_checkpoint_hash_reads_a_file_or_a_folder(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "w.bin").write_bytes(b"x")
    before = checkpoint_sha256(tmp_path / "a")
    assert before == checkpoint_sha256(tmp_path / "a") and len(before) == 64
    (tmp_path / "a" / "w.bin").rename(tmp_path / "a" / "v.bin")  # the same bytes under another name
    assert checkpoint_sha256(tmp_path / "a") != before
    assert checkpoint_sha256(tmp_path / "a" / "v.bin") != checkpoint_sha256(tmp_path / "a")


def test_records_summary_names_each_runs_checkpoint_and_keeps_untrained_agents(tmp_path):
    model = tmp_path / "model.zip"
    model.write_bytes(b"weights")
    with RecordStore(tmp_path / "records.sqlite") as store:
        for r in (run(), run(agent="sac-cirl", encoder="scene", checkpoint=model)):
            store.ensure_run(r)
            store.add(r.run_id, rec(0, True))
            store.add(r.run_id, rec(1, False))
    write_leaderboard(load_records([tmp_path]), tmp_path / "board")
    summary = pd.read_csv(tmp_path / "board" / "records-summary.csv").set_index("agent")
    assert list(summary.index) == ["oracle", "sac-cirl"] and list(summary["episodes"]) == [2, 2]
    assert pd.isna(summary.loc["oracle", "checkpoint_sha256"])
    assert summary.loc["sac-cirl", "checkpoint_sha256"] == checkpoint_sha256(model)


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
    # a board's hand-written claims open its README, its notes close it; the tables stay in between
    (tmp_path / "board" / "CLAIMS.md").write_text("## What the paper claims\n\n| claim | evidence |\n")
    (tmp_path / "board" / "NOTES.md").write_text("## Notes\n\nclosing words\n")
    write_leaderboard(frame, tmp_path / "board")
    readme = (tmp_path / "board" / "README.md").read_text()
    assert readme.startswith("# sgbench leaderboard\n\n## What the paper claims")
    assert readme.index("What the paper claims") < readme.index("## pole (state track") < readme.index("closing words")
    # the same database found twice counts once
    assert len(load_records([tmp_path, tmp_path / "a" / "records.sqlite"])) == len(frame)
