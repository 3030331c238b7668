"""A disk store of generated v2 layouts, shared by every process on the machine.

Generating a layout takes 0.1-0.5 s (:func:`sgbench.sim.layouts.make_layout`: placements,
chairs scored against planner paths, reachability probes), and every training episode draws a
new one. The ids a run draws follow from its seed alone (each reset is seeded by the seed and
the episode's index), so every run of one seed on one task (each encoder, builder and agent)
draws the same ids: the first generates them, the others read them from here.

A stored layout is its spec as JSON (``TaskSpec.model_dump``), under
``<root>/<generator>/<spec>/<layout id>.json``: ``generator`` hashes the source of the code
that generates layouts (this package's layouts, geometry, planner and start-pose modules) and
numpy's version, so
a changed generator never reads another's layouts; ``spec`` is the task spec's content hash.
A file that does not parse, or whose layout is not the one asked for, is generated again and
replaced. Writes go to a temporary file renamed into place, so readers in other processes see
a whole file or none; a store that cannot be written (read-only, full disk) is skipped and the
layout is only kept in memory.

The root is ``$SGBENCH_LAYOUT_STORE``, else ``$XDG_CACHE_HOME/sgbench/layouts``, else
``~/.cache/sgbench/layouts``; ``SGBENCH_LAYOUT_STORE=off`` turns the store off.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import tempfile
from pathlib import Path

GENERATOR_MODULES = ("layouts.py", "geometry.py", "episode.py", "spec.py", "robot.py", "../planning/grid.py")
"""Sources (relative to ``sgbench/sim/``) whose bytes name the generator (with numpy's version:
its random streams and floating point)."""


def store_root() -> Path | None:
    """The store's folder, or ``None`` when ``SGBENCH_LAYOUT_STORE=off``."""
    value = os.environ.get("SGBENCH_LAYOUT_STORE", "").strip()
    if value.lower() in ("off", "0", "none", "false"):
        return None
    if value:
        return Path(value).expanduser()
    cache = os.environ.get("XDG_CACHE_HOME", "").strip() or str(Path.home() / ".cache")
    return Path(cache) / "sgbench" / "layouts"


@functools.lru_cache(maxsize=1)
def generator_hash() -> str:
    """16 hex digits of SHA-256 over the generator's sources and numpy's version."""
    import numpy

    here = Path(__file__).resolve().parent
    digest = hashlib.sha256(numpy.__version__.encode())
    for name in GENERATOR_MODULES:
        digest.update(name.encode())
        digest.update((here / name).read_bytes())
    return digest.hexdigest()[:16]


def _path(root: Path, spec_hash: str, layout: int) -> Path:
    return root / generator_hash() / spec_hash[:16] / f"{int(layout)}.json"


def load(spec_hash: str, layout: int):
    """The stored layout (a :class:`~sgbench.sim.spec.TaskSpec`), or ``None`` if there is none
    (or the store is off, or the file is unreadable or holds another layout)."""
    from sgbench.sim.spec import TaskSpec

    root = store_root()
    if root is None:
        return None
    try:
        made = TaskSpec.model_validate(json.loads(_path(root, spec_hash, layout).read_text()))
    except (OSError, ValueError):  # none yet, half a disk, an old format: generate it again
        return None
    return made if made.layout == int(layout) else None


def save(spec_hash: str, layout: int, made) -> None:
    """Store ``made`` (layout ``layout`` of the spec with content hash ``spec_hash``); a store
    that cannot be written is skipped."""
    root = store_root()
    if root is None:
        return
    path = _path(root, spec_hash, layout)
    tmp = None
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}-", suffix=".tmp", dir=path.parent)
        with os.fdopen(fd, "w") as f:
            f.write(json.dumps(made.model_dump(mode="json"), sort_keys=True))
        os.replace(tmp, path)
        tmp = None
    except OSError:  # read-only or full: the layout stays in memory only
        pass
    finally:
        if tmp is not None:
            try:
                os.unlink(tmp)
            except OSError:
                pass
