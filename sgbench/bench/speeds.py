"""Measured speeds of training and evaluation, per agent and task: what ``sgbench evaluate``'s
estimate of how long a command takes is made of.

The committed table (:data:`SPEEDS_FILE`, ``baselines/speeds.csv``) is measured by
``sgbench bench speeds --write``: the training speed (environment steps per second, and the
seconds of the distillation after the budget) from the sidecars of the shipped checkpoints
(``baselines/checkpoints/*/*/model.json``: each recorded by its own training run on these
2-core machines), and the evaluation speed (seconds per episode, one worker) from the
``wall_time`` of every committed per-episode record (``leaderboard/*/records/``). Reading it
imports nothing heavy (the csv module), so the estimate is printed within a second of the start.
"""

from __future__ import annotations

import csv
import json
import statistics
from dataclasses import asdict, dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[2]
SPEEDS_FILE = ROOT / "baselines" / "speeds.csv"
RUN_SETUP_S = 20.0
"""Seconds a run spends before its first episode or training step (imports, the text encoder, the
environment and its layouts, the workers), measured as the first progress line's delay."""
DEFAULT_EPISODE_S = 2.0
"""Seconds per episode of an agent and task the table has not measured."""


@dataclass(frozen=True)
class Speed:
    agent: str
    task: str
    protocol: str
    train_steps_per_s: float | None
    """Environment steps per second of training (median over the shipped checkpoints), or None."""
    distill_s: float | None
    """Seconds of the distillation after the training budget (median), or None."""
    episode_s: float | None
    """Seconds per evaluation episode in one worker (median over the committed records' runs), or None."""
    measured_from: str


def _median(values):
    values = [float(v) for v in values if v is not None and v == v]
    return round(statistics.median(values), 3) if values else None


def measure_speeds(shipped_dir: Path | None = None, records_dirs: list[Path] | None = None) -> list[Speed]:
    """The table from the shipped checkpoints' sidecars and the committed records (see the module)."""
    from sgbench.records import open_records

    shipped_dir = shipped_dir or ROOT / "baselines" / "checkpoints"
    records_dirs = records_dirs or [ROOT / "leaderboard" / b / "records" for b in ("v1", "v2")]
    train: dict[tuple, list] = {}
    for sidecar in sorted(shipped_dir.glob("*/*/model.json")):
        meta = json.loads(sidecar.read_text())
        key = (meta.get("agent", sidecar.parent.parent.name), meta["task"], str(meta.get("protocol", "1")))
        train.setdefault(key, []).append((meta.get("steps_per_s"), meta.get("distill_s")))
    episodes: dict[tuple, list] = {}
    for folder in records_dirs:
        for packed in sorted(folder.glob("**/records.sqlite.gz")):
            with open_records(packed) as conn:
                rows = conn.execute("SELECT r.agent, r.task, r.protocol_version, AVG(e.wall_time) FROM episodes e "
                                    "JOIN runs r USING (run_id) GROUP BY r.run_id").fetchall()
            for agent, task, version, wall in rows:
                episodes.setdefault((agent, task, str(version)), []).append(wall)
    rows = []
    for key in sorted(set(train) | set(episodes)):
        t = train.get(key, [])
        rows.append(Speed(*key, _median(s for s, _ in t), _median(d for _, d in t), _median(episodes.get(key, [])),
                          measured_from=f"{len(t)} shipped checkpoints, {len(episodes.get(key, []))} committed runs"))
    return rows


def write_speeds(rows: list[Speed], path: Path = SPEEDS_FILE) -> Path:
    with path.open("w", newline="") as f:
        writer = csv.DictWriter(f, fieldnames=list(asdict(rows[0])))
        writer.writeheader()
        for row in rows:
            writer.writerow({k: "" if v is None else v for k, v in asdict(row).items()})
    return path


def load_speeds(path: Path = SPEEDS_FILE) -> dict[tuple[str, str, str], Speed]:
    """{(agent, task, protocol): Speed} of the committed table ({} without one)."""
    if not path.exists():
        return {}
    out = {}
    with path.open(newline="") as f:
        for r in csv.DictReader(f):
            num = {k: (float(r[k]) if r[k] else None) for k in ("train_steps_per_s", "distill_s", "episode_s")}
            out[(r["agent"], r["task"], r["protocol"])] = Speed(r["agent"], r["task"], r["protocol"], **num,
                                                               measured_from=r["measured_from"])
    return out


def _lookup(table, agent: str, task: str, protocol: str) -> Speed | None:
    """The agent's row for the task, else its row on another task of the protocol, else another
    trained agent's (a plugin agent trains at about a built-in's speed)."""
    for key in [(agent, task, protocol)] + [k for k in sorted(table) if k[0] == agent and k[2] == protocol]:
        if key in table:
            return table[key]
    return None


def estimate_train_s(agent: str, task: str, protocol: str, budget: int, table=None) -> float:
    """Seconds to train ``budget`` steps (with the distillation), from the table (dagger's row where
    the agent has none)."""
    table = load_speeds() if table is None else table
    row = _lookup(table, agent, task, protocol) or _lookup(table, "dagger", task, protocol)
    if row is None or not row.train_steps_per_s:
        return budget / 50.0
    return budget / row.train_steps_per_s + (row.distill_s or 0.0)


def estimate_eval_s(agent: str, task: str, protocol: str, episodes: int, workers: int = 1, table=None) -> float:
    """Seconds to play ``episodes`` in ``workers`` processes, from the table."""
    table = load_speeds() if table is None else table
    row = _lookup(table, agent, task, protocol)
    per_episode = row.episode_s if row is not None and row.episode_s else DEFAULT_EPISODE_S
    return episodes * per_episode / max(1, min(workers, 2))
