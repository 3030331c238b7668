"""Planar (top-down) geometry of a scene, in the map frame.

The map frame has its origin at the room's south-west inner corner, x pointing east,
y north, z up; lengths are metres and angles radians (yaw counter-clockwise from +x).
Every obstacle stands on the floor, so a footprint (a circle or an oriented rectangle)
is all the start-pose sampler and the grid planner need to tell free space from
occupied space for a disc-shaped robot.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass
from typing import Iterable, Literal

import numpy as np


def _box_signed_distance(p: np.ndarray, cos, sin, half) -> np.ndarray:
    """Signed distance (metres) of offsets ``p[..., 2]`` from a box's centre to the box of yaw
    (``cos``, ``sin``) and half extents ``half``; these broadcast against ``p``'s leading axes."""
    local = np.stack([cos * p[..., 0] + sin * p[..., 1], -sin * p[..., 0] + cos * p[..., 1]], axis=-1)
    q = np.abs(local) - half
    return np.linalg.norm(np.maximum(q, 0.0), axis=-1) + np.minimum(np.max(q, axis=-1), 0.0)


@dataclass(frozen=True)
class Footprint:
    """The floor area of one obstacle.

    :param kind: ``"box"`` (oriented rectangle) or ``"circle"``.
    :param center: (x, y) centre in the map frame, metres.
    :param half_extent: (hx, hy) half side lengths of a box in its own frame, metres.
    :param yaw: rotation of a box about z, radians.
    :param radius: radius of a circle, metres.
    :param name: the object's id, for messages.
    """

    kind: Literal["box", "circle"]
    center: tuple[float, float]
    half_extent: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    radius: float = 0.0
    name: str = ""

    def signed_distance(self, xy: np.ndarray) -> np.ndarray:
        """Signed distance (metres) from points ``xy[..., 2]`` to the boundary: < 0 inside."""
        p = np.asarray(xy, dtype=np.float64) - np.asarray(self.center)
        if self.kind == "circle":
            return np.linalg.norm(p, axis=-1) - self.radius
        return _box_signed_distance(p, np.cos(self.yaw), np.sin(self.yaw), np.asarray(self.half_extent))

    def contains(self, xy: np.ndarray) -> np.ndarray:
        return self.signed_distance(xy) < 0.0


@dataclass(frozen=True)
class FloorPlan:
    """The free floor of a room: its size and the footprints standing on it.

    :param size: (width along x, depth along y) of the room's inner floor, metres.
    :param footprints: obstacles on the floor (furniture, obstacles, chairs).
    """

    size: tuple[float, float]
    footprints: tuple[Footprint, ...]

    def with_footprints(self, extra: Iterable[Footprint]) -> "FloorPlan":
        return FloorPlan(self.size, self.footprints + tuple(extra))

    def clearance(self, xy: np.ndarray) -> np.ndarray:
        """Distance (metres) from points ``xy[..., 2]`` to the nearest wall or obstacle.

        Negative inside an obstacle or outside the room.
        """
        xy = np.asarray(xy, dtype=np.float64)
        w, d = self.size
        best = np.minimum.reduce([xy[..., 0], w - xy[..., 0], xy[..., 1], d - xy[..., 1]])
        for sd in self._signed_distances_by_kind(xy):
            best = np.minimum(best, sd.min(axis=-1))
        return best

    def _signed_distances_by_kind(self, xy: np.ndarray) -> list[np.ndarray]:
        """``(..., B)`` to the boxes and ``(..., C)`` to the circles, each only if there are any:
        every footprint in one broadcast, with :meth:`Footprint.signed_distance`'s arithmetic."""
        boxes, circles = self._stacked
        out = []
        if boxes is not None:
            centers, cos, sin, half = boxes
            out.append(_box_signed_distance(xy[..., None, :] - centers, cos, sin, half))
        if circles is not None:
            centers, radii = circles
            out.append(np.linalg.norm(xy[..., None, :] - centers, axis=-1) - radii)
        return out

    @functools.cached_property
    def _stacked(self):
        """The footprints as arrays: boxes (centres (B, 2), cos yaw (B,), sin yaw (B,), half extents
        (B, 2)) and circles (centres (C, 2), radii (C,)); ``None`` for a kind the plan lacks."""
        boxes = [fp for fp in self.footprints if fp.kind != "circle"]
        circles = [fp for fp in self.footprints if fp.kind == "circle"]
        box_arrays = None if not boxes else (
            np.array([fp.center for fp in boxes], dtype=np.float64),
            np.array([np.cos(fp.yaw) for fp in boxes]), np.array([np.sin(fp.yaw) for fp in boxes]),
            np.array([fp.half_extent for fp in boxes], dtype=np.float64))
        circle_arrays = None if not circles else (
            np.array([fp.center for fp in circles], dtype=np.float64), np.array([fp.radius for fp in circles]))
        return box_arrays, circle_arrays

    def is_free(self, xy: np.ndarray, radius: float) -> np.ndarray:
        """Whether a disc of ``radius`` metres centred at ``xy`` touches nothing."""
        return self.clearance(xy) > radius
