"""The ``sgbench`` command line."""

from __future__ import annotations

import argparse
import json
import sys
import time
from pathlib import Path

_STARTED = time.perf_counter()
"""When this process started running sgbench (the progress lines' elapsed time counts from here)."""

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
    info = _render(args.task, Path(args.out), args.episode_seed, args.steps, args.camera_size, options, protocol, split)
    print(f"{args.task}: {_outcome_text(info)}")
    print(f"wrote {args.out}")
    return 0


def _demo_seeds(task: str, agent: str, protocol: int) -> list[int]:
    """The seeds of ``agent``'s shipped scene-encoder checkpoints for ``task`` (ground-truth graphs, the
    standard budget) in ``protocol``'s suite."""
    from sgbench.training.checkpoints import shipped_checkpoint
    from sgbench.training.config import TrainSettings, standard_budget

    budget = standard_budget(task, agent)
    return [seed for seed in range(10)
            if shipped_checkpoint(TrainSettings(task=task, builder="ground-truth", encoder="scene", seed=seed,
                                                agent=agent, protocol=protocol), budget) is not None]


def _cmd_demo(args) -> int:
    """The main job: the demo's agents on one task (protocol v2's test split, or v1), from shipped
    checkpoints only, then their board beside the committed rows of that task."""
    from dataclasses import replace

    from sgbench.evaluate import EvalConfig, evaluate
    from sgbench.leaderboard import COMMITTED_RECORDS, leaderboard_tables, load_records, markdown_table
    from sgbench.leaderboard import write_leaderboard
    from sgbench.training.config import TRAINED_AGENTS

    out = Path(args.out)
    agents = [a for value in (args.agents if isinstance(args.agents[0], list) else [args.agents]) for a in value]
    split = "test" if args.protocol == 2 else None
    where = f"protocol v2, {split} split" if split else "protocol v1"
    print(f"sgbench demo: {', '.join(agents)} on {args.task!r} ({where}, {args.workers} workers), from shipped "
          f"checkpoints, no training; records in {out}/, board in {out / 'leaderboard'}/", flush=True)
    from sgbench.validity import REFERENCE_SETTINGS

    for agent in agents:
        options = REFERENCE_SETTINGS.get(args.task, {}).get(agent, {}) if split else {}
        config = EvalConfig(task=args.task, agent=agent, workers=args.workers, out=str(out / agent),
                            episodes=args.episodes, protocol=args.protocol, split=split, agent_options=dict(options))
        if agent in TRAINED_AGENTS:  # the shipped checkpoints only: the demo never trains
            shipped = _demo_seeds(args.task, agent, args.protocol)
            seeds = shipped if args.all_seeds else shipped[:1]  # one shows a shipped checkpoint's row
            if not seeds:
                print(f"{agent}: no checkpoint shipped for {args.task!r} in baselines/checkpoints/{agent}/; skipped "
                      f"(train one with `sgbench train --agent {agent} --task {args.task}`)")
                continue
            config = replace(config, encoder="scene", seeds=tuple(seeds))
        evaluate(config, progress=not args.quiet)
    mine = load_records([out])
    committed_dir = COMMITTED_RECORDS[1 if args.protocol == 2 else 0] / args.task
    committed = load_records([committed_dir]) if committed_dir.exists() else mine.iloc[:0]
    frame = load_records([out] + ([committed_dir] if committed_dir.exists() else []))
    if split:
        frame = frame[frame["split"] == split].reset_index(drop=True)
    tables = leaderboard_tables(frame)
    write_leaderboard(frame, out / "leaderboard", tables=tables)
    for (version, track, task), table in sorted(tables.items()):
        print(f"\n{task} ({track} track, protocol v{version}{', ' + split + ' split' if split else ''}): success "
              f"rates in %; 'run' says which rows this demo played ('yours = committed': a shipped checkpoint, "
              f"the committed row's own agent) and which are the committed board's\n")
        print(markdown_table(table, mine=set(mine["config_hash"]), committed=set(committed["config_hash"])))
    if args.picture:
        info = _render(args.task, out / f"{args.task}.png", 0, None, 256, {})
        print(f"\nscene picture (greedy agent, {_outcome_text(info)}): {out / f'{args.task}.png'}")
    return 0


