"""The bad-input battery (issue 17): every fault a user can run into ends with one clear line
(what, where, what to do), exit code 2, no traceback, and nothing written or half-written.

Each case runs the command line as a user would (``sgbench.cli.main``, or a real process
where a kill is part of the case) and checks the message, the exit code and the files.
"""

from __future__ import annotations

import importlib
import os
import shutil
import signal
import sqlite3
import subprocess
import sys
import time
from pathlib import Path

import pytest

from sgbench.cli import main

REPO = Path(__file__).resolve().parents[1]
SHIPPED = REPO / "baselines" / "checkpoints" / "dagger" / "pole-ground-truth-scene-state-seed0"
FAST = ["--task", "pole", "--text-encoder", "hashing", "--quiet"]


def files_under(path: Path) -> list[Path]:
    path = Path(path)
    return sorted(p for p in path.rglob("*") if p.is_file()) if path.exists() else []


def refused(capsys, argv: list[str], *fragments: str) -> str:
    """Run ``sgbench argv``: exit code 2, one error line (the last of stderr) holding every fragment."""
    rc = main(argv)
    out, err = capsys.readouterr()
    assert rc == 2, f"exit code {rc}\n{out}\n{err}"
    assert "Traceback" not in err, err
    line = err.strip().splitlines()[-1]
    assert line.startswith(f"sgbench {argv[0]}: error: "), err
    for fragment in fragments:
        assert fragment in line, f"{fragment!r} not in {line!r}"
    return line


def evaluate(out: Path, *extra: str, agent: str = "random") -> list[str]:
    return ["evaluate", "--agent", agent, *FAST, "--out", str(out), *extra]


def counts(db: Path) -> tuple[int, int]:
    conn = sqlite3.connect(db)
    try:
        return tuple(conn.execute(f"SELECT COUNT(*) FROM {t}").fetchone()[0] for t in ("runs", "episodes"))
    finally:
        conn.close()


NAN_ENCODER = '''
import torch


class NanOnRealGraphs(torch.nn.Module):
    """Finite on the dummy batch (5 nodes), NaN on real graphs (padded to 32 nodes)."""

    def __init__(self, text_dim):
        super().__init__()
        self.output_dim = 2
        self.layer = torch.nn.Linear(1, 2)

    def forward(self, nodes, mask, goal, pose):
        out = self.layer(mask.sum(dim=1, keepdim=True))
        return out * float("nan") if nodes.shape[1] > 5 else out
'''


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    """A folder of a user's plugin modules, the working directory (``module:attr`` resolves from
    it as ``python -m`` would, without PYTHONPATH); sys.path is restored afterwards."""
    folder = tmp_path / "plugins"
    folder.mkdir()
    monkeypatch.setattr(sys, "path", list(sys.path))
    monkeypatch.chdir(folder)

    def write(name: str, source: str) -> Path:
        path = folder / f"{name}.py"
        path.write_text(source)
        importlib.invalidate_caches()
        return path

    return write


def _mount_tmpfs(path: Path, options: str) -> bool:
    path.mkdir(parents=True, exist_ok=True)
    if os.geteuid() != 0 or shutil.which("mount") is None:
        return False
    return subprocess.run(["mount", "-t", "tmpfs", "-o", options, "tmpfs", str(path)],
                          capture_output=True).returncode == 0


@pytest.fixture
def small_disk(tmp_path):
    """A real 2 MiB file system (tmpfs) to fill up; skipped where this process may not mount one."""
    where = tmp_path / "disk"
    if not _mount_tmpfs(where, "size=2m"):
        pytest.skip("needs root to mount a small tmpfs (a real full disk)")
    yield where
    subprocess.run(["umount", "-l", str(where)], capture_output=True)


@pytest.fixture
def read_only_dir(tmp_path):
    """A folder no one may write: a read-only tmpfs as root (root ignores modes), else mode 0o555."""
    where = tmp_path / "ro"
    if os.geteuid() == 0:
        if not _mount_tmpfs(where, "ro,size=64k"):
            pytest.skip("root without mount: cannot make a read-only folder")
        yield where
        subprocess.run(["umount", "-l", str(where)], capture_output=True)
    else:
        where.mkdir()
        where.chmod(0o555)
        yield where
        where.chmod(0o755)


