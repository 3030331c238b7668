"""The generic registry: decorator, entry points, module:attr; clear errors."""

import sys
import types

import pytest

from sgbench.registry import Registry, RegistryError


def test_decorator_and_description():
    reg = Registry("widget")

    @reg.register("round")
    class Round:
        """A round widget.

        More text."""

    assert reg.get("round") is Round
    assert reg.entry("round").description == "A round widget."
    assert reg.names() == ["round"]
    with pytest.raises(ValueError, match="already registered"):
        reg.register("round", object())


def test_unknown_name_lists_valid_ones():
    reg = Registry("widget")
    reg.register("a", 1)
    reg.register("b", 2)
    with pytest.raises(RegistryError, match=r"unknown widget 'c'; valid widgets: a, b"):
        reg.get("c")


def test_module_attr_path(monkeypatch):
    mod = types.ModuleType("my_plugin_mod")

    class Thing:
        """A thing from a module path."""

    mod.Thing = Thing
    monkeypatch.setitem(sys.modules, "my_plugin_mod", mod)
    reg = Registry("widget")
    assert reg.get("my_plugin_mod:Thing") is Thing
    with pytest.raises(RegistryError, match="has no attribute 'Nope'"):
        reg.get("my_plugin_mod:Nope")
    with pytest.raises(RegistryError, match="cannot import module 'no_such_module_xyz'"):
        reg.get("no_such_module_xyz:Thing")


def test_entry_points_of_an_installed_package(tmp_path, monkeypatch):
    """A real distribution on sys.path (dist-info with entry_points.txt), found by importlib.metadata."""
    import importlib

    pkg = tmp_path / "my_sgbench_plugin"
    pkg.mkdir()
    (pkg / "__init__.py").write_text(
        "import torch\n"
        "class Constant(torch.nn.Module):\n"
        "    \"\"\"A constant feature, shipped by another package.\"\"\"\n"
        "    def __init__(self, text_dim):\n"
        "        super().__init__()\n"
        "        self.output_dim = 1\n"
        "    def forward(self, nodes, mask, goal, pose):\n"
        "        return torch.ones(nodes.shape[0], 1)\n")
    dist = tmp_path / "my_sgbench_plugin-0.1.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-sgbench-plugin\nVersion: 0.1\n")
    (dist / "entry_points.txt").write_text("[sgbench.encoders]\nconstant-from-ep = my_sgbench_plugin:Constant\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    importlib.invalidate_caches()

    from sgbench.encoders import make_encoder

    reg = Registry("graph encoder", group="sgbench.encoders")  # a fresh registry scans the group
    entry = reg.entry("constant-from-ep")
    assert entry.description == "A constant feature, shipped by another package."
    assert "my-sgbench-plugin" in entry.source
    # and the real registry (as `sgbench list encoders` uses it) once it rescans
    from sgbench import encoders

    monkeypatch.setattr(encoders.ENCODERS, "_entries", dict(encoders.ENCODERS._entries))  # restored afterwards
    monkeypatch.setattr(encoders.ENCODERS, "_entry_points_loaded", False)
    assert "constant-from-ep" in encoders.ENCODERS.names()
    assert make_encoder("constant-from-ep", text_dim=8).output_dim == 1


def test_task_registry_accepts_a_spec_path(tmp_path):
    from sgbench.sim.tasks import TASKS_DIR, get_task_spec

    path = tmp_path / "mine.toml"
    path.write_text((TASKS_DIR / "pole.toml").read_text().replace('name = "pole"', 'name = "mine"'))
    assert get_task_spec(str(path)).name == "mine"
    with pytest.raises(RegistryError, match="unknown task 'nope'; valid tasks: pole, random-chairs, two-wall"):
        get_task_spec("nope")


def test_a_lazy_entry_imports_its_module_at_first_use(monkeypatch):
    """``register_lazy``: named and listed at once, imported when used; a restored copy of the entries finds it again."""
    module = types.ModuleType("lazy_plugin_mod")
    exec('class Thing:\n    """A thing imported late."""\n', module.__dict__)
    imported = []

    def find(name, *args, **kwargs):
        imported.append(name)
        return module

    reg = Registry("thing")
    reg.register_lazy("late", "lazy_plugin_mod:Thing")
    monkeypatch.setattr("sgbench.registry._import_module", find)
    assert reg.names() == ["late"] and "late" in reg and imported == []
    saved = dict(reg._entries)
    assert reg.get("late") is module.Thing and imported == ["lazy_plugin_mod"]
    assert reg.entry("late").description == "A thing imported late."
    reg._entries = saved  # as a test's scratch registry is restored
    assert reg.get("late") is module.Thing and [e.name for e in reg.entries()] == ["late"]
    with pytest.raises(ValueError, match="already registered"):
        reg.register("late", object)


def test_listing_the_agents_imports_nothing_of_training():
    import subprocess

    code = ("import sys; from sgbench.agents import AGENTS; assert 'sac-cirl' in AGENTS and 'dagger' in AGENTS; "
            "print(sorted(m for m in sys.modules if m.startswith('sgbench.training')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == "[]"
