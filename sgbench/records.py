"""Durable per-episode records: an embedded SQLite database in WAL mode.

One database per output folder (``<out>/records.sqlite``). A *run* is one trained agent
(one configuration and seed) on one task; its id is the hash of everything that defines
it, so running the same command again continues the same run. Each episode's record is
committed on its own: a run killed at any moment (even ``kill -9``) loses at most the
episodes in flight, and its primary key (run, episode) makes counting one twice
impossible.
"""

from __future__ import annotations

import contextlib
import gzip
import json
import os
import sqlite3
import tempfile
import time
from contextlib import contextmanager, nullcontext
from dataclasses import asdict, dataclass, field
from pathlib import Path

from sgbench.protocol import PROTOCOL_VERSION, ProtocolError

SCHEMA = """
CREATE TABLE IF NOT EXISTS meta (key TEXT PRIMARY KEY, value TEXT NOT NULL);
CREATE TABLE IF NOT EXISTS runs (
    run_id TEXT PRIMARY KEY,
    protocol_version TEXT NOT NULL,
    task TEXT NOT NULL,
    task_spec_hash TEXT NOT NULL,
    episode_set_hash TEXT NOT NULL,
    track TEXT NOT NULL,
    builder TEXT NOT NULL,
    builder_options TEXT NOT NULL,
    encoder TEXT NOT NULL,
    encoder_options TEXT NOT NULL,
    text_encoder TEXT NOT NULL,
    agent TEXT NOT NULL,
    agent_options TEXT NOT NULL,
    config_hash TEXT NOT NULL,
    seed INTEGER NOT NULL,
    budget INTEGER NOT NULL,
    standard_budget INTEGER NOT NULL,
    checkpoint TEXT,
    code_version TEXT NOT NULL,
    created_at REAL NOT NULL,
    checkpoint_sha256 TEXT,
    plugins TEXT,
    set_size INTEGER,
    split TEXT
);
CREATE TABLE IF NOT EXISTS episodes (
    run_id TEXT NOT NULL REFERENCES runs(run_id),
    episode_id TEXT NOT NULL,
    target_index INTEGER NOT NULL,
    chair_config INTEGER,
    start_distance REAL NOT NULL,
    heading_error REAL NOT NULL,
    success INTEGER NOT NULL,
    collision INTEGER NOT NULL,
    time_out INTEGER NOT NULL,
    spl REAL NOT NULL,
    shortest_path REAL NOT NULL,
    path_length REAL NOT NULL,
    final_distance_error REAL NOT NULL,
    final_angle_error REAL NOT NULL,
    steps INTEGER NOT NULL,
    wall_time REAL NOT NULL,
    recorded_at REAL NOT NULL,
    layout INTEGER,
    graph_node_precision REAL,
    graph_node_recall REAL,
    graph_box_iou REAL,
    graph_miou REAL,
    PRIMARY KEY (run_id, episode_id)
);
"""

GRAPH_QUALITY_COLUMNS = ("graph_node_precision", "graph_node_recall", "graph_box_iou", "graph_miou")
"""Per-episode columns: the quality of the graph the episode's agent saw (``sgbench graph-quality``'s
``node_precision``, ``node_recall``, ``box_iou`` and ``miou``, :func:`sgbench.quality.score_graph`);
NULL for agents without graphs and for records made before they were kept."""


PARTIAL_SUFFIX = "+partial"
"""Appended to the ``config_hash`` of a configuration's partial-set seeds when it also has full-set ones
(a board row of their own: :func:`sgbench.leaderboard.leaderboard_tables`)."""


TRAIN_KEYS = ("train_builder", "train_builder_options")
"""Agent-option keys that say what a trained agent was trained on, where it plays other graphs
(``sgbench robustness``): the same agent otherwise, e.g. for its graph-free reference."""


