"""A startup hook: every Python process of this environment finds the sgbench ids.

Why: Gymnasium 1.x loads no plugins (0.26-0.29 read the ``gymnasium.envs`` entry-point
group at import; 1.0 dropped it). Gymnasium's module prefix (``gym.make("sgbench:<id>")``)
imports sgbench first, so code that names an id can reach it from any fresh interpreter
(stable-baselines3's ``SubprocVecEnv`` workers included) without this hook. What the prefix
cannot reach is a tool that makes an environment from an id written in a file, as registered
(no prefix), and never imports the package that registered it: ManiSkill's
``python -m mani_skill.trajectory.replay_trajectory`` reads ``env_id`` from the trajectory's
JSON and calls ``gym.make`` on it. That is what this hook is for.

How: ``sgbench-ids.pth`` in site-packages (written by ``scripts/setup.sh``, or
``python -m sgbench.tooling hook install``) loads this file, by path, at interpreter
start. It imports nothing there (stdlib only, no ``sgbench``, no Gymnasium): it puts a
finder on ``sys.meta_path`` that waits for the first ``import gymnasium``, and right
after Gymnasium has loaded it imports ``sgbench``, which registers the ids (about 0.1 s
more, in processes that import Gymnasium only). ``SGBENCH_NO_AUTOREGISTER=1`` turns it
off for one process; ``python -m sgbench.tooling hook remove`` for good.
"""

from __future__ import annotations

import os
import sys
import sysconfig

PTH_NAME = "sgbench-ids.pth"
TRIGGER = "gymnasium"
"""The module whose import registers the ids (ManiSkill imports it too)."""


def _register_ids() -> None:
    if "sgbench" in sys.modules:  # sgbench is importing Gymnasium itself: it registers on its own
        return
    try:
        import sgbench  # noqa: F401  (registers the Gymnasium and ManiSkill ids)
    except Exception as exc:  # a broken sgbench must not break Gymnasium's import
        print(f"{PTH_NAME}: could not import sgbench to register its ids ({type(exc).__name__}: {exc}); "
              f"'python -m sgbench.tooling hook remove' removes this hook", file=sys.stderr)


class GymnasiumImportHook:
    """A meta-path finder that lets the real finders load :data:`TRIGGER`, then registers the
    sgbench ids; it removes itself on first use."""

    def find_spec(self, fullname, path=None, target=None):
        if fullname != TRIGGER:
            return None
        self.uninstall()
        import importlib.util

        spec = importlib.util.find_spec(fullname)
        loader = getattr(spec, "loader", None)
        if loader is None or not hasattr(loader, "exec_module"):
            return spec
        real_exec = loader.exec_module

        def exec_module(module):
            real_exec(module)
            try:
                del loader.exec_module  # the loader's own method again
            except AttributeError:
                pass
            _register_ids()

        loader.exec_module = exec_module
        return spec

    def uninstall(self) -> None:
        if self in sys.meta_path:
            sys.meta_path.remove(self)


def install_hook() -> None:
    """Called by the ``.pth`` line at interpreter start."""
    if os.environ.get("SGBENCH_NO_AUTOREGISTER") == "1" or TRIGGER in sys.modules:
        return
    if not any(type(f).__name__ == "GymnasiumImportHook" for f in sys.meta_path):  # by name: this file may load twice
        sys.meta_path.insert(0, GymnasiumImportHook())


def pth_line(module_file: str | None = None) -> str:
    """The one line of ``sgbench-ids.pth``: load this file by path if it still exists."""
    path = os.path.abspath(module_file or __file__)
    return ("import os, importlib.util as _u; _p = " + repr(path) + "; "
            "_s = _u.spec_from_file_location('_sgbench_autoregister', _p) if os.path.isfile(_p) else None; "
            "_m = _u.module_from_spec(_s) if _s else None; _s.loader.exec_module(_m) if _s else None; "
            "_m.install_hook() if _m else None\n")


def default_site_dir() -> str:
    """This interpreter's site-packages (the virtual environment's, in one)."""
    return sysconfig.get_paths()["purelib"]


def install(site_dir: str | None = None) -> str:
    """Write the ``.pth`` file; returns its path."""
    target = os.path.join(site_dir or default_site_dir(), PTH_NAME)
    with open(target, "w", encoding="utf-8") as f:
        f.write(pth_line())
    return target


def remove(site_dir: str | None = None) -> str | None:
    """Delete the ``.pth`` file; returns its path, or ``None`` if there was none."""
    target = os.path.join(site_dir or default_site_dir(), PTH_NAME)
    if not os.path.exists(target):
        return None
    os.remove(target)
    return target


def status(site_dir: str | None = None) -> tuple[str, bool, bool]:
    """(path of the ``.pth``, whether it exists, whether it loads this very file)."""
    target = os.path.join(site_dir or default_site_dir(), PTH_NAME)
    if not os.path.exists(target):
        return target, False, False
    with open(target, encoding="utf-8") as f:
        return target, True, f.read() == pth_line()
