"""Declarative task specs: the TOML files in ``tasks/``.

A spec says everything a scene is made of (room, coloured walls, furniture, obstacles,
the target object and its possible positions with their text commands, chair
configurations) and the episode rules (time limit, success thresholds). Units are
metres and radians; positions are in the map frame (see :mod:`sgbench.sim.geometry`).

Specs are validated strictly: an unknown field, an unknown colour or a target that
lies inside an obstacle fails with a :class:`TaskSpecError` naming the file and the
field, before any simulator is started.
"""

from __future__ import annotations

import hashlib
import json
import math
import sys
from functools import cached_property
from pathlib import Path
from typing import Annotated, Literal

from pydantic import AfterValidator, BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from sgbench.sim.colors import PALETTE
from sgbench.sim.geometry import FloorPlan, Footprint

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

Vec2 = Annotated[list[float], Field(min_length=2, max_length=2)]
Vec3 = Annotated[list[float], Field(min_length=3, max_length=3)]
Positive = Annotated[float, Field(gt=0)]


class TaskSpecError(ValueError):
    """A task spec that cannot be used; the message names the file and the field."""


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)  # nan/inf fail at their field


def _check_colour(value: str) -> str:
    if value not in PALETTE:
        raise ValueError(f"unknown colour {value!r}; known colours: {', '.join(sorted(PALETTE))}")
    return value


Colour = Annotated[str, AfterValidator(_check_colour), Field(description="a colour of sgbench.sim.colors.PALETTE")]

WALL_SIDES = ("north", "south", "east", "west")


class RoomSpec(_Strict):
    """The room: a rectangular floor from (0, 0) to ``size``, closed by four walls."""

    size: Vec2 = Field(description="inner floor (x width, y depth), metres")
    wall_height: Positive = 1.2
    wall_thickness: Positive = 0.1
    floor_color: Colour = "light-grey"
    walls: dict[Literal["north", "south", "east", "west"], Colour] = Field(
        default_factory=dict, description="colour per wall side; unnamed sides are white"
    )

    @field_validator("size")
    @classmethod
    def _positive_size(cls, value: list[float]) -> list[float]:
        if min(value) <= 0:
            raise ValueError("room size must be positive")
        return value

    def wall_color(self, side: str) -> str:
        return self.walls.get(side, "white")


class ObjectSpec(_Strict):
    """A static object standing on the floor: furniture or an obstacle.

    A ``box`` has a full ``extent`` (x, y, z) in its own frame, turned by ``yaw``; a
    ``cylinder`` has ``radius`` and ``height``. ``center`` is the (x, y) of the
    footprint's centre; the object rests on the floor.
    """

    id: str
    tag: str = Field(description="the object's class in words, as a scene graph names it")
    shape: Literal["box", "cylinder"]
    center: Vec2
    extent: Vec3 | None = None
    radius: Positive | None = None
    height: Positive | None = None
    yaw: float = 0.0
    color: Colour

    @model_validator(mode="after")
    def _shape_fields(self) -> "ObjectSpec":
        if self.shape == "box":
            if self.extent is None or self.radius is not None:
                raise ValueError("a box needs `extent` (and no `radius`)")
            if min(self.extent) <= 0:
                raise ValueError("extent must be positive")
        else:
            if self.radius is None or self.height is None or self.extent is not None:
                raise ValueError("a cylinder needs `radius` and `height` (and no `extent`)")
        return self

    @property
    def box_extent(self) -> tuple[float, float, float]:
        """Full extent (x, y, z) of the object's axis-aligned box in its own frame, metres."""
        if self.shape == "box":
            return tuple(self.extent)  # type: ignore[return-value]
        return (2 * self.radius, 2 * self.radius, self.height)  # type: ignore[operator]

    @property
    def footprint(self) -> Footprint:
        if self.shape == "cylinder":
            return Footprint("circle", tuple(self.center), radius=self.radius, name=self.id)
        return Footprint(
            "box", tuple(self.center), half_extent=(self.extent[0] / 2, self.extent[1] / 2), yaw=self.yaw, name=self.id
        )