# ---------------------------------------------------------------------------- --episodes
@pytest.mark.parametrize("k, fragment", [("0", "at least 1, got 0"), ("-5", "at least 1, got -5"),
                                         ("100000", "has only 300 episodes")])
def test_episodes_out_of_range(capsys, tmp_path, k, fragment):
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--episodes", k), "--episodes", fragment)
    assert not out.exists()


# ---------------------------------------------------------------------------- workers and checkpoints
def test_agent_failing_in_its_worker_ends_the_command_at_once(capsys, tmp_path, plugin_dir):
    plugin_dir("needs_gpu", '''
class NeedsGpu:
    """An agent whose constructor fails (as one needing a missing device would)."""

    def __init__(self, env, seed=0):
        raise RuntimeError("no CUDA device here")
''')
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--episodes", "4", "--workers", "2", agent="needs_gpu:NeedsGpu"),
            "agent 'needs_gpu:NeedsGpu' failed to start", "RuntimeError: no CUDA device here", "worker")
    assert files_under(out) == []


def test_truncated_checkpoint_with_workers_is_refused_before_a_run_row(capsys, tmp_path):
    ckpt = tmp_path / "ckpt" / "model.zip"
    ckpt.parent.mkdir()
    whole = (SHIPPED / "model.zip").read_bytes()
    ckpt.write_bytes(whole[: len(whole) // 2])  # cut short: half a file
    shutil.copy(SHIPPED / "model.json", ckpt.parent / "model.json")
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--encoder", "scene", "--checkpoint", str(ckpt), "--workers", "2",
                             agent="dagger"), str(ckpt), "truncated or corrupt", "--retrain")
    assert not out.exists()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_corrupted_checkpoint_bytes_are_refused_before_a_run_row(capsys, tmp_path, workers):
    """Bytes changed inside a deflated member (the length is whole): zlib fails, not the zip's directory."""
    ckpt = tmp_path / "ckpt" / "model.zip"
    ckpt.parent.mkdir()
    import random
    import zipfile
    import zlib

    whole = bytearray((SHIPPED / "model.zip").read_bytes())
    with zipfile.ZipFile(SHIPPED / "model.zip") as archive:
        start = archive.getinfo("policy.pth").header_offset + 100  # inside the deflated weights
    rng = random.Random(0)
    whole[start:start + 256] = bytes(rng.randrange(256) for _ in range(256))
    ckpt.write_bytes(bytes(whole))
    with pytest.raises(zlib.error), zipfile.ZipFile(ckpt) as archive:  # the fault of the case: zlib's, not the zip's
        archive.testzip()
    shutil.copy(SHIPPED / "model.json", ckpt.parent / "model.json")
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--encoder", "scene", "--checkpoint", str(ckpt), "--workers", workers,
                             agent="dagger"), str(ckpt), "truncated or corrupt", "--retrain")
    assert not out.exists()


def test_bad_sidecar_names_its_file(capsys, tmp_path):
    ckpt = tmp_path / "ckpt" / "model.zip"
    ckpt.parent.mkdir()
    shutil.copy(SHIPPED / "model.zip", ckpt)
    (ckpt.parent / "model.json").write_text('{"task": "pole", "seed"')  # cut short
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--encoder", "scene", "--checkpoint", str(ckpt), agent="dagger"),
            str(ckpt.parent / "model.json"), "not valid JSON")
    assert not out.exists()


def test_encoder_nan_on_real_graphs_names_the_plugin_and_leaves_nothing(capsys, tmp_path, plugin_dir):
    plugin_dir("nan_encoder", NAN_ENCODER)
    out = tmp_path / "out"
    line = refused(capsys, evaluate(out, "--encoder", "nan_encoder:NanOnRealGraphs", "--budget", "60",
                                    "--hyper", "learning_starts=10", "--hyper", "distill_steps=0", "--episodes", "2",
                                    agent="dagger"),
                   "graph encoder 'nan_encoder:NanOnRealGraphs'", "NaN/inf", "on a real graph", "step")
    assert "while training" in line
    assert not out.exists()  # no records, no half-trained checkpoint folder