def _late_ratio_line(r: dict) -> str:
    """``bench train``'s ratio over the second half of the steps; "the later curriculum levels" only for
    a training that has a curriculum (start distances played)."""
    levels = " (the later curriculum levels)" if r["distances"] else ""
    return f"  ratio over the second half of the steps{levels} {r['late_ratio']:.2f}"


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

        from sgbench.agents import AGENTS

        agent = args.agent or "oracle"
        builder, encoder = _graph_settings(AGENTS.get(agent), agent, args.builder, args.encoder)
        config = EvalConfig(task=args.task, agent=agent, builder=builder, encoder=encoder,
                            text_encoder=args.text_encoder, track=args.track, checkpoint=args.checkpoint,
                            protocol=args.protocol, split="test" if args.protocol == 2 else None)
        r = bench_eval(config, episodes=args.episodes or 20)
        print(f"sgbench bench eval: {r['task']} / {r['agent']} ({r['track']} track, protocol v{r['protocol']}"
              f"{', ' + r['split'] + ' set' if r['split'] else ''}), {r['episodes']} episodes, "
              f"{r['steps']} steps in {r['wall_s']:.1f} s: {r['episodes_per_s']:.2f} episodes/s, "
              f"{r['steps_per_s']:.0f} steps/s")
        return _report_shares(r, args.json)
    if args.what == "train":
        from sgbench.bench.train import bench_train
        from sgbench.registry import parse_options

        say = (lambda m: print("  " + m, file=sys.stderr)) if not args.quiet else (lambda m: None)
        agent = args.agent or "sac-cirl"  # as sgbench train
        r = bench_train(task=args.task, encoder=args.encoder or "scene", steps=args.steps,
                        text_encoder=args.text_encoder, hyper=parse_options(args.hyper), progress=say, agent=agent,
                        protocol=args.protocol, device=args.device, cold_store=args.cold_store,
                        start_distance=args.start_distance)
        starts = f", curriculum from {r['start_distance']:g} m" if r["start_distance"] is not None else ""
        print(f"sgbench bench train: {agent} on {r['task']} (protocol v{args.protocol}, {r['encoder']} encoder, "
              f"{r['features']} features, {r['device']}{', cold layout store' if r['cold_store'] else ''}{starts}), "
              f"{r['steps']} steps, one process, a bare SB3 SAC alternating every {r['chunk']} steps; "
              f"load average {r['load'][0]:.1f} -> {r['load'][1]:.1f}")
        print(f"  {agent} {r['steps_per_s']:6.1f} steps/s   bare SB3 SAC {r['bare_steps_per_s']:6.1f} steps/s   "
              f"ratio {r['ratio']:.2f}   ({r['command']})")
        if r["late_ratio"] is not None:
            print(_late_ratio_line(r))
        if r["distances"]:
            print(f"  start distances played (curriculum levels): {', '.join(f'{d:g}' for d in r['distances'])} m")
        if r["distill"]:
            d = r["distill"]
            print(f"  distillation {d['steps']} steps in {d['seconds']:.0f} s: {d['steps_per_s']:6.1f} steps/s   "
                  f"bare MLP fit {d['bare_steps_per_s']:6.1f} steps/s   ratio {d['ratio']:.2f}")
        return _report_shares(r, args.json)
    if args.what == "leaderboard":
        from sgbench.bench.startup import bench_leaderboard

        r = bench_leaderboard(rounds=args.rounds)
        print(f"sgbench bench leaderboard: the committed rows ({r['episodes']:,} episode records of {r['runs']} runs), "
              f"median of {r['rounds']} rounds")
        for part in ("load_s", "tables_s", "write_s", "total_s"):
            print(f"  {part:9s} {r[part]:7.2f} s")
        print(f"  bare read of the same databases (gzip + SQLite + pandas) {r['bare_s']:.2f} s; ratio "
              f"{r['ratio']:.1f}")
        if args.json:
            Path(args.json).write_text(json.dumps(r, indent=2))
        return 0
    if args.what == "startup":
        from sgbench.bench.startup import bench_startup

        rows = bench_startup(rounds=args.rounds)
        print(f"sgbench bench startup: wall time of a fresh process, median of {args.rounds} rounds, against "
              f"`python -c pass`")
        for r in rows:
            print(f"  {r['command']:34s} {r['seconds']:6.2f} s   bare {r['bare_seconds']:5.2f} s   ratio "
                  f"{r['ratio']:5.1f}")
        if args.json:
            Path(args.json).write_text(json.dumps(rows, indent=2))
        return 0
    if args.what == "speeds":
        from sgbench.bench.speeds import SPEEDS_FILE, measure_speeds, write_speeds

        rows = measure_speeds()
        print(f"{'agent':10s} {'task':14s} {'v':2s} {'train steps/s':>13s} {'distill s':>9s} {'s/episode':>9s}  "
              f"measured from")
        for r in rows:
            print(f"{r.agent:10s} {r.task:14s} {r.protocol:2s} {r.train_steps_per_s or '':>13} {r.distill_s or '':>9} "
                  f"{r.episode_s or '':>9}  {r.measured_from}")
        print(f"wrote {write_speeds(rows, Path(args.json) if args.json else SPEEDS_FILE)}")
        return 0
    raise SystemExit(f"unknown benchmark {args.what!r}")


BENCHMARKS = ("env", "graph", "eval", "train", "leaderboard", "startup", "speeds")
"""What ``sgbench bench`` times."""

DEMO_AGENTS = ("oracle", "prior-search", "dagger")
"""The demo's agents, in board order: the privileged planner (the ceiling), the graph-free floor
(``prior-search``, the best reference agent on every v2 val set, with the task's chosen settings,
:data:`sgbench.validity.REFERENCE_SETTINGS`) and a shipped trained agent (its scene-encoder
checkpoints in ``baselines/checkpoints/``)."""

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
    rows = registry.listing()  # sgbench's own without importing them: no torch, no SAPIEN
    broken = registry.broken()
    width = max([len(name) for name, _, _ in rows] + [len(n) for n in broken] + [4])
    for name, description, source in rows:
        source = "" if source == "builtin" else f"  [{source}]"
        print(f"{name.ljust(width)}  {description}{source}")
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
    target = 0 if args.target is None else args.target
    if not 0 <= target < len(spec.targets):
        raise ValueError(f"--target {args.target}: task {spec.name!r} has {len(spec.targets)} targets")
    chair_config = args.chair_config if args.chair_config is not None else (0 if spec.chair_configs else None)
    view = SceneView(spec, target, chair_config)
    text_encoder = make_text_encoder(args.text_encoder)
    builder = make_builder(builder_name, **options)
    return view, build_graph(view, builder, text_encoder, args.text_encoder, seed=args.episode_seed), text_encoder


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
    seeds = list(_parse_seeds(args.episode_seeds, "--episode-seeds"))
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
        fresh = generate_episode_set(task, seed=args.generator_seed, protocol=protocol, split=split)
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
    splits = ["val", "test"] if args.split == "both" else [args.split]
    summaries, family = [], []
    for task in tasks:
        for split in splits:
            summary, agents = measure_validity(task, split=split, records=args.records,
                                               workers=args.workers, progress=not args.quiet)
            summaries.append(summary)
            family += agents
            blocked = "" if summary["blocked"] != summary["blocked"] else f", blocked {100 * summary['blocked']:.1f}%"
            print(f"{summary['task']} ({split}, {summary['scored']} scored of {summary['episodes']} episodes on "
                  f"{summary['layouts']} layouts): ambiguous {100 * summary['ambiguous']:.1f}%{blocked}")
            for a in agents:
                mark = "  <- floor" if a["floor"] else ""
                print(f"  {a['agent']:<16} {a['options'] or '-':<14} SR {100 * a['SR']:5.1f}% "
                      f"[{100 * a['lo']:.1f}, {100 * a['hi']:.1f}]{mark}")
            print(f"  floor {100 * summary['floor_SR']:.1f}% ({summary['floor_agent']}): "
                  f"{'valid' if summary['valid'] else 'NOT VALID'}")
    if args.out:
        for path in write_validity(summaries, family, args.out):
            print(f"wrote {path}")
    return 0


