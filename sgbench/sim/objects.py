"""The ground-truth object list of a scene: what a perfect detector would report.

Graph builders consume this list (the ``ground-truth`` builder directly, the ``noisy``
builder through a detection-noise model). Boxes are axis-aligned in the object's own
frame: ``center`` is the 3D box centre in the map frame (metres), ``extent`` its full
size along the object's x, y, z (metres) and ``yaw`` its rotation about z (radians).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from sgbench.sim.spec import TaskSpec


@dataclass(frozen=True)
class SceneObject:
    id: str
    tag: str
    center: tuple[float, float, float]
    extent: tuple[float, float, float]
    color: str
    yaw: float = 0.0

    @property
    def center_array(self) -> np.ndarray:
        return np.asarray(self.center, dtype=np.float64)

    @property
    def extent_array(self) -> np.ndarray:
        return np.asarray(self.extent, dtype=np.float64)


def wall_boxes(spec: TaskSpec) -> dict[str, tuple[tuple[float, float, float], tuple[float, float, float]]]:
    """The four walls as boxes: side -> (centre (x, y, z), full extent), map frame, metres.

    The walls stand just outside the floor; west and east ones run past the corners, so the
    four boxes close the room. The simulator builds exactly these boxes.
    """
    w, d = spec.room.size
    t, h = spec.room.wall_thickness, spec.room.wall_height
    return {
        "west": ((-t / 2, d / 2, h / 2), (t, d + 2 * t, h)),
        "east": ((w + t / 2, d / 2, h / 2), (t, d + 2 * t, h)),
        "south": ((w / 2, -t / 2, h / 2), (w + 2 * t, t, h)),
        "north": ((w / 2, d + t / 2, h / 2), (w + 2 * t, t, h)),
    }


def ground_truth_objects(spec: TaskSpec, target_index: int, chair_config: int | None) -> list[SceneObject]:
    """Walls, furniture and obstacles, the chairs of ``chair_config`` and the target object."""
    out = [SceneObject(f"wall-{side}", f"{spec.room.wall_color(side)} wall", c, e, spec.room.wall_color(side))
           for side, (c, e) in wall_boxes(spec).items()]
    for obj in spec.objects:
        ex, ey, ez = obj.box_extent
        out.append(SceneObject(obj.id, obj.tag, (obj.center[0], obj.center[1], ez / 2), (ex, ey, ez), obj.color, obj.yaw))
    if chair_config is not None and spec.chair_configs:
        ex, ey, ez = spec.chair.extent
        for k, chair in enumerate(spec.chair_configs[chair_config]):
            out.append(SceneObject(f"chair-{k}", "chair", (chair.center[0], chair.center[1], ez / 2), (ex, ey, ez),
                                   chair.color, chair.yaw))
    tgt, pos = spec.target_object, spec.targets[target_index].position
    out.append(SceneObject("target", tgt.tag, (pos[0], pos[1], pos[2] + tgt.height / 2),
                           (2 * tgt.radius, 2 * tgt.radius, tgt.height), tgt.color))
    return out
