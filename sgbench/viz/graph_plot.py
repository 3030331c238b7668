"""Scene graphs drawn over the top-down map: boxes, tags and edges."""

from __future__ import annotations

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patches  # noqa: E402

from sgbench.graph import SceneGraph  # noqa: E402
from sgbench.sim.colors import PALETTE  # noqa: E402
from sgbench.sim.spec import TaskSpec  # noqa: E402
from sgbench.viz.topdown import draw_map  # noqa: E402

EDGE_STYLE = {"on": dict(color="crimson", lw=1.8, ls="-"), "near": dict(color="tab:blue", lw=0.8, ls=":")}


def draw_graph(ax, graph: SceneGraph) -> None:
    """Overlay node boxes (dashed outlines), tags and relation edges."""
    for i, node in enumerate(graph.nodes):
        corners = node.footprint_corners()
        colour = PALETTE.get(node.color or "", (0.1, 0.1, 0.1, 1.0))
        ax.add_patch(patches.Polygon(corners, closed=True, fill=False, ec="black", lw=1.6, ls="--", zorder=8))
        ax.add_patch(patches.Polygon(corners, closed=True, fill=True, fc=colour, alpha=0.25, zorder=8))
        ax.plot(*node.center[:2], "o", color="black", ms=3, zorder=9)
        ax.annotate(f"{i}:{node.tag}", node.center[:2], xytext=(3, 3), textcoords="offset points", fontsize=6.5,
                    zorder=10, bbox=dict(boxstyle="round,pad=0.15", fc="white", alpha=0.8, lw=0))
    for e in graph.edges:
        a, b = graph.nodes[e.source].center[:2], graph.nodes[e.target].center[:2]
        ax.plot([a[0], b[0]], [a[1], b[1]], zorder=7, **EDGE_STYLE.get(e.relation, {}))
    for rel, style in EDGE_STYLE.items():
        ax.plot([], [], label=f"'{rel}' edge", **style)


def graph_figure(spec: TaskSpec, target_index: int, chair_config: int | None, graphs: dict[str, SceneGraph]):
    """One panel per graph (e.g. ground truth and a builder's), each over the map."""
    fig, axes = plt.subplots(1, len(graphs), figsize=(6.4 * len(graphs), 5.8))
    for ax, (title, graph) in zip(np.atleast_1d(axes), graphs.items()):
        draw_map(ax, spec, target_index, chair_config,
                 title=f"{title}: {len(graph.nodes)} nodes, {len(graph.relations('on'))} 'on', "
                       f"{len(graph.relations('near'))} 'near' edges")
        draw_graph(ax, graph)
        ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=4, fontsize=7, frameon=False)
    fig.tight_layout()
    return fig
