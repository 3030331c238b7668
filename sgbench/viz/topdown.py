"""Top-down maps of a task, drawn with matplotlib in the map frame (metres)."""

from __future__ import annotations

import math

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from matplotlib import patches, transforms  # noqa: E402

from sgbench.sim.colors import rgba  # noqa: E402
from sgbench.sim.objects import wall_boxes  # noqa: E402
from sgbench.sim.robot import ROBOT_RADIUS  # noqa: E402
from sgbench.sim.spec import TaskSpec  # noqa: E402


def _box(ax, center, extent_xy, yaw, colour, **kw):
    ex, ey = extent_xy
    rect = patches.Rectangle((-ex / 2, -ey / 2), ex, ey, facecolor=colour, edgecolor="black", lw=0.8, **kw)
    rect.set_transform(transforms.Affine2D().rotate(yaw).translate(*center) + ax.transData)
    ax.add_patch(rect)


def _robot(ax, x, y, yaw, colour, label=None, alpha=1.0):
    ax.add_patch(patches.Circle((x, y), ROBOT_RADIUS, facecolor=colour, edgecolor="black", alpha=alpha, lw=1.0,
                                label=label, zorder=5))
    ax.arrow(x, y, 0.55 * math.cos(yaw), 0.55 * math.sin(yaw), width=0.04, head_width=0.16, color="black",
             alpha=alpha, zorder=6, length_includes_head=True)


def draw_map(ax, spec: TaskSpec, target_index: int | None = None, chair_config: int | None = None,
             pose=None, start=None, path=None, title: str | None = None) -> None:
    """Draw the room, walls, furniture, obstacles, chairs, target positions and the robot.

    :param pose: current robot pose (x, y, yaw) or ``None``.
    :param start: start pose (x, y, yaw) or ``None``.
    :param path: (N, 2) array of visited positions or ``None``.
    """
    w, d = spec.room.size
    ax.add_patch(patches.Rectangle((0, 0), w, d, facecolor=rgba(spec.room.floor_color), edgecolor="none", zorder=0))
    for side, (centre, extent) in wall_boxes(spec).items():
        corner = (centre[0] - extent[0] / 2, centre[1] - extent[1] / 2)
        ax.add_patch(patches.Rectangle(corner, extent[0], extent[1], facecolor=rgba(spec.room.wall_color(side)),
                                       edgecolor="black", lw=0.8))
    for obj in spec.objects:
        colour = rgba(obj.color)
        if obj.shape == "cylinder":
            ax.add_patch(patches.Circle(obj.center, obj.radius, facecolor=colour, edgecolor="black", lw=0.8))
        else:
            _box(ax, obj.center, obj.extent[:2], obj.yaw, colour)
        ax.annotate(obj.tag, obj.center, fontsize=7, ha="center", va="center", color="white" if sum(colour[:3]) < 1.2
                    else "black", zorder=4)
    if chair_config is not None and spec.chair_configs:
        for chair in spec.chair_configs[chair_config]:
            _box(ax, chair.center, spec.chair.extent[:2], chair.yaw, rgba(chair.color))
            ax.annotate("chair", chair.center, fontsize=6, ha="center", va="center",
                        color="white" if chair.color == "black" else "black", zorder=4)
    for i, target in enumerate(spec.targets):
        current = i == target_index
        ax.plot(*target.position[:2], marker="*" if current else "o", ms=14 if current else 5,
                color="gold" if current else "white", mec="black", zorder=7,
                label="target" if current else None)
        if current:
            ax.add_patch(patches.Circle(target.position[:2], spec.episode.success_distance, fill=False, ls="--",
                                        ec="green", lw=1.2, zorder=3, label=f"success radius {spec.episode.success_distance} m"))
    if path is not None and len(path) > 1:
        path = np.asarray(path)
        ax.plot(path[:, 0], path[:, 1], "-", color="tab:blue", lw=1.5, zorder=4, label="path")
    if start is not None:
        _robot(ax, *start, colour="white", label="start pose", alpha=0.7)
    if pose is not None:
        _robot(ax, *pose, colour="tab:orange", label="robot")
    ax.set_xlim(-0.3, w + 0.3)
    ax.set_ylim(-0.3, d + 0.3)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m, map frame)")
    ax.set_ylabel("y (m)")
    if title:
        ax.set_title(title, fontsize=9)
    ax.legend(loc="upper center", bbox_to_anchor=(0.5, -0.12), ncol=3, fontsize=7, frameon=False)


def scene_figure(spec: TaskSpec, camera_rgb: np.ndarray | None, *, target_index, chair_config, pose, start,
                 path=None, command: str = "", outcome: str = ""):
    """A figure: the top-down map beside the robot camera's view."""
    ncols = 2 if camera_rgb is not None else 1
    fig, axes = plt.subplots(1, ncols, figsize=(6.5 * ncols, 5.6), gridspec_kw=dict(width_ratios=[1.3, 1][:ncols]))
    axes = np.atleast_1d(axes)
    title = f"{spec.name}: \"{command}\"" + (f"\n{outcome}" if outcome else "")
    draw_map(axes[0], spec, target_index, chair_config, pose=pose, start=start, path=path, title=title)
    if camera_rgb is not None:
        axes[1].imshow(camera_rgb)
        h, w = camera_rgb.shape[:2]
        axes[1].set_title(f"robot camera ({w}x{h}) at the robot pose shown", fontsize=9)
        axes[1].axis("off")
    fig.tight_layout()
    return fig
