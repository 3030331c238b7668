"""One registry mechanism for every kind of plugin.

Tasks, graph builders, text encoders, graph encoders and agents each have a
:class:`Registry`. A plugin gets into one in three ways:

- a decorator: ``@ENCODERS.register("my-enc")`` (or the ``register_encoder`` alias);
- an entry point of an installed package, in the registry's group
  (``[project.entry-points."sgbench.encoders"] my-enc = "mypkg.mod:MyEncoder"``);
- a ``module:attr`` string wherever a name is asked for (``--encoder mypkg.mod:MyEncoder``).

Unknown names fail with the list of valid ones.
"""

from __future__ import annotations

import importlib
import inspect
import json
import os
import sys
from dataclasses import dataclass
from importlib.metadata import entry_points
from typing import Any, Callable, Generic, TypeVar

T = TypeVar("T")


class RegistryError(KeyError):
    """An unknown or unloadable plugin name; the message lists the valid names."""

    def __str__(self) -> str:  # KeyError would quote the message
        return str(self.args[0])


class PluginError(ValueError):
    """A plugin returned something of the wrong shape, type or value, or lacks a method."""


@dataclass(frozen=True)
class Entry(Generic[T]):
    name: str
    obj: T
    description: str
    source: str  # "builtin", "entry point <dist>", or "module:attr"


def _first_line(obj: Any) -> str:
    doc = inspect.getdoc(obj) or ""
    return doc.strip().splitlines()[0] if doc.strip() else ""


def _import_module(module_name: str):
    """Import ``module_name`` as ``python -m`` would: the working directory comes first when the
    module is not found elsewhere (a user's ``my_encoders.py`` needs no PYTHONPATH)."""
    try:
        return importlib.import_module(module_name)
    except ModuleNotFoundError as exc:
        cwd = os.getcwd()
        top = module_name.split(".")[0]
        if exc.name not in (top, module_name) or cwd in sys.path or "" in sys.path:
            raise
        sys.path.insert(0, cwd)  # what `python -m` does; spawned workers inherit it
        importlib.invalidate_caches()
        return importlib.import_module(module_name)


