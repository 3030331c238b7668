"""``sgbench bench graph``: time per graph for each builder and per encoder forward pass.

Builders are timed without the cache, each against the bare cost of what every builder
starts from in the same run: listing the scene's ground-truth objects and embedding their
tags. Encoders are timed on a padded batch of real graphs (forward pass, no gradients)
against the bare cost of concatenating the state parts of the observation (what the
``none`` encoder leaves the policy to do).
"""

from __future__ import annotations

import statistics
import time
from dataclasses import dataclass

import torch

from sgbench.builders import SceneView, build_graph, make_builder
from sgbench.encoders import make_encoder
from sgbench.sim.tasks import get_task_spec


@dataclass
class Timing:
    kind: str  # "builder" or "encoder"
    name: str
    detail: str
    seconds: float
    bare_seconds: float

    @property
    def ratio(self) -> float:
        return self.seconds / self.bare_seconds


def _median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def bench_builders(task: str, builders: list[str], text_encoder, repeats: int = 20, progress=None) -> list[Timing]:
    spec = get_task_spec(task)
    view = SceneView(spec, 0, 0 if spec.chair_configs else None)
    bare = _median_time(lambda: text_encoder.encode([o.tag for o in view.objects()]), repeats)
    out = []
    for name in builders:
        builder = make_builder(name)
        n = repeats if name != "perception" else 3
        if name == "perception":  # the renderer's one-off start (first frame) is not a per-graph cost
            t0 = time.perf_counter()
            build_graph(view, builder, text_encoder, seed=0, cache=None)
            if progress:
                progress(f"perception: first scan in a fresh process {time.perf_counter() - t0:.1f} s (renderer start-up)")
        seconds = _median_time(lambda: build_graph(view, builder, text_encoder, seed=1, cache=None), n)
        out.append(Timing("builder", name, f"{task}, median of {n}", seconds, bare))
        if progress:
            progress(f"builder {name}: {seconds * 1e3:.2f} ms per graph")
    return out


def bench_encoders(task: str, encoders: list[str], text_encoder, batch_sizes=(1, 256), max_nodes: int = 32,
                   repeats: int = 50) -> list[Timing]:
    spec = get_task_spec(task)
    view = SceneView(spec, 0, 0 if spec.chair_configs else None)
    graph = build_graph(view, make_builder("ground-truth"), text_encoder, cache=None)
    tensor = torch.from_numpy(graph.to_tensor())
    out = []
    torch.set_grad_enabled(False)
    try:
        for b in batch_sizes:
            nodes = torch.zeros(b, max_nodes, tensor.shape[1])
            nodes[:, : len(tensor)] = tensor
            mask = torch.zeros(b, max_nodes)
            mask[:, : len(tensor)] = 1
            goal = torch.from_numpy(text_encoder.encode([spec.targets[0].command])).expand(b, -1).contiguous()
            pose = torch.zeros(b, 3)
            vel = torch.zeros(b, 2)
            bare = _median_time(lambda: torch.cat([vel, pose, goal], dim=1), repeats)
            for name in encoders:
                enc = make_encoder(name, text_encoder.dim).eval()
                seconds = _median_time(lambda: enc(nodes, mask, goal, pose), repeats)
                out.append(Timing("encoder", name, f"batch {b} x {max_nodes} nodes", seconds, bare))
    finally:
        torch.set_grad_enabled(True)
    return out
