"""The task registry: names of the shipped task specs in ``tasks/`` and users' own.

A task is a spec file; ``get_task_spec`` accepts a registered name (``"pole"``) or a
path to a ``.toml`` file, and caches parsed specs.
"""

from __future__ import annotations

import os
from functools import lru_cache
from pathlib import Path

from sgbench.registry import Registry
from sgbench.sim.spec import TaskSpec, load_task_spec

TASKS: Registry[Path] = Registry("task", group="sgbench.tasks")

TASKS_DIR = Path(os.environ.get("SGBENCH_TASKS_DIR", Path(__file__).resolve().parents[2] / "tasks"))
"""Where the shipped specs live: the repository's ``tasks/`` (``SGBENCH_TASKS_DIR`` overrides)."""

BUILTIN_TASKS = {
    "pole": "The paper's simple scene: one table, five bowl positions, a red pole in front.",
    "two-wall": "The paper's complex scene: blue and yellow walls with a table each, obstacles.",
    "random-chairs": "The two-wall room with red and black chairs in 9 configurations of 0-3 chairs.",
}
for _name, _text in BUILTIN_TASKS.items():
    TASKS.register(_name, TASKS_DIR / f"{_name}.toml", description=_text)


PROTOCOLS = (1, 2)
"""Protocol 1: the paper's fixed scenes (``tasks/<name>.toml``); protocol 2: layouts that
vary, with train / val / test splits (``tasks/v2/<name>.toml``)."""


def task_path(task: str | Path, protocol: int = 1) -> Path:
    """The spec file of a task name (in ``protocol``'s suite) or path (whatever its protocol)."""
    if isinstance(task, Path) or str(task).endswith(".toml"):
        return Path(task)
    protocol = check_protocol(protocol)
    obj = Path(TASKS.get(str(task)))
    return obj if protocol == 1 else obj.parent / "v2" / obj.name


def check_protocol(protocol) -> int:
    try:
        value = int(protocol)
    except (TypeError, ValueError):
        value = None
    if value not in PROTOCOLS:
        raise ValueError(f"unknown protocol {protocol!r}; valid protocols: {', '.join(map(str, PROTOCOLS))}")
    return value


@lru_cache(maxsize=None)
def _load(path: Path, mtime: float) -> TaskSpec:
    return load_task_spec(path)


def get_task_spec(task: str | Path, protocol: int = 1) -> TaskSpec:
    """Parse (once) and return the spec of a task name (in ``protocol``'s suite) or ``.toml`` path."""
    path = task_path(task, protocol).resolve()
    mtime = path.stat().st_mtime if path.exists() else 0.0
    return _load(path, mtime)
