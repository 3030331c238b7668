"""Standard RL tooling on the sgbench ids, from the command line.

::

    python -m sgbench.tooling hook install|remove|status   # the startup hook (sgbench.autoregister)
    python -m sgbench.tooling check [--ids SGBench-Pole-Paper-v0,...] [--sim-backend physx_cpu] [--obs-mode state] [--steps 5]

``check`` makes each ManiSkill id (default: every one, both suites: ``-Paper-v0`` and
``-Layouts-v0``) with ``gym.make`` as ManiSkill's tools do, resets it
seeded and steps it, one line per id. Bad input (an unknown id, a simulation backend this
machine cannot run, e.g. ``physx_cuda`` without a GPU) is one line on stderr, exit code 2.
"""

from __future__ import annotations

import argparse
import sys


def _cmd_hook(args) -> int:
    from sgbench import autoregister

    if args.action == "install":
        print(f"installed {autoregister.install(args.site)}: any Python of this environment that imports "
              f"gymnasium registers the sgbench ids")
    elif args.action == "remove":
        path = autoregister.remove(args.site)
        print(f"removed {path}" if path else "no hook was installed")
    else:
        path, exists, current = autoregister.status(args.site)
        print(f"{path}: " + ("installed" if current else "installed, but for another checkout (reinstall)"
                             if exists else "not installed"))
    return 0


def _cmd_check(args) -> int:
    import gymnasium as gym
    import numpy as np

    import sgbench  # noqa: F401  (registers the ids)
    from sgbench.sim.registration import every_maniskill_id

    ids = [i.strip() for i in args.ids.split(",") if i.strip()] if args.ids else every_maniskill_id()
    for env_id in ids:
        if env_id not in gym.registry:
            raise ValueError(f"unknown id {env_id!r}; sgbench's ManiSkill ids: " + ", ".join(every_maniskill_id()))
    for env_id in ids:
        try:
            env = gym.make(env_id, sim_backend=args.sim_backend, obs_mode=args.obs_mode)
        except (AssertionError, NotImplementedError) as exc:  # ManiSkill's checks of obs_mode and the like
            raise ValueError(f"{env_id}: {exc}") from exc
        try:
            env.reset(seed=0)
            rng = np.random.default_rng(0)
            for _ in range(args.steps):
                env.step(rng.uniform(-1.0, 1.0, size=(1, 2)).astype(np.float32))
            base = env.unwrapped
            print(f"{env_id}: ok ({base.backend.sim_backend}, obs_mode={base.obs_mode}, "
                  f"{int(base.elapsed_steps[0])} steps)")
        finally:
            env.close()
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="python -m sgbench.tooling", description=__doc__.split("\n\n")[0])
    sub = parser.add_subparsers(dest="command", required=True)
    p = sub.add_parser("hook", help="the startup hook that registers the ids in every process of this environment")
    p.add_argument("action", choices=["install", "remove", "status"])
    p.add_argument("--site", default=None, help="site-packages folder (default: this interpreter's)")
    p.set_defaults(func=_cmd_hook)
    p = sub.add_parser("check", help="make, reset and step the ManiSkill ids")
    p.add_argument("--ids", default=None,
                   help="comma-separated ids (default: every SGBench-* id, -Paper-v0 and -Layouts-v0)")
    p.add_argument("--sim-backend", default="physx_cpu")
    p.add_argument("--obs-mode", default="state")
    p.add_argument("--steps", type=int, default=5)
    p.set_defaults(func=_cmd_check)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    try:
        return args.func(args)
    except (ValueError, OSError) as exc:
        print(f"python -m sgbench.tooling {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
