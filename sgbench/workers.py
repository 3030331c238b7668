"""Worker processes for ``sgbench evaluate --workers N``: started, checked, then fed.

Unlike a ``multiprocessing.Pool`` (whose workers are daemonic, so an agent cannot start a
process of its own, and which respawns a worker whose initializer fails, forever), every
worker here is an ordinary (spawned, non-daemonic) process that first builds its state
with ``init(*args)`` and reports back. :class:`WorkerPool` waits until all of them are
ready; the first that fails (an exception, or a process that dies) ends the pool at once
and raises :class:`WorkerError` with that worker's error, before the caller has written
anything. A worker whose parent is gone (``kill -9``) exits by itself.
"""

from __future__ import annotations

import multiprocessing as mp
import os
import queue
from typing import Callable, Iterable, Iterator


class WorkerError(ValueError):
    """A worker failed to start or to run a task; the message is the worker's error."""


def _describe(exc: BaseException) -> tuple[str, str]:
    """(kind, message) of an exception, picklable whatever the exception is."""
    from sgbench.registry import PluginError

    kind = "plugin" if isinstance(exc, PluginError) else "value" if isinstance(exc, ValueError) else "other"
    text = str(exc) if kind != "other" else f"{type(exc).__name__}: {exc}"
    return kind, text


def _worker_main(index: int, init: Callable, init_args: tuple, run: Callable, tasks, results, parent: int) -> None:
    try:
        init(*init_args)
    except BaseException as exc:  # noqa: BLE001 -- reported to the parent, which decides
        results.put(("failed", index, _describe(exc)))
        return
    results.put(("ready", index, None))
    while True:
        try:
            item = tasks.get(timeout=1.0)
        except queue.Empty:
            if os.getppid() != parent:  # orphaned: the parent was killed; nobody reads the results
                results.cancel_join_thread()
                return
            continue
        if item is None:
            return
        key, payload = item
        try:
            results.put(("done", key, run(payload)))
        except BaseException as exc:  # noqa: BLE001
            results.put(("error", index, _describe(exc)))
            return


class WorkerPool:
    """``n`` spawned processes, each running ``init(*init_args)`` once and then ``run(task)``
    for the tasks it is given. ``init`` and ``run`` must be importable module-level functions.

    :param what: what a worker builds, in words, for messages (``"agent 'x'"``).
    :raises WorkerError: from the constructor, if a worker fails to start.
    """

    def __init__(self, n: int, init: Callable, init_args: tuple, run: Callable, what: str = "worker"):
        ctx = mp.get_context("spawn")
        self.n, self.what = int(n), what
        self.tasks, self.results = ctx.Queue(), ctx.Queue()
        self.procs = [ctx.Process(target=_worker_main, name=f"sgbench-worker-{i}", daemon=False,
                                  args=(i, init, init_args, run, self.tasks, self.results, os.getpid()))
                      for i in range(self.n)]
        try:
            for p in self.procs:
                p.start()
            ready = 0
            while ready < self.n:
                kind, index, payload = self._next("while starting")
                if kind == "ready":
                    ready += 1
                else:
                    self._raise(index, payload, "failed to start")
        except BaseException:
            self.close(force=True)
            raise

    def _next(self, when: str):
        """The next message; a worker that ended without one raises :class:`WorkerError`."""
        while True:
            try:
                return self.results.get(timeout=0.5)
            except queue.Empty:
                pass
            dead = [(i, p.exitcode) for i, p in enumerate(self.procs) if p.exitcode is not None]
            if dead:  # its last words may still be on the way
                try:
                    return self.results.get(timeout=2.0)
                except queue.Empty:
                    i, code = dead[0]
                    raise WorkerError(f"worker {i + 1} of {self.n} ({self.what}) died {when} with exit code {code}"
                                      + (" (killed: out of memory?)" if code == -9 else "")) from None

    def _raise(self, index: int, payload: tuple[str, str], what: str):
        kind, text = payload
        from sgbench.registry import PluginError

        cls = PluginError if kind == "plugin" else WorkerError
        if kind == "other":  # a plugin's own bug: name whose, and where
            raise cls(f"{self.what} {what} in worker {index + 1} of {self.n}: {text}")
        raise cls(f"{text} (in worker {index + 1} of {self.n})")

    def imap_unordered(self, tasks: Iterable) -> Iterator:
        """Results of ``run(task)`` for every task, as they finish; the first error raises."""
        todo = list(tasks)
        for key, task in enumerate(todo):
            self.tasks.put((key, task))
        for _ in range(len(todo)):
            kind, index, payload = self._next("while running")
            if kind == "done":
                yield payload
            else:
                self._raise(index, payload, "failed")

    def close(self, force: bool = False) -> None:
        if not force:
            for _ in self.procs:
                self.tasks.put(None)
            for p in self.procs:
                p.join(timeout=10)
        for p in self.procs:
            if p.is_alive():
                p.terminate()
        for p in self.procs:
            if p.pid is not None:
                p.join(timeout=5)
        self.tasks.cancel_join_thread()
        self.tasks.close()
        self.results.close()

    def __enter__(self):
        return self

    def __exit__(self, exc_type, *exc):
        self.close(force=exc_type is not None)
