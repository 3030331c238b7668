"""Load one of the repository's ``scripts/*.py`` as a module, for the tests of what it computes."""

import importlib.util
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def load_script(name: str, monkeypatch=None):
    """``scripts/<name>.py`` as the module ``name``. With ``monkeypatch`` it is also put in
    ``sys.modules`` (for the test's length) before it runs, where its dataclasses look it up."""
    spec = importlib.util.spec_from_file_location(name, ROOT / "scripts" / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    if monkeypatch is not None:
        import sys

        monkeypatch.setitem(sys.modules, name, module)
    spec.loader.exec_module(module)
    return module
