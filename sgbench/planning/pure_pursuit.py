"""Pure Pursuit path following for the differential-drive base, after the SGN-CIRL authors.

Poses are (x, y, yaw) in the map frame (metres, radians, yaw counter-clockwise from +x);
commands are (forward speed in m/s, yaw rate in rad/s), for
:func:`sgbench.sim.robot.velocity_to_action`.

The follower runs through phases:

1. ``align``: turn in place towards the lookahead point until the heading error is
   below ``heading_tolerance`` (pi/80 rad, about 2.25 degrees).
2. ``track``: Pure Pursuit: steer towards the point ``lookahead`` (0.35 m) of arc length
   ahead of the robot's projection on the path, with ``w = 2 sin(alpha) / L * v``
   (alpha: the angle from the heading to that point, L: the lookahead). Where ``w``
   exceeds the yaw-rate limit both ``v`` and ``w`` are scaled down, keeping the
   curvature (so the robot slows in bends instead of leaving the path); within
   ``slowdown_distance`` of the end ``v`` ramps down to ``min_speed``. If alpha ever
   exceeds ``realign_angle`` (pi/2) the robot turns in place again (phase ``align``).
3. ``face``: once within ``goal_tolerance`` of the last waypoint (or past it), turn in
   place to face ``face_point`` (the target) or to ``final_yaw``, to ``heading_tolerance``.
4. ``done``: commands are (0, 0); :attr:`PurePursuit.done` is true.
"""

from __future__ import annotations

import math

import numpy as np

from sgbench.sim.robot import MAX_FORWARD_SPEED, MAX_YAW_RATE


def _wrap(a: float) -> float:
    return (a + math.pi) % (2 * math.pi) - math.pi


