"""Vector environments across processes: which start method is safe with SAPIEN's renderer.

A process that has built a SAPIEN scene holds a Vulkan render context (lavapipe on these
CPU machines). A child made from it by ``fork`` inherits that context without lavapipe's
threads, and the first scene the child builds hangs for ever inside
``svulkan2::core::Context::~Context()``. Gymnasium's ``AsyncVectorEnv`` builds one
environment in the parent (to read the spaces) and then starts its workers with the
default start method, which is ``fork`` on Linux before Python 3.14; so
``gym.make_vec(id, n, vectorization_mode="async")`` hung.

:func:`prepare_process` runs before every sgbench simulator is built. The first time:

- where multiprocessing's default start method is (or would be) ``fork``, it makes
  :data:`SAFE_START_METHOD` the default (``forkserver``, as stable-baselines3's
  ``SubprocVecEnv`` and Python 3.14 do; ``spawn`` where there is no forkserver). It
  replaces ``fork`` even when it was fixed before (tqdm's first progress bar fixes the
  default to ``fork``, so "set by the user" cannot be told apart), since a forked child
  of this process can no longer build a simulator. ``spawn`` or ``forkserver`` set
  before are kept, and a context asked for by name (``multiprocessing.get_context("fork")``,
  ``vector_kwargs=dict(context=...)``, ``SubprocVecEnv(start_method=...)``) is used as given;
- it has the forkserver preload :data:`PRELOAD` (its workers then start in about a
  second instead of importing torch, SAPIEN and ManiSkill each);
- it marks every child forked from this process from then on, so that a simulator built
  in such a child fails at once with :data:`FORK_MESSAGE` instead of hanging.
"""

from __future__ import annotations

import multiprocessing
import os

SAFE_START_METHOD = "forkserver" if "forkserver" in multiprocessing.get_all_start_methods() else "spawn"
"""The default start method of a process that builds simulators (it replaces ``fork``)."""

FORK_MESSAGE = (
    "this process was forked from one that had built a SAPIEN simulator, and SAPIEN's "
    "renderer cannot start again after fork (it would hang): start workers with 'forkserver' "
    "or 'spawn' instead, e.g. gym.make_vec(..., vector_kwargs=dict(context='forkserver')), "
    "SubprocVecEnv(..., start_method='forkserver'), or leave multiprocessing's start method "
    "unset and sgbench chooses one"
)

_prepared = False
_forked_from_renderer = False


class ForkedRendererError(RuntimeError):
    """A simulator was about to be built in a child forked after SAPIEN started rendering."""


def _mark_forked_child() -> None:
    global _forked_from_renderer
    _forked_from_renderer = True


def _raise_forked_renderer_error():
    raise ForkedRendererError(FORK_MESSAGE)


class _ForkedRendererReply:
    """What a forked worker sends its parent before it dies: unpickled there, it raises
    :class:`ForkedRendererError`, so the caller sees that error, not the broken pipe."""

    def __reduce__(self):
        return _raise_forked_renderer_error, ()


def _tell_the_parent() -> None:
    """In a forked worker process (Gymnasium's ``AsyncVectorEnv``, stable-baselines3's ``SubprocVecEnv``
    and any other that talks to its parent over a :func:`multiprocessing.Pipe`): send the parent a
    :class:`_ForkedRendererReply` on the worker's end of the pipe (the first connection among the
    process's arguments), where the parent waits for the worker's first answer."""
    from multiprocessing.connection import Connection

    process = multiprocessing.current_process()
    for arg in getattr(process, "_args", None) or ():
        if isinstance(arg, Connection):
            try:
                arg.send(_ForkedRendererReply())
            except (OSError, ValueError):  # the parent is gone or the pipe closed: it learns from the exit
                pass
            return


def prepare_process() -> None:
    """Call before building a SAPIEN scene in this process (see the module's docstring).

    :raises ForkedRendererError: in a child forked from a process that had built one.
    """
    global _prepared
    if _forked_from_renderer:
        _tell_the_parent()
        raise ForkedRendererError(FORK_MESSAGE)
    if _prepared:
        return
    _prepared = True
    os.register_at_fork(after_in_child=_mark_forked_child)
    if multiprocessing.get_start_method(allow_none=True) in (None, "fork"):
        multiprocessing.set_start_method(SAFE_START_METHOD, force=True)
    add_forkserver_preload(*PRELOAD)


PRELOAD = ("sgbench.sim.gym_env",)
"""Modules the forkserver imports once, so that its workers start with SAPIEN, ManiSkill and
torch imported (importing them creates no render context: forking after it is safe)."""

_OURS = {"sgbench", *PRELOAD}


def add_forkserver_preload(*modules: str) -> None:
    """Add ``modules`` to what the forkserver imports before it forks workers, while its list
    is Python's default (``['__main__']``) or holds only sgbench's, and the server has not
    started. ``import sgbench`` adds ``sgbench`` (so ``gym.make("sgbench/Pole-Paper-v0")`` works in
    the workers of stable-baselines3's ``SubprocVecEnv`` from a notebook or pytest too); the
    first simulator adds :data:`PRELOAD`. A list the user set stays as it is."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    if server is None or getattr(server, "_forkserver_pid", None) is not None:
        return
    current = list(getattr(server, "_preload_modules", None) or [])
    if not current or not set(current) <= {"__main__", *_OURS}:
        return
    multiprocessing.set_forkserver_preload(current + [m for m in modules if m not in current])
