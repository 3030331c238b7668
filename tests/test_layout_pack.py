"""The train-layout packs shipped with sgbench: current, complete, and the very layouts the generator makes."""

import pytest

from sgbench.sim import layout_store, layouts
from sgbench.sim.layout_prefetch import episode_layout
from sgbench.sim.tasks import get_task_spec

TASKS = ("pole", "two-wall", "random-chairs")


@pytest.mark.parametrize("task", TASKS)
def test_each_v2_task_ships_a_current_pack_of_the_standard_seeds_layouts(task):
    spec = get_task_spec(task, 2)
    path = layout_store.pack_path(spec.content_hash)
    assert path.exists(), (f"{path.name} missing: the layout generator changed, so its packs are stale; "
                           "run `.venv/bin/python scripts/pack_layouts.py` and commit sgbench/sim/assets/train-layouts/")
    held = set(layout_store._pack(spec.content_hash))
    wanted = {episode_layout(seed, k) for seed in layout_store.PACK_SEEDS for k in range(layout_store.PACK_EPISODES)}
    assert wanted <= held
    stale = [p.name for p in layout_store.PACK_DIR.glob(f"{spec.content_hash[:16]}-*") if p != path]
    assert not stale, f"packs of another generator still shipped: {stale}"


@pytest.mark.parametrize("task", TASKS)
def test_a_packed_layout_is_the_one_the_generator_makes(task):
    spec = get_task_spec(task, 2)
    for k in (0, 399, layout_store.PACK_EPISODES - 1):
        layout = episode_layout(1, k)
        assert layout_store.shipped(spec.content_hash, layout).model_dump() == layouts._make_layout(spec, layout).model_dump()


def test_a_fresh_machine_reads_the_pack_and_generates_nothing(tmp_path, monkeypatch):
    spec = get_task_spec("two-wall", 2)
    monkeypatch.setenv("SGBENCH_LAYOUT_STORE", str(tmp_path / "empty-store"))
    layouts.clear_memory_cache()

    def refuse(*args):
        raise AssertionError("generated a layout the pack holds")

    monkeypatch.setattr(layouts, "_make_layout", refuse)
    try:
        made = layouts.make_layout(spec, episode_layout(2, 17))
        assert made.layout == episode_layout(2, 17)
        assert not (tmp_path / "empty-store").exists()  # read from the pack, nothing written
        assert 999_999 not in layout_store._pack(spec.content_hash)
        with pytest.raises(AssertionError, match="generated"):
            layouts.make_layout(spec, 999_999)  # not in the pack (beyond the standard seeds' episodes): generated
    finally:
        layouts.clear_memory_cache()


def test_the_pack_can_be_turned_off(monkeypatch, tmp_path):
    spec = get_task_spec("pole", 2)
    layout = episode_layout(0, 0)
    monkeypatch.setenv("SGBENCH_LAYOUT_STORE", "off")
    monkeypatch.setenv("SGBENCH_LAYOUT_PACK", "off")
    layout_store._pack.cache_clear()
    try:
        assert layout_store.load(spec.content_hash, layout) is None
    finally:
        layout_store._pack.cache_clear()