def load_object(path: str) -> Any:
    """Import ``module:attr`` (attr may be dotted); the module is looked up as ``python -m`` would,
    the working directory included."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise RegistryError(f"{path!r} is not of the form 'module:attr'")
    try:
        obj = _import_module(module_name)
    except ImportError as exc:
        raise RegistryError(f"cannot import module {module_name!r} for {path!r}: {exc} (looked in the working "
                            f"directory and sys.path)") from exc
    except Exception as exc:  # the module itself is broken: say which and how
        raise RegistryError(f"module {module_name!r} (for {path!r}) failed to import: "
                            f"{type(exc).__name__}: {exc}") from exc
    for part in attr.split("."):
        try:
            obj = getattr(obj, part)
        except AttributeError:
            raise RegistryError(f"module {module_name!r} has no attribute {attr!r} (from {path!r})") from None
    return obj


class Registry(Generic[T]):
    """Named plugins of one kind.

    :param kind: what the plugins are, in words ("graph encoder"), for messages.
    :param group: the entry-point group scanned for installed plugins, or ``None``.
    """

    def __init__(self, kind: str, group: str | None = None):
        self.kind = kind
        self.group = group
        self._entries: dict[str, Entry[T]] = {}
        self._broken: dict[str, str] = {}
        """Installed plugins whose entry point failed to load: name -> what went wrong (and what to do)."""
        self._entry_points_loaded = group is None
        self._lazy: dict[str, tuple[str, str | None]] = {}
        """Built-ins named by ``module:attr`` (:meth:`register_lazy`), imported at first use."""

    def register_lazy(self, name: str, path: str, *, description: str | None = None) -> None:
        """Register the object at ``path`` (``module:attr``) under ``name`` without importing its module:
        that happens when the name is first used (listed, asked for), as for an entry point. For a
        built-in whose module must not be imported with the registry's (it would close a circle)."""
        self._lazy[name] = (path, description)

    def _resolve(self, name: str) -> None:
        """Import a :meth:`register_lazy` name's object into the entries (it stays declared: entries
        that a test restores to an earlier copy find it again)."""
        path, description = self._lazy[name]
        obj = load_object(path)  # its module may register it itself (a decorator)
        if name not in self._entries:
            self.register(name, obj, description=description)

    def register(self, name: str, obj: T | None = None, *, description: str | None = None,
                 override: bool = False, source: str = "builtin") -> Callable[[T], T] | T:
        """Register ``obj`` under ``name``; without ``obj``, a decorator."""

        def add(target: T) -> T:
            if not name or ":" in name:
                raise ValueError(f"invalid {self.kind} name {name!r}: non-empty and without ':'")
            if name in self._entries and not override and self._entries[name].obj is not target:
                raise ValueError(f"{self.kind} {name!r} is already registered ({self._entries[name].source})")
            if name in self._lazy and not override:
                here = f"{getattr(target, '__module__', '')}:{getattr(target, '__qualname__', '')}"
                if here != self._lazy[name][0]:
                    raise ValueError(f"{self.kind} {name!r} is already registered (builtin, {self._lazy[name][0]})")
            self._entries[name] = Entry(name, target, description or _first_line(target), source)
            return target

        return add if obj is None else add(obj)

    def _load_entry_points(self) -> None:
        """Load the group's entry points. A broken one (misspelled, failing to import) is kept
        aside with its error: only a command that asks for it fails, never the others."""
        if self._entry_points_loaded:
            return
        self._entry_points_loaded = True
        for ep in entry_points(group=self.group):
            if ep.name in self._entries or ep.name in self._broken:
                continue
            dist = getattr(ep, "dist", None)
            dist_name = dist.name if dist else None
            try:
                obj = ep.load()
            except Exception as exc:  # a broken plugin must not hide the others
                self._broken[ep.name] = (
                    f"{self.kind} plugin {ep.name!r} (entry point {ep.name} = {ep.value!r} in group {self.group!r}"
                    f"{f' of the package {dist_name!r}' if dist_name else ''}) failed to load: "
                    f"{type(exc).__name__}: {exc}; fix that entry point"
                    f"{f' or uninstall {dist_name!r}' if dist_name else ''}")
                continue
            self.register(ep.name, obj, source=f"entry point {dist_name or ep.value}")

    def broken(self) -> dict[str, str]:
        """Installed plugins that failed to load: name -> the error (``sgbench list`` shows them)."""
        self._load_entry_points()
        return dict(self._broken)

    def names(self) -> list[str]:
        self._load_entry_points()
        return sorted(set(self._entries) | set(self._lazy))

    def entries(self) -> list[Entry[T]]:
        self._load_entry_points()
        for name in self._lazy:
            if name not in self._entries:
                self._resolve(name)
        return [self._entries[n] for n in sorted(self._entries)]

    def entry(self, name: str) -> Entry[T]:
        """The entry of ``name``, or of a ``module:attr`` path (imported, not registered)."""
        if ":" in name:
            obj = load_object(name)
            return Entry(name, obj, _first_line(obj), name)
        self._load_entry_points()
        if name in self._lazy and name not in self._entries:
            self._resolve(name)
        try:
            return self._entries[name]
        except KeyError:
            if name in self._broken:
                raise RegistryError(self._broken[name]) from None
            valid = ", ".join(self.names()) or "(none)"
            raise RegistryError(f"unknown {self.kind} {name!r}; valid {self.kind}s: {valid} "
                                f"(or a 'module:attr' path)") from None

    def get(self, name: str) -> T:
        return self.entry(name).obj

    def __contains__(self, name: str) -> bool:
        self._load_entry_points()
        return name in self._entries or name in self._lazy


def parse_options(pairs: list[str] | None) -> dict[str, Any]:
    """Plugin options from the command line (``--builder-opt``, ``--encoder-opt``, ``--agent-opt``):
    ``["miss_prob=0.2", "labels=true"]`` -> ``{"miss_prob": 0.2, "labels": True}`` (JSON values, else strings)."""
    options: dict[str, Any] = {}
    for pair in pairs or []:
        key, sep, value = pair.partition("=")
        if not sep or not key:
            raise ValueError(f"option {pair!r} is not of the form key=value")
        try:
            options[key.strip()] = json.loads(value)
        except json.JSONDecodeError:
            options[key.strip()] = value
    return options


def options_dict(options) -> dict:
    """A plugin's options as a dict, from JSON text (a record's column), a dict or nothing."""
    if isinstance(options, str):
        return json.loads(options) if options.strip() else {}
    return dict(options) if isinstance(options, dict) else {}


def with_options(name: str, options) -> str:
    """``name`` with its non-default options, e.g. ``sac-cirl (curriculum=false)``: rows of one
    name but other options are other configurations and must read differently."""
    options = options_dict(options)
    if not options:
        return str(name)
    return f"{name} ({', '.join(f'{k}={json.dumps(v)}' for k, v in sorted(options.items()))})"