def _parse_seeds(text: str, flag: str = "--seeds") -> tuple[int, ...]:
    try:
        seeds = tuple(int(s) for s in text.split(",") if s.strip())
    except ValueError:
        raise ValueError(f"{flag} must be comma-separated integers, got {text!r}") from None
    if not seeds:
        raise ValueError(f"{flag} is empty")
    return seeds


def _graph_settings(agent_cls, agent: str, builder: str | None, encoder: str | None) -> tuple[str, str]:
    """The builder and encoder of a run: for an agent that reads graphs the given ones (None:
    ``ground-truth`` and ``scene``); for one that does not, ``--builder`` or ``--encoder`` is an error
    (it would be ignored), else ``ground-truth`` and ``none``."""
    if getattr(agent_cls, "uses_graph", False):
        return builder or "ground-truth", encoder or "scene"
    given = [flag for flag, value in (("--builder", builder), ("--encoder", encoder)) if value is not None]
    if given:
        raise ValueError(f"agent {agent!r} reads no scene graph, so {' and '.join(given)} would be ignored: leave "
                         f"{'them' if len(given) > 1 else 'it'} out, or give an agent that reads graphs (dagger, "
                         f"sac-cirl, or your own with uses_graph = True)")
    return "ground-truth", "none"


def _eval_config(args, task: str | None = None, split: str | None = None, agent_cls=None):
    from sgbench.agents import AGENTS
    from sgbench.registry import parse_options
    from sgbench.evaluate import EvalConfig

    agent_cls = agent_cls or AGENTS.get(args.agent)
    builder, encoder = _graph_settings(agent_cls, args.agent, args.builder, args.encoder)
    return EvalConfig(
        task=task or args.task, agent=args.agent, builder=builder, builder_options=parse_options(args.builder_opt),
        encoder=encoder, encoder_options=parse_options(args.encoder_opt), text_encoder=args.text_encoder,
        agent_options=parse_options(args.agent_opt), track=args.track, seeds=_parse_seeds(args.seeds),
        budget=args.budget, checkpoint=args.checkpoint, workers=args.workers, episodes=args.episodes, out=args.out,
        backend=args.backend, video=args.video, retrain=args.retrain, hyper=parse_options(args.hyper),
        protocol=args.protocol, split=split if split is not None else args.split, train_builder=args.train_builder,
        train_builder_options=parse_options(args.train_builder_opt),
        fresh_layouts=getattr(args, "fresh_layouts", 0), fresh_seed=getattr(args, "fresh_seed", 0))


def _eval_splits(args, task: str) -> list[str | None]:
    """The splits a task is played on: protocol 2 without --split (or ``both``): val, then test."""
    from sgbench.sim.tasks import get_task_spec

    if not get_task_spec(task, args.protocol).has_layouts:
        if args.split not in (None, "both"):
            from sgbench.protocol import check_split

            check_split("1", args.split)  # protocol 1 has no splits: its error
        return [None]
    return ["val", "test"] if args.split in (None, "both") else [args.split]


def _cmd_evaluate(args) -> int:
    """Every task (``--task all``) x seed x split, resumably: the plan and its estimate first, then one
    progress line per step with an ETA."""
    from sgbench.plan import Progress, describe_plan, plan_runs, total_seconds
    from sgbench.sim.tasks import TASKS

    tasks = TASKS.names() if args.task == "all" else [args.task]
    seeds = _parse_seeds(args.seeds)
    say = (lambda m: None) if args.quiet else (lambda m: print(m, file=sys.stderr, flush=True))
    say(f"sgbench evaluate: agent {args.agent} on {', '.join(tasks)} (protocol {args.protocol}) x seeds "
        f"{','.join(map(str, seeds))}; records in {Path(args.out) / 'records.sqlite'}")
    from sgbench.agents import AGENTS
    from sgbench.bench.speeds import RUN_SETUP_S
    from sgbench.protocol import load_episode_set

    from dataclasses import replace

    agent_cls = AGENTS.get(args.agent)
    trainable = bool(getattr(agent_cls, "trainable", False))
    jobs = []
    for task in tasks:
        splits = _eval_splits(args, task)
        jobs.append((replace(_eval_config(args, task, None, agent_cls), split=splits[0]), splits))
    budgets = {c.task: (c.budget if c.budget is not None else (int(agent_cls.standard_budget(c.task)) if trainable
                                                                else 0)) for c, _ in jobs}
    from sgbench.evaluate import check_config, evaluate

    try:
        from sgbench.sim.episode import DISTANCE_LEVELS

        # a fresh set holds one episode per distance level on each of its layouts (not generated here)
        sizes = {c.task: (c.fresh_layouts * len(DISTANCE_LEVELS) if c.fresh_layouts else
                          len(load_episode_set(c.task, protocol=str(2 if s[0] else 1), split=s[0]))) for c, s in jobs}
    except Exception:
        for config, _ in jobs:  # the full check says what is wrong, in the protocol's own words
            check_config(config)
        raise
    quick = plan_runs(jobs, trainable, budgets, sizes, full=False)
    steps = sum(len(r.splits) for r in quick)
    progress = Progress(steps, total_seconds(quick, RUN_SETUP_S), enabled=not args.quiet, start=_STARTED)
    progress.say(f"[0/{steps}] planning {len(quick)} runs x their splits (a first estimate)")
    for config, _ in jobs:  # names, plugins, options and --out before anything is trained or written
        check_config(config)
    runs = plan_runs(jobs, trainable, budgets, sizes, full=True)
    say("what will run:")
    for line in describe_plan(runs, RUN_SETUP_S):
        say(line)
    progress.left_s = total_seconds(runs, RUN_SETUP_S)
    by_task = {}
    for r in runs:
        by_task.setdefault(r.task, []).append(r)
    frames = []
    for config, splits in jobs:
        planned = by_task[config.task]
        for i, split in enumerate(splits):
            estimate = sum(r.eval_s / len(r.splits) + RUN_SETUP_S + (r.train_s + RUN_SETUP_S if i == 0 and
                                                                       r.checkpoint == "train" else 0) for r in planned)
            what = f"{config.task} ({split or 'the set'}), seeds {','.join(map(str, config.seeds))}"
            trains = [r.seed for r in planned if r.checkpoint == "train"]
            progress.step(what + (f": training seeds {','.join(map(str, trains))} first" if i == 0 and trains
                                  else ""), estimate)
            frames.append(evaluate(replace(config, split=split), progress=not args.quiet,
                                   log=(lambda m: None) if args.quiet else print))
    progress.close()
    for frame in frames:
        _print_summary(frame, Path(args.out))
    return 0