def checkpoint_sha256(path: str | Path) -> str:
    """SHA-256 of a checkpoint's content: the file's bytes, or a folder's files (names and bytes) in order."""
    import hashlib

    path = Path(path)
    digest = hashlib.sha256()
    files = sorted(p for p in path.rglob("*") if p.is_file()) if path.is_dir() else [path]
    for f in files:
        if path.is_dir():
            digest.update(f.relative_to(path).as_posix().encode() + b"\0")
        with open(f, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                digest.update(chunk)
    return digest.hexdigest()


@dataclass(frozen=True)
class RunInfo:
    """Everything that defines a run (and so its id)."""

    task: str
    task_spec_hash: str
    episode_set_hash: str
    track: str
    builder: str
    builder_options: dict
    encoder: str
    encoder_options: dict
    text_encoder: str
    agent: str
    agent_options: dict
    seed: int
    budget: int
    standard_budget: int
    checkpoint: str | None
    code_version: str
    protocol_version: str = PROTOCOL_VERSION
    checkpoint_sha256: str | None = None
    """The checkpoint file's content hash: records of two different files never share a run."""
    plugins: dict = field(default_factory=dict)
    """Third-party plugins' provenance (:func:`sgbench.plugins.provenance`): a run resumes only
    with the same versions. Not part of the run id."""
    set_size: int = 0
    """How many episodes the whole episode set holds (a run of ``--episodes K`` records fewer)."""
    split: str | None = None
    """Protocol v2: the episode set's split (``val`` or ``test``); ``None`` in v1."""

    @property
    def config(self) -> dict:
        """The configuration without the seed: what 'the same method' means across seeds.
        (``split`` counts only where set, so v1's run ids stay as they were.)"""
        d = asdict(self)
        for k in ("seed", "checkpoint", "code_version", "checkpoint_sha256", "plugins", "set_size"):
            d.pop(k)
        if d["split"] is None:
            d.pop("split")
        return d

    @property
    def config_hash(self) -> str:
        import hashlib

        return hashlib.sha256(json.dumps(self.config, sort_keys=True).encode()).hexdigest()[:16]

    @property
    def run_id(self) -> str:
        return f"{self.task}-{self.agent}-{self.config_hash}-s{self.seed}"


@dataclass(frozen=True)
class EpisodeRecord:
    episode_id: str
    target_index: int
    chair_config: int | None
    start_distance: float
    heading_error: float
    success: bool
    collision: bool
    time_out: bool
    spl: float
    shortest_path: float
    path_length: float
    final_distance_error: float
    final_angle_error: float
    steps: int
    wall_time: float
    extra: dict = field(default_factory=dict, compare=False)
    layout: int | None = None
    """Protocol v2: the episode's layout id; ``None`` in v1."""
    graph_node_precision: float | None = None
    """The quality of the episode's graph (:data:`GRAPH_QUALITY_COLUMNS`); ``None`` without a graph."""
    graph_node_recall: float | None = None
    graph_box_iou: float | None = None
    graph_miou: float | None = None


def recorded_episodes(db: str | Path, split: str | None = None) -> int:
    """Episodes in the records database ``db`` (those of ``split`` only, if given), read-only: a
    ``records.sqlite`` or its compressed copy (``records.sqlite.gz``, :func:`pack_records`); 0 where
    there is no database or it cannot be read (a run not started, a file cut short)."""
    db = Path(db)
    if not db.exists():
        return 0
    query, args = "SELECT COUNT(*) FROM episodes", ()
    if split is not None:
        query, args = "SELECT COUNT(*) FROM episodes JOIN runs USING (run_id) WHERE split = ?", (split,)
    try:
        with open_records(db) as conn:
            return int(conn.execute(query, args).fetchone()[0])
    except (ProtocolError, sqlite3.Error):
        return 0


@contextmanager
def open_records(path: str | Path):
    """A read connection to a records database, ``records.sqlite`` or its ``.gz`` copy (unpacked into
    a temporary file for the connection's life)."""
    path = Path(path)
    packed = path.suffix == ".gz"
    with tempfile.TemporaryDirectory(prefix="sgbench-records-") if packed else nullcontext() as tmp:
        if packed:
            plain = Path(tmp) / "records.sqlite"
            try:
                plain.write_bytes(gzip.decompress(path.read_bytes()))
            except (OSError, EOFError) as exc:
                raise ProtocolError(f"{path}: not a gzip-compressed records database ({exc}); leave it out") from None
            path = plain
        with _read_only_connection(path) as conn:
            yield conn


@contextmanager
def _read_only_connection(path: Path):
    """A connection that only reads ``path``, wherever it lies: a read-only mount or folder included.

    SQLite opens a WAL database for reading only where it may create its ``-shm`` index beside it;
    where it may not (a read-only location), a database with no pending write-ahead log is opened
    ``immutable`` (read as it lies, nothing created), and one with a log is read from a copy of both
    files (its last records are in the log)."""
    uri = path.resolve().as_uri()
    conn = sqlite3.connect(f"{uri}?mode=ro", uri=True)
    try:
        try:
            conn.execute("SELECT COUNT(*) FROM sqlite_master").fetchone()
        except sqlite3.OperationalError:
            if not (path.is_file() and os.access(path, os.R_OK)) or os.access(path.parent, os.W_OK):
                raise  # not a matter of a read-only location: said as it is
            conn.close()
            wal = path.with_name(path.name + "-wal")
            if wal.exists() and wal.stat().st_size > 0:
                with tempfile.TemporaryDirectory(prefix="sgbench-records-") as tmp:
                    import shutil

                    copy = Path(tmp) / path.name
                    shutil.copyfile(path, copy)
                    shutil.copyfile(wal, copy.with_name(copy.name + "-wal"))
                    with _read_only_connection(copy) as inner:
                        yield inner
                return
            conn = sqlite3.connect(f"{uri}?mode=ro&immutable=1", uri=True)
        yield conn
    finally:
        conn.close()


def pack_records(db: str | Path, dest: str | Path) -> None:
    """``dest`` (``records.sqlite.gz``) becomes a compact, gzip-compressed copy of the records database
    ``db``: a consistent snapshot (SQLite's backup, so rows still in the write-ahead log come too, even
    while ``db`` is written), compressed with no name or time in its header (the same database, the
    same bytes), written beside ``dest`` and moved into place (a kill leaves ``dest`` as it was). The
    committed boards' form; ``sgbench leaderboard`` reads it as it reads ``db``."""
    import shutil

    from sgbench.files import write_atomic

    with tempfile.TemporaryDirectory() as tmp:
        flat = Path(tmp) / "records.sqlite"
        with contextlib.closing(sqlite3.connect(f"file:{db}?mode=ro", uri=True)) as src, \
                contextlib.closing(sqlite3.connect(flat)) as dst:
            src.backup(dst)
            dst.execute("PRAGMA journal_mode=DELETE")
            dst.execute("VACUUM")

        def write(path: Path) -> None:
            with flat.open("rb") as plain, path.open("wb") as raw, \
                    gzip.GzipFile(filename="", fileobj=raw, mode="wb", compresslevel=9, mtime=0) as packed:
                shutil.copyfileobj(plain, packed)

        write_atomic(dest, write)


def _plugin_change(old: dict | None, new: dict) -> str | None:
    """How the plugins a run's records were made with differ from ``new``, in words; None if not."""
    if old is None:
        return None
    for role in sorted(set(old) | set(new)):
        if old.get(role) != new.get(role):
            def say(p):
                if not p:
                    return "none"
                return ", ".join(f"{k} {v}" for k, v in sorted(p.items()))
            return f"{role} {say(old.get(role))}, but it is now {say(new.get(role))}"
    return None


def _create_atomically(path: Path, protocol_version: str = PROTOCOL_VERSION) -> None:
    """Make an empty record database at ``path`` unless one is there: built beside it under a
    temporary name and renamed into place, so a kill at any moment leaves either no database
    or a complete one (never a 0-byte file). A 0-byte file (left by older versions) is
    replaced. Concurrent creators serialise on a lock of the folder."""
    import fcntl
    import os

    if path.exists() and path.stat().st_size > 0:
        return
    fd = os.open(path.parent, os.O_RDONLY)
    try:
        fcntl.flock(fd, fcntl.LOCK_EX)
        if path.exists() and path.stat().st_size > 0:
            return  # another process made it meanwhile
        for stale in path.parent.glob(f".{path.name}.*.tmp"):  # a creator killed mid-way (we hold the lock)
            stale.unlink(missing_ok=True)
        tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
        try:
            conn = sqlite3.connect(tmp)
            try:
                conn.execute("PRAGMA journal_mode=WAL")  # kept in the file
                with conn:
                    conn.executescript(SCHEMA)
                    conn.execute("INSERT OR IGNORE INTO meta VALUES ('protocol_version', ?)", (protocol_version,))
            finally:
                conn.close()
            with open(tmp, "rb") as f:
                os.fsync(f.fileno())
            os.replace(tmp, path)
            os.fsync(fd)
        finally:
            tmp.unlink(missing_ok=True)
    finally:
        os.close(fd)


class RecordStore:
    """The records of one output folder, all of one protocol version."""

    def __init__(self, path: str | Path, protocol_version: str = PROTOCOL_VERSION):
        self.path = Path(path)
        self.protocol_version = str(protocol_version)
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self.check(self.path, self.protocol_version)
        _create_atomically(self.path, self.protocol_version)  # a kill at any moment leaves no database, or a whole one
        self._pending: dict[str, RunInfo] = {}
        """Runs taken by :meth:`ensure_run` whose row waits for their first record."""
        self.conn = sqlite3.connect(self.path, timeout=60.0)
        self.conn.execute("PRAGMA journal_mode=WAL")
        self.conn.execute("PRAGMA synchronous=NORMAL")
        with self.conn:
            self.conn.executescript(SCHEMA)
            self.conn.execute("INSERT OR IGNORE INTO meta VALUES ('protocol_version', ?)", (self.protocol_version,))
            columns = {r[1] for r in self.conn.execute("PRAGMA table_info(runs)")}
            for column, kind in (("checkpoint_sha256", "TEXT"), ("plugins", "TEXT"), ("set_size", "INTEGER"),
                                 ("split", "TEXT")):
                if column not in columns:  # a database from before these were kept: its runs adopt the next ones
                    self.conn.execute(f"ALTER TABLE runs ADD COLUMN {column} {kind}")
            episode_columns = {r[1] for r in self.conn.execute("PRAGMA table_info(episodes)")}
            for column, kind in (("layout", "INTEGER"), *((c, "REAL") for c in GRAPH_QUALITY_COLUMNS)):
                if column not in episode_columns:  # older records: NULL (unknown) in these
                    try:
                        self.conn.execute(f"ALTER TABLE episodes ADD COLUMN {column} {kind}")
                    except sqlite3.OperationalError as exc:  # another process added it meanwhile
                        if "duplicate column" not in str(exc):
                            raise

    @staticmethod
    def check(path: str | Path, protocol_version: str = PROTOCOL_VERSION) -> None:
        """Refuse (:class:`ProtocolError`, before anything is written or trained) a database at
        ``path`` that is not one of this protocol version's. Creates nothing; an absent or empty
        (0-byte) file passes: it holds no records."""
        path = Path(path)
        if not path.exists() or (path.is_file() and path.stat().st_size == 0):
            return
        if not path.is_file():
            raise ProtocolError(f"{path}: is not a file; use another --out folder. Nothing was written.")
        try:
            conn = sqlite3.connect(f"{path.resolve().as_uri()}?mode=rw", uri=True, timeout=60.0)
        except sqlite3.Error as exc:
            raise ProtocolError(f"{path}: cannot be opened ({exc}); use another --out folder. "
                                f"Nothing was written.") from None
        try:
            tables = {r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type='table'")}
            if not tables:
                return  # an empty database (made, never filled): adopted
            if "meta" not in tables or "runs" not in tables:
                raise sqlite3.DatabaseError(f"no table {'meta' if 'meta' not in tables else 'runs'}")
            row = conn.execute("SELECT value FROM meta WHERE key='protocol_version'").fetchone()
            runs = conn.execute("SELECT COUNT(*) FROM runs").fetchone()[0]
        except sqlite3.DatabaseError as exc:
            raise ProtocolError(f"{path}: not a sgbench record database ({exc}); use another --out folder "
                                f"or move the file away. Nothing was written.") from None
        finally:
            conn.close()
        if row is None and runs:
            raise ProtocolError(f"{path}: holds {runs} runs but no protocol version (its meta row is gone): its "
                                f"records cannot be told apart from another version's. Use another --out folder; "
                                f"nothing was written.")
        if row is not None and row[0] != str(protocol_version):
            raise ProtocolError(f"{path}: records of protocol version {row[0]!r}; this run writes version "
                                f"{str(protocol_version)!r}. Use another --out folder; nothing was written.")

    def _check_version(self) -> None:
        self.check(self.path, self.protocol_version)

    def close(self) -> None:
        self.conn.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def ensure_run(self, run: RunInfo) -> None:
        """Take ``run`` as the run of the records to come. An existing run continues only with the
        same checkpoint file; a new one is written with its first episode record (:meth:`add`, in
        one transaction), so a run that fails before its first episode leaves no run row.

        The run id is the configuration and seed, so a retrained or re-distilled checkpoint of
        the same settings (or of a changed ``baselines/`` standard) has the same id; its
        episodes must not join the old file's. Raises :class:`ProtocolError` then, before
        writing anything. A run without episodes yet, or recorded before the guard (no
        hash), takes this checkpoint's.
        """
        if self.conn.execute("SELECT 1 FROM runs WHERE run_id=?", (run.run_id,)).fetchone() is None:
            self._pending[run.run_id] = run
            return
        with self.conn:  # one transaction: a concurrent evaluate of the same run inserts it once
            self._write_run(run)

    def _write_run(self, run: RunInfo) -> None:
        """Insert ``run`` unless it is there, or bring its row up to date; inside a transaction."""
        values = asdict(run)
        values.update(run_id=run.run_id, config_hash=run.config_hash, created_at=time.time())
        for k in ("builder_options", "encoder_options", "agent_options"):
            values[k] = json.dumps(values[k], sort_keys=True)
        cols = ", ".join(values)
        marks = ", ".join(f":{k}" for k in values)
        values["plugins"] = json.dumps(values["plugins"], sort_keys=True)
        self.conn.execute(f"INSERT OR IGNORE INTO runs ({cols}) VALUES ({marks})", values)
        old_path, old_hash, old_plugins = self.conn.execute(
            "SELECT checkpoint, checkpoint_sha256, plugins FROM runs WHERE run_id=?", (run.run_id,)).fetchone()
        n = self.conn.execute("SELECT COUNT(*) FROM episodes WHERE run_id=?", (run.run_id,)).fetchone()[0]
        self._refuse_mixing(run, old_path, old_hash, old_plugins, n)
        if n == 0:  # no episode yet: the run is this checkpoint's and these plugins'
            self.conn.execute("UPDATE runs SET checkpoint=?, checkpoint_sha256=?, plugins=? WHERE run_id=?",
                              (run.checkpoint, run.checkpoint_sha256, values["plugins"], run.run_id))
        elif old_hash is None and run.checkpoint_sha256 is not None:
            self.conn.execute("UPDATE runs SET checkpoint_sha256=? WHERE run_id=?",
                              (run.checkpoint_sha256, run.run_id))
        if n > 0 and old_plugins is None:  # recorded before plugins were kept: adopts these
            self.conn.execute("UPDATE runs SET plugins=? WHERE run_id=?", (values["plugins"], run.run_id))
        self.conn.execute("UPDATE runs SET set_size=? WHERE run_id=? AND (set_size IS NULL OR set_size=0)",
                          (run.set_size, run.run_id))

    def _refuse_mixing(self, run: RunInfo, old_path, old_hash, old_plugins, n: int) -> None:
        if n == 0:
            return
        changed = _plugin_change(json.loads(old_plugins) if old_plugins else None, run.plugins)
        if changed:
            raise ProtocolError(
                f"{self.path}: run {run.run_id} has {n} episode records made with {changed}: its episodes "
                f"would mix two versions of the plugin. Use another --out folder (or restore the plugin); "
                f"nothing was written.")
        if old_hash is not None and old_hash != run.checkpoint_sha256:
            raise ProtocolError(
                f"{self.path}: run {run.run_id} has {n} episode records of checkpoint {old_path} "
                f"(sha256 {old_hash[:12]}), but this checkpoint {run.checkpoint} is another file "
                f"(sha256 {(run.checkpoint_sha256 or 'none')[:12]}): its episodes would mix two agents. "
                f"Use another --out folder; nothing was written.")

    def check_run(self, run: RunInfo) -> None:
        """What :meth:`ensure_run` would refuse, without writing anything."""
        row = self.conn.execute("SELECT checkpoint, checkpoint_sha256, plugins FROM runs WHERE run_id=?",
                                (run.run_id,)).fetchone()
        if row is not None:
            n = self.conn.execute("SELECT COUNT(*) FROM episodes WHERE run_id=?", (run.run_id,)).fetchone()[0]
            self._refuse_mixing(run, *row, n)

    def done_episode_ids(self, run_id: str) -> set[str]:
        return {r[0] for r in self.conn.execute("SELECT episode_id FROM episodes WHERE run_id=?", (run_id,))}

    def add(self, run_id: str, record: EpisodeRecord) -> bool:
        """Commit one episode's record; False if it was already there."""
        values = asdict(record)
        values.pop("extra")
        values.update(run_id=run_id, recorded_at=time.time())
        for k in ("success", "collision", "time_out"):
            values[k] = int(values[k])
        cols = ", ".join(values)
        marks = ", ".join(f":{k}" for k in values)
        pending = self._pending.get(run_id)
        try:
            with self.conn:  # a new run's row comes with its first record
                if pending is not None:
                    self._write_run(pending)
                cur = self.conn.execute(f"INSERT OR IGNORE INTO episodes ({cols}) VALUES ({marks})", values)
            self._pending.pop(run_id, None)
        except sqlite3.OperationalError as exc:  # a full disk: say where (the records before it are committed)
            if getattr(exc, "sqlite_errorcode", None) == sqlite3.SQLITE_FULL or "disk is full" in str(exc):
                import errno

                raise OSError(errno.ENOSPC, "No space left on device", str(self.path)) from exc
            raise
        return cur.rowcount == 1

    def episodes_frame(self, run_ids: list[str] | None = None):
        import pandas as pd

        query = ("SELECT * FROM episodes JOIN runs USING (run_id)"
                 + (f" WHERE run_id IN ({','.join('?' * len(run_ids))})" if run_ids else ""))
        return pd.read_sql_query(query, self.conn, params=run_ids or None)
