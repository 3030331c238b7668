"""The ``perception`` builder: a scene graph from what a camera sees (ConceptGraphs / BBQ style).

Pipeline, per scene configuration:

1. **Scan.** The robot is teleported along a scan trajectory planned from the room size
   alone (:func:`scan_poses`): viewpoints at the cell centres of a grid over the floor,
   at each one the base turns in place through ``headings`` evenly spaced headings. The
   camera may pass through furniture; that only hides a few frames.
2. **Render.** At each pose the robot's forward camera renders RGB, depth (mm) and
   per-actor instance segmentation (:class:`SceneRenderer`, one ManiSkill
   ``SceneGraphNavEnv`` per task, reused across that task's scenes).
3. **Back-project.** Pixels with a depth in ``[min_depth, max_depth]`` are lifted to 3D
   with the camera intrinsics (OpenCV convention, pixel centres at ``u + 0.5``) and moved
   to the map frame with the camera extrinsics.
4. **Fuse** per instance (segmentation id) over all frames. The id -> actor-name mapping
   stands in for a detector's class label: actor names become tags through the spec
   (an object id -> its tag, ``chair-*`` -> ``chair``, ``target`` -> the target object's
   tag, ``wall-<side>`` -> ``"<colour> wall"``); the floor and the robot's own links
   are not objects.
5. **Clean** each instance's cloud with open3d: voxel down-sampling, statistical
   outlier removal and, optionally, DBSCAN keeping the largest cluster; instances with
   fewer than ``min_points`` points left are dropped.
6. **Box** each instance with open3d's axis-aligned box, or (``box="oriented"``, the
   default) a gravity-aligned box turned by a yaw: the minimum-area rectangle of the
   points' footprint (convex hull, rotating calipers), kept only where it is clearly
   (10 %) smaller than the axis-aligned footprint, so that round objects stay aligned.
   Yaw is wrapped into ``[-pi/4, pi/4)`` (x and y extents swapped as needed).
7. **Describe.** Node colour: the PALETTE colour nearest to the instance's mean colour
   (sRGB to linear, times ``exposure`` to undo the renderer's shading, which darkens
   most surfaces to about half their albedo). Confidence: ``n / (n + 50)`` for ``n``
   points after cleaning. Edges: :func:`sgbench.graph.spatial_edges`.

It never reads object poses from the simulator: only images, depth, segmentation,
camera intrinsics/extrinsics and the id -> actor-name mapping.

``graph.extras`` holds the fused cloud: ``points`` (P, 3) float32 map frame, ``colors``
(P, 3) float32 in [0, 1], ``labels`` (P,) int32 node index per point, -1 for the floor
and dropped instances; plus ``instances`` (per node: actor name, point count) and
``timing`` (seconds: ``render``, ``fusion``, ``total``). :func:`write_ply` exports it.
"""

from __future__ import annotations

import atexit
import json
import math
import os
import re
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

import numpy as np

from sgbench.builders import SceneView, register_builder
from sgbench.graph import Node, SceneGraph, spatial_edges
from sgbench.sim.colors import PALETTE
from sgbench.sim.spec import TaskSpec

# ---------------------------------------------------------------------------------- scan plan


def scan_poses(room_size, viewpoints: int = 6, headings: int = 8) -> np.ndarray:
    """(N, 3) scan poses ``[x, y, yaw]`` (map frame) from the room size only.

    About ``viewpoints`` positions at the cell centres of an ``nx`` x ``ny`` grid over the
    floor (``nx / ny`` follows the room's aspect ratio), each with ``headings`` headings
    evenly spaced over the full turn; odd viewpoints are offset by half a step.
    """
    w, d = (float(v) for v in room_size)
    viewpoints, headings = max(1, int(viewpoints)), max(1, int(headings))
    nx = max(1, int(round(math.sqrt(viewpoints * w / d))))
    ny = max(1, int(math.ceil(viewpoints / nx)))
    poses = []
    k = 0
    for j in range(ny):
        for i in range(nx):
            x, y = w * (i + 0.5) / nx, d * (j + 0.5) / ny
            offset = (k % 2) * math.pi / headings
            for h in range(headings):
                yaw = (2 * math.pi * h / headings + offset + math.pi) % (2 * math.pi) - math.pi
                poses.append((x, y, yaw))
            k += 1
    return np.asarray(poses, dtype=np.float64)


