"""One ManiSkill3 task that builds any sgbench task spec.

The Gymnasium-facing environment (numpy, unbatched, seeded by ``reset``) is
:class:`sgbench.sim.gym_env.NavigationGymEnv`; this is the ManiSkill side, batched
torch as ManiSkill's own tasks are, for users of ManiSkill's tools.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, replace

import numpy as np
import sapien
import torch
from mani_skill.envs.sapien_env import BaseEnv
from mani_skill.sensors.camera import CameraConfig
from mani_skill.utils import sapien_utils
from mani_skill.utils.structs.types import SimConfig

from sgbench.sim import episode as rules
from sgbench.sim.backend import check_sim_backend
from sgbench.sim.objects import SceneObject, ground_truth_objects
from sgbench.sim.robot import CAMERA_LINK, ROBOT_RADIUS
from sgbench.sim.robot_base import DiffDriveBase
from sgbench.sim.layouts import LAYOUT_SPLITS, check_split, make_layout
from sgbench.sim.scene import BuiltScene, build_scene, place_chairs, place_layout
from sgbench.sim.spec import TaskSpec
from sgbench.sim.tasks import get_task_spec
from sgbench.sim.vector import prepare_process

SIM_FREQ = 60
"""Physics steps per second (the authors' 1/60 s)."""
CONTROL_FREQ = 15
"""Actions per second: 4 physics steps per action."""


@dataclass(frozen=True)
class EpisodeConfig:
    """What one episode is: target placement, chair configuration and start pose."""

    target_index: int
    chair_config: int | None
    start: rules.StartPose
    layout: int | None = None
    """The layout id (protocol v2), ``None`` in v1's fixed scenes."""

    @property
    def options(self) -> dict:
        """The ``reset`` options that replay this episode exactly."""
        out = dict(target_index=self.target_index, chair_config=self.chair_config,
                   start_pose=[self.start.x, self.start.y, self.start.yaw])
        if self.layout is not None:
            out["layout"] = self.layout
        return out


class SceneGraphNavEnv(BaseEnv):
    """**Task Description:** drive a differential-drive base to the target object named
    by the text command (the bowl on a table) until it is within 1.1 m of it and faces
    it within 13 degrees, without touching anything (SGN-CIRL, Section III.B).

    **Randomizations:** the target placement (one of the spec's ``targets``), the chair
    configuration (tasks with ``chair_configs``), the start distance R and heading error
    phi (uniform over the spec's ranges unless given in ``reset`` options), the start
    position angle alpha (uniform, resampled until the start pose is admissible).

    **Success Conditions:** distance error <= 1.1 m and angle error <= 13 degrees.
    **Failure:** any contact of the robot with a wall, furniture, obstacle or chair.
    Episodes are cut after the spec's ``max_steps`` (512) actions as a time-out.

    ``reset(options=...)`` accepts ``target_index``, ``chair_config``,
    ``start_distance`` (R, m), ``heading_error`` (phi, rad) and ``start_pose``
    ([x, y, yaw] in the map frame), each overriding its random draw.

    **Protocol v2** (``protocol=2``, or a spec with ``[layouts]``): every episode also
    draws a layout id from the ``split``'s range (:data:`sgbench.sim.layouts.LAYOUT_SPLITS`;
    training uses ``train``), or takes ``reset(options={"layout": k})``; the scene
    (walls' colours, furniture, obstacles, bowl spots, chairs) becomes layout ``k``
    (:attr:`scene_spec`) without rebuilding.
    """

    SUPPORTED_ROBOTS = [DiffDriveBase.uid]
    SUPPORTED_REWARD_MODES = ("sparse", "none")
    agent: DiffDriveBase

    def __init__(self, *args, task: str = "pole", camera_size: int | list[int] = 64, camera_fov: float = 1.2,
                 robot_uids: str = DiffDriveBase.uid, protocol: int = 1, split: str = "train",
                 contact_grace_physics_steps: int = 0, **kwargs):
        self.task_spec: TaskSpec = get_task_spec(task, protocol)
        if int(contact_grace_physics_steps) < 0:
            raise ValueError(f"contact_grace_physics_steps must be >= 0, got {contact_grace_physics_steps}")
        self.contact_grace_physics_steps = int(contact_grace_physics_steps)
        """Training only (the authors' code: 8): a control step that ends within the episode's first
        this many physics steps does not check contacts. The protocol's evaluation keeps 0."""
        """The task: v1's fixed scene, or a v2 task's description of what varies."""
        self.split = check_split(split)
        self.scene_spec: TaskSpec = self.task_spec
        """The spec of this episode's scene: the task's own (v1) or its layout's (v2)."""
        if self.task_spec.has_layouts:
            self.scene_spec = make_layout(self.task_spec, LAYOUT_SPLITS[self.split][0])
        width, height = (camera_size, camera_size) if isinstance(camera_size, int) else camera_size
        self.camera_width, self.camera_height, self.camera_fov = int(width), int(height), float(camera_fov)
        self.episode: EpisodeConfig | None = None
        self.collided = False
        self._target_xy = np.zeros(2)
        if max(self.camera_width, self.camera_height) <= 128:
            # lavapipe renders small frames faster on one thread (measured 1.0-2.5 ms vs
            # 2.2-3.7 ms at 64x64); it reads this before the first render device exists.
            os.environ.setdefault("LP_NUM_THREADS", "1")
        kwargs.setdefault("reward_mode", "sparse")
        kwargs.setdefault("render_backend", "cpu")
        check_sim_backend(kwargs.get("sim_backend", "auto"), kwargs.get("num_envs", 1))
        prepare_process()  # fork is unsafe from here on: choose a start method that works (sgbench.sim.vector)
        super().__init__(*args, robot_uids=robot_uids, **kwargs)

    # ------------------------------------------------------------------ configuration
    @property
    def _default_sim_config(self):
        return SimConfig(sim_freq=SIM_FREQ, control_freq=CONTROL_FREQ)

    @property
    def _default_sensor_configs(self):
        return [CameraConfig("camera", pose=sapien.Pose(), width=self.camera_width, height=self.camera_height,
                             fov=self.camera_fov, near=0.05, far=20.0,
                             mount=self.agent.robot.links_map[CAMERA_LINK])]

    @property
    def _default_human_render_camera_configs(self):
        w, d = self.task_spec.room.size
        pose = sapien_utils.look_at(eye=[w / 2, d / 2 - 0.01, 1.2 * max(w, d)], target=[w / 2, d / 2, 0.0])
        return [CameraConfig("overview", pose=pose, width=320, height=240, fov=0.9, near=0.1, far=50.0)]

    def _load_agent(self, options: dict):
        super()._load_agent(options, sapien.Pose())

    def _load_scene(self, options: dict):
        self.built: BuiltScene = build_scene(self.scene, self.task_spec)

    def _after_reconfigure(self, options):
        self._base_body = self.agent.base_link._objs[0]
        self._base_controller = self.agent.controller.controllers["base"]

    # ------------------------------------------------------------------ episodes
    def _initialize_episode(self, env_idx: torch.Tensor, options: dict):
        rng = self._episode_rng
        layout = None
        if self.task_spec.has_layouts:  # v1 draws nothing here: its episode streams stay as they were
            start_id, stop_id = LAYOUT_SPLITS[self.split]
            layout = int(rng.randint(start_id, stop_id))
            if options.get("layout") is not None:
                layout = int(options["layout"])
            self.scene_spec = make_layout(self.task_spec, layout)
            place_layout(self.built, self.scene_spec)
        elif options.get("layout") is not None:
            raise ValueError(f"task {self.task_spec.name!r} has one fixed scene (protocol v1): it takes no layout option")
        spec = self.scene_spec
        # always draw every quantity, in one order, so options never shift the stream
        target_index = int(rng.randint(len(spec.targets)))
        chair_config = int(rng.randint(len(spec.chair_configs))) if spec.chair_configs else None
        distance = float(rng.uniform(*spec.episode.start_distance))
        heading_error = float(rng.uniform(*spec.episode.start_heading_error))
        target_index = int(options.get("target_index", target_index))
        if not 0 <= target_index < len(spec.targets):
            raise ValueError(f"target_index {target_index} out of range: task {spec.name!r} has {len(spec.targets)} targets")
        if options.get("chair_config") is not None:
            chair_config = int(options["chair_config"])
            if not 0 <= chair_config < len(spec.chair_configs):
                raise ValueError(f"chair_config {chair_config} out of range: task {spec.name!r} has "
                                 f"{len(spec.chair_configs)} chair configurations")
        target = spec.targets[target_index]
        self._target_xy = np.array(target.position[:2])
        plan = spec.floor_plan(chair_config)
        if options.get("start_pose") is not None:
            x, y, yaw = (float(v) for v in options["start_pose"])
            clearance = float(plan.clearance(np.array([x, y])))
            if clearance <= ROBOT_RADIUS:
                raise ValueError(f"start_pose {[x, y, yaw]} collides: clearance {clearance:.3f} m < robot radius {ROBOT_RADIUS} m")
            dist, ang = rules.errors(x, y, yaw, self._target_xy)
            start = rules.StartPose(x, y, yaw, dist, ang, math.atan2(y - self._target_xy[1], x - self._target_xy[0]), 0)
        else:
            start = rules.sample_start_pose(
                plan, self._target_xy,
                float(options.get("start_distance", distance)), float(options.get("heading_error", heading_error)),
                rng, ROBOT_RADIUS, spec.episode.max_start_tries)
        self.built.target.set_pose(sapien.Pose(list(target.position)))
        if spec.chair_configs:
            place_chairs(self.built, spec.chair_configs[chair_config])
        self.agent.robot.set_qpos(torch.tensor([[start.x, start.y, start.yaw]], dtype=torch.float32))
        self.agent.robot.set_qvel(torch.zeros((1, 3)))
        self.episode = EpisodeConfig(target_index, chair_config, start, layout)
        self.collided = False
        self._refresh_state()

    @property
    def target_position(self) -> np.ndarray:
        """(x, y) of this episode's target in the map frame, metres (privileged)."""
        return self._target_xy.copy()

    @property
    def command(self) -> str:
        """The episode's text command."""
        return self.scene_spec.targets[self.episode.target_index].command

    def ground_truth_objects(self) -> list[SceneObject]:
        """The objects of the current episode's scene (walls, furniture, chairs, target)."""
        return ground_truth_objects(self.scene_spec, self.episode.target_index, self.episode.chair_config)

    # ------------------------------------------------------------------ state
    def base_state(self) -> tuple[np.ndarray, np.ndarray]:
        """(pose [x, y, yaw] in the map frame, velocity [forward m/s, yaw rate rad/s])."""
        if self.gpu_sim_enabled:
            qpos = self.agent.robot.get_qpos()[0].cpu().numpy().astype(np.float64)
            qvel = self.agent.robot.get_qvel()[0].cpu().numpy().astype(np.float64)
        else:  # the numpy arrays of the one PhysX articulation, without torch
            px = self.agent.robot._objs[0]
            qpos, qvel = px.qpos.astype(np.float64), px.qvel.astype(np.float64)
        yaw = float(rules.wrap_angle(qpos[2]))
        forward = qvel[0] * math.cos(yaw) + qvel[1] * math.sin(yaw)
        return np.array([qpos[0], qpos[1], yaw]), np.array([forward, qvel[2]])

    def _robot_in_contact(self) -> bool:
        """Whether the robot's base touches anything (PhysX contact report)."""
        base = self._base_body
        for contact in self.scene.px.get_contacts():
            if contact.bodies[0] is base or contact.bodies[1] is base:
                if any(p.separation < 1e-3 for p in contact.points):
                    return True
        return False

    def advance(self, action) -> None:
        """One control step (4 physics steps) without building ManiSkill's observation,
        info and reward: the Gymnasium environment's path, which reads :meth:`outcome`,
        :attr:`pose`, :attr:`velocity` and the camera itself. ``step`` stays ManiSkill's."""
        if self.gpu_sim_enabled:
            self._step_action(action)
        else:  # BaseEnv._step_action without its torch batching: one CPU env, one base controller
            self._base_controller.set_action(action)
            self._before_control_step()
            for _ in range(self._sim_steps_per_control):
                self._before_simulation_step()
                self.scene.step()
                self._after_simulation_step()
            self._after_control_step()
        self._elapsed_steps += 1

    def camera_images(self) -> dict[str, np.ndarray]:
        """Render the forward camera now: the textures of the obs mode (``rgb`` (H, W, 3)
        uint8; ``depth`` (H, W, 1) int16 mm; ``segmentation`` (H, W, 1) int16), numpy."""
        data = self._get_obs_sensor_data()["camera"]
        return {k: v[0].cpu().numpy() for k, v in data.items()}

    def camera_rgb(self) -> np.ndarray:
        """Render the forward camera's colour image now, in any obs mode: (H, W, 3) uint8."""
        self.scene.update_render(update_sensors=True, update_human_render_cameras=False)
        camera = self._sensors["camera"]
        camera.capture()
        return camera.get_obs(rgb=True, depth=False, position=False, segmentation=False)["rgb"][0].cpu().numpy()

    def _refresh_state(self) -> None:
        """Read the base's pose and velocity once per control step (everything else reuses them)."""
        self.pose, self.velocity = self.base_state()
        self.distance_error, self.angle_error = rules.errors(*self.pose, self._target_xy)

    def _after_control_step(self):
        # contacts are read once a control step, after its physics steps (_elapsed_steps counts the earlier ones)
        if (int(self._elapsed_steps[0]) + 1) * self._sim_steps_per_control > self.contact_grace_physics_steps:
            self.collided = self.collided or self._robot_in_contact()
        self._refresh_state()

    def get_state_dict(self):
        """ManiSkill's state (actors, articulations, controller) plus ``task``, a (1, 5) float32
        row: target index, chair configuration (-1: none), layout (-1: none), collided so far,
        elapsed steps: what success, reward and time-out read beyond the physics."""
        state = super().get_state_dict()
        ep = self.episode
        state["task"] = torch.tensor([[ep.target_index, -1 if ep.chair_config is None else ep.chair_config,
                                       -1 if ep.layout is None else ep.layout, float(self.collided),
                                       int(self._elapsed_steps[0])]], dtype=torch.float32)
        return state

    def set_state_dict(self, state: dict, env_idx: torch.Tensor = None):
        """Restore a state of :meth:`get_state_dict` and refresh everything derived from it
        (pose, velocity, errors, target, layout, collision flag, elapsed steps), so the next
        observation, reward and success read the restored state. A state without ``task``
        (from ``set_state`` of a flat vector) keeps the episode and reads the target's
        position from the bowl."""
        task = state.get("task")
        if task is not None:
            row = np.asarray(task.cpu() if isinstance(task, torch.Tensor) else task, dtype=np.float64).reshape(-1)
            target_index, chair_config, layout, collided, elapsed = (int(round(v)) for v in row[:5])
            if self.task_spec.has_layouts and layout >= 0 and layout != self.episode.layout:
                self.scene_spec = make_layout(self.task_spec, layout)
                place_layout(self.built, self.scene_spec)  # colours and parked actors; poses follow below
            self.episode = replace(self.episode, target_index=target_index,
                                   chair_config=None if chair_config < 0 else chair_config,
                                   layout=None if layout < 0 else layout)
            self.collided = bool(collided)
            self._elapsed_steps[:] = elapsed
        super().set_state_dict(state, env_idx)
        if task is not None:
            self._target_xy = np.array(self.scene_spec.targets[self.episode.target_index].position[:2])
        else:
            self._target_xy = self.built.target.pose.p[0, :2].cpu().numpy().astype(np.float64)
        self._refresh_state()

    def outcome(self) -> dict[str, bool | float]:
        """The episode's state after the last step, as plain Python values."""
        ep = self.task_spec.episode
        within = rules.is_success(self.distance_error, self.angle_error, ep.success_distance,
                                  math.radians(ep.success_angle_deg))
        success = within and not self.collided
        time_out = not success and not self.collided and int(self._elapsed_steps[0]) >= ep.max_steps
        failed = self.collided or time_out
        reward = rules.step_reward(self.distance_error, self.angle_error, ep.success_distance,
                                   math.radians(ep.success_angle_deg), failed)
        return dict(success=success, collision=self.collided, time_out=time_out,
                    distance_error=self.distance_error, angle_error=self.angle_error, reward=reward)

    def evaluate(self) -> dict:
        out = self.outcome()
        flags = np.array([[out["success"], out["collision"], out["time_out"]]])
        errs = np.array([[out["distance_error"], out["angle_error"], out["reward"]]], dtype=np.float32)
        return dict(
            success=torch.from_numpy(flags[:, 0]), fail=torch.from_numpy(flags[:, 1]),
            collision=torch.from_numpy(flags[:, 1]), time_out=torch.from_numpy(flags[:, 2]),
            distance_error=torch.from_numpy(errs[:, 0]), angle_error=torch.from_numpy(errs[:, 1]),
            reward=torch.from_numpy(errs[:, 2]),
        )

    def _get_obs_extra(self, info: dict):
        return dict(pose=torch.from_numpy(self.pose.astype(np.float32))[None],
                    velocity=torch.from_numpy(self.velocity.astype(np.float32))[None])

    def compute_sparse_reward(self, obs, action, info: dict):
        return info["reward"]


from sgbench.sim.registration import register_maniskill_envs  # noqa: E402

register_maniskill_envs(SceneGraphNavEnv)
