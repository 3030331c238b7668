"""The standard Gymnasium environment of every sgbench task.

``gym.make("sgbench/Pole-Paper-v0", track="state")`` gives a plain ``gymnasium.Env``: numpy
observations without a batch dimension, Python rewards and flags, seeding through
``reset(seed=...)`` as Gymnasium's rules say. Underneath runs the ManiSkill3 task
:class:`sgbench.sim.env.SceneGraphNavEnv` on SAPIEN (one CPU environment).

Observation tracks (a ``spaces.Dict``; every track keeps its parts separate):

- ``state``: ``velocity`` (forward m/s, yaw rate rad/s), ``pose`` (x m, y m, yaw rad,
  map frame), ``command`` (the text command's embedding, ``text_encoder``'s dim).
- ``rgb``: the same plus ``rgb``, the forward camera's image (H, W, 3) uint8.

The observation is produced after the action has been applied: no one-step lag.
``info`` reports ``success``, ``collision``, ``time_out``, ``distance_error`` (m),
``angle_error`` (rad), ``elapsed_steps``, ``target_index``, ``chair_config`` and
``command`` (the text), ``layout`` (protocol v2's layout id, else ``None``) and ``episode_seed`` (what everything random in the episode,
graph noise included, is drawn from).
"""

from __future__ import annotations

import json
import math
import gymnasium as gym
import numpy as np
from gymnasium import spaces

from sgbench.sim.env import SceneGraphNavEnv
from sgbench.sim.objects import SceneObject
from sgbench.sim.robot import MAX_FORWARD_SPEED, MAX_YAW_RATE
from sgbench.text import DEFAULT_TEXT_ENCODER, make_text_encoder

TRACKS = ("state", "rgb")
_MS_OBS_MODE = {"state": "none", "rgb": "rgb"}