def test_encoder_nan_in_evaluation_names_the_plugin_and_the_episode(capsys, tmp_path, plugin_dir):
    plugin_dir("nan_encoder_eval", NAN_ENCODER)
    plugin_dir("graph_policy", '''
import numpy as np
import torch

from sgbench.encoders.extractor import SceneGraphExtractor


class GraphPolicy:
    """Acts on the graph encoder's features (as a trained policy would)."""

    uses_graph = True

    def __init__(self, env, seed=0, encoder="none", encoder_options=None):
        self.features = SceneGraphExtractor(env.observation_space, encoder=encoder, encoder_options=encoder_options)

    def reset(self, obs, info):
        pass

    def act(self, obs, info):
        keys = ("velocity", "pose", "command", "graph", "graph_mask")
        self.features({k: torch.as_tensor(obs[k], dtype=torch.float32)[None] for k in keys})
        return np.zeros(2, dtype=np.float32)
''')
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--encoder", "nan_encoder_eval:NanOnRealGraphs", "--episodes", "2",
                             agent="graph_policy:GraphPolicy"),
            "graph encoder 'nan_encoder_eval:NanOnRealGraphs'", "NaN/inf", "on a real graph", "(in episode pole-")
    assert counts(out / "records.sqlite") == (0, 0)  # no episode record, no run row of 0 episodes


# ---------------------------------------------------------------------------- plugins
def test_broken_entry_point_fails_only_the_command_that_uses_it(capsys, tmp_path, monkeypatch):
    dist = tmp_path / "site" / "my_broken_plugin-0.1.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-broken-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[sgbench.encoders]\nbroken-enc = my_broken_plugn.encoders:Enc\n")
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    importlib.invalidate_caches()
    from sgbench.encoders import ENCODERS

    for attr, value in (("_entries", dict(ENCODERS._entries)), ("_broken", {}), ("_entry_points_loaded", False)):
        monkeypatch.setattr(ENCODERS, attr, value)
    assert main(evaluate(tmp_path / "fine", "--episodes", "1", agent="oracle")) == 0  # untouched by it
    assert main(["list", "encoders"]) == 0
    listed = capsys.readouterr().out
    assert "scene" in listed and "broken-enc" in listed and "BROKEN" in listed
    out = tmp_path / "out"
    refused(capsys, evaluate(out, "--encoder", "broken-enc", agent="sac-cirl"), "'broken-enc'",
            "my_broken_plugn.encoders:Enc", "entry point", "my-broken-plugin", "ModuleNotFoundError")
    assert not out.exists()


@pytest.mark.parametrize("agent, extra, fragments", [
    ("sac-cirl", ["--encoder", "scene", "--agent-opt", "distill_steps=100"],
     ["unknown --agent-opt distill_steps", "pass --hyper distill_steps=VALUE"]),
    ("oracle", ["--agent-opt", "speed_up=2"], ["agent 'oracle': unknown --agent-opt speed_up", "its options:"]),
    ("random", ["--hyper", "distill_steps=100"], ["agent 'random' is not trainable: it takes no --hyper"]),
    ("sac-cirl", ["--encoder", "scene", "--hyper", "distil_steps=100"],
     ["unknown sac-cirl hyper-parameters ['distil_steps']"]),
])
def test_bad_agent_options_write_no_run_row(capsys, tmp_path, agent, extra, fragments):
    out = tmp_path / "out"
    refused(capsys, evaluate(out, *extra, agent=agent), *fragments)
    assert not out.exists()


def test_a_changed_plugin_does_not_resume_its_run(capsys, tmp_path, plugin_dir):
    source = plugin_dir("straight_on", '''
import numpy as np


class StraightOn:
    """Drives straight ahead at full speed."""

    def __init__(self, env, seed=0):
        pass

    def reset(self, obs, info):
        pass

    def act(self, obs, info):
        return np.array([1.0, 0.0], dtype=np.float32)
''')
    out = tmp_path / "out"
    assert main(evaluate(out, "--episodes", "2", agent="straight_on:StraightOn")) == 0
    db = out / "records.sqlite"
    plugins = sqlite3.connect(db).execute("SELECT plugins FROM runs").fetchone()[0]
    assert "straight_on:StraightOn" in plugins and "source_sha256" in plugins
    source.write_text(source.read_text().replace("full speed", "full speed (edited)"))
    before = counts(db)
    refused(capsys, evaluate(out, "--episodes", "3", agent="straight_on:StraightOn"), str(db),
            "2 episode records made with agent", "source_sha256", "Use another --out folder")
    assert counts(db) == before