# ---------------------------------------------------------------------------------- renderer


@dataclass
class Frame:
    """One rendered view: ``rgb`` (H, W, 3) uint8, ``depth`` (H, W) float32 metres (0: nothing),
    ``segmentation`` (H, W) int32 instance ids, ``intrinsic`` (3, 3) OpenCV, ``cam2world``
    (4, 4) OpenCV camera frame (x right, y down, z forward) to map frame."""

    rgb: np.ndarray
    depth: np.ndarray
    segmentation: np.ndarray
    intrinsic: np.ndarray
    cam2world: np.ndarray
    pose: np.ndarray


def _spec_toml(spec: TaskSpec) -> str:
    """A TOML text of ``spec`` (every field as ``key = value`` with inline tables)."""

    def value(v):
        if isinstance(v, dict):
            return "{ " + ", ".join(f"{json.dumps(k)} = {value(x)}" for k, x in v.items() if x is not None) + " }"
        if isinstance(v, (list, tuple)):
            return "[" + ", ".join(value(x) for x in v) + "]"
        if isinstance(v, bool):
            return "true" if v else "false"
        if isinstance(v, float):
            return repr(float(v))
        if isinstance(v, int):
            return str(v)
        return json.dumps(str(v))

    data = spec.model_dump(mode="json", exclude_none=True)
    return "".join(f"{k} = {value(v)}\n" for k, v in data.items())


def _task_argument(spec: TaskSpec) -> str:
    """What ``SceneGraphNavEnv(task=...)`` needs to build exactly ``spec``: its registered
    name where that is the same spec, else a temporary TOML file of it."""
    from sgbench.sim.tasks import TASKS, get_task_spec

    try:
        if spec.name in TASKS.names() and get_task_spec(spec.name).content_hash == spec.content_hash:
            return spec.name
    except Exception:  # noqa: BLE001  (an unloadable registered spec: fall back to a file)
        pass
    folder = Path(tempfile.gettempdir()) / "sgbench-specs"
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{re.sub(r'[^A-Za-z0-9_.-]', '_', spec.name)}-{spec.content_hash}.toml"
    if not path.exists():
        tmp = path.with_suffix(f".{os.getpid()}.tmp")
        tmp.write_text(_spec_toml(spec))
        os.replace(tmp, path)
    return str(path)