class NavigationGymEnv(gym.Env):
    """A sgbench task as a Gymnasium environment.

    :param task: a registered task name (``sgbench tasks``) or a spec ``.toml`` path.
    :param track: ``"state"`` or ``"rgb"``.
    :param camera_size: camera resolution, an int (square) or (width, height); the
        paper used 400.
    :param text_encoder: registered text encoder for the command (``sgbench list text-encoders``).
    :param text_encoder_options: keyword options of that encoder.
    :param render_mode: ``None`` or ``"rgb_array"`` (a top-down SAPIEN view of the room).
    :param sim_options: extra keyword arguments for the ManiSkill environment.
    :param protocol: ``1`` (the paper's fixed scenes) or ``2`` (layouts that vary; the
        ids ``sgbench/*-Layouts-v0``); a spec path decides by itself.
    :param split: protocol 2: which layouts ``reset`` draws from (``train``, ``val``,
        ``test``); training uses ``train`` only. ``reset(options={"layout": k})`` picks one.
    """

    metadata = {"render_modes": ["rgb_array"], "render_fps": 15}

    def __init__(self, task: str = "pole", track: str = "state", camera_size: int | tuple[int, int] = 64,
                 text_encoder: str = DEFAULT_TEXT_ENCODER, text_encoder_options: dict | None = None,
                 render_mode: str | None = None, sim_options: dict | None = None, protocol: int = 1,
                 split: str = "train"):
        if track not in TRACKS:
            raise ValueError(f"unknown track {track!r}; valid tracks: {', '.join(TRACKS)}")
        if render_mode not in (None, *self.metadata["render_modes"]):
            raise ValueError(f"unknown render_mode {render_mode!r}; valid: {self.metadata['render_modes']}")
        self.track = track
        self.render_mode = render_mode
        self.sim = SceneGraphNavEnv(task=task, obs_mode=_MS_OBS_MODE[track], camera_size=camera_size,
                                    render_mode="rgb_array" if render_mode else None, protocol=protocol, split=split,
                                    **(sim_options or {}))
        self.spec_task = self.sim.task_spec
        self.text_encoder = make_text_encoder(text_encoder, **(text_encoder_options or {}))
        self.text_encoder_name = json.dumps({"name": text_encoder, "options": text_encoder_options or {}},
                                            sort_keys=True)
        commands = sorted({t.command for t in self.spec_task.targets})
        self._command_embedding = dict(zip(commands, self.text_encoder.encode(commands)))

        w, d = self.spec_task.room.size
        parts = {
            "velocity": spaces.Box(np.array([-2 * MAX_FORWARD_SPEED, -2 * MAX_YAW_RATE], np.float32),
                                   np.array([2 * MAX_FORWARD_SPEED, 2 * MAX_YAW_RATE], np.float32), dtype=np.float32),
            "pose": spaces.Box(np.array([0.0, 0.0, -math.pi], np.float32), np.array([w, d, math.pi], np.float32),
                               dtype=np.float32),
            "command": spaces.Box(-1.0, 1.0, (self.text_encoder.dim,), dtype=np.float32),
        }
        if track == "rgb":
            parts["rgb"] = spaces.Box(0, 255, (self.sim.camera_height, self.sim.camera_width, 3), dtype=np.uint8)
        self.observation_space = spaces.Dict(parts)
        self.action_space = spaces.Box(-1.0, 1.0, (2,), dtype=np.float32)
        self._lows = {k: s.low for k, s in parts.items() if k in ("velocity", "pose")}
        self._highs = {k: s.high for k, s in parts.items() if k in ("velocity", "pose")}

    # ------------------------------------------------------------------ Gymnasium API
    def reset(self, *, seed: int | None = None, options: dict | None = None):
        """Start an episode.

        With ``seed``, the episode (target, chairs, start pose) and all that follows are
        reproducible; without one, the environment's generator moves on. ``options``
        may fix ``target_index``, ``chair_config``, ``start_distance`` (m),
        ``heading_error`` (rad) or ``start_pose`` ([x, y, yaw]).
        """
        super().reset(seed=seed)
        self.episode_seed = int(self.np_random.integers(0, 2**31 - 1))
        self.sim.reset(seed=self.episode_seed, options=dict(options or {}))
        return self._observation(), self._info(self.sim.outcome())

    def step(self, action):
        action = np.asarray(action, dtype=np.float32)
        if action.shape != (2,):
            raise ValueError(f"action must have shape (2,) (forward, yaw rate in [-1, 1]); got {action.shape}")
        if not np.all(np.isfinite(action)):
            raise ValueError(f"action must be finite; got {action}")
        self.sim.advance(action)
        out = self.sim.outcome()
        terminated = bool(out["success"] or out["collision"])
        truncated = bool(out["time_out"])
        return self._observation(), float(out["reward"]), terminated, truncated, self._info(out)

    def render(self):
        if self.render_mode != "rgb_array":
            return None
        return self.sim.render_rgb_array()[0].cpu().numpy()

    def close(self):
        if getattr(self, "sim", None) is not None:
            self.sim.close()
            self.sim = None

    # ------------------------------------------------------------------ state (as on the ManiSkill ids)
    def get_state_dict(self) -> dict:
        """The episode's whole state, as the ManiSkill ids give it (batched torch tensors): the
        simulator's (:meth:`sgbench.sim.env.SceneGraphNavEnv.get_state_dict`: actors,
        articulations, controller and the ``task`` row) plus ``episode_seed``, a (1,) int64
        tensor (what the episode's graph noise is drawn from)."""
        import torch

        state = self.sim.get_state_dict()
        state["episode_seed"] = torch.tensor([int(getattr(self, "episode_seed", 0))], dtype=torch.int64)
        return state

    def set_state_dict(self, state: dict) -> None:
        """Restore a state of :meth:`get_state_dict`: the next step continues it exactly (observation,
        reward, success, time-out). Call it on ``env.unwrapped``; Gymnasium's ``TimeLimit`` wrapper
        (of ``gym.make``) keeps its own step count, which a restore does not move."""
        state = dict(state)
        seed = state.pop("episode_seed", None)
        if seed is not None:
            self.episode_seed = int(seed.reshape(-1)[0]) if hasattr(seed, "reshape") else int(seed)
        self.sim.set_state_dict(state)

    # ------------------------------------------------------------------ helpers
    @property
    def command(self) -> str:
        return self.sim.command

    @property
    def scene_spec(self):
        """The spec of this episode's scene (:class:`~sgbench.sim.spec.TaskSpec`): the task's
        own in protocol v1, its layout's in v2 (``info["layout"]``). Planners, graph
        builders and maps read this one."""
        return self.sim.scene_spec

    @property
    def target_position(self) -> np.ndarray:
        """(x, y) of the target, map frame, metres: privileged, for scripted agents and maps."""
        return self.sim.target_position

    def ground_truth_objects(self) -> list[SceneObject]:
        """The scene's objects this episode (for graph builders; never in the observation)."""
        return self.sim.ground_truth_objects()

    def _observation(self) -> dict[str, np.ndarray]:
        obs = {
            "velocity": np.clip(self.sim.velocity, self._lows["velocity"], self._highs["velocity"]).astype(np.float32),
            "pose": np.clip(self.sim.pose, self._lows["pose"], self._highs["pose"]).astype(np.float32),
            "command": self._command_embedding[self.sim.command].copy(),
        }
        if self.track == "rgb":
            obs["rgb"] = self.sim.camera_images()["rgb"]
        return obs

    def _info(self, out: dict) -> dict:
        ep = self.sim.episode
        return dict(
            success=bool(out["success"]), collision=bool(out["collision"]), time_out=bool(out["time_out"]),
            distance_error=float(out["distance_error"]), angle_error=float(out["angle_error"]),
            elapsed_steps=int(self.sim.elapsed_steps[0]), target_index=ep.target_index,
            chair_config=ep.chair_config, command=self.sim.command, episode_seed=self.episode_seed,
            start_distance=ep.start.distance, start_heading_error=ep.start.heading_error, layout=ep.layout,
        )
