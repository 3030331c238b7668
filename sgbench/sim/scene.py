"""Builds the SAPIEN actors of a task spec inside a ManiSkill scene.

In v1's fixed scenes walls, furniture and obstacles never move: they are static actors.
The target object and the chairs change between episodes, so they are kinematic actors
that an episode moves into place; chairs not used by the episode's configuration are
parked far outside the room, where nothing can touch them.

A protocol-v2 task (a spec with ``layouts``) changes its scene every episode without
rebuilding it: its furniture and obstacles are kinematic too, each wall side has one box
per colour it may carry (``white`` and the spec's ``wall_colors``), and
:func:`place_layout` moves a concrete layout's actors into place and parks the rest.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import sapien
from mani_skill.envs.scene import ManiSkillScene
from mani_skill.utils.structs import Actor
from transforms3d.euler import euler2quat

from sgbench.sim.colors import rgba
from sgbench.sim.objects import wall_boxes
from sgbench.sim.spec import ChairSpec, ObjectSpec, TaskSpec

# a SAPIEN cylinder's axis is its local x; this turns it upright
_UPRIGHT = euler2quat(0.0, -np.pi / 2, 0.0)
PARKING = np.array([-50.0, -50.0])
"""Where unused chairs wait, map frame, metres: far outside every room."""


def _material(colour: str, roughness: float = 0.7) -> sapien.render.RenderMaterial:
    return sapien.render.RenderMaterial(base_color=list(rgba(colour)), roughness=roughness, metallic=0.0)


def _yaw_quat(yaw: float) -> list[float]:
    return list(euler2quat(0.0, 0.0, yaw))


@dataclass
class BuiltScene:
    """Handles to the actors an episode moves."""

    target: Actor
    chairs: dict[str, list[Actor]] = field(default_factory=dict)
    """Chair actors by colour, as many per colour as the busiest configuration needs."""
    static: list[Actor] = field(default_factory=list)
    objects: dict[str, Actor] = field(default_factory=dict)
    """Movable furniture and obstacles by id (protocol v2)."""
    walls: dict[tuple[str, str], Actor] = field(default_factory=dict)
    """Movable wall boxes by (side, colour) (protocol v2)."""


def _build_object(scene: ManiSkillScene, obj: ObjectSpec, kinematic: bool = False) -> Actor:
    builder = scene.create_actor_builder()
    mat = _material(obj.color)
    if obj.shape == "box":
        half = [e / 2 for e in obj.extent]
        local = sapien.Pose([0, 0, half[2]])
        builder.add_box_collision(pose=local, half_size=half)
        builder.add_box_visual(pose=local, half_size=half, material=mat)
    else:
        local = sapien.Pose([0, 0, obj.height / 2], _UPRIGHT)
        builder.add_cylinder_collision(pose=local, radius=obj.radius, half_length=obj.height / 2)
        builder.add_cylinder_visual(pose=local, radius=obj.radius, half_length=obj.height / 2, material=mat)
    builder.initial_pose = sapien.Pose([obj.center[0], obj.center[1], 0.0], _yaw_quat(obj.yaw))
    return builder.build_kinematic(name=obj.id) if kinematic else builder.build_static(name=obj.id)


def _build_wall(scene: ManiSkillScene, centre, extent, colour: str, name: str, kinematic: bool) -> Actor:
    builder = scene.create_actor_builder()
    half = [e / 2 for e in extent]
    builder.add_box_collision(half_size=half)
    builder.add_box_visual(half_size=half, material=_material(colour))
    builder.initial_pose = sapien.Pose(list(centre))
    return builder.build_kinematic(name=name) if kinematic else builder.build_static(name=name)


def _build_walls(scene: ManiSkillScene, spec: TaskSpec) -> list[Actor]:
    return [_build_wall(scene, centre, extent, spec.room.wall_color(side), f"wall-{side}", False)
            for side, (centre, extent) in wall_boxes(spec).items()]


def _build_floor(scene: ManiSkillScene, spec: TaskSpec) -> Actor:
    """A visual floor slab; the robot hangs on its root joints and needs no floor contact."""
    w, d = spec.room.size
    builder = scene.create_actor_builder()
    builder.add_box_visual(half_size=[w / 2 + 0.5, d / 2 + 0.5, 0.01], material=_material(spec.room.floor_color, 0.9))
    builder.initial_pose = sapien.Pose([w / 2, d / 2, -0.01])
    return builder.build_static(name="floor")


def _build_target(scene: ManiSkillScene, spec: TaskSpec) -> Actor:
    tgt = spec.target_object
    builder = scene.create_actor_builder()
    local = sapien.Pose([0, 0, tgt.height / 2], _UPRIGHT)
    builder.add_cylinder_collision(pose=local, radius=tgt.radius, half_length=tgt.height / 2)
    builder.add_cylinder_visual(pose=local, radius=tgt.radius, half_length=tgt.height / 2,
                                material=_material(tgt.color, 0.3))
    builder.initial_pose = sapien.Pose(list(spec.targets[0].position))
    return builder.build_kinematic(name="target")


def _build_chair(scene: ManiSkillScene, spec: TaskSpec, colour: str, name: str) -> Actor:
    """A chair from boxes: seat, backrest on the -x side, four legs; one box collision."""
    ex, ey, ez = spec.chair.extent
    seat_h = spec.chair.seat_height
    mat = _material(colour, 0.5)
    builder = scene.create_actor_builder()
    builder.add_box_collision(pose=sapien.Pose([0, 0, ez / 2]), half_size=[ex / 2, ey / 2, ez / 2])
    seat_t, leg = 0.05, 0.04
    builder.add_box_visual(pose=sapien.Pose([0, 0, seat_h - seat_t / 2]),
                           half_size=[ex / 2, ey / 2, seat_t / 2], material=mat)
    back_h = ez - seat_h
    builder.add_box_visual(pose=sapien.Pose([-ex / 2 + seat_t / 2, 0, seat_h + back_h / 2]),
                           half_size=[seat_t / 2, ey / 2, back_h / 2], material=mat)
    for sx in (-1, 1):
        for sy in (-1, 1):
            builder.add_box_visual(
                pose=sapien.Pose([sx * (ex / 2 - leg / 2), sy * (ey / 2 - leg / 2), (seat_h - seat_t) / 2]),
                half_size=[leg / 2, leg / 2, (seat_h - seat_t) / 2], material=mat)
    builder.initial_pose = sapien.Pose([PARKING[0], PARKING[1], 0.0])
    return builder.build_kinematic(name=name)


def build_scene(scene: ManiSkillScene, spec: TaskSpec) -> BuiltScene:
    """Add every actor of ``spec`` to ``scene`` (for a v2 task: of all its layouts)."""
    if spec.layouts is not None:
        return _build_layout_scene(scene, spec)
    static = [_build_floor(scene, spec), *_build_walls(scene, spec)]
    static += [_build_object(scene, obj) for obj in spec.objects]
    built = BuiltScene(target=_build_target(scene, spec), static=static)
    needed: dict[str, int] = {}
    for config in spec.chair_configs:
        for colour in {c.color for c in config}:
            needed[colour] = max(needed.get(colour, 0), sum(c.color == colour for c in config))
    _build_chairs(scene, spec, built, needed)
    return built


def _build_layout_scene(scene: ManiSkillScene, spec: TaskSpec) -> BuiltScene:
    built = BuiltScene(target=_build_target(scene, spec), static=[_build_floor(scene, spec)])
    colours = ["white", *(c for c in spec.layouts.wall_colors if c != "white")]
    for side, (centre, extent) in wall_boxes(spec).items():
        for colour in colours:
            built.walls[(side, colour)] = _build_wall(scene, centre, extent, colour, f"wall-{side}-{colour}", True)
    for obj in spec.objects:
        built.objects[obj.id] = _build_object(scene, obj, kinematic=True)
    chairs = spec.layouts.chairs
    if chairs is not None:
        _build_chairs(scene, spec, built, {colour: chairs.count[1] for colour in chairs.colors})
    _park(list(built.walls.values()))
    return built


def _park(actors: list[Actor], first: int = 0) -> None:
    for k, actor in enumerate(actors):
        actor.set_pose(sapien.Pose([PARKING[0] - 12.0 * (first + k), PARKING[1] - 12.0, 0.0]))


def place_layout(built: BuiltScene, layout: TaskSpec) -> None:
    """Move the actors of a v2 scene to the concrete ``layout`` (walls, furniture,
    obstacles; chairs: :func:`place_chairs`)."""
    boxes = wall_boxes(layout)
    parked = []
    for (side, colour), actor in built.walls.items():
        if layout.room.wall_color(side) == colour:
            actor.set_pose(sapien.Pose(list(boxes[side][0])))
        else:
            parked.append(actor)
    _park(parked)
    for obj in layout.objects:
        built.objects[obj.id].set_pose(sapien.Pose([obj.center[0], obj.center[1], 0.0], _yaw_quat(obj.yaw)))


def _build_chairs(scene: ManiSkillScene, spec: TaskSpec, built: BuiltScene, needed: dict[str, int]) -> None:
    for colour, count in sorted(needed.items()):
        built.chairs[colour] = [_build_chair(scene, spec, colour, f"chair-{colour}-{k}") for k in range(count)]


def place_chairs(built: BuiltScene, chairs: list[ChairSpec]) -> None:
    """Move the chairs of one configuration into place and park the rest."""
    used = {colour: 0 for colour in built.chairs}
    for chair in chairs:
        actor = built.chairs[chair.color][used[chair.color]]
        used[chair.color] += 1
        actor.set_pose(sapien.Pose([chair.center[0], chair.center[1], 0.0], _yaw_quat(chair.yaw)))
    parked = 0
    for colour, actors in built.chairs.items():
        for actor in actors[used[colour]:]:
            actor.set_pose(sapien.Pose([PARKING[0] - 2.0 * parked, PARKING[1], 0.0]))
            parked += 1
