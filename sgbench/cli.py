"""The ``sgbench`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path


def _cmd_tasks(args) -> int:
    from sgbench.sim.registration import maniskill_id
    from sgbench.sim.tasks import TASKS, get_task_spec

    rows = []
    for entry in TASKS.entries():
        spec = get_task_spec(entry.name)
        configs = len(spec.chair_configs) or 1
        rows.append((entry.name, spec.env_id, maniskill_id(entry.name), str(len(spec.targets)), str(configs),
                     entry.description))
    header = ("task", "gymnasium id", "maniskill id", "targets", "configs", "description")
    widths = [max(len(r[i]) for r in rows + [header]) for i in range(5)]
    for row in [header, *rows]:
        print("  ".join(c.ljust(w) for c, w in zip(row[:5], widths)) + "  " + row[5])
    return 0


def _outcome_text(info: dict) -> str:
    kind = "SUCCESS" if info["success"] else "COLLISION" if info["collision"] else "TIME-OUT" if info["time_out"] else "running"
    return (f"{kind} after {info['elapsed_steps']} steps: distance error {info['distance_error']:.2f} m, "
            f"angle error {info['angle_error'] * 57.2958:.1f} deg")


def _render(task: str, out: Path, seed: int, steps: int | None, camera_size: int, options: dict) -> dict:
    """Reset, drive the greedy agent for ``steps`` (None: to the end), save the figure."""
    import matplotlib.pyplot as plt

    from sgbench.agents.greedy import GreedyAgent
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.viz.topdown import scene_figure

    env = NavigationGymEnv(task=task, track="rgb", camera_size=camera_size)
    try:
        obs, info = env.reset(seed=seed, options=options)
        start = env.sim.episode.start
        agent = GreedyAgent(env)
        path = [obs["pose"][:2].copy()]
        n = 0
        while steps is None or n < steps:
            obs, _, terminated, truncated, info = env.step(agent.act(obs, info))
            path.append(obs["pose"][:2].copy())
            n += 1
            if terminated or truncated:
                break
        fig = scene_figure(env.spec_task, obs["rgb"], target_index=info["target_index"],
                           chair_config=info["chair_config"], pose=obs["pose"], start=(start.x, start.y, start.yaw),
                           path=path, command=info["command"], outcome=f"greedy agent: {_outcome_text(info)}")
        out.parent.mkdir(parents=True, exist_ok=True)
        fig.savefig(out, dpi=110, bbox_inches="tight")
        plt.close(fig)
        return info
    finally:
        env.close()


def _episode_options(args) -> dict:
    options = {}
    if args.target is not None:
        options["target_index"] = args.target
    if getattr(args, "chair_config", None) is not None:
        options["chair_config"] = args.chair_config
    if getattr(args, "distance", None) is not None:
        options["start_distance"] = args.distance
    return options


def _cmd_render(args) -> int:
    info = _render(args.task, Path(args.out), args.seed, args.steps, args.camera_size, _episode_options(args))
    print(f"{args.task}: {_outcome_text(info)}")
    print(f"wrote {args.out}")
    return 0


def _cmd_demo(args) -> int:
    from sgbench.sim.tasks import TASKS

    out = Path(args.out)
    print("sgbench demo: one episode of the greedy scripted agent on each task (seed "
          f"{args.seed}); pictures in {out}/")
    for task in TASKS.names():
        path = out / f"{task}.png"
        info = _render(task, path, args.seed, None, args.camera_size, {})
        print(f"  {task:14s} {_outcome_text(info)}  -> {path}")
    return 0


def _cmd_bench(args) -> int:
    if args.what == "env":
        from sgbench.bench.env import bench_env

        results = bench_env(task=args.task, camera_size=args.camera_size, steps=args.steps, rounds=args.rounds,
                            progress=(lambda m: print("  " + m, file=sys.stderr)) if not args.quiet else None)
        print(f"sgbench bench env: task {args.task}, camera {args.camera_size}x{args.camera_size}, one process, "
              f"median of {args.rounds} rounds of {args.steps} steps")
        print(f"{'track':6s} {'env steps/s':>12s} {'bare SAPIEN steps/s':>20s} {'ratio':>6s} {'reset ms':>9s}")
        for r in results:
            print(f"{r.track:6s} {r.env_steps_per_s:12.0f} {r.bare_steps_per_s:20.0f} {r.ratio:6.2f} {r.reset_ms:9.1f}")
        if args.json:
            Path(args.json).write_text(json.dumps([r.as_dict() for r in results], indent=2))
        return 0
    raise SystemExit(f"unknown benchmark {args.what!r}")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sgbench", description="Scene-graph navigation benchmark (SAPIEN / ManiSkill3).")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tasks", help="list the registered tasks")
    p.set_defaults(func=_cmd_tasks)

    p = sub.add_parser("render", help="picture of a task: top-down map beside the robot camera")
    p.add_argument("--task", default="pole")
    p.add_argument("--out", default="scene.png")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=30, help="greedy-agent steps before the picture (0: the start pose)")
    p.add_argument("--camera-size", type=int, default=256)
    p.add_argument("--target", type=int, default=None, help="target index (default: random)")
    p.add_argument("--chair-config", type=int, default=None)
    p.add_argument("--distance", type=float, default=None, help="start distance R in metres")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("demo", help="render each task and run one episode of a scripted agent")
    p.add_argument("--out", default="out/demo")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--camera-size", type=int, default=256)
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("bench", help="benchmarks of the hot paths")
    p.add_argument("what", choices=["env"])
    p.add_argument("--task", default="pole")
    p.add_argument("--camera-size", type=int, default=64)
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--json", default=None, help="also write the results as JSON")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from sgbench.registry import RegistryError
    from sgbench.sim.episode import StartPoseError
    from sgbench.sim.spec import TaskSpecError

    try:
        return args.func(args)
    except (RegistryError, TaskSpecError, StartPoseError, ValueError) as exc:
        print(f"sgbench {args.command}: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