def _print_summary(frame, out: Path) -> None:
    """One run's summary per seed, of the episodes its board counts (protocol v2: the scored ones)."""
    from sgbench.evaluate import summarize
    from sgbench.protocol import SCORING_MARGIN, scored_episodes

    first = frame.iloc[0]
    split = first.get("split")
    counted, what = scored_episodes(frame), ""
    if str(first.get("protocol_version")) == "2":
        what = f"; SR of the {len(counted)} scored episodes (starts beyond the success distance + {SCORING_MARGIN:g} m), as the board"
        if counted.empty:
            print(f"\n{first['task']}: none of the {len(frame)} episodes recorded in {out / 'records.sqlite'} is scored "
                  f"(every start lies within the success distance + {SCORING_MARGIN:g} m)")
            return
    print(f"\n{first['task']}{f' ({split})' if isinstance(split, str) else ''} / agent {first['agent']} / builder "
          f"{first['builder']} / encoder {first['encoder']} ({first['track']} track): {len(frame)} episode records in "
          f"{out / 'records.sqlite'}{what}")
    shown = summarize(counted).copy()
    for col in shown.columns:
        if col.startswith("SR") or col in ("collision", "time_out"):
            shown[col] = shown[col].map(lambda v: f"{100 * v:.1f}" if v == v else "")
    shown["SPL"] = shown["SPL"].map(lambda v: f"{v:.3f}" if v == v else "")
    shown["steps"] = shown["steps"].map(lambda v: f"{v:.0f}" if v == v else "")
    shown["n"] = shown["n"].map(lambda v: f"{v:.0f}" if v == v else "")
    print(shown.to_string(index=False))
    print("(percentages; SR_lo/SR_hi: 95% Wilson interval; mean/std: over seeds)")


def _cmd_leaderboard(args) -> int:
    from sgbench.evaluate import check_out_folder
    from sgbench.leaderboard import COMMITTED_RECORDS, leaderboard_tables, load_records, markdown_table, write_leaderboard

    check_out_folder(args.out)  # before minutes of bootstraps, not after
    paths = list(args.records) or ([Path("runs")] if Path("runs").exists() else [])
    wanted = None
    if not args.no_committed:  # the board's own rows, so a new run sits beside them without retraining
        mine_only = load_records(paths) if paths else None
        paths += _committed_paths(mine_only)
        if mine_only is not None and not mine_only.empty:
            wanted = set(zip(mine_only["protocol_version"].astype(str), mine_only["task"]))
    if not paths:
        raise ValueError("no records: give record databases or folders (e.g. runs/eval), or leave out --no-committed")
    frame = load_records(paths)
    if wanted is not None:  # the tasks of the user's records only (the reference records hold every task)
        keep = [(str(v), t) in wanted for v, t in zip(frame["protocol_version"], frame["task"])]
        frame = frame[keep].reset_index(drop=True)
    tables = leaderboard_tables(frame)
    committed = set(frame.loc[frame["source"].map(_is_committed), "config_hash"]) if len(frame) else set()
    mine = set(frame.loc[~frame["source"].map(_is_committed), "config_hash"]) if len(frame) else set()
    from sgbench.leaderboard import scored_records
    from sgbench.stats import improvement_over

    for (version, track, task), table in sorted(tables.items()):  # the user's rows beside the committed ones
        if committed and mine:
            g = scored_records(frame[(frame["protocol_version"].astype(str) == version) & (frame["track"] == track)
                                     & (frame["task"] == task)], version, task)  # what the board's numbers count
            table = table.assign(P_vs_committed=improvement_over(g, table, mine - committed, committed - mine))
        print(f"\n{task} ({track} track, protocol v{version})\n"
              f"{markdown_table(table, mine=mine if committed and mine else None, committed=committed)}")
    for path in write_leaderboard(frame, args.out, tables=tables, html=args.html):
        print(f"wrote {path}")
    return 0


def _committed_paths(mine) -> list[Path]:
    """The committed records to compile beside the user's ``mine``: those of the protocol versions and
    tasks that ``mine`` has (their tables are the ones the user's rows are in); all of them without."""
    from sgbench.leaderboard import COMMITTED_RECORDS

    roots = {"1": COMMITTED_RECORDS[0], "2": COMMITTED_RECORDS[1]}
    if mine is None or mine.empty:
        return [p for p in COMMITTED_RECORDS if p.exists()]
    wanted = {(str(v), str(t)) for v, t in zip(mine["protocol_version"], mine["task"])}
    tasks = [roots[v] / t for v, t in sorted(wanted) if v in roots and (roots[v] / t).is_dir()]
    # the reference agents' records hold every task of their board: the caller keeps the wanted tasks
    references = sorted({roots[v] / "reference" for v, _ in wanted if v in roots and (roots[v] / "reference").is_dir()})
    return tasks + references


def _is_committed(source: str) -> bool:
    """Whether a records file is one of the committed boards' (``leaderboard/v*/records/``)."""
    from sgbench.leaderboard import COMMITTED_RECORDS

    path = Path(source).resolve()
    return any(path.is_relative_to(root) for root in COMMITTED_RECORDS)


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
    print("(SR in % over every seed's scored episodes; graph_*: mean quality of those episodes' graphs; "
          "`sgbench leaderboard` draws the curves with seed-aware bands)")
    return 0


