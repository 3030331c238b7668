"""The ``sgbench`` command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from sgbench.text import DEFAULT_TEXT_ENCODER


def _cmd_tasks(args) -> int:
    from sgbench.sim.registration import gymnasium_id, maniskill_id
    from sgbench.sim.tasks import TASKS, get_task_spec

    rows = []
    for entry in TASKS.entries():
        spec = get_task_spec(entry.name)
        configs = len(spec.chair_configs) or 1
        rows.append((entry.name, gymnasium_id(entry.name), maniskill_id(entry.name), str(len(spec.targets)), str(configs),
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


def _render(task: str, out: Path, seed: int, steps: int | None, camera_size: int, options: dict,
            protocol: int = 1, split: str = "train") -> dict:
    """Reset, drive the greedy agent for ``steps`` (None: to the end), save the figure."""
    import matplotlib.pyplot as plt

    from sgbench.agents.greedy import GreedyAgent
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.viz.topdown import scene_figure

    env = NavigationGymEnv(task=task, track="rgb", camera_size=camera_size, protocol=protocol, split=split)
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
        fig = scene_figure(env.scene_spec, obs["rgb"], target_index=info["target_index"],
                           chair_config=info["chair_config"], pose=obs["pose"], start=(start.x, start.y, start.yaw),
                           path=path, command=info["command"] + ("" if info.get("layout") is None else
                                                                 f" (layout {info['layout']}, {split})"),
                           outcome=f"greedy agent: {_outcome_text(info)}")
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
    from sgbench.sim.layouts import LAYOUT_SPLITS, check_split

    options = _episode_options(args)
    protocol = 2 if (args.split is not None or args.layout is not None) else args.protocol
    split = check_split(args.split or ("test" if args.layout is not None else "train"))
    if args.layout is not None:
        first, stop = LAYOUT_SPLITS[split]
        if not 0 <= args.layout < stop - first:
            raise ValueError(f"--layout {args.layout}: the {split} split has layouts 0..{stop - first - 1}")
        options["layout"] = first + args.layout
    info = _render(args.task, Path(args.out), args.seed, args.steps, args.camera_size, options, protocol, split)
    print(f"{args.task}: {_outcome_text(info)}")
    print(f"wrote {args.out}")
    return 0


def _cmd_demo(args) -> int:
    """The main job: the standard protocol on one task for the reference agents, then the leaderboard."""
    from dataclasses import replace

    from sgbench.evaluate import EvalConfig, evaluate
    from sgbench.leaderboard import leaderboard_tables, load_records, markdown_table, write_leaderboard

    out = Path(args.out)
    print(f"sgbench demo: the standard protocol on task {args.task!r} for agents {', '.join(args.agents)} "
          f"({args.workers} workers); records in {out}/, leaderboard in {out / 'leaderboard'}/")
    from sgbench.training.config import TRAINED_AGENTS

    for agent in args.agents:
        config = EvalConfig(task=args.task, agent=agent, workers=args.workers, out=str(out / agent),
                            episodes=args.episodes)
        if agent in TRAINED_AGENTS:  # the shipped checkpoints only: the demo never trains
            from sgbench.training.checkpoints import shipped_seeds

            seeds = shipped_seeds(args.task, builder="ground-truth", encoder="scene", agent=agent)
            if not seeds:
                print(f"{agent}: no checkpoint shipped for {args.task!r} in baselines/checkpoints/{agent}/; skipped "
                      f"(train one with `sgbench train --agent {agent} --task {args.task}`)")
                continue
            config = replace(config, encoder="scene", seeds=tuple(seeds))
        evaluate(config, progress=not args.quiet)
    frame = load_records([out])
    write_leaderboard(frame, out / "leaderboard")
    for (version, track, task), table in sorted(leaderboard_tables(frame).items()):
        print(f"\n{task} ({track} track, protocol v{version}): success rates in %\n")
        print(markdown_table(table))
    if args.picture:
        info = _render(args.task, out / f"{args.task}.png", 0, None, 256, {})
        print(f"\nscene picture (greedy agent, {_outcome_text(info)}): {out / f'{args.task}.png'}")
    return 0


def _report_shares(result: dict, json_path: str | None) -> int:
    """Print a benchmark's time shares (``result["share"]``) and write the result as JSON if asked."""
    for part, share in result["share"].items():
        print(f"  {part:13s} {100 * share:5.1f}%")
    if json_path:
        Path(json_path).write_text(json.dumps(result, indent=2))
    return 0