class SceneRenderer:
    """Renders RGB-D + instance segmentation of one task's scenes from given base poses.

    Owns one ``SceneGraphNavEnv(obs_mode="rgb+depth+segmentation", render_backend="cpu")``
    per camera setting, built on first use and reused for every scene configuration of
    the task (:meth:`render` resets it to the view's target and chair configuration).

    :attr:`timing` records the one-off costs, in seconds: ``import_s`` (importing the
    simulator), ``make_s`` (building the first environment), ``first_reset_s`` and
    ``first_frame_s``. In a process's first renderer ``make_s`` includes SAPIEN's
    once-per-process set-up of the CPU renderer (its BRDF table: about 11 s on 2 cores).
    """

    def __init__(self, spec: TaskSpec | str | Path):
        if not isinstance(spec, TaskSpec):
            from sgbench.sim.tasks import get_task_spec

            spec = get_task_spec(spec)
        self.spec = spec
        self._task_arg = _task_argument(spec)
        self._envs: dict[tuple[int, float], Any] = {}
        self.timing: dict[str, float] = {}

    def env(self, camera_size: int = 128, camera_fov: float = 1.2):
        key = (int(camera_size), round(float(camera_fov), 6))
        if key not in self._envs:
            os.environ.setdefault("LP_NUM_THREADS", "1")
            t0 = time.perf_counter()
            from sgbench.sim.env import SceneGraphNavEnv

            self.timing.setdefault("import_s", time.perf_counter() - t0)
            t0 = time.perf_counter()
            env = SceneGraphNavEnv(task=self._task_arg, obs_mode="rgb+depth+segmentation", camera_size=key[0],
                                   camera_fov=key[1], render_backend="cpu")
            self.timing.setdefault("make_s", time.perf_counter() - t0)
            if env.task_spec.content_hash != self.spec.content_hash:
                env.close()
                raise RuntimeError(f"renderer for task {self.spec.name!r}: the environment built a different spec")
            self._envs[key] = env
        return self._envs[key]

    def instance_names(self, camera_size: int = 128, camera_fov: float = 1.2) -> dict[int, str | None]:
        """Segmentation id -> actor name; ``None`` for the robot's own links."""
        from mani_skill.utils.structs import Link

        env = self.env(camera_size, camera_fov)
        return {int(i): (None if isinstance(obj, Link) else str(obj.name))
                for i, obj in env.segmentation_id_map.items()}

    def render(self, view: SceneView, poses, camera_size: int = 128, camera_fov: float = 1.2) -> list[Frame]:
        """Put the scene in ``view``'s configuration and render the camera at each base pose."""
        import torch

        if view.spec.content_hash != self.spec.content_hash:
            raise ValueError(f"renderer for task {self.spec.name!r} cannot render a scene of task {view.spec.name!r}")
        env = self.env(camera_size, camera_fov)
        t0 = time.perf_counter()
        env.reset(seed=0, options=dict(target_index=int(view.target_index), chair_config=view.chair_config))
        self.timing.setdefault("first_reset_s", time.perf_counter() - t0)
        frames = []
        for pose in np.asarray(poses, dtype=np.float64).reshape(-1, 3):
            env.agent.robot.set_qpos(torch.tensor(pose[None], dtype=torch.float32))
            t0 = time.perf_counter()
            images = env.camera_images()
            if "first_frame_s" not in self.timing:
                self.timing["first_frame_s"] = time.perf_counter() - t0
            params = env.get_sensor_params()["camera"]
            extrinsic = np.eye(4)
            extrinsic[:3, :4] = params["extrinsic_cv"][0].cpu().numpy()
            frames.append(Frame(
                rgb=images["rgb"][..., :3],
                depth=images["depth"][..., 0].astype(np.float32) / 1000.0,
                segmentation=images["segmentation"][..., 0].astype(np.int32),
                intrinsic=params["intrinsic_cv"][0].cpu().numpy().astype(np.float64),
                cam2world=np.linalg.inv(extrinsic),
                pose=pose.copy(),
            ))
        return frames

    def close(self) -> None:
        for env in self._envs.values():
            env.close()
        self._envs.clear()


_RENDERERS: dict[tuple[str, str], SceneRenderer] = {}


def get_renderer(task: TaskSpec | str | Path) -> SceneRenderer:
    """The module's renderer of a task (a spec, a registered name or a ``.toml`` path), built once."""
    if not isinstance(task, TaskSpec):
        from sgbench.sim.tasks import get_task_spec

        task = get_task_spec(task)
    key = (task.name, task.content_hash)
    if key not in _RENDERERS:
        _RENDERERS[key] = SceneRenderer(task)
    return _RENDERERS[key]


def default_renderer_factory(view: SceneView | TaskSpec | str | Path) -> SceneRenderer:
    """The renderer for a scene view (or task): the module's cached one for its task.

    Use it as ``view.renderer_factory = lambda: default_renderer_factory(view)``, or
    build views with :func:`renderer_factory` / :func:`perception_view`.
    """
    return get_renderer(view.spec if isinstance(view, SceneView) else view)


def renderer_factory(task: TaskSpec | str | Path) -> Callable[[], SceneRenderer]:
    """A zero-argument ``SceneView.renderer_factory`` for ``task``."""
    return lambda: get_renderer(task)


def perception_view(task: TaskSpec | str | Path, target_index: int = 0, chair_config: int | None = None) -> SceneView:
    """A :class:`SceneView` of ``task`` with the module's renderer."""
    if not isinstance(task, TaskSpec):
        from sgbench.sim.tasks import get_task_spec

        task = get_task_spec(task)
    if chair_config is None and task.chair_configs:
        chair_config = 0
    return SceneView(task, target_index, chair_config, renderer_factory=renderer_factory(task))


def close_renderers() -> None:
    """Close every cached renderer's environments (also done at interpreter exit)."""
    for renderer in _RENDERERS.values():
        renderer.close()
    _RENDERERS.clear()


atexit.register(close_renderers)

# ---------------------------------------------------------------------------------- geometry


