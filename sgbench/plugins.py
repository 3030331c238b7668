"""Where a run's plugins come from: what the records keep so a run never mixes two versions.

A plugin that sgbench ships is covered by the records' ``code_version``. Any other (an
entry point of an installed package, a ``module:attr`` path, a class registered from a
user's module) is described by :func:`provenance`: its distribution and version where it
comes from an installed package, and always the SHA-256 of the source file that defines it,
so that editing a plugin (even in an editable install, whose version does not move) is a
different plugin. :meth:`sgbench.records.RecordStore.ensure_run` refuses to resume a run
whose records were made with other versions.
"""

from __future__ import annotations

import hashlib
import inspect
import sys
from functools import lru_cache
from pathlib import Path


def _source_file(obj) -> Path | None:
    module = sys.modules.get(getattr(obj, "__module__", "") or "")
    for candidate in (obj, module):
        try:
            path = inspect.getsourcefile(candidate) if candidate is not None else None
        except TypeError:
            path = None
        if path and Path(path).is_file():
            return Path(path)
    return None


@lru_cache(maxsize=None)
def _dist_of_top_level(top: str) -> tuple[str, ...]:
    from importlib.metadata import packages_distributions

    return tuple(packages_distributions().get(top, ()))


def provenance(entry) -> dict:
    """What identifies a registry entry's plugin: ``{}`` for sgbench's own, else
    ``{"object": "module:qualname", "dist": ..., "version": ..., "source_sha256": ...}``
    (the keys that apply)."""
    from importlib.metadata import PackageNotFoundError, version

    obj = entry.obj
    module = getattr(obj, "__module__", None) or ""
    if module == "sgbench" or module.startswith("sgbench."):
        return {}
    info: dict = {"object": f"{module}:{getattr(obj, '__qualname__', type(obj).__name__)}"}
    dist = None
    if entry.source.startswith("entry point "):
        dist = entry.source.removeprefix("entry point ")
    elif module and module != "__main__":
        dists = _dist_of_top_level(module.split(".")[0])
        dist = dists[0] if dists else None
    if dist:
        try:
            info.update(dist=dist, version=version(dist))
        except PackageNotFoundError:
            pass
    path = _source_file(obj)
    if path is not None:
        info["source_sha256"] = hashlib.sha256(path.read_bytes()).hexdigest()[:16]
    else:
        try:  # defined where no file is (a notebook cell, exec): its own source
            info["source_sha256"] = hashlib.sha256(inspect.getsource(obj).encode()).hexdigest()[:16]
        except (OSError, TypeError):
            pass
    return info


def run_plugins(config, uses_graph: bool) -> dict:
    """The provenance of every third-party plugin of an evaluation (``agent``, ``text_encoder``
    and, for agents that read graphs, ``builder`` and ``encoder``); sgbench's own are left out."""
    from sgbench.agents import AGENTS
    from sgbench.builders import BUILDERS
    from sgbench.encoders import ENCODERS
    from sgbench.text import TEXT_ENCODERS

    roles = [("agent", AGENTS, config.agent), ("text_encoder", TEXT_ENCODERS, config.text_encoder)]
    if uses_graph:
        roles += [("builder", BUILDERS, config.builder), ("encoder", ENCODERS, config.encoder)]
    out = {}
    for role, registry, name in roles:
        info = provenance(registry.entry(name))
        if info:
            out[role] = info
    return out
