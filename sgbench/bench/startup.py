"""Benchmarks of how fast the command line answers and the leaderboard compiles.

- :func:`bench_startup`: the wall time of fresh ``sgbench --help``, ``sgbench list ...`` and
  ``sgbench --version`` processes, against a bare ``python -c pass`` of the same interpreter in
  the same run (the ratio is what a change to the imports moves).
- :func:`bench_leaderboard`: compiling the committed rows (``leaderboard/v*/records/``): loading,
  the tables (seed-aware statistics) and writing the board, against a bare read of the same
  databases (gunzip, SQLite, pandas).
"""

from __future__ import annotations

import statistics
import subprocess
import sys
import tempfile
import time

COMMANDS = (["--help"], ["--version"], ["list", "agents"], ["list", "encoders"], ["evaluate", "--help"])


def _wall(argv: list[str]) -> float:
    t0 = time.perf_counter()
    subprocess.run(argv, capture_output=True, check=False)
    return time.perf_counter() - t0


def bench_startup(rounds: int = 3) -> list[dict]:
    bare = statistics.median(_wall([sys.executable, "-c", "pass"]) for _ in range(rounds))
    rows = []
    for args in COMMANDS:
        seconds = statistics.median(_wall([sys.executable, "-m", "sgbench.cli", *args]) for _ in range(rounds))
        rows.append(dict(command="sgbench " + " ".join(args), seconds=seconds, bare_seconds=bare,
                         ratio=seconds / bare))
    return rows


def bench_leaderboard(rounds: int = 1) -> dict:
    import gzip
    import sqlite3

    import pandas as pd

    from sgbench.leaderboard import COMMITTED_RECORDS, leaderboard_tables, load_records, write_leaderboard

    paths = [p for p in COMMITTED_RECORDS if p.exists()]
    files = sorted(f for p in paths for f in p.glob("**/records.sqlite.gz"))
    timings = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        frame = load_records(paths)
        t1 = time.perf_counter()
        tables = leaderboard_tables(frame)
        t2 = time.perf_counter()
        with tempfile.TemporaryDirectory() as out:
            write_leaderboard(frame, out, tables=tables)
        t3 = time.perf_counter()
        timings.append((t1 - t0, t2 - t1, t3 - t2, t3 - t0))
    bare = []
    for _ in range(rounds):
        t0 = time.perf_counter()
        for f in files:
            with tempfile.NamedTemporaryFile(suffix=".sqlite") as tmp:
                tmp.write(gzip.decompress(f.read_bytes()))
                tmp.flush()
                conn = sqlite3.connect(tmp.name)
                pd.read_sql_query("SELECT * FROM episodes JOIN runs USING (run_id)", conn)
                conn.close()
        bare.append(time.perf_counter() - t0)
    med = [statistics.median(t[i] for t in timings) for i in range(4)]
    return dict(rounds=rounds, runs=len(files), episodes=len(frame), load_s=med[0], tables_s=med[1], write_s=med[2],
                total_s=med[3], bare_s=statistics.median(bare), ratio=med[3] / statistics.median(bare))