# ---------------------------------------------------------------------------- the records database
def test_a_zero_byte_database_is_adopted(capsys, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "records.sqlite").write_bytes(b"")
    assert main(evaluate(out, "--episodes", "1")) == 0
    assert counts(out / "records.sqlite") == (1, 1)


def test_a_kill_while_the_database_is_made_leaves_none_or_a_whole_one(tmp_path):
    """Killed at the first sight of a file in --out (the database being made, or just made)."""
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "sgbench.cli", *evaluate(out, "--episodes", "2")]
    proc = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, start_new_session=True)
    deadline = time.time() + 120
    while time.time() < deadline and proc.poll() is None:
        if out.exists() and os.listdir(out):
            break
        time.sleep(0.0005)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    db = out / "records.sqlite"
    if db.exists():  # whole: the schema and its protocol version are there
        assert db.stat().st_size > 0
        assert sqlite3.connect(db).execute("SELECT value FROM meta").fetchone() is not None
    assert main(evaluate(out, "--episodes", "2")) == 0
    assert counts(db)[1] == 2
    assert [p.name for p in out.iterdir() if p.name.endswith(".tmp")] == []


def test_a_database_without_its_meta_row_is_refused(capsys, tmp_path):
    out = tmp_path / "out"
    assert main(evaluate(out, "--episodes", "1")) == 0
    db = out / "records.sqlite"
    with sqlite3.connect(db) as conn:
        conn.execute("DELETE FROM meta")
    refused(capsys, evaluate(out, "--episodes", "2"), str(db), "meta row is gone", "Use another --out folder")
    assert counts(db) == (1, 1)


def test_a_foreign_file_in_place_of_the_database_is_refused(capsys, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "records.sqlite").write_text("episode_id,success\npole-0000,1\n")
    refused(capsys, evaluate(out, "--episodes", "1"), "records.sqlite", "not a sgbench record database")
    assert (out / "records.sqlite").read_text().startswith("episode_id")


# ---------------------------------------------------------------------------- task specs
def _spec(tmp_path: Path, name: str, edit) -> Path:
    path = tmp_path / name
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(edit((REPO / "tasks" / "pole.toml").read_text()))
    return path


def test_a_spec_under_a_builtin_name_with_other_content_is_refused(capsys, tmp_path):
    spec = _spec(tmp_path, "pole.toml", lambda t: t.replace('description = "', 'description = "Mine: ', 1))
    out = tmp_path / "out"
    refused(capsys, ["evaluate", "--agent", "random", "--task", str(spec), "--text-encoder", "hashing",
                     "--out", str(out), "--quiet"], str(spec), "names the built-in task 'pole'",
            "a name of its own")
    assert not out.exists()


def test_a_spec_under_its_own_name_works_end_to_end_by_the_advice_printed(capsys, tmp_path):
    """No episode set yet: the advice is a command that works, writes the set beside the spec, and evaluate finds it."""
    import shlex

    spec = _spec(tmp_path / "specs", "my.toml", lambda t: t.replace('name = "pole"', 'name = "my-pole"', 1))
    shipped = sorted((REPO / "tasks").rglob("*"))
    out = tmp_path / "out"
    argv = ["evaluate", "--agent", "random", "--task", str(spec), "--text-encoder", "hashing", "--episodes", "2",
            "--out", str(out), "--quiet"]
    line = refused(capsys, argv, "no episode set for task 'my-pole'", f"sgbench episodes --task {spec}")
    assert not out.exists()
    advice = line.split("`")[1]
    assert main(shlex.split(advice)[1:]) == 0, capsys.readouterr().err
    assert (spec.parent / "my.episodes.json").exists()  # beside the spec, not in the project's tasks/
    assert sorted((REPO / "tasks").rglob("*")) == shipped
    assert main(argv) == 0, capsys.readouterr().err
    assert counts(out / "records.sqlite") == (1, 2)


