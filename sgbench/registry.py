"""One registry mechanism for every kind of plugin.

Tasks, graph builders, text encoders, graph encoders and agents each have a
:class:`Registry`. A plugin gets into one in three ways:

- a decorator: ``@ENCODERS.register("my-enc")`` (or the ``register_encoder`` alias);
- an entry point of an installed package, in the registry's group
  (``[project.entry-points."sgbench.encoders"] my-enc = "mypkg.mod:MyEncoder"``);
- a ``module:attr`` string wherever a name is asked for (``--encoder mypkg.mod:MyEncoder``), or
  ``file.py:attr`` for a class in a file of the user's (``--encoder my_enc.py:NearestNode``);
- a plugin file or module named once (``sgbench --plugin my_enc.py ...``, or the environment
  variable ``SGBENCH_PLUGINS``, paths or modules separated by ``os.pathsep``): it is imported
  before a registry is first read, in every process (workers included), so the names its
  decorators register reach every command, ``sgbench list`` included.

sgbench's own plugins are *lazy* entries (:meth:`Registry.register_lazy`: a name, a
``module:attr`` and a description), so listing them imports no module (no torch, no SAPIEN);
the module is imported when the plugin is first asked for. Unknown names fail with the
list of valid ones and the close matches.
"""

from __future__ import annotations

import difflib
import importlib
import importlib.util
import inspect
import json
import os
import sys
from dataclasses import dataclass
from pathlib import Path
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


PLUGINS_ENV = "SGBENCH_PLUGINS"
"""Plugin files or modules (``os.pathsep``-separated) every sgbench process imports before it first
reads a registry; ``--plugin`` adds to it, so worker processes load the same plugins."""

_loaded_plugins: dict[str, Any] = {}
"""What :func:`load_plugin` imported: the plugin as given (a resolved path for files) -> its module."""


def is_plugin_file(module_part: str) -> bool:
    """Whether a plugin reference names a Python file (``my_enc.py``, ``plugins/my_enc.py``) rather
    than a module (``my_enc``, ``mypkg.encoders``)."""
    return module_part.endswith(".py") or os.sep in module_part or "/" in module_part


def _import_file(path_text: str):
    """Import the Python file ``path_text`` as the module named after its stem (``my_enc.py`` ->
    ``my_enc``), once: a second import of the same file gives the same module."""
    path = Path(path_text).expanduser()
    if not path.is_file():
        raise RegistryError(f"plugin file {path_text}: no such file (give a path to a .py file, relative to "
                            f"{os.getcwd()} or absolute)")
    path = path.resolve()
    key = str(path)
    if key in _loaded_plugins:
        return _loaded_plugins[key]
    name = path.stem
    if not name.isidentifier():
        raise RegistryError(f"plugin file {path_text}: {name!r} is not a Python module name; rename the file "
                            f"(letters, digits and underscores)")
    existing = sys.modules.get(name)
    if existing is not None:
        where = getattr(existing, "__file__", None)
        if where and Path(where).resolve() == path:
            _loaded_plugins[key] = existing
            return existing
        raise RegistryError(f"plugin file {path_text}: a module named {name!r} is already imported (from "
                            f"{where or 'built-in'}); rename the file")
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # pickling (worker processes) finds its classes by module name
    try:
        spec.loader.exec_module(module)
    except Exception as exc:
        sys.modules.pop(name, None)
        raise RegistryError(f"plugin file {path_text} failed to import: {type(exc).__name__}: {exc}") from exc
    _loaded_plugins[key] = module
    return module


def load_plugin(plugin: str, export: bool = True):
    """Import a plugin file (``my_enc.py``) or module (``mypkg.encoders``), whose decorators register
    its plugins; with ``export``, add it to :data:`PLUGINS_ENV` so that processes started from this
    one (evaluation workers, SB3's environment workers) import it too. Returns the module."""
    plugin = plugin.strip()
    if not plugin:
        raise RegistryError("--plugin: empty; give a .py file or a module name")
    if is_plugin_file(plugin):
        module = _import_file(plugin)
        ref = str(Path(plugin).expanduser().resolve())
    else:
        if plugin in _loaded_plugins:
            return _loaded_plugins[plugin]
        try:
            module = _import_module(plugin)
        except ImportError as exc:
            raise RegistryError(f"plugin module {plugin!r}: cannot import it: {exc} (looked in the working "
                                f"directory and sys.path; a file is given with its .py)") from exc
        except Exception as exc:
            raise RegistryError(f"plugin module {plugin!r} failed to import: {type(exc).__name__}: {exc}") from exc
        _loaded_plugins[plugin] = module
        ref = plugin
    if export:
        current = [p for p in os.environ.get(PLUGINS_ENV, "").split(os.pathsep) if p]
        if ref not in current:
            os.environ[PLUGINS_ENV] = os.pathsep.join(current + [ref])
    return module