def _cmd_bench(args) -> int:
    if args.what == "env":
        from sgbench.bench.env import bench_env

        results = bench_env(task=args.task, camera_size=args.camera_size, steps=args.steps, rounds=args.rounds,
                            progress=(lambda m: print("  " + m, file=sys.stderr)) if not args.quiet else None,
                            protocol=args.protocol)
        print(f"sgbench bench env: task {args.task} (protocol v{args.protocol}), camera {args.camera_size}x"
              f"{args.camera_size}, one process, median of {args.rounds} rounds of {args.steps} steps")
        print(f"{'track':6s} {'env steps/s':>12s} {'bare SAPIEN steps/s':>20s} {'ratio':>6s} {'reset ms':>9s}"
              + (f" {'cached-layout reset ms':>23s}" if args.protocol == 2 else ""))
        for r in results:
            print(f"{r.track:6s} {r.env_steps_per_s:12.0f} {r.bare_steps_per_s:20.0f} {r.ratio:6.2f} {r.reset_ms:9.1f}"
                  + (f" {r.reset_cached_ms:23.1f}" if args.protocol == 2 else ""))
        if args.json:
            Path(args.json).write_text(json.dumps([r.as_dict() for r in results], indent=2))
        return 0
    if args.what == "graph":
        from sgbench.bench.graph import bench_builders, bench_encoders
        from sgbench.builders import BUILDERS
        from sgbench.encoders import ENCODERS
        from sgbench.text import make_text_encoder

        text_encoder = make_text_encoder(args.text_encoder)
        builders = [b for b in ("ground-truth", "noisy", "perception") if b in BUILDERS]
        say = (lambda m: print("  " + m, file=sys.stderr)) if not args.quiet else None
        rows = bench_builders(args.task, builders, text_encoder, progress=say)
        rows += bench_encoders(args.task, ENCODERS.names(), text_encoder)
        print(f"sgbench bench graph: task {args.task}, text encoder {args.text_encoder} (dim {text_encoder.dim})")
        print(f"{'kind':8s} {'name':14s} {'setting':24s} {'time':>11s} {'bare':>11s} {'ratio':>8s}")
        for r in rows:
            print(f"{r.kind:8s} {r.name:14s} {r.detail:24s} {r.seconds * 1e3:9.3f}ms {r.bare_seconds * 1e3:9.3f}ms "
                  f"{r.ratio:8.1f}")
        if args.json:
            Path(args.json).write_text(json.dumps([dict(vars(r), ratio=r.ratio) for r in rows], indent=2))
        return 0
    if args.what == "eval":
        from sgbench.bench.eval import bench_eval
        from sgbench.evaluate import EvalConfig

        config = EvalConfig(task=args.task, agent=args.agent or "oracle", builder=args.builder,
                            encoder=args.encoder or "none",
                            text_encoder=args.text_encoder, track=args.track, checkpoint=args.checkpoint,
                            protocol=args.protocol, split="test" if args.protocol == 2 else None)
        r = bench_eval(config, episodes=args.episodes)
        print(f"sgbench bench eval: {r['task']} / {r['agent']} ({r['track']} track, protocol v{r['protocol']}"
              f"{', ' + r['split'] + ' set' if r['split'] else ''}), {r['episodes']} episodes, "
              f"{r['steps']} steps in {r['wall_s']:.1f} s: {r['episodes_per_s']:.2f} episodes/s, "
              f"{r['steps_per_s']:.0f} steps/s")
        return _report_shares(r, args.json)
    if args.what == "train":
        from sgbench.bench.train import bench_train
        from sgbench.registry import parse_options

        say = (lambda m: print("  " + m, file=sys.stderr)) if not args.quiet else (lambda m: None)
        agent = args.agent or "dagger"
        r = bench_train(task=args.task, encoder=args.encoder or "scene", steps=args.steps,
                        text_encoder=args.text_encoder, hyper=parse_options(args.hyper), progress=say, agent=agent,
                        protocol=args.protocol)
        print(f"sgbench bench train: {agent} on {r['task']} (protocol v{args.protocol}, {r['encoder']} encoder, "
              f"{r['features']} features), {r['steps']} steps, one process")
        print(f"  {agent} {r['steps_per_s']:6.1f} steps/s   bare SB3 SAC {r['bare_steps_per_s']:6.1f} steps/s   "
              f"ratio {r['ratio']:.2f}")
        if r["distill"]:
            d = r["distill"]
            print(f"  distillation {d['steps']} steps in {d['seconds']:.0f} s: {d['steps_per_s']:6.1f} steps/s   "
                  f"bare MLP fit {d['bare_steps_per_s']:6.1f} steps/s   ratio {d['ratio']:.2f}")
        return _report_shares(r, args.json)
    raise SystemExit(f"unknown benchmark {args.what!r}")