@pytest.mark.parametrize("edit, field", [
    (lambda t: t.replace("size = [8.0, 6.0]", "size = [nan, 6.0]", 1), "room.size[0]"),
    (lambda t: t.replace('shape = "box"', 'shape = "box"\nyaw = nan', 1), "objects[0].yaw"),
])
def test_nan_in_a_spec_names_its_field(capsys, tmp_path, edit, field):
    spec = _spec(tmp_path, "mine.toml", edit)
    assert "nan" in spec.read_text()
    out = tmp_path / "out"
    refused(capsys, ["evaluate", "--agent", "random", "--task", str(spec), "--out", str(out), "--quiet"],
            f"{spec}: {field}: Input should be a finite number")
    assert not out.exists()


def test_a_binary_spec_names_its_file(capsys, tmp_path):
    spec = tmp_path / "binary.toml"
    spec.write_bytes(bytes(range(256)) * 4)
    out = tmp_path / "out"
    refused(capsys, ["evaluate", "--agent", "random", "--task", str(spec), "--out", str(out), "--quiet"],
            str(spec), "not a text (UTF-8) TOML file")
    assert not out.exists()


# ---------------------------------------------------------------------------- the output folder and the disk
def test_a_file_in_place_of_out(capsys, tmp_path):
    out = tmp_path / "results"
    out.write_text("not a folder")
    refused(capsys, evaluate(out, "--episodes", "1"), str(out), "is a file, not a folder")
    refused(capsys, evaluate(out / "sub", "--episodes", "1"), str(out / "sub"), "cannot be made", "is a file")
    assert out.read_text() == "not a folder"


def test_a_read_only_out(capsys, read_only_dir):
    refused(capsys, evaluate(read_only_dir, "--episodes", "1"), str(read_only_dir), "is not writable")
    refused(capsys, evaluate(read_only_dir / "new", "--episodes", "1"), "cannot be made", "not writable")
    assert files_under(read_only_dir) == []


def test_leaderboard_into_a_read_only_folder(capsys, tmp_path, read_only_dir):
    assert main(evaluate(tmp_path / "records", "--episodes", "1")) == 0
    refused(capsys, ["leaderboard", str(tmp_path / "records"), "--out", str(read_only_dir / "board")],
            str(read_only_dir / "board"), "read-only or no permission", "give a folder you can write to")


def test_a_full_disk_keeps_the_records_and_the_rerun_resumes(capsys, small_disk):
    out = small_disk / "out"
    assert main(evaluate(out, "--episodes", "1")) == 0  # the database and its first record
    filler = small_disk / "filler"
    with open(filler, "wb") as f:  # leave ~96 KiB: the WAL's index and a few records
        free = shutil.disk_usage(small_disk).free
        f.write(b"\0" * max(free - 96 * 1024, 0))
    refused(capsys, evaluate(out, "--episodes", "40"), "no space left on the device", "records.sqlite",
            "free some space and rerun the same command", "resumes from them")
    kept = counts(out / "records.sqlite")[1]
    assert 1 <= kept < 40
    filler.unlink()
    assert main(evaluate(out, "--episodes", "40")) == 0
    episodes = sqlite3.connect(out / "records.sqlite").execute("SELECT episode_id FROM episodes").fetchall()
    assert len(episodes) == 40 and len(set(episodes)) == 40


# ---------------------------------------------------------------------------- the leaderboard
def test_leaderboard_on_a_corrupt_database_or_a_csv(capsys, tmp_path):
    bad = tmp_path / "bad" / "records.sqlite"
    bad.parent.mkdir()
    bad.write_bytes(b"SQLite format 3\0" + os.urandom(3000))
    csv = tmp_path / "results.csv"
    csv.write_text("agent,SR\noracle,1.0\n")
    board = tmp_path / "board"
    refused(capsys, ["leaderboard", str(bad.parent), "--out", str(board)], str(bad), "not a sgbench record database")
    refused(capsys, ["leaderboard", str(csv), "--out", str(board)], str(csv), "not a sgbench record database")
    assert not board.exists()