class PurePursuit:
    """Follow a polyline of waypoints with Pure Pursuit, turning in place at both ends.

    :param path: (K, 2) waypoints, map frame, metres (K >= 1; the first is the start).
    :param lookahead: L, metres.
    :param speed: cruise forward speed, m/s (the authors' 0.3).
    :param max_yaw_rate: yaw-rate limit, rad/s.
    :param heading_tolerance: heading error (rad) at which a turn in place ends.
    :param turn_gain: proportional gain of turns in place, 1/s (saturated at ``max_yaw_rate``).
    :param goal_tolerance: distance (metres) to the last waypoint at which tracking ends.
    :param slowdown_distance: distance (metres) to the last waypoint below which the
        speed ramps down linearly (0: no ramp).
    :param min_speed: the slowest forward speed while tracking, m/s.
    :param realign_angle: |alpha| (rad) beyond which the robot stops and turns in place.
    :param face_point: (x, y) to face at the end (the target), metres; or ``None``.
    :param final_yaw: heading (rad) to turn to at the end when ``face_point`` is ``None``;
        with neither, the follower is done on arrival.
    :param start_tracking: start in phase ``track`` instead of ``align`` (the first turn
        in place happens only if the lookahead point is beyond ``realign_angle``), as for
        a robot picked up in mid-path.
    """

    def __init__(self, path, lookahead: float = 0.35, speed: float = 0.3, max_yaw_rate: float = MAX_YAW_RATE,
                 heading_tolerance: float = math.pi / 80, turn_gain: float = 3.0, goal_tolerance: float = 0.05,
                 slowdown_distance: float = 0.4, min_speed: float = 0.08, realign_angle: float = math.pi / 2,
                 face_point=None, final_yaw: float | None = None, start_tracking: bool = False):
        pts = np.asarray(path, dtype=np.float64).reshape(-1, 2)
        if len(pts) == 0:
            raise ValueError("the path needs at least one waypoint")
        if lookahead <= 0 or not 0 < speed <= MAX_FORWARD_SPEED or max_yaw_rate <= 0 or heading_tolerance <= 0:
            raise ValueError(f"need lookahead > 0, 0 < speed <= {MAX_FORWARD_SPEED} m/s, max_yaw_rate > 0 and "
                             f"heading_tolerance > 0")
        keep = np.concatenate([[True], np.linalg.norm(np.diff(pts, axis=0), axis=1) > 1e-9])
        self.path = pts[keep]
        self.lookahead = float(lookahead)
        self.speed = float(speed)
        self.max_yaw_rate = float(max_yaw_rate)
        self.heading_tolerance = float(heading_tolerance)
        self.turn_gain = float(turn_gain)
        self.goal_tolerance = float(goal_tolerance)
        self.slowdown_distance = float(slowdown_distance)
        self.min_speed = float(min(min_speed, speed))
        self.realign_angle = float(realign_angle)
        self.face_point = None if face_point is None else np.asarray(face_point, dtype=np.float64)[:2]
        self.final_yaw = final_yaw
        seg = np.diff(self.path, axis=0)
        self._seg_len = np.linalg.norm(seg, axis=1)
        self._cum = np.concatenate([[0.0], np.cumsum(self._seg_len)])
        self.length = float(self._cum[-1])
        """Arc length of the path, metres."""
        self.progress = 0.0
        """Arc length (metres) of the robot's furthest projection on the path so far."""
        self.phase = ("track" if start_tracking else "align") if len(self.path) > 1 else "face"
        self.lookahead_point = self.path[-1].copy()
        """The point (x, y) pursued at the last command, metres."""

    @property
    def done(self) -> bool:
        """True once the robot has arrived and turned to its final heading."""
        return self.phase == "done"

    # ------------------------------------------------------------------ geometry
    def point_at(self, s: float) -> np.ndarray:
        """The path point at arc length ``s`` (metres, clipped to [0, length])."""
        if len(self.path) == 1:
            return self.path[0].copy()
        s = min(max(s, 0.0), self.length)
        k = int(np.clip(np.searchsorted(self._cum, s, side="right") - 1, 0, len(self._seg_len) - 1))
        t = 0.0 if self._seg_len[k] == 0 else (s - self._cum[k]) / self._seg_len[k]
        return self.path[k] + t * (self.path[k + 1] - self.path[k])

    def _project(self, xy: np.ndarray) -> float:
        """Arc length of the closest path point to ``xy`` among the segments from the
        current progress up to ``lookahead + 1`` m further (never behind the progress)."""
        if len(self.path) == 1:
            return 0.0
        first = int(np.clip(np.searchsorted(self._cum, self.progress, side="right") - 1, 0, len(self._seg_len) - 1))
        last = int(np.searchsorted(self._cum, self.progress + self.lookahead + 1.0, side="right"))
        last = min(max(last, first + 1), len(self._seg_len))
        a, b = self.path[first:last], self.path[first + 1:last + 1]
        ab = b - a
        lens = self._seg_len[first:last]
        t = np.clip(np.einsum("ij,ij->i", xy - a, ab) / np.maximum(lens ** 2, 1e-18), 0.0, 1.0)
        d = np.linalg.norm(a + t[:, None] * ab - xy, axis=1)
        k = int(np.argmin(d))
        return max(self.progress, float(self._cum[first + k] + t[k] * lens[k]))

    def _turn(self, error: float) -> float:
        return float(np.clip(self.turn_gain * error, -self.max_yaw_rate, self.max_yaw_rate))

    # ------------------------------------------------------------------ control
    def command(self, pose) -> tuple[float, float]:
        """(forward speed m/s, yaw rate rad/s) for the robot at ``pose`` (x, y, yaw)."""
        x, y, yaw = (float(v) for v in np.asarray(pose, dtype=np.float64).reshape(-1)[:3])
        xy = np.array([x, y])
        if self.phase in ("align", "track"):
            self.progress = self._project(xy)
            end = self.path[-1]
            to_end = float(np.linalg.norm(end - xy))
            last_dir = self.path[-1] - self.path[-2]
            passed = self.progress >= self.length - 1e-9 and float((xy - end) @ last_dir) >= 0.0
            if to_end < self.goal_tolerance or passed:
                self.phase = "face"
            else:
                self.lookahead_point = self.point_at(self.progress + self.lookahead)
                dx, dy = self.lookahead_point - xy
                alpha = _wrap(math.atan2(dy, dx) - yaw)
                if self.phase == "track" and abs(alpha) > self.realign_angle:
                    self.phase = "align"
                if self.phase == "align":
                    if abs(alpha) >= self.heading_tolerance:
                        return 0.0, self._turn(alpha)
                    self.phase = "track"
                v = self.speed
                if self.slowdown_distance > 0:
                    v = min(v, max(self.min_speed, self.speed * to_end / self.slowdown_distance))
                w = 2.0 * math.sin(alpha) / self.lookahead * v
                if abs(w) > self.max_yaw_rate:  # keep the curvature: slow down instead of leaving the path
                    v *= self.max_yaw_rate / abs(w)
                    w = math.copysign(self.max_yaw_rate, w)
                return v, w
        if self.phase == "face":
            if self.face_point is not None:
                goal_yaw = math.atan2(self.face_point[1] - y, self.face_point[0] - x)
            elif self.final_yaw is not None:
                goal_yaw = float(self.final_yaw)
            else:
                self.phase = "done"
                return 0.0, 0.0
            error = _wrap(goal_yaw - yaw)
            if abs(error) >= self.heading_tolerance:
                return 0.0, self._turn(error)
            self.phase = "done"
        return 0.0, 0.0