REGISTRIES = {
    "tasks": ("sgbench.sim.tasks", "TASKS"),
    "builders": ("sgbench.builders", "BUILDERS"),
    "text-encoders": ("sgbench.text", "TEXT_ENCODERS"),
    "encoders": ("sgbench.encoders", "ENCODERS"),
    "agents": ("sgbench.agents", "AGENTS"),
}


def _registry(kind: str):
    import importlib

    module, attr = REGISTRIES[kind]
    return getattr(importlib.import_module(module), attr)


def _cmd_list(args) -> int:
    registry = _registry(args.kind)
    entries = registry.entries()
    broken = registry.broken()
    width = max([len(e.name) for e in entries] + [len(n) for n in broken] + [4])
    for e in entries:
        source = "" if e.source == "builtin" else f"  [{e.source}]"
        print(f"{e.name.ljust(width)}  {e.description}{source}")
    for name, error in sorted(broken.items()):
        print(f"{name.ljust(width)}  BROKEN: {error}")
    return 0


def _build_view_graph(args, builder_name: str, options: dict):
    from sgbench.builders import SceneView, build_graph, make_builder
    from sgbench.sim.tasks import get_task_spec
    from sgbench.text import make_text_encoder

    spec = get_task_spec(args.task)
    if args.chair_config is not None and not 0 <= args.chair_config < len(spec.chair_configs):
        raise ValueError(f"--chair-config {args.chair_config}: task {spec.name!r} has "
                         f"{len(spec.chair_configs)} chair configurations")
    if not 0 <= args.target < len(spec.targets):
        raise ValueError(f"--target {args.target}: task {spec.name!r} has {len(spec.targets)} targets")
    chair_config = args.chair_config if args.chair_config is not None else (0 if spec.chair_configs else None)
    view = SceneView(spec, args.target, chair_config)
    text_encoder = make_text_encoder(args.text_encoder)
    builder = make_builder(builder_name, **options)
    return view, build_graph(view, builder, text_encoder, args.text_encoder, seed=args.seed), text_encoder


def _cmd_graph(args) -> int:
    import matplotlib.pyplot as plt

    from sgbench.registry import parse_options
    from sgbench.viz.graph_plot import graph_figure

    options = parse_options(args.builder_opt)
    view, graph, _ = _build_view_graph(args, args.builder, options)
    graphs = {f"builder '{args.builder}'": graph}
    if args.builder != "ground-truth":
        _, truth, _ = _build_view_graph(args, "ground-truth", {})
        graphs = {"ground truth": truth, **graphs}
    fig = graph_figure(view.spec, view.target_index, view.chair_config, graphs)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(args.out, dpi=110, bbox_inches="tight")
    plt.close(fig)
    print(f"{args.task} / {args.builder}: {len(graph)} nodes, {len(graph.edges)} edges")
    for src, rel, dst in graph.relations("on"):
        print(f"  {src} on {dst}")
    print(f"wrote {args.out}")
    if args.ply:
        if "points" not in graph.extras:
            raise ValueError(f"--ply: builder {args.builder!r} makes no point cloud (the perception builder does)")
        from sgbench.builders.perception import write_ply

        write_ply(graph, args.ply)
        print(f"wrote {args.ply} ({len(graph.extras['points'])} points)")
    return 0