class ChairModel(_Strict):
    """The shape shared by all chairs of a task: seat, backrest and four legs."""

    extent: Vec3 = [0.5, 0.5, 0.9]
    seat_height: Positive = 0.45


class ChairSpec(_Strict):
    """One chair of a chair configuration; the backrest is on the chair's -x side."""

    center: Vec2
    yaw: float = 0.0
    color: Colour


class TargetObjectSpec(_Strict):
    """The object to find (the paper's bowl): a short cylinder."""

    tag: str = "bowl"
    radius: Positive = 0.08
    height: Positive = 0.06
    color: Colour = "white"


class TargetSpec(_Strict):
    """One possible target placement and the text command that names it."""

    position: Vec3 = Field(description="(x, y, z) of the bottom centre of the target object")
    on: str | None = Field(default=None, description="id of the object the target rests on")
    command: str = Field(min_length=1)


class EpisodeSpec(_Strict):
    """Episode rules of the paper's Section III.B."""

    max_steps: Annotated[int, Field(gt=0)] = 512
    success_distance: Positive = 1.1
    success_angle_deg: Positive = 13.0
    start_distance: Vec2 = Field(default=[1.2, 3.0], description="default range of R, metres")
    start_heading_error: Vec2 = Field(default=[0.0, math.pi], description="default range of phi, radians")
    max_start_tries: Annotated[int, Field(gt=0)] = 2000


class PlacementSpec(_Strict):
    """How one object of the spec moves from layout to layout (protocol v2).

    Every placed object's *front* is its local -x side. Rules:

    - ``free``: anywhere in the room, its footprint at least ``margin`` metres off the
      walls, yaw uniform over ``yaw`` (radians; the spec's yaw when omitted);
    - ``against-wall``: its back (local +x side) against the wall that carries the colour
      ``wall``, its length (local y) along the wall, at a uniform position along it;
    - ``in-front-of``: in front of the object ``of``: ``distance`` metres ahead of its
      centre along its front, ``lateral`` metres to the side (both uniform over the ranges).
    """

    id: str
    rule: Literal["free", "against-wall", "in-front-of"]
    wall: Colour | None = None
    of: str | None = None
    distance: Vec2 = [1.2, 1.8]
    lateral: Vec2 = [-0.5, 0.5]
    yaw: Vec2 | None = None
    margin: Annotated[float, Field(ge=0)] = 0.0

    @model_validator(mode="after")
    def _rule_fields(self) -> "PlacementSpec":
        if self.rule == "against-wall" and self.wall is None:
            raise ValueError("rule 'against-wall' needs `wall` (the colour of the wall it stands against)")
        if self.rule == "in-front-of" and self.of is None:
            raise ValueError("rule 'in-front-of' needs `of` (the id of the object it stands in front of)")
        return self


class SpotsSpec(_Strict):
    """Where the target may rest on its carrier: redrawn every layout (protocol v2).

    ``x`` and ``y`` are ranges in the carrier's own frame (metres from its centre; -x is its
    front); the spots of one carrier keep ``min_separation`` metres apart.
    """

    x: Vec2
    y: Vec2
    min_separation: Annotated[float, Field(ge=0)] = 0.6


class ChairPlacement(_Strict):
    """The chairs of a layout (protocol v2): ``count`` (inclusive range) chairs of the given
    colours, each put where it blocks the most chair-free planner paths among candidates:
    ``candidate_paths`` paths from starts 2.0-3.0 m from a random target, ``candidate_spots``
    spots on them ``before_goal`` metres (along the path) before the goal region."""

    count: Annotated[list[int], Field(min_length=2, max_length=2)] = [0, 3]
    count_weights: list[Annotated[float, Field(ge=0)]] | None = Field(
        default=None, description="relative weight of each count in the range; uniform when omitted")
    colors: list[Colour] = Field(min_length=1)
    candidate_paths: Annotated[int, Field(gt=0)] = 64
    candidate_spots: Annotated[int, Field(gt=0)] = 160
    before_goal: Vec2 = [0.0, 1.0]


    @model_validator(mode="after")
    def _weights(self) -> "ChairPlacement":
        if not 0 <= self.count[0] <= self.count[1]:
            raise ValueError("count must be [low, high] with 0 <= low <= high")
        n = self.count[1] - self.count[0] + 1
        if self.count_weights is not None and (len(self.count_weights) != n or sum(self.count_weights) <= 0):
            raise ValueError(f"count_weights needs {n} weights (one per count in {self.count}) with a positive sum")
        return self


