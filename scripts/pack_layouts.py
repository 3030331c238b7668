"""Write the train-layout packs shipped with sgbench (``sgbench/sim/assets/train-layouts/``).

A pack holds, for one protocol-v2 task, the train layouts that the first
``layout_store.PACK_EPISODES`` episodes of every seed in ``layout_store.PACK_SEEDS`` draw, so a
fresh machine trains without generating them (:mod:`sgbench.sim.layout_store`). Run it after a
change to the layout generator (``tests/test_layout_pack.py`` fails until then); it reads what
the disk store already holds and generates the rest, and removes the packs of older generators.

    OMP_NUM_THREADS=1 nice -n 10 .venv/bin/python scripts/pack_layouts.py            # every v2 task
    .venv/bin/python scripts/pack_layouts.py --tasks two-wall
"""

from __future__ import annotations

import argparse
import sys
import time

PACKED_TASKS = ("pole", "two-wall", "random-chairs")
"""The benchmark's own v2 tasks."""


def main(argv=None) -> int:
    from sgbench.sim import layout_store
    from sgbench.sim.layout_prefetch import episode_layout
    from sgbench.sim.layouts import make_layout
    from sgbench.sim.tasks import get_task_spec

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--tasks", default=",".join(PACKED_TASKS), help="comma-separated v2 tasks (default: %(default)s)")
    args = p.parse_args(argv)
    for task in [t for t in args.tasks.split(",") if t]:
        spec = get_task_spec(task, 2)
        ids = sorted({episode_layout(seed, k) for seed in layout_store.PACK_SEEDS
                      for k in range(layout_store.PACK_EPISODES)})
        t0, made = time.time(), {}
        for n, layout in enumerate(ids, 1):
            made[layout] = make_layout(spec, layout)
            if n % 200 == 0 or n == len(ids):
                print(f"{task}: {n}/{len(ids)} layouts ({time.time() - t0:.0f} s)", flush=True)
        path = layout_store.pack_path(spec.content_hash)
        for old in layout_store.PACK_DIR.glob(f"{spec.content_hash[:16]}-*.jsonl.xz"):
            if old != path:
                old.unlink()
                print(f"removed {old} (another generator's)")
        print(f"wrote {layout_store.write_pack(spec.content_hash, made)} ({path.stat().st_size / 1e3:.0f} kB, "
              f"{len(made)} layouts)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
