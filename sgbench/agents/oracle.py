"""The oracle: grid planning on the true map plus Pure Pursuit (the benchmark's upper bound)."""

from __future__ import annotations

import math
import warnings

import numpy as np

from sgbench.agents import register_agent
from sgbench.planning import DEFAULT_GOAL_MARGIN, PlanningError, PurePursuit, planner_for
from sgbench.sim.episode import wrap_angle
from sgbench.sim.robot import velocity_to_action


@register_agent("oracle")
class OracleAgent:
    """Privileged: plans on the true map (task spec, chair configuration, target position) and follows with Pure Pursuit.

    The SGN-CIRL authors' control module: on ``reset`` the cached
    :func:`sgbench.planning.planner_for` grid planner of the episode's scene (0.1 m
    cells, obstacles inflated 0.1 m beyond the robot's radius, costed wall rings)
    gives a path from the start pose to the goal region of the episode's target (within
    ``success_distance - goal_margin`` = 1.0 m of it); :class:`sgbench.planning.PurePursuit`
    follows it (turn in place, pursue with lookahead 0.35 m, turn to face the target), and
    (v, w) are mapped to actions by :func:`sgbench.sim.robot.velocity_to_action`.

    It reads what no learned agent may see (the scene's true floor plan and the
    target's position), so it is an upper bound of the benchmark, not a baseline.

    :param env: the Gymnasium env (a :class:`sgbench.sim.gym_env.NavigationGymEnv`, wrapped or not).
    :param speed: cruise forward speed, m/s. The authors' follower drives at 0.3 m/s;
        the oracle defaults to 0.6 m/s so that long detours fit the 512-step (34 s) time
        limit with room to spare (Pure Pursuit slows down in bends by itself).
    :param lookahead: Pure Pursuit lookahead, metres.
    :param seed: the run's seed (the oracle is deterministic: unused).
    :param goal_margin: how far inside the success distance the goal region ends, metres.
    :param planner_options: keyword options of :class:`sgbench.planning.GridPlanner`.
    :param follower_options: keyword options of :class:`sgbench.planning.PurePursuit`.
    """

    def __init__(self, env, seed: int = 0, speed: float = 0.6, lookahead: float = 0.35,
                 goal_margin: float = DEFAULT_GOAL_MARGIN, finish_in_sight: bool = True,
                 planner_options: dict | None = None, follower_options: dict | None = None):
        self.env = env.unwrapped
        self.speed = float(speed)
        self.lookahead = float(lookahead)
        self.goal_margin = float(goal_margin)
        self.finish_in_sight = bool(finish_in_sight)
        self.planner_options = dict(planner_options or {})
        self.follower_options = dict(follower_options or {})
        self.planner = None
        self.path: np.ndarray | None = None
        """This episode's waypoints (K, 2), map frame, metres; ``None`` if planning failed."""
        self.follower: PurePursuit | None = None
        self.plan_error: str | None = None
        """Why this episode could not be planned, or ``None``."""
        self._label_paths: dict = {}

    def _episode(self, info) -> None:
        """Take this episode's planner (cached per scene configuration) and target."""
        spec = self.env.unwrapped.scene_spec
        planner = planner_for(spec, info.get("chair_config"), goal_margin=self.goal_margin, **self.planner_options)
        if planner is not self.planner:
            self._label_paths = {}
        self.planner = planner
        self._target_index = int(info["target_index"])
        self._target_xy = np.asarray(self.env.target_position, dtype=np.float64)

    def _plan(self, start: np.ndarray) -> np.ndarray:
        path = self.planner.path(start, self._target_index)
        if self.finish_in_sight:
            path = self.planner.finish_in_sight(path, self._target_index)
        return path

    def reset(self, obs, info) -> None:
        self._episode(info)
        target_xy = self._target_xy
        start = np.asarray(obs["pose"], dtype=np.float64)[:2]
        try:
            self.path = self._plan(start)
            self.plan_error = None
        except PlanningError as exc:  # the episode still runs: the oracle turns to the target and waits
            self.path, self.plan_error = None, str(exc)
            warnings.warn(f"oracle: no path this episode: {exc}", RuntimeWarning, stacklevel=2)
        path = self.path if self.path is not None else start[None]
        self.follower = PurePursuit(path, lookahead=self.lookahead, speed=self.speed, face_point=target_xy,
                                    **self.follower_options)

    def label(self, obs, info, new_episode: bool = False) -> np.ndarray | None:
        """What the control module would do at this observation, planned afresh from its pose.

        The expert's action for a state the expert did not drive to (a DAgger label, Ross
        et al. 2011): a path from the robot's grid cell to the target's goal region
        (cached per cell: paths from one 0.1 m cell differ only in their first point,
        which is replaced by the robot's position), followed by a new Pure Pursuit
        follower already *tracking* (it pursues the lookahead point while that is within
        ``realign_angle`` of the heading, and turns in place otherwise, as the expert does
        in mid-path). Within the goal region it turns to face the target.
        ``new_episode``: take the episode's planner and target from ``info`` first
        (needed once per episode when :meth:`reset` was not called).

        :returns: the action in the task's action space, or ``None`` where no path exists
            (the pose is inside an inflated obstacle and no free cell is near).
        """
        if new_episode or self.planner is None:
            self._episode(info)
        pose = np.asarray(obs["pose"], dtype=np.float64)
        xy = pose[:2]
        key = (self._target_index, self.planner.cell_of(xy))
        path = self._label_paths.get(key)
        if path is None:
            try:
                path = self._plan(xy)
            except PlanningError:
                path = False
            self._label_paths[key] = path
        if path is False:
            return None
        path = np.array(path, dtype=np.float64)
        path[0] = xy
        follower = PurePursuit(path, lookahead=self.lookahead, speed=self.speed, face_point=self._target_xy,
                               start_tracking=True, **self.follower_options)
        forward, yaw_rate = follower.command(pose)
        return velocity_to_action(forward, yaw_rate)

    def act(self, obs, info) -> np.ndarray:
        if self.follower is None:
            raise RuntimeError("call reset(obs, info) before act")
        forward, yaw_rate = self.follower.command(obs["pose"])
        if self.follower.done:  # keep facing the target (holds the heading against any drift)
            x, y, yaw = (float(v) for v in obs["pose"])
            error = float(wrap_angle(math.atan2(self._target_xy[1] - y, self._target_xy[0] - x) - yaw))
            forward, yaw_rate = 0.0, self.follower.turn_gain * error
        return velocity_to_action(forward, yaw_rate)