class LayoutsSpec(_Strict):
    """What varies between the layouts of a protocol-v2 task (see :mod:`sgbench.sim.layouts`)."""

    seed: int = Field(description="salt of the layout generator: layout k is drawn from hash(task, seed, k)")
    wall_colors: list[Colour] = Field(default_factory=list, description="colours drawn onto distinct walls")
    place: list[PlacementSpec] = Field(default_factory=list)
    spots: SpotsSpec | None = None
    chairs: ChairPlacement | None = None
    gap: Positive = Field(default=0.8, description="free gap (m) kept between placed footprints: the robot passes")
    max_tries: Annotated[int, Field(gt=0)] = 2000


class TaskSpec(_Strict):
    """A whole navigation task.

    A spec with ``layouts`` is a protocol-v2 task: it describes what varies, and
    :func:`sgbench.sim.layouts.make_layout` turns it and a layout id into a concrete spec
    (no ``layouts``, ``layout`` set to the id). A spec with neither is one of v1's fixed scenes.
    """

    name: str
    env_id: str = Field(description="Gymnasium id, e.g. sgbench/Pole-v0")
    description: str
    room: RoomSpec
    objects: list[ObjectSpec] = Field(default_factory=list)
    target_object: TargetObjectSpec = Field(default_factory=TargetObjectSpec)
    targets: list[TargetSpec] = Field(min_length=1)
    chair: ChairModel = Field(default_factory=ChairModel)
    chair_configs: list[list[ChairSpec]] = Field(default_factory=list)
    episode: EpisodeSpec = Field(default_factory=EpisodeSpec)
    layouts: LayoutsSpec | None = None
    layout: int | None = Field(default=None, description="the layout id of a concrete protocol-v2 layout")

    @model_validator(mode="after")
    def _consistent(self) -> "TaskSpec":
        ids = [o.id for o in self.objects]
        dupes = sorted({i for i in ids if ids.count(i) > 1})
        if dupes:
            raise ValueError(f"objects: duplicate ids {dupes}")
        if self.layouts is not None:
            for i, rule in enumerate(self.layouts.place):
                if rule.id not in ids:
                    raise _FieldError(("layouts", "place", i, "id"), f"no object with id {rule.id!r}; ids: {ids}")
                if rule.of is not None and rule.of not in ids:
                    raise _FieldError(("layouts", "place", i, "of"), f"no object with id {rule.of!r}; ids: {ids}")
                if rule.wall is not None and rule.wall not in self.layouts.wall_colors:
                    raise _FieldError(("layouts", "place", i, "wall"),
                                      f"no wall carries {rule.wall!r}; layouts.wall_colors: {self.layouts.wall_colors}")
            if len(self.layouts.wall_colors) > len(WALL_SIDES):
                raise _FieldError(("layouts", "wall_colors"), f"at most {len(WALL_SIDES)} walls")
        w, d = self.room.size
        by_id = {o.id: o for o in self.objects}
        for i, obj in enumerate(self.objects):
            if not (0 < obj.center[0] < w and 0 < obj.center[1] < d):
                raise _FieldError(("objects", i, "center"), f"{obj.center} is outside the room (0..{w}, 0..{d})")
        for i, target in enumerate(self.targets):
            loc = ("targets", i, "position")
            x, y, _ = target.position
            if not (0 < x < w and 0 < y < d):
                raise _FieldError(loc, f"{target.position} is outside the room (0..{w}, 0..{d})")
            if target.on is not None:
                if target.on not in by_id:
                    raise _FieldError(("targets", i, "on"), f"no object with id {target.on!r}; ids: {ids}")
                if not by_id[target.on].footprint.contains([x, y]):
                    raise _FieldError(loc, f"{target.position} is not on {target.on!r}")
            for obj in self.objects:
                if obj.id != target.on and obj.footprint.contains([x, y]):
                    raise _FieldError(loc, f"{target.position} is inside the obstacle {obj.id!r}")
            for c, config in enumerate(self.chair_configs):
                for k, chair in enumerate(config):
                    if self.chair_footprint(chair).contains([x, y]):
                        raise _FieldError(loc, f"{target.position} is inside chair_configs[{c}][{k}]")
        return self

    def chair_footprint(self, chair: ChairSpec, name: str = "chair") -> Footprint:
        ex, ey, _ = self.chair.extent
        return Footprint("box", tuple(chair.center), half_extent=(ex / 2, ey / 2), yaw=chair.yaw, name=name)

    def floor_plan(self, chair_config: int | None = None) -> FloorPlan:
        """The floor plan of the static scene, with the chairs of ``chair_config`` if given."""
        plan = FloorPlan(tuple(self.room.size), tuple(o.footprint for o in self.objects))
        if chair_config is not None and self.chair_configs:
            chairs = self.chair_configs[chair_config]
            plan = plan.with_footprints(self.chair_footprint(c, f"chair{k}") for k, c in enumerate(chairs))
        return plan

    @property
    def num_chair_configs(self) -> int:
        return max(1, len(self.chair_configs))

    @property
    def has_layouts(self) -> bool:
        """Whether this is a protocol-v2 task whose layouts vary."""
        return self.layouts is not None

    @cached_property
    def content_hash(self) -> str:
        """SHA-256 of the spec's content (not its formatting): 16 hex digits.

        ``layouts`` and ``layout`` count only when set, so v1's specs keep their hashes."""
        data = self.model_dump(mode="json")
        for key in ("layouts", "layout"):
            if data.get(key) is None:
                data.pop(key, None)
        blob = json.dumps(data, sort_keys=True).encode()
        return hashlib.sha256(blob).hexdigest()[:16]