def _cmd_train(args) -> int:
    from sgbench.registry import parse_options
    from sgbench.training.config import TrainSettings
    from sgbench.training.run import run_training
    from sgbench.training.snapshots import parse_snapshots

    settings = TrainSettings(
        task=args.task, builder=args.builder or "ground-truth", builder_options=parse_options(args.builder_opt),
        encoder=args.encoder or "scene", encoder_options=parse_options(args.encoder_opt),
        text_encoder=args.text_encoder, track=args.track, seed=args.seed, budget=args.budget, out=args.out, curriculum=args.curriculum,
        imitation=args.imitation, imitation_share=args.imitation_share, shaping=args.shaping,
        hyper=parse_options(args.hyper), protocol=args.protocol, agent=args.agent, device=args.device,
        snapshots=parse_snapshots(args.snapshots))
    path = run_training(settings, progress=not args.quiet)
    print(f"checkpoint: {path}")
    return 0


class Parser(argparse.ArgumentParser):
    """sgbench's argument parser: defaults in every help line, close-match suggestions for a
    mistyped subcommand, choice or flag (exit code 2, as argparse's own errors)."""

    def __init__(self, *args, **kwargs):
        kwargs.setdefault("formatter_class", argparse.ArgumentDefaultsHelpFormatter)
        super().__init__(*args, **kwargs)

    def error(self, message: str):
        import difflib
        import re

        match = re.search(r"invalid choice: '([^']*)' \(choose from (.*)\)", message)
        if match:
            choices = re.findall(r"'([^']*)'", match.group(2)) or [c.strip() for c in match.group(2).split(",")]
            close = difflib.get_close_matches(match.group(1), choices, n=3, cutoff=0.5)
            if close:
                message += f"; did you mean {' or '.join(repr(c) for c in close)}?"
        super().error(message)


class DeprecatedFlag(argparse.Action):
    """An old flag name, kept working: it stores into the new flag's ``dest`` and says, once on
    stderr, what the flag is called now."""

    def __init__(self, option_strings, dest, new: str, why: str = "", **kwargs):
        self.new, self.why = new, why
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)

    def __call__(self, parser, namespace, values, option_string=None):
        print(f"{parser.prog}: warning: {option_string} is deprecated, use {self.new}{self.why}", file=sys.stderr)
        setattr(namespace, self.dest, values)


def _comma_list(text: str) -> list[str]:
    return [part.strip() for part in str(text).split(",") if part.strip()]


PROTOCOL_HELP = "1: the paper's fixed scenes; 2: layouts that vary, trained on train layouts (tasks/v2/)"
SEEDS_HELP = "training seeds, comma-separated, e.g. 0,1,2"
WORKERS_HELP = "processes that play episodes side by side (2 on a 2-core machine)"