def _cmd_graph_quality(args) -> int:
    from sgbench.registry import parse_options
    from sgbench.quality import evaluate_builders, write_quality_table
    from sgbench.sim.tasks import TASKS
    from sgbench.text import make_text_encoder

    tasks = TASKS.names() if args.task == "all" else [args.task]
    if args.builder == "all":
        builders = [("ground-truth", {}), ("noisy", {}), ("perception", {})]
    else:
        builders = [(args.builder, parse_options(args.builder_opt))]
    seeds = [int(s) for s in args.seeds.split(",")]
    df = evaluate_builders(tasks, builders, make_text_encoder(args.text_encoder), seeds,
                           progress=lambda m: print("  " + m, file=sys.stderr))
    print(df.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    if args.out:
        for path in write_quality_table(df, Path(args.out)):
            print(f"wrote {path}")
    return 0


def _cmd_episodes(args) -> int:
    from sgbench.protocol import episode_set_path, generate_episode_set, load_episode_set, write_episode_set
    from sgbench.sim.tasks import TASKS, check_protocol

    tasks = TASKS.names() if args.task == "all" else [args.task]
    protocol = str(check_protocol(args.protocol))
    splits = [None] if protocol == "1" else (["val", "test"] if args.split is None else [args.split])
    for task, split in ((t, sp) for t in tasks for sp in splits):
        fresh = generate_episode_set(task, seed=args.seed, protocol=protocol, split=split)
        name = episode_set_path(task, protocol, split).name
        path = Path(args.out) / name if args.out else episode_set_path(task, protocol, split)
        if split:
            task = f"{task} ({split})"
        if args.check:
            committed = load_episode_set(task.split(" ")[0], path, protocol=protocol, split=split)
            same = committed.content_hash == fresh.content_hash
            print(f"{task}: {len(committed)} episodes in {path}: "
                  f"{'identical to' if same else 'DIFFERENT from'} a fresh generation from seed {fresh.generator_seed}")
            if not same:
                return 1
            continue
        write_episode_set(fresh, path)
        levels = ", ".join(f"{lv:g}" for lv in fresh.distance_levels)
        print(f"{task}: wrote {len(fresh)} episodes (R levels {levels} m; seed {fresh.generator_seed}) to {path}")
    return 0


def _cmd_validity(args) -> int:
    from sgbench.sim.tasks import TASKS
    from sgbench.validity import measure_validity, write_validity

    tasks = TASKS.names() if args.task == "all" else [args.task]
    rows = []
    for task in tasks:
        row = measure_validity(task, split=args.split, records=args.records, workers=args.workers,
                               progress=not args.quiet)
        rows.append(row)
        blocked = "" if row["blocked"] != row["blocked"] else f", blocked by chairs {100 * row['blocked']:.1f}%"
        print(f"{row['task']} ({row['split']}, {row['episodes']} episodes on {row['layouts']} layouts): ambiguous "
              f"{100 * row['ambiguous']:.1f}%{blocked}; oracle SR {100 * row['oracle_SR']:.1f}%, graph-free floor "
              f"(prior-goal) {100 * row['floor_SR']:.1f}% [{100 * row['floor_lo']:.1f}, {100 * row['floor_hi']:.1f}]"
              f": {'valid' if row['valid'] else 'NOT VALID'}")
    if args.out:
        for path in write_validity(rows, args.out):
            print(f"wrote {path}")
    return 0


def _parse_seeds(text: str) -> tuple[int, ...]:
    try:
        seeds = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise ValueError(f"--seeds must be comma-separated integers, got {text!r}") from None
    if not seeds:
        raise ValueError("--seeds is empty")
    return seeds


def _eval_config(args):
    from sgbench.registry import parse_options
    from sgbench.evaluate import EvalConfig

    return EvalConfig(
        task=args.task, agent=args.agent, builder=args.builder, builder_options=parse_options(args.builder_opt),
        encoder=args.encoder, encoder_options=parse_options(args.encoder_opt), text_encoder=args.text_encoder,
        agent_options=parse_options(args.agent_opt), track=args.track, seeds=_parse_seeds(args.seeds),
        budget=args.budget, checkpoint=args.checkpoint, workers=args.workers, episodes=args.episodes, out=args.out,
        backend=args.backend, video=args.video, retrain=args.retrain, hyper=parse_options(args.hyper),
        protocol=args.protocol, split=args.split, train_builder=args.train_builder,
        train_builder_options=parse_options(args.train_builder_opt))


def _cmd_evaluate(args) -> int:
    from sgbench.evaluate import evaluate, summarize

    config = _eval_config(args)
    frame = evaluate(config, progress=not args.quiet)
    table = summarize(frame)
    first = frame.iloc[0]
    print(f"\n{config.task} / agent {config.agent} / builder {first['builder']} / encoder {first['encoder']} "
          f"({config.track} track): {len(frame)} episode records in {Path(config.out) / 'records.sqlite'}")
    shown = table.copy()
    for col in shown.columns:
        if col.startswith("SR") or col in ("collision", "time_out"):
            shown[col] = shown[col].map(lambda v: f"{100 * v:.1f}" if v == v else "")
    shown["SPL"] = shown["SPL"].map(lambda v: f"{v:.3f}" if v == v else "")
    shown["steps"] = shown["steps"].map(lambda v: f"{v:.0f}" if v == v else "")
    shown["n"] = shown["n"].map(lambda v: f"{v:.0f}" if v == v else "")
    print(shown.to_string(index=False))
    print("(percentages; SR_lo/SR_hi: 95% Wilson interval; mean/std: over seeds)")
    return 0


def _cmd_leaderboard(args) -> int:
    from sgbench.evaluate import check_out_folder
    from sgbench.leaderboard import COMMITTED_RECORDS, leaderboard_tables, load_records, markdown_table, write_leaderboard

    check_out_folder(args.out)  # before minutes of bootstraps, not after
    paths = list(args.records) or ([Path("runs")] if Path("runs").exists() else [])
    if not args.no_committed:  # the board's own rows, so a new run sits beside them without retraining
        paths += [p for p in COMMITTED_RECORDS if p.exists()]
    if not paths:
        raise ValueError("no records: give record databases or folders (e.g. runs/eval), or leave out --no-committed")
    frame = load_records(paths)
    for (version, track, task), table in sorted(leaderboard_tables(frame).items()):
        print(f"\n{task} ({track} track, protocol v{version})\n{markdown_table(table)}")
    for path in write_leaderboard(frame, args.out):
        print(f"wrote {path}")
    return 0


def _cmd_robustness(args) -> int:
    from sgbench.robustness import parse_levels, robustness, sweep_base

    levels = parse_levels(args.levels)
    base = sweep_base(_eval_config(args))
    table = robustness(base, levels, noise=args.noise, progress=not args.quiet)
    print(f"\n{base.task} (protocol v2, test) / agent {base.agent} / encoder {base.encoder} / builder {base.builder} "
          f"(noise {args.noise}), trained on {base.train_builder or '-'}: records in "
          f"{Path(base.out) / 'records.sqlite'}")
    shown = table.assign(SR=table["SR"].map(lambda v: f"{100 * v:.1f}"))
    print(shown.to_string(index=False, float_format=lambda v: f"{v:.3f}"))
    print("(SR in % over every seed's episodes; graph_*: mean quality of the episodes' graphs; "
          "`sgbench leaderboard` draws the curves with seed-aware bands)")
    return 0


def _cmd_train(args) -> int:
    from sgbench.registry import parse_options
    from sgbench.training.config import TrainSettings
    from sgbench.training.run import run_training

    settings = TrainSettings(
        task=args.task, builder=args.builder, builder_options=parse_options(args.builder_opt),
        encoder=args.encoder, encoder_options=parse_options(args.encoder_opt), text_encoder=args.text_encoder,
        track=args.track, seed=args.seed, budget=args.budget, out=args.out, curriculum=args.curriculum,
        imitation=args.imitation, imitation_share=args.imitation_share, shaping=args.shaping,
        hyper=parse_options(args.hyper), protocol=args.protocol, agent=args.agent)
    path = run_training(settings, progress=not args.quiet)
    print(f"checkpoint: {path}")
    return 0


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="sgbench", description="Scene-graph navigation benchmark (SAPIEN / ManiSkill3).")
    sub = parser.add_subparsers(dest="command", required=True)

    p = sub.add_parser("tasks", help="list the registered tasks")
    p.set_defaults(func=_cmd_tasks)

    p = sub.add_parser("list", help="list registered plugins with their one-line descriptions")
    p.add_argument("kind", choices=sorted(REGISTRIES))
    p.set_defaults(func=_cmd_list)

    def scene_args(p):
        p.add_argument("--task", default="two-wall")
        p.add_argument("--target", type=int, default=0, help="target index")
        p.add_argument("--chair-config", type=int, default=None)
        p.add_argument("--seed", type=int, default=0, help="episode seed (noise of stochastic builders)")
        p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER)

    p = sub.add_parser("graph", help="draw a builder's scene graph over the map, next to the ground truth")
    scene_args(p)
    p.add_argument("--builder", default="ground-truth")
    p.add_argument("--builder-opt", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--out", default="graph.png")
    p.add_argument("--ply", default=None, help="also export the fused point cloud (perception builder)")
    p.set_defaults(func=_cmd_graph)

    p = sub.add_parser("graph-quality", help="score builders against ground truth (the paper's Table I)")
    p.add_argument("--task", default="pole", help="a task or 'all'")
    p.add_argument("--builder", default="perception", help="a builder or 'all'")
    p.add_argument("--builder-opt", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--seeds", default="0,1,2", help="episode seeds for stochastic builders")
    p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER)
    p.add_argument("--out", default="out/graph-quality",
                   help="folder for graph-quality.csv/.md ('' to skip; the committed table: --out leaderboard)")
    p.set_defaults(func=_cmd_graph_quality)

    p = sub.add_parser("episodes", help="(re)generate a task's frozen episode set from its recorded seed")
    p.add_argument("--task", default="all", help="a task or 'all'")
    p.add_argument("--seed", type=int, default=None, help="generator seed (default: the recorded one)")
    p.add_argument("--out", default=None, help="folder (default: beside the task spec)")
    p.add_argument("--check", action="store_true", help="only check that the committed set regenerates identically")
    p.add_argument("--protocol", type=int, default=1, help="1: the paper's scenes; 2: layouts with val/test splits")
    p.add_argument("--split", default=None, choices=["val", "test"], help="(protocol 2) one split (default: both)")
    p.set_defaults(func=_cmd_episodes)

    p = sub.add_parser("validity", help="(protocol 2) measure whether a task's test set needs the graph")
    p.add_argument("--task", default="all", help="a task or 'all'")
    p.add_argument("--split", default="test", choices=["val", "test"])
    p.add_argument("--records", default="runs/validity", help="where the oracle's and prior-goal's records go")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--out", default="out/validity",
                   help="folder for validity.csv/.md ('' to skip; the committed table: --out leaderboard)")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_validity)

    def agent_run_args(p, out: str, checkpoint_help: str, train_builder_default: str):
        """What ``evaluate`` and ``robustness`` share: the agent, its graph encoder's and its training's
        options, the seeds and the checkpoint, the workers and the folder."""
        p.add_argument("--train-builder", default=None,
                       help=f"(trainable agents) the graphs it is trained on, where they differ from those it is "
                            f"tested on (default: {train_builder_default}); records name it in the agent's options")
        p.add_argument("--train-builder-opt", action="append", default=[], metavar="KEY=VALUE")
        p.add_argument("--encoder-opt", action="append", default=[], metavar="KEY=VALUE")
        p.add_argument("--agent-opt", action="append", default=[], metavar="KEY=VALUE")
        p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER)
        p.add_argument("--track", default="state", choices=["state", "rgb"])
        p.add_argument("--seeds", default="0", help="training seeds, e.g. 0,1,2")
        p.add_argument("--budget", type=int, default=None, help="training steps (default: the task's standard budget)")
        p.add_argument("--checkpoint", default=None, help=checkpoint_help)
        p.add_argument("--hyper", action="append", default=[], metavar="KEY=VALUE",
                       help="(trainable agents) override a training hyper-parameter, e.g. distill_steps=500")
        p.add_argument("--retrain", action="store_true",
                       help="train even where baselines/checkpoints/ ships a checkpoint for this configuration")
        p.add_argument("--workers", type=int, default=1)
        p.add_argument("--episodes", type=int, default=None, metavar="K",
                       help="a representative subset of K episodes (stratified over distances and layouts; the same K "
                            "always the same episodes)")
        p.add_argument("--out", default=out)
        p.add_argument("--quiet", action="store_true")

    p = sub.add_parser("evaluate", help="run the standard protocol and record every episode")
    p.add_argument("--task", required=True)
    p.add_argument("--agent", required=True, help="sgbench list agents")
    p.add_argument("--builder", default="ground-truth")
    p.add_argument("--builder-opt", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--encoder", default="none")
    agent_run_args(p, "runs/eval", "test this trained agent instead of training one", "the --builder's")
    p.add_argument("--protocol", type=int, default=1,
                   help="1: the paper's fixed scenes; 2: layouts that vary, trained on train layouts (tasks/v2/)")
    p.add_argument("--split", default=None,
                   help="(protocol 2) val: for choosing settings; test (default): for reporting, never for choosing")
    p.add_argument("--backend", default="local", choices=["local", "ray"])
    p.add_argument("--video", type=int, default=0, metavar="K", help="save GIFs of the first K episodes")
    p.set_defaults(func=_cmd_evaluate)

    p = sub.add_parser("train", help="train sac-cirl (the paper's method) or dagger; rerun the same command to resume")
    p.add_argument("--task", required=True)
    p.add_argument("--agent", default="sac-cirl", choices=["sac-cirl", "dagger"],
                   help="sac-cirl (default): the paper's method, baselines/sac-cirl.toml; dagger: the planner's "
                        "imitation recipe (DAgger labels, cloning, distilled actor), baselines/dagger.toml")
    p.add_argument("--builder", default="ground-truth")
    p.add_argument("--builder-opt", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--encoder", default="scene")
    p.add_argument("--encoder-opt", action="append", default=[], metavar="KEY=VALUE")
    p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER)
    p.add_argument("--track", default="state", choices=["state", "rgb"])
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--budget", type=int, default=None, help="environment steps (default: baselines/<agent>.toml)")
    p.add_argument("--protocol", type=int, default=1,
                   help="1: the paper's fixed scenes; 2: the task's v2 layouts, trained on its train layouts only")
    p.add_argument("--out", default="runs/train")
    cur = p.add_mutually_exclusive_group()
    cur.add_argument("--curriculum", dest="curriculum", action="store_true", default=None,
                     help="the paper's (R, phi) curriculum (default: [train] curriculum of baselines/<agent>.toml: "
                          "on for sac-cirl, off for dagger)")
    cur.add_argument("--no-curriculum", dest="curriculum", action="store_false",
                     help="the task's own start distribution")
    imi = p.add_mutually_exclusive_group()
    imi.add_argument("--imitation", dest="imitation", action="store_true", default=None,
                     help="the control module's demonstration episodes (the standard of both agents)")
    imi.add_argument("--no-imitation", dest="imitation", action="store_false", help="no control-module demonstrations")
    p.add_argument("--imitation-share", type=float, default=None, help="share of demonstration episodes (0.3)")
    sha = p.add_mutually_exclusive_group()
    sha.add_argument("--shaping", dest="shaping", action="store_true", default=None,
                     help="add the training-only progress reward of sgbench/shaping.py (dagger's standard)")
    sha.add_argument("--no-shaping", dest="shaping", action="store_false",
                     help="train on the paper's reward alone (sac-cirl's standard)")
    p.add_argument("--hyper", action="append", default=[], metavar="KEY=VALUE",
                   help="override a [hyper] value of baselines/<agent>.toml, e.g. bc_weight=0")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_train)

    p = sub.add_parser("leaderboard", help="compile records into tables and plots")
    p.add_argument("records", nargs="*", default=[],
                   help="record databases or folders (default: runs/); the committed rows are added unless --no-committed")
    p.add_argument("--no-committed", action="store_true",
                   help="leave out the committed records of the boards' rows (leaderboard/v1/records/, "
                        "leaderboard/v2/records/)")
    p.add_argument("--out", default="out/leaderboard",
                   help="folder for the tables and plots (default: out/leaderboard; the committed boards: scripts/publish.sh)")
    p.set_defaults(func=_cmd_leaderboard)

    p = sub.add_parser("robustness", help="(protocol 2, test) success rate against graph quality: sweep the noisy "
                                          "builder's level, each level an evaluate run")
    p.add_argument("--task", required=True)
    p.add_argument("--agent", required=True, help="a graph agent (sgbench list agents)")
    p.add_argument("--encoder", required=True)
    p.add_argument("--builder", default="noisy", help="a builder with a `level` and a `noise` option (noisy)")
    p.add_argument("--builder-opt", action="append", default=[], metavar="KEY=VALUE",
                   help="the builder's other options, the same at every level")
    p.add_argument("--levels", default="0,0.5,1,1.5,2",
                   help="noise levels (0: ground truth, 1: the noisy builder's defaults, 2: twice the noise)")
    p.add_argument("--noise", default="per-layout", choices=["per-layout", "per-episode"],
                   help="per-layout (default): one detector graph per scene; per-episode: a redraw every episode")
    agent_run_args(p, "runs/robustness", "sweep this trained agent instead of training one",
                   "the checkpoint's, else ground-truth")
    p.set_defaults(func=_cmd_robustness, protocol=2, split="test", backend="local", video=0)

    p = sub.add_parser("render", help="picture of a task: top-down map beside the robot camera")
    p.add_argument("--task", default="pole")
    p.add_argument("--out", default="scene.png")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument("--steps", type=int, default=30, help="greedy-agent steps before the picture (0: the start pose)")
    p.add_argument("--camera-size", type=int, default=256)
    p.add_argument("--target", type=int, default=None, help="target index (default: random)")
    p.add_argument("--chair-config", type=int, default=None)
    p.add_argument("--distance", type=float, default=None, help="start distance R in metres")
    p.add_argument("--protocol", type=int, default=1, help="2: a layout of the task's v2 suite")
    p.add_argument("--split", default=None, choices=["train", "val", "test"], help="(protocol 2) whose layouts")
    p.add_argument("--layout", type=int, default=None, metavar="K",
                   help="(protocol 2) the K-th layout of --split (default test); its id is the split's first + K")
    p.set_defaults(func=_cmd_render)

    p = sub.add_parser("demo", help="the main job: evaluate the reference agents on a task, print the leaderboard")
    p.add_argument("--task", default="pole")
    p.add_argument("--agents", nargs="+", default=["oracle", "random", "dagger"],
                   help="agents to evaluate; dagger and sac-cirl run their shipped scene-encoder checkpoints (all "
                        "seeds; an agent with none shipped is skipped)")
    p.add_argument("--workers", type=int, default=2)
    p.add_argument("--episodes", type=int, default=None, metavar="K",
                   help="a representative subset of K episodes of the set")
    p.add_argument("--out", default="out/demo")
    p.add_argument("--picture", action="store_true", help="also render the task with a scripted episode")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_demo)

    p = sub.add_parser("bench", help="benchmarks of the hot paths")
    p.add_argument("what", choices=["env", "graph", "eval", "train"])
    p.add_argument("--task", default="pole")
    p.add_argument("--camera-size", type=int, default=64)
    p.add_argument("--protocol", type=int, choices=[1, 2], default=1,
                   help="(env, train, eval) protocol: 1, the paper's fixed scenes; 2, layouts that vary (env and "
                        "train: a new train layout every episode; eval: the test set)")
    p.add_argument("--steps", type=int, default=2000)
    p.add_argument("--rounds", type=int, default=3)
    p.add_argument("--json", default=None, help="also write the results as JSON")
    p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER, help="(graph, eval) text encoder")
    p.add_argument("--agent", default=None, help="(eval) agent (default oracle); (train) dagger (default) or sac-cirl")
    p.add_argument("--builder", default="ground-truth", help="(eval) graph builder")
    p.add_argument("--encoder", default=None, help="(eval, train) graph encoder (default: none for eval, scene for train)")
    p.add_argument("--track", default="state", choices=["state", "rgb"], help="(eval) track")
    p.add_argument("--checkpoint", default=None, help="(eval) trained agent")
    p.add_argument("--episodes", type=int, default=20, help="(eval) episodes to play")
    p.add_argument("--hyper", action="append", default=[], metavar="KEY=VALUE",
                   help="(train) override a [hyper] value of baselines/<agent>.toml, e.g. expert_labels=all")
    p.add_argument("--quiet", action="store_true")
    p.set_defaults(func=_cmd_bench)
    return parser


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    from sgbench.registry import PluginError, RegistryError
    from sgbench.sim.episode import StartPoseError
    from sgbench.protocol import ProtocolError
    from sgbench.sim.spec import TaskSpecError

    from sgbench.errors import environment_error_message

    try:
        return args.func(args)
    except (RegistryError, PluginError, TaskSpecError, StartPoseError, ProtocolError, ValueError,
            FileNotFoundError) as exc:
        print(f"sgbench {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except Exception as exc:  # a full disk, a folder it may not write, a broken database: one line, no traceback
        message = environment_error_message(exc)
        if message is None:
            raise
        print(f"sgbench {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