class _FieldError(ValueError):
    def __init__(self, loc: tuple, msg: str):
        super().__init__(msg)
        self.loc = loc
        self.msg = msg


def _format_loc(loc: tuple) -> str:
    out = ""
    for part in loc:
        if isinstance(part, int):
            out += f"[{part}]"
        else:
            out += f".{part}" if out else str(part)
    return out or "(top level)"


def load_task_spec(path: str | Path) -> TaskSpec:
    """Read and validate a task spec TOML file.

    :raises TaskSpecError: naming ``path`` and the offending field.
    """
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text())
    except FileNotFoundError:
        raise TaskSpecError(f"{path}: no such task spec file") from None
    except UnicodeDecodeError as exc:
        raise TaskSpecError(f"{path}: not a text (UTF-8) TOML file ({exc.reason} at byte {exc.start}); "
                            f"give a task spec .toml") from None
    except IsADirectoryError:
        raise TaskSpecError(f"{path}: is a folder, not a task spec file") from None
    except tomllib.TOMLDecodeError as exc:
        raise TaskSpecError(f"{path}: not valid TOML: {exc}") from None
    try:
        return TaskSpec.model_validate(data)
    except ValidationError as exc:
        lines = []
        for err in exc.errors():
            ctx_err = (err.get("ctx") or {}).get("error")
            if isinstance(ctx_err, _FieldError):
                loc, msg = ctx_err.loc, ctx_err.msg
            else:
                loc, msg = err["loc"], err["msg"]
                if err["type"] == "extra_forbidden":
                    msg = "unknown field"
                msg = msg.removeprefix("Value error, ")
            lines.append(f"{path}: {_format_loc(tuple(loc))}: {msg}")
        raise TaskSpecError("\n".join(lines)) from None
