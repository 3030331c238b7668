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

Behind the disk store lies a read-only one shipped with the package: the *train-layout pack*,
``assets/train-layouts/<spec>-<generator>.jsonl.xz`` beside this module, which holds the train
layouts that standard trainings draw (:data:`PACK_SEEDS` x the first :data:`PACK_EPISODES`
episodes, ids from :func:`sgbench.sim.layout_prefetch.episode_layout`), so that a fresh machine
trains at the speed of a warm store. A line is ``<layout id>\t<spec JSON>``, the same JSON as a
store file. A pack of another generator is never read (its name says which); ``scripts/
pack_layouts.py`` writes the packs again after the generator changes (``tests/test_layout_pack.py``
says when), and ``SGBENCH_LAYOUT_PACK=off`` ignores them.
"""

from __future__ import annotations

import functools
import hashlib
import json
import lzma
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


PACK_DIR = Path(__file__).resolve().parent / "assets" / "train-layouts"
"""Where the train-layout packs lie."""
PACK_SEEDS = (0, 1, 2)
"""Training seeds whose layouts the packs hold (the published grids' seeds)."""
PACK_EPISODES = 800
"""Episodes of each seed whose layouts the packs hold (a standard ``dagger`` run plays 376-703 on v2,
``sac-cirl`` 316-409); later ones come from the store, or are generated ahead of need
(:mod:`sgbench.sim.layout_prefetch`)."""


def pack_path(spec_hash: str) -> Path:
    """The train-layout pack of the spec with content hash ``spec_hash`` for the current generator."""
    return PACK_DIR / f"{spec_hash[:16]}-{generator_hash()}.jsonl.xz"


@functools.lru_cache(maxsize=16)
def _pack(spec_hash: str) -> dict[int, str]:
    """The pack's layouts as ``{id: spec JSON}`` (empty where there is no pack, or it is unreadable)."""
    if os.environ.get("SGBENCH_LAYOUT_PACK", "").strip().lower() in ("off", "0", "none", "false"):
        return {}
    try:
        with lzma.open(pack_path(spec_hash), "rt", encoding="utf-8") as f:
            lines = f.read().splitlines()
    except (OSError, lzma.LZMAError, EOFError):
        return {}
    out = {}
    for line in lines:
        layout, _, blob = line.partition("\t")
        if layout.isdigit() and blob:
            out[int(layout)] = blob
    return out


def shipped(spec_hash: str, layout: int):
    """Layout ``layout`` from the spec's train-layout pack (a :class:`~sgbench.sim.spec.TaskSpec`),
    or ``None`` where the pack does not hold it."""
    from sgbench.sim.spec import TaskSpec

    blob = _pack(spec_hash).get(int(layout))
    if blob is None:
        return None
    try:
        made = TaskSpec.model_validate(json.loads(blob))
    except ValueError:
        return None
    return made if made.layout == int(layout) else None


def write_pack(spec_hash: str, layouts: dict) -> Path:
    """Write the pack of ``layouts`` (``{id: TaskSpec}``) for the spec ``spec_hash`` and the current
    generator, whole or not at all; returns its path."""
    from sgbench.files import write_atomic

    lines = [f"{int(i)}\t{json.dumps(made.model_dump(mode='json'), sort_keys=True)}" for i, made in sorted(layouts.items())]
    path = pack_path(spec_hash)

    def write(tmp: Path) -> None:
        with lzma.open(tmp, "wt", encoding="utf-8", preset=9) as f:
            f.write("\n".join(lines) + "\n")

    write_atomic(path, write)
    _pack.cache_clear()
    return path


def _path(root: Path, spec_hash: str, layout: int) -> Path:
    return root / generator_hash() / spec_hash[:16] / f"{int(layout)}.json"


def load(spec_hash: str, layout: int):
    """The stored layout (a :class:`~sgbench.sim.spec.TaskSpec`): from the disk store, else from the
    shipped train-layout pack; ``None`` if neither holds it (a disk file that is unreadable or holds
    another layout counts as none)."""
    from sgbench.sim.spec import TaskSpec

    root = store_root()
    if root is not None:
        try:
            made = TaskSpec.model_validate(json.loads(_path(root, spec_hash, layout).read_text()))
        except (OSError, ValueError):  # none yet, half a disk, an old format: the pack, or generate it
            made = None
        if made is not None and made.layout == int(layout):
            return made
    return shipped(spec_hash, layout)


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