def build_parser() -> argparse.ArgumentParser:
    import sgbench

    parser = Parser(prog="sgbench", description="Scene-graph navigation benchmark (SAPIEN / ManiSkill3).",
                    epilog="Plugins: a name registered by a decorator in your own file reaches every command "
                           "with --plugin my_enc.py (or SGBENCH_PLUGINS); wherever a name is asked, "
                           "'module:attr' and 'file.py:attr' work too.")
    parser.add_argument("--version", action="version", version=f"sgbench {sgbench.__version__}")
    plugin_help = ("a plugin file (my_enc.py) or module (mypkg.encoders) to import first, so the names its "
                   "decorators register reach this command; repeatable or comma-separated")
    parser.add_argument("--plugin", dest="plugins", action="append", default=[], metavar="FILE_OR_MODULE",
                        help=plugin_help)
    sub = parser.add_subparsers(dest="command", required=True, metavar="COMMAND", parser_class=Parser)

    def command(name: str, help: str, **kwargs) -> Parser:
        p = sub.add_parser(name, help=help, description=help[0].upper() + help[1:] + ".", **kwargs)
        p.add_argument("--plugin", dest="sub_plugins", action="append", default=[], metavar="FILE_OR_MODULE",
                       help=plugin_help)
        return p

    def opts(p, flag: str, whose: str):
        p.add_argument(flag, action="append", default=[], metavar="KEY=VALUE",
                       help=f"an option of {whose} (JSON value, else text); repeatable")

    p = command("tasks", "list the registered tasks with their ids")
    p.set_defaults(func=_cmd_tasks)

    p = command("list", "list registered plugins with their one-line descriptions")
    p.add_argument("kind", choices=sorted(REGISTRIES), help="which registry")
    p.set_defaults(func=_cmd_list)

    def scene_args(p):
        p.add_argument("--task", default="pole", help="a task name (sgbench tasks) or a spec .toml")
        p.add_argument("--target", type=int, default=None, help="target index (None: 0)")
        p.add_argument("--chair-config", type=int, default=None, help="chair configuration (random-chairs)")
        p.add_argument("--episode-seed", type=int, default=0,
                       help="episode seed (the noise of stochastic builders)")
        p.add_argument("--seed", dest="episode_seed", type=int, action=DeprecatedFlag, new="--episode-seed",
                       why=" (--seed means a training seed elsewhere)")
        p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER, help="text encoder (sgbench list text-encoders)")

    p = command("graph", "draw a builder's scene graph over the map, next to the ground truth")
    scene_args(p)
    p.add_argument("--builder", default=None, help="graph builder (sgbench list builders; None: ground-truth)")
    opts(p, "--builder-opt", "the builder")
    p.add_argument("--out", default="graph.png", help="the picture to write")
    p.add_argument("--ply", default=None, help="also export the fused point cloud to this .ply (perception builder)")
    p.set_defaults(func=_cmd_graph)

    p = command("graph-quality", "score builders against ground truth (the paper's Table I)")
    p.add_argument("--task", default="pole", help="a task or 'all'")
    p.add_argument("--builder", default="perception", help="a builder or 'all'")
    opts(p, "--builder-opt", "the builder")
    p.add_argument("--episode-seeds", default="0,1,2",
                   help="episode seeds of stochastic builders, comma-separated")
    p.add_argument("--seeds", dest="episode_seeds", action=DeprecatedFlag, new="--episode-seeds",
                   why=" (--seeds means training seeds elsewhere)")
    p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER, help="text encoder (sgbench list text-encoders)")
    p.add_argument("--out", default="out/graph-quality",
                   help="folder for graph-quality.csv/.md ('' to skip; the committed table: --out leaderboard)")
    p.set_defaults(func=_cmd_graph_quality)

    p = command("episodes", "(re)generate a task's frozen episode set from its recorded seed")
    p.add_argument("--task", default="all", help="a task or 'all'")
    p.add_argument("--generator-seed", type=int, default=None,
                   help="the episode generator's seed (None: the one recorded in the set)")
    p.add_argument("--seed", dest="generator_seed", type=int, action=DeprecatedFlag, new="--generator-seed",
                   why=" (--seed means a training seed elsewhere)")
    p.add_argument("--out", default=None, help="folder (None: beside the task spec)")
    p.add_argument("--check", action="store_true", help="only check that the committed set regenerates identically")
    p.add_argument("--protocol", type=int, default=1, choices=[1, 2], help=PROTOCOL_HELP)
    p.add_argument("--split", default=None, choices=["val", "test"], help="(protocol 2) one split (None: both)")
    p.set_defaults(func=_cmd_episodes)

    p = command("validity", "(protocol 2) the graph-free reference family and the floor, per task and split")
    p.add_argument("--task", default="all", help="a task or 'all'")
    p.add_argument("--split", default="both", choices=["val", "test", "both"], help="which sets")
    p.add_argument("--records", default="runs/validity", help="where the reference agents' records go: <records>/<agent>/")
    p.add_argument("--workers", type=int, default=1, help=WORKERS_HELP)
    p.add_argument("--out", default="out/validity",
                   help="folder for validity.csv/.md ('' to skip; the committed table: --out leaderboard)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")
    p.set_defaults(func=_cmd_validity)

    def agent_run_args(p, out: str, checkpoint_help: str, train_builder_default: str):
        """What ``evaluate`` and ``robustness`` share: the agent, its graph encoder's and its training's
        options, the seeds and the checkpoint, the workers and the folder."""
        p.add_argument("--train-builder", default=None,
                       help=f"(trainable agents) the graphs it is trained on, where they differ from those it is "
                            f"tested on (None: {train_builder_default}); records name it in the agent's options")
        opts(p, "--train-builder-opt", "the training builder")
        opts(p, "--encoder-opt", "the graph encoder")
        opts(p, "--agent-opt", "the agent")
        p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER, help="text encoder (sgbench list text-encoders)")
        p.add_argument("--track", default="state", choices=["state", "rgb"], help="what the agent observes")
        p.add_argument("--seeds", default="0", help=SEEDS_HELP)
        p.add_argument("--budget", type=int, default=None,
                       help="training steps (None: the task's standard budget, baselines/<agent>.toml)")
        p.add_argument("--checkpoint", default=None, help=checkpoint_help)
        opts(p, "--hyper", "the training (trainable agents), e.g. distill_steps=500")
        p.add_argument("--retrain", action="store_true",
                       help="train even where baselines/checkpoints/ ships a checkpoint for this configuration")
        p.add_argument("--workers", type=int, default=1, help=WORKERS_HELP)
        p.add_argument("--episodes", type=int, default=None, metavar="K",
                       help="a representative subset of K episodes (stratified over distances and layouts; the same K "
                            "always the same episodes; None: the whole set)")
        p.add_argument("--out", default=out, help="folder of the records (records.sqlite) and checkpoints")
        p.add_argument("--quiet", action="store_true", help="no progress lines")

    p = command("evaluate", "run the standard protocol and record every episode; rerun the same command to resume")
    p.add_argument("--task", required=True,
                   help="a task (sgbench tasks), a spec .toml, or 'all' (every task, one after the other)")
    p.add_argument("--agent", required=True, help="the agent (sgbench list agents, module:attr or file.py:attr)")
    p.add_argument("--builder", default=None,
                   help="(agents that read graphs) graph builder (None: ground-truth); an error for other agents")
    opts(p, "--builder-opt", "the builder")
    p.add_argument("--encoder", default=None,
                   help="(agents that read graphs) graph encoder (sgbench list encoders, module:attr or "
                        "file.py:attr; None: scene); an error for other agents")
    agent_run_args(p, "runs/eval", "test this trained agent instead of training one", "the --builder's")
    p.add_argument("--protocol", type=int, default=1, choices=[1, 2], help=PROTOCOL_HELP)
    p.add_argument("--split", default=None, choices=["val", "test", "both"],
                   help="(protocol 2) val: for choosing settings; test: for reporting, never for choosing; both "
                        "(None): val, then test, after one training")
    p.add_argument("--fresh-layouts", type=int, default=0, metavar="K",
                   help="(protocol 2) play K new layouts of the split's id range, outside its frozen set, instead of "
                        "the frozen set; records carry split '<split>-fresh<K>-seed<S>' and never join a frozen "
                        "board (0: the frozen set)")
    p.add_argument("--fresh-seed", type=int, default=0, metavar="S", help="which fresh layouts (with --fresh-layouts)")
    p.add_argument("--backend", default="local", choices=["local", "ray"], help="where the workers run")
    p.add_argument("--video", type=int, default=0, metavar="K", help="save GIFs of the first K episodes")
    p.set_defaults(func=_cmd_evaluate)

    p = command("train", "train sac-cirl (the paper's method) or dagger; rerun the same command to resume")
    p.add_argument("--task", required=True, help="a task (sgbench tasks) or a spec .toml")
    p.add_argument("--agent", default="sac-cirl", choices=["sac-cirl", "dagger"],
                   help="sac-cirl: the paper's method, baselines/sac-cirl.toml; dagger: the planner's "
                        "imitation recipe (DAgger labels, cloning, distilled actor), baselines/dagger.toml")
    p.add_argument("--builder", default=None, help="graph builder (None: ground-truth)")
    opts(p, "--builder-opt", "the builder")
    p.add_argument("--encoder", default=None, help="graph encoder (None: scene)")
    opts(p, "--encoder-opt", "the graph encoder")
    p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER, help="text encoder (sgbench list text-encoders)")
    p.add_argument("--track", default="state", choices=["state", "rgb"], help="what the agent observes")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--budget", type=int, default=None,
                   help="training steps (None: the task's standard budget, baselines/<agent>.toml)")
    p.add_argument("--protocol", type=int, default=1, choices=[1, 2], help=PROTOCOL_HELP)
    p.add_argument("--out", default="runs/train", help="folder of the training runs")
    cur = p.add_mutually_exclusive_group()
    cur.add_argument("--curriculum", dest="curriculum", action="store_true", default=None,
                     help="the paper's (R, phi) curriculum (None: [train] curriculum of baselines/<agent>.toml: "
                          "on for sac-cirl, off for dagger)")
    cur.add_argument("--no-curriculum", dest="curriculum", action="store_false",
                     help="the task's own start distribution")
    imi = p.add_mutually_exclusive_group()
    imi.add_argument("--imitation", dest="imitation", action="store_true", default=None,
                     help="the control module's demonstration episodes (the standard of both agents)")
    imi.add_argument("--no-imitation", dest="imitation", action="store_false", help="no control-module demonstrations")
    p.add_argument("--imitation-share", type=float, default=None,
                   help="share of demonstration episodes (None: baselines/<agent>.toml's, 0.3)")
    sha = p.add_mutually_exclusive_group()
    sha.add_argument("--shaping", dest="shaping", action="store_true", default=None,
                     help="add the training-only progress reward of sgbench/shaping.py (dagger's standard)")
    sha.add_argument("--no-shaping", dest="shaping", action="store_false",
                     help="train on the paper's reward alone (sac-cirl's standard)")
    opts(p, "--hyper", "the training: a [hyper] value of baselines/<agent>.toml, e.g. bc_weight=0")
    p.add_argument("--device", default="cpu", help="where the networks train: cpu, or cuda / cuda:N where torch "
                                                   "sees a CUDA device (scripts/setup.sh installs the matching torch)")
    p.add_argument("--snapshots", default=None, metavar="STEPS",
                   help="also save the policy when the run reaches these step counts, comma-separated, e.g. "
                        "12000,25000,50000: <run>/snapshots/<steps>/model.zip, each evaluable with sgbench evaluate "
                        "--checkpoint as a training of that many steps; the training itself is unchanged")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_train)

    p = command("leaderboard", "compile records into tables and plots, beside the committed rows")
    p.add_argument("records", nargs="*", default=[],
                   help="record databases or folders (none given: runs/); the committed rows are added unless "
                        "--no-committed")
    p.add_argument("--no-committed", action="store_true",
                   help="leave out the committed records of the boards' rows (leaderboard/v1/records/, "
                        "leaderboard/v2/records/)")
    p.add_argument("--out", default="out/leaderboard",
                   help="folder for the tables and plots (the committed boards: scripts/publish.sh)")
    p.add_argument("--html", action="store_true",
                   help="also write OUT/index.html: every board on one static page (tabs, sortable columns, the "
                        "figures, links to each row's records, config and checkpoints; no server, no network)")
    p.set_defaults(func=_cmd_leaderboard)

    p = command("robustness", "(protocol 2, test) success rate against graph quality: sweep the noisy "
                              "builder's level, each level an evaluate run")
    p.add_argument("--task", required=True, help="a task (sgbench tasks) or a spec .toml")
    p.add_argument("--agent", required=True, help="a graph agent (sgbench list agents)")
    p.add_argument("--encoder", required=True, help="graph encoder (sgbench list encoders)")
    p.add_argument("--builder", default="noisy", help="a builder with a `level` and a `noise` option")
    p.add_argument("--builder-opt", action="append", default=[], metavar="KEY=VALUE",
                   help="the builder's other options, the same at every level; repeatable")
    p.add_argument("--levels", default="0,0.5,1,1.5,2",
                   help="noise levels, comma-separated (0: ground truth, 1: the noisy builder's defaults, 2: twice "
                        "the noise)")
    p.add_argument("--noise", default="per-layout", choices=["per-layout", "per-episode"],
                   help="per-layout: one detector graph per scene; per-episode: a redraw every episode")
    agent_run_args(p, "runs/robustness", "sweep this trained agent instead of training one",
                   "the checkpoint's, else ground-truth")
    p.set_defaults(func=_cmd_robustness, protocol=2, split="test", backend="local", video=0)

    p = command("render", "picture of a task: top-down map beside the robot camera")
    p.add_argument("--task", default="pole", help="a task name (sgbench tasks) or a spec .toml")
    p.add_argument("--out", default="scene.png", help="the picture to write")
    p.add_argument("--episode-seed", type=int, default=0, help="episode seed (start pose, target)")
    p.add_argument("--seed", dest="episode_seed", type=int, action=DeprecatedFlag, new="--episode-seed",
                   why=" (--seed means a training seed elsewhere)")
    p.add_argument("--steps", type=int, default=30, help="greedy-agent steps before the picture (0: the start pose)")
    p.add_argument("--camera-size", type=int, default=256, help="camera image side in pixels")
    p.add_argument("--target", type=int, default=None, help="target index (None: random)")
    p.add_argument("--chair-config", type=int, default=None, help="chair configuration (random-chairs)")
    p.add_argument("--distance", type=float, default=None, help="start distance R in metres (None: random)")
    p.add_argument("--protocol", type=int, default=1, choices=[1, 2], help=PROTOCOL_HELP)
    p.add_argument("--split", default=None, choices=["train", "val", "test"],
                   help="(protocol 2) whose layouts (None: train, or test with --layout)")
    p.add_argument("--layout", type=int, default=None, metavar="K",
                   help="(protocol 2) the K-th layout of --split; its id is the split's first + K")
    p.set_defaults(func=_cmd_render)

    p = command("demo", "the main job: the reference agents on protocol v2's test split from shipped checkpoints "
                        "(no training), their board beside the committed rows")
    p.add_argument("--task", default="pole", help="a task (sgbench tasks)")
    p.add_argument("--agents", nargs="+", default=",".join(DEMO_AGENTS), type=_comma_list, metavar="A,B",
                   help="agents, comma-separated; a trained agent (dagger, sac-cirl) runs its shipped "
                        "scene-encoder checkpoints (see --all-seeds; one with none shipped is skipped)")
    p.add_argument("--all-seeds", action="store_true",
                   help="play every shipped seed of a trained agent (without it: the first shipped seed)")
    p.add_argument("--protocol", type=int, default=2, choices=[1, 2],
                   help=PROTOCOL_HELP + "; the demo plays v2's test split, v1 the paper's fixed scenes")
    p.add_argument("--workers", type=int, default=1, help=WORKERS_HELP)
    p.add_argument("--episodes", type=int, default=None, metavar="K",
                   help="a representative subset of K episodes of the set (None: the whole set)")
    p.add_argument("--out", default="out/demo", help="folder of the records and the board")
    p.add_argument("--picture", action="store_true", help="also render the task with a scripted episode")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_demo)

    p = command("bench", "benchmarks of the hot paths (each against a bare baseline in the same run)")
    p.add_argument("what", choices=BENCHMARKS, help="what to time")
    p.add_argument("--task", default="pole", help="a task (sgbench tasks)")
    p.add_argument("--camera-size", type=int, default=64, help="(env) camera image side in pixels")
    p.add_argument("--protocol", type=int, choices=[1, 2], default=1,
                   help=PROTOCOL_HELP + " (env and train: a new train layout every episode; eval: the test set)")
    p.add_argument("--steps", type=int, default=2000, help="(env, train) steps per round")
    p.add_argument("--rounds", type=int, default=3, help="(env, leaderboard, startup) rounds; the median is reported")
    p.add_argument("--json", default=None, help="also write the results as JSON")
    p.add_argument("--text-encoder", default=DEFAULT_TEXT_ENCODER, help="(graph, eval, train) text encoder")
    p.add_argument("--agent", default=None,
                   help="(eval) agent (None: oracle); (train) sac-cirl or dagger (None: sac-cirl, as sgbench train)")
    p.add_argument("--builder", default=None, help="(eval) graph builder (None: ground-truth)")
    p.add_argument("--encoder", default=None,
                   help="(eval, train) graph encoder (None: scene for agents that read graphs)")
    p.add_argument("--track", default="state", choices=["state", "rgb"], help="(eval) what the agent observes")
    p.add_argument("--checkpoint", default=None, help="(eval) trained agent")
    p.add_argument("--episodes", type=int, default=None, metavar="K", help="(eval) episodes to play (None: 20)")
    p.add_argument("--device", default="cpu", help="(train) where the networks train: cpu, or cuda / cuda:N")
    p.add_argument("--cold-store", action="store_true",
                   help="(train, protocol 2) start from an empty layout store, as a fresh machine (the shipped "
                        "train-layout packs still answer; SGBENCH_LAYOUT_PACK=off ignores them too)")
    p.add_argument("--start-distance", type=float, default=None, metavar="R",
                   help="(train) the curriculum's first start distance in m (default: [curriculum] r_start of "
                        "baselines/<agent>.toml); 3.0 times the last distance level")
    opts(p, "--hyper", "the training (train): a [hyper] value of baselines/<agent>.toml, e.g. expert_labels=all")
    p.add_argument("--quiet", action="store_true", help="no progress lines")
    p.set_defaults(func=_cmd_bench)
    return parser