@pytest.fixture
def read_only_copy(tmp_path):
    """``copy(folder)``: the folder's files in a location no one may write (a tmpfs remounted read-only as
    root, else modes 0o444/0o555), as a records database on a read-only mount is."""
    mounted = []

    def copy(folder: Path) -> Path:
        where = tmp_path / f"ro-{len(mounted)}"
        root = os.geteuid() == 0
        if root and not _mount_tmpfs(where, "size=8m"):
            pytest.skip("root without mount: cannot make a read-only folder")
        mounted.append(where)
        shutil.copytree(folder, where, dirs_exist_ok=True)
        if root:
            assert subprocess.run(["mount", "-o", "remount,ro", str(where)], capture_output=True).returncode == 0
        else:
            for f in files_under(where):
                f.chmod(0o444)
            where.chmod(0o555)
        return where

    yield copy
    for where in mounted:
        if os.geteuid() == 0:
            subprocess.run(["umount", "-l", str(where)], capture_output=True)
        else:
            where.chmod(0o755)


def test_leaderboard_reads_a_valid_database_on_a_read_only_mount(capsys, tmp_path, read_only_copy):
    assert main(evaluate(tmp_path / "records", "--episodes", "2")) == 0
    ro = read_only_copy(tmp_path / "records")
    before = {f.name: f.read_bytes() for f in files_under(ro)}
    with pytest.raises(OSError):  # truly read-only
        (ro / "probe").write_text("x")
    board = tmp_path / "board"
    assert main(["leaderboard", str(ro), "--no-committed", "--out", str(board)]) == 0, capsys.readouterr().err
    assert "| random | - | - |" in (board / "pole-state-v1.md").read_text()
    assert {f.name: f.read_bytes() for f in files_under(ro)} == before


@pytest.mark.parametrize("edit, fragments", [
    ("UPDATE meta SET value='2'", ["says protocol v1", "holds protocol v2's records", "leave this database out"]),
    ("UPDATE meta SET value='2'; UPDATE runs SET protocol_version='2'",
     ["protocol-v2 run with no split", "leave this database out"]),
    ("UPDATE runs SET split='test'", ["protocol-v1 run with split 'test'", "v1 has no splits"]),
    ("UPDATE meta SET value='2'; UPDATE runs SET protocol_version='2', split='test'",
     ["has no layout id (protocol v1's)", "another protocol's episode"]),
])
def test_leaderboard_refuses_records_of_another_protocol_or_split(capsys, tmp_path, edit, fragments):
    """A database whose meta, runs, splits and episodes disagree on the protocol: never a board of the wrong one."""
    out = tmp_path / "records"
    assert main(evaluate(out, "--episodes", "1")) == 0
    with sqlite3.connect(out / "records.sqlite") as conn:
        conn.executescript(edit)
    board = tmp_path / "board"
    refused(capsys, ["leaderboard", str(out), "--no-committed", "--out", str(board)], str(out / "records.sqlite"),
            *fragments)
    assert not board.exists()


def test_leaderboard_numbers_do_not_depend_on_record_order(tmp_path):
    import numpy as np

    from sgbench.leaderboard import load_records, write_leaderboard
    from sgbench.records import EpisodeRecord, RecordStore, RunInfo

    rng = np.random.default_rng(0)
    rows = [EpisodeRecord(f"pole-{i:04d}", i % 5, None, [1.0, 2.0, 2.4, 3.0][i % 4], float(rng.uniform(0, 3)),
                          bool(rng.uniform() < 0.7), False, False, float(rng.uniform()), float(rng.uniform(1, 3)),
                          float(rng.uniform(1, 4)), float(rng.uniform()), float(rng.uniform()), int(rng.integers(9, 500)),
                          float(rng.uniform())) for i in range(200)]
    run = RunInfo(task="pole", task_spec_hash="h", episode_set_hash="e", track="state", builder="-",
                  builder_options={}, encoder="-", encoder_options={}, text_encoder="hashing", agent="random",
                  agent_options={}, seed=0, budget=0, standard_budget=0, checkpoint=None, code_version="t",
                  set_size=300)
    csvs = []
    for name, order in (("in-order", rows), ("resumed", rows[150:] + rows[:150][::-1])):
        with RecordStore(tmp_path / name / "records.sqlite") as store:
            store.ensure_run(run)
            for r in order:
                store.add(run.run_id, r)
        write_leaderboard(load_records([tmp_path / name]), tmp_path / f"board-{name}")
        csvs.append(next((tmp_path / f"board-{name}").glob("pole-state-v*.csv")).read_bytes())
    assert csvs[0] == csvs[1]