def backproject(frame: Frame, min_depth: float = 0.05, max_depth: float = 10.0):
    """Map-frame points of a frame's valid pixels: ``(xyz (N, 3), rgb (N, 3) uint8, ids (N,))``."""
    depth = frame.depth
    valid = (depth >= min_depth) & (depth <= max_depth) & (frame.segmentation > 0)
    v, u = np.nonzero(valid)
    z = depth[v, u].astype(np.float64)
    k = frame.intrinsic
    x = (u + 0.5 - k[0, 2]) * z / k[0, 0]
    y = (v + 0.5 - k[1, 2]) * z / k[1, 1]
    cam = np.stack([x, y, z], axis=1)
    world = cam @ frame.cam2world[:3, :3].T + frame.cam2world[:3, 3]
    return world, frame.rgb[v, u], frame.segmentation[v, u]


def _min_area_rectangle(xy: np.ndarray) -> tuple[float, np.ndarray, np.ndarray] | None:
    """(yaw, centre (2,), extent (2,)) of the minimum-area rectangle around 2D points."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        hull = xy[ConvexHull(xy).vertices]
    except (QhullError, ValueError):
        return None
    edges = np.roll(hull, -1, axis=0) - hull
    angles = np.unique(np.mod(np.arctan2(edges[:, 1], edges[:, 0]), np.pi / 2))
    best = None
    for a in angles:
        c, s = math.cos(a), math.sin(a)
        local = hull @ np.array([[c, -s], [s, c]])  # rows: points in the frame turned by a
        lo, hi = local.min(0), local.max(0)
        area = float(np.prod(hi - lo))
        if best is None or area < best[0]:
            mid = (lo + hi) / 2
            best = (area, a, np.array([c * mid[0] - s * mid[1], s * mid[0] + c * mid[1]]), hi - lo)
    _, yaw, centre, extent = best
    if yaw >= math.pi / 4:  # wrap into [-pi/4, pi/4), swapping the sides
        yaw -= math.pi / 2
        extent = extent[::-1].copy()
    return float(yaw), centre, extent


def fit_box(points: np.ndarray, oriented: bool = True, min_extent: float = 0.02):
    """(centre (3,), extent (3,), yaw) of a gravity-aligned box around ``points``.

    Axis-aligned from open3d's ``get_axis_aligned_bounding_box``; with ``oriented`` the
    footprint is the minimum-area rectangle where it is 10 % smaller than the aligned one.
    """
    import open3d as o3d

    aabb = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(points)).get_axis_aligned_bounding_box()
    lo, hi = np.asarray(aabb.min_bound), np.asarray(aabb.max_bound)
    centre, extent, yaw = (lo + hi) / 2, hi - lo, 0.0
    if oriented and len(points) >= 3:
        rect = _min_area_rectangle(points[:, :2])
        if rect is not None and rect[2].prod() < 0.9 * max(extent[0] * extent[1], 1e-12):
            yaw, centre[:2], extent[:2] = rect[0], rect[1], rect[2]
    return centre, np.maximum(extent, min_extent), float(yaw)


def _srgb_to_linear(c: np.ndarray) -> np.ndarray:
    return np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4)


def nearest_palette_colour(rgb01: np.ndarray, exposure: float = 2.0) -> str:
    """The PALETTE colour nearest (linear RGB) to a rendered mean colour in [0, 1] (sRGB)."""
    linear = np.clip(_srgb_to_linear(np.asarray(rgb01, dtype=np.float64)) * exposure, 0.0, 1.0)
    names = list(PALETTE)
    table = np.array([PALETTE[n][:3] for n in names])
    return names[int(np.argmin(np.linalg.norm(table - linear, axis=1)))]


def actor_tag(name: str, spec: TaskSpec) -> str | None:
    """The class label a detector would give an actor: its tag through the spec (``None``: not an object)."""
    ids = {o.id: o.tag for o in spec.objects}
    if name in ids:
        return ids[name]
    if name == "target":
        return spec.target_object.tag
    if name.startswith("chair-"):
        return "chair"
    if name.startswith("wall-") and name[5:] in ("north", "south", "east", "west"):
        return f"{spec.room.wall_color(name[5:])} wall"
    return None


# ---------------------------------------------------------------------------------- builder


@register_builder("perception")
class PerceptionBuilder:
    """Perception: RGB-D + instance segmentation along a scan, fused per instance, cleaned and boxed with open3d."""

    stochastic = False

    def __init__(self, camera_size: int = 128, camera_fov: float = 1.2, viewpoints: int = 6, headings: int = 8,
                 voxel_size: float = 0.03, min_depth: float = 0.05, max_depth: float = 10.0, min_points: int = 20,
                 outlier_neighbors: int = 20, outlier_std: float = 2.0, dbscan_eps: float = 0.0,
                 box: str = "oriented", min_extent: float = 0.02, exposure: float = 2.0, keep_floor: bool = True):
        if int(camera_size) < 8:
            raise ValueError(f"perception builder: camera_size must be >= 8, got {camera_size}")
        for name, value in dict(viewpoints=viewpoints, headings=headings).items():
            if int(value) < 1:
                raise ValueError(f"perception builder: {name} must be >= 1, got {value}")
        for name, value in dict(voxel_size=voxel_size, max_depth=max_depth, min_extent=min_extent,
                                exposure=exposure, camera_fov=camera_fov).items():
            if not float(value) > 0:
                raise ValueError(f"perception builder: {name} must be > 0, got {value}")
        if not 0 <= float(min_depth) < float(max_depth):
            raise ValueError(f"perception builder: need 0 <= min_depth < max_depth, got {min_depth}, {max_depth}")
        if box not in ("oriented", "aligned"):
            raise ValueError(f"perception builder: box must be 'oriented' or 'aligned', got {box!r}")
        if float(dbscan_eps) < 0 or int(min_points) < 1 or int(outlier_neighbors) < 0:
            raise ValueError("perception builder: dbscan_eps must be >= 0, min_points >= 1, outlier_neighbors >= 0")
        self.camera_size, self.camera_fov = int(camera_size), float(camera_fov)
        self.viewpoints, self.headings = int(viewpoints), int(headings)
        self.voxel_size, self.min_depth, self.max_depth = float(voxel_size), float(min_depth), float(max_depth)
        self.min_points, self.outlier_neighbors, self.outlier_std = int(min_points), int(outlier_neighbors), float(outlier_std)
        self.dbscan_eps, self.box, self.min_extent = float(dbscan_eps), box, float(min_extent)
        self.exposure, self.keep_floor = float(exposure), bool(keep_floor)

    # the scan ---------------------------------------------------------------------
    def poses(self, spec: TaskSpec) -> np.ndarray:
        return scan_poses(spec.room.size, self.viewpoints, self.headings)

    def _clean(self, xyz: np.ndarray, rgb: np.ndarray):
        """Voxel down-sampling, statistical outlier removal, optional DBSCAN (largest cluster)."""
        import open3d as o3d

        pcd = o3d.geometry.PointCloud(o3d.utility.Vector3dVector(xyz))
        pcd.colors = o3d.utility.Vector3dVector(rgb)
        pcd = pcd.voxel_down_sample(self.voxel_size)
        if self.outlier_neighbors > 0 and len(pcd.points) > self.outlier_neighbors:
            pcd, _ = pcd.remove_statistical_outlier(nb_neighbors=self.outlier_neighbors, std_ratio=self.outlier_std)
        if self.dbscan_eps > 0 and len(pcd.points) >= self.min_points:
            labels = np.asarray(pcd.cluster_dbscan(eps=self.dbscan_eps, min_points=4))
            if (labels >= 0).any():
                largest = np.bincount(labels[labels >= 0]).argmax()
                pcd = pcd.select_by_index(np.nonzero(labels == largest)[0])
        return np.asarray(pcd.points), np.asarray(pcd.colors)

    def build(self, view: SceneView, text_encoder, seed: int | None = None) -> SceneGraph:
        t0 = time.perf_counter()
        spec = view.spec
        renderer = view.renderer()
        frames = renderer.render(view, self.poses(spec), self.camera_size, self.camera_fov)
        names = renderer.instance_names(self.camera_size, self.camera_fov)
        t1 = time.perf_counter()

        xyz, rgb, ids = zip(*(backproject(f, self.min_depth, self.max_depth) for f in frames))
        xyz, rgb, ids = np.concatenate(xyz), np.concatenate(rgb).astype(np.float64) / 255.0, np.concatenate(ids)
        order = np.argsort(ids, kind="stable")
        xyz, rgb, ids = xyz[order], rgb[order], ids[order]
        uniq, starts = np.unique(ids, return_index=True)
        bounds = list(zip(starts, list(starts[1:]) + [len(ids)]))

        detections = []  # (tag, name, points, colours)
        floor_parts = []
        for inst, (a, b) in zip(uniq, bounds):
            name = names.get(int(inst))
            if name is None:  # the robot's own links, or an unknown id
                continue
            tag = actor_tag(name, spec)
            if tag is None:
                if name == "floor" and self.keep_floor:
                    floor_parts.append(self._clean(xyz[a:b], rgb[a:b]))
                continue
            pts, cols = self._clean(xyz[a:b], rgb[a:b])
            if len(pts) >= self.min_points:
                detections.append((tag, name, pts, cols))

        object_ids = {o.id for o in spec.objects} | {"target"} | {f"wall-{s}" for s in ("north", "south", "east", "west")}
        embeddings = text_encoder.encode([d[0] for d in detections]) if detections else []
        nodes, all_pts, all_cols, all_labels, instances = [], [], [], [], []
        for k, ((tag, name, pts, cols), emb) in enumerate(zip(detections, embeddings)):
            centre, extent, yaw = fit_box(pts, self.box == "oriented", self.min_extent)
            n = len(pts)
            nodes.append(Node(tag, centre, extent, emb, color=nearest_palette_colour(cols.mean(0), self.exposure),
                              confidence=float(n / (n + 50.0)), yaw=yaw,
                              object_id=name if name in object_ids else None))
            all_pts.append(pts)
            all_cols.append(cols)
            all_labels.append(np.full(n, k, dtype=np.int32))
            instances.append(dict(actor=name, points=int(n)))
        for pts, cols in floor_parts:
            all_pts.append(pts)
            all_cols.append(cols)
            all_labels.append(np.full(len(pts), -1, dtype=np.int32))
        t2 = time.perf_counter()
        extras = dict(
            points=(np.concatenate(all_pts) if all_pts else np.zeros((0, 3))).astype(np.float32),
            colors=(np.concatenate(all_cols) if all_cols else np.zeros((0, 3))).astype(np.float32),
            labels=np.concatenate(all_labels) if all_labels else np.zeros(0, dtype=np.int32),
            instances=instances,
            frames=len(frames),
            timing=dict(render=t1 - t0, fusion=t2 - t1, total=t2 - t0),
        )
        return SceneGraph(nodes, spatial_edges(nodes), extras=extras)


# ---------------------------------------------------------------------------------- export


def write_ply(graph: SceneGraph, path: str | Path) -> Path:
    """Write the graph's fused point cloud to a binary PLY with open3d.

    Vertices carry ``x y z`` (float), ``red green blue`` (uchar) and ``labels`` (int: node
    index, -1 unlabelled). A graph without a fused cloud (box-only builders) is written
    as the labelled box-surface samples of :func:`sgbench.graph.graph_points`.
    Written to a temporary file and renamed into place.
    """
    import open3d as o3d

    path = Path(path)
    if "points" in graph.extras:
        points = np.asarray(graph.extras["points"], dtype=np.float32).reshape(-1, 3)
        colors = np.asarray(graph.extras.get("colors", np.full((len(points), 3), 0.5)), dtype=np.float64)
        labels = np.asarray(graph.extras.get("labels", np.full(len(points), -1)), dtype=np.int32)
    else:
        from sgbench.graph import graph_points
        from sgbench.sim.colors import rgba

        points, labels = graph_points(graph)
        points = points.astype(np.float32)
        colors = np.array([rgba(graph.nodes[i].color)[:3] if graph.nodes[i].color in PALETTE else (0.5, 0.5, 0.5)
                           for i in labels]).reshape(-1, 3)
    pcd = o3d.t.geometry.PointCloud(o3d.core.Tensor(points))
    pcd.point.colors = o3d.core.Tensor(np.clip(np.round(colors * 255), 0, 255).astype(np.uint8).reshape(-1, 3))
    pcd.point.labels = o3d.core.Tensor(labels.astype(np.int32).reshape(-1, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.{os.getpid()}.tmp.ply")
    if not o3d.t.io.write_point_cloud(str(tmp), pcd, write_ascii=False):
        raise OSError(f"open3d could not write {tmp}")
    os.replace(tmp, path)
    return path