def parse_args(parser: argparse.ArgumentParser, argv: list[str]) -> argparse.Namespace:
    """``parser.parse_args`` with close-match suggestions for unrecognized flags (exit 2)."""
    import difflib

    args, extras = parser.parse_known_args(argv)
    if extras:
        sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[args.command]
        flags = [f for f in sub._option_string_actions if f.startswith("--")]
        hints = []
        for extra in extras:
            if extra.startswith("-"):
                close = difflib.get_close_matches(extra.split("=")[0], flags, n=2, cutoff=0.6)
                if close:
                    hints.append(f"{extra.split('=')[0]}: did you mean {' or '.join(close)}?")
        sub.error(f"unrecognized arguments: {' '.join(extras)}" + (f" ({'; '.join(hints)})" if hints else "")
                  + f"; see sgbench {args.command} --help")
    args.plugins = [p for value in args.plugins + getattr(args, "sub_plugins", []) for p in _comma_list(value)]
    return args


def load_plugins(args) -> None:
    """Import the ``--plugin`` files and modules (and ``SGBENCH_PLUGINS``) before the command runs."""
    from sgbench.registry import load_env_plugins, load_plugin

    for plugin in args.plugins:
        load_plugin(plugin)
    load_env_plugins()


USER_ERRORS = (("sgbench.registry", "RegistryError"), ("sgbench.registry", "PluginError"),
               ("sgbench.sim.spec", "TaskSpecError"), ("sgbench.sim.episode", "StartPoseError"),
               ("sgbench.protocol", "ProtocolError"))
"""A user's mistakes (one line, exit 2), by module and name: looked up only in modules already imported
(an exception of a module never imported cannot have been raised), so the command line imports none
of them (``sgbench.protocol`` imports SAPIEN) before the command needs it."""


def _is_user_error(exc: BaseException) -> bool:
    classes = tuple(getattr(sys.modules[m], name) for m, name in USER_ERRORS if m in sys.modules)
    return isinstance(exc, (ValueError, FileNotFoundError) + classes)


def main(argv: list[str] | None = None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    parser = build_parser()
    args = parse_args(parser, argv)
    from sgbench.errors import environment_error_message

    try:
        load_plugins(args)
        return args.func(args)
    except Exception as exc:  # a user's mistake, a full disk, a folder it may not write: one line, no traceback
        if _is_user_error(exc):
            message = str(exc)
        else:
            message = environment_error_message(exc)
            if message is None:
                raise
        print(f"sgbench {args.command}: error: {message}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