_env_plugins_loaded = False


def load_env_plugins() -> None:
    """Import the plugins of :data:`PLUGINS_ENV`, once per process (every registry calls it first)."""
    global _env_plugins_loaded
    if _env_plugins_loaded:
        return
    _env_plugins_loaded = True
    for plugin in os.environ.get(PLUGINS_ENV, "").split(os.pathsep):
        if plugin.strip():
            load_plugin(plugin, export=False)


def load_object(path: str) -> Any:
    """Import ``module:attr`` or ``file.py:attr`` (attr may be dotted); a module is looked up as
    ``python -m`` would, the working directory included; a file is imported as the module of its stem."""
    module_name, _, attr = path.partition(":")
    if not module_name or not attr:
        raise RegistryError(f"{path!r} is not of the form 'module:attr' or 'file.py:attr'")
    if is_plugin_file(module_name):
        obj = _import_file(module_name)
        module_name = obj.__name__
    else:
        obj = None
    try:
        obj = obj if obj is not None else _import_module(module_name)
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
        self._lazy: dict[str, tuple[str, str]] = {}
        """Built-ins not imported yet: name -> ("module:attr", description)."""

    def register_lazy(self, name: str, target: str, description: str | None = None) -> None:
        """Register a built-in by where it lives (``"sgbench.agents.oracle:OracleAgent"``) without
        importing it: listed with ``description``, imported when first asked for (its module's
        decorator then registers the object itself)."""
        if not name or ":" in name or ":" not in target:
            raise ValueError(f"invalid lazy {self.kind} {name!r} -> {target!r}")
        self._lazy[name] = (target, description)

    def _resolve(self, name: str) -> None:
        """Import a lazy entry's module (its decorator registers it), else register its attribute."""
        target, description = self._lazy[name]
        obj = load_object(target)
        if name not in self._entries:  # imported before (its decorator ran into another table) or undecorated
            self.register(name, obj, description=description)

    def register(self, name: str, obj: T | None = None, *, description: str | None = None,
                 override: bool = False, source: str = "builtin") -> Callable[[T], T] | T:
        """Register ``obj`` under ``name``; without ``obj``, a decorator."""

        def add(target: T) -> T:
            if not name or ":" in name:
                raise ValueError(f"invalid {self.kind} name {name!r}: non-empty and without ':'")
            if name in self._entries and not override and self._entries[name].obj is not target:
                raise ValueError(f"{self.kind} {name!r} is already registered ({self._entries[name].source})")
            lazy = self._lazy.get(name)  # a built-in's module registers what was listed lazily
            if lazy is not None and source != "builtin" and not override:
                raise ValueError(f"{self.kind} {name!r} is a built-in ({lazy[0]}); give yours another name")
            self._entries[name] = Entry(name, target, description or _first_line(target), source)
            return target

        return add if obj is None else add(obj)

    def _load_entry_points(self) -> None:
        """Load the group's entry points. A broken one (misspelled, failing to import) is kept
        aside with its error: only a command that asks for it fails, never the others."""
        load_env_plugins()
        if self._entry_points_loaded:
            return
        self._entry_points_loaded = True
        from importlib.metadata import entry_points

        for ep in entry_points(group=self.group):
            if ep.name in self._entries or ep.name in self._lazy or ep.name in self._broken:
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
        """Every registered name, built-ins included, without importing any (lazy entries stay lazy)."""
        self._load_entry_points()
        return sorted(set(self._entries) | set(self._lazy))

    def listing(self) -> list[tuple[str, str, str]]:
        """(name, description, source) of every plugin, imported or not: what ``sgbench list`` prints,
        without importing a built-in's module."""
        self._load_entry_points()
        rows = {n: (n, d, "builtin") for n, (_, d) in self._lazy.items()}
        rows.update({n: (n, e.description, e.source) for n, e in self._entries.items()})
        return [rows[n] for n in sorted(rows)]

    def entries(self) -> list[Entry[T]]:
        """Every entry, with its object (this imports every lazy built-in)."""
        self._load_entry_points()
        for name in self._lazy:
            if name not in self._entries:
                self._resolve(name)
        return [self._entries[n] for n in sorted(self._entries)]

    def suggest(self, name: str) -> str:
        """``"; did you mean 'x'?"`` for the close matches of a mistyped name, else ``""``."""
        close = difflib.get_close_matches(name, self.names(), n=3, cutoff=0.6)
        return f"; did you mean {' or '.join(repr(c) for c in close)}?" if close else ""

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
            raise RegistryError(f"unknown {self.kind} {name!r}; valid {self.kind}s: {valid} (or 'module:attr', "
                                f"'file.py:attr', or --plugin FILE_OR_MODULE for one registered by decorator)"
                                f"{self.suggest(name)}") from None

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
