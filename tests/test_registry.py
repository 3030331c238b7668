"""The generic registry: decorator, entry points, module:attr; clear errors."""

import sys
import types
from importlib.metadata import EntryPoint

import pytest

from sgbench import registry as registry_mod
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


def test_entry_points(monkeypatch):
    mod = types.ModuleType("ep_plugin_mod")

    class FromEntryPoint:
        """Installed through an entry point."""

    mod.FromEntryPoint = FromEntryPoint
    monkeypatch.setitem(sys.modules, "ep_plugin_mod", mod)
    eps = [EntryPoint(name="ep-widget", value="ep_plugin_mod:FromEntryPoint", group="sgbench.widgets")]
    monkeypatch.setattr(registry_mod, "entry_points", lambda group: [e for e in eps if e.group == group])
    reg = Registry("widget", group="sgbench.widgets")
    assert "ep-widget" in reg.names()
    assert reg.get("ep-widget") is FromEntryPoint
    assert reg.entry("ep-widget").description == "Installed through an entry point."


def test_task_registry_accepts_a_spec_path(tmp_path):
    from sgbench.sim.tasks import TASKS_DIR, get_task_spec

    path = tmp_path / "mine.toml"
    path.write_text((TASKS_DIR / "pole.toml").read_text().replace('name = "pole"', 'name = "mine"'))
    assert get_task_spec(str(path)).name == "mine"
    with pytest.raises(RegistryError, match="unknown task 'nope'; valid tasks: pole, random-chairs, two-wall"):
        get_task_spec("nope")
