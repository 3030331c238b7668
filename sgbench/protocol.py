"""The standard success-rate protocol: frozen episode sets, metrics and their version.

An **episode set** is committed data beside the task spec (``tasks/<task>.episodes.json``)
and regenerable from its recorded generator seed (``sgbench episodes --task T``). Every
episode fixes the target placement, the chair configuration, the start distance R (m),
the heading error phi (rad) and the admissible start pose (x, y, yaw; map frame), and has
an id. Everything random inside an episode (the noisy builder's detections, a random
agent's actions) is drawn from a generator seeded by :func:`episode_seed` of that id, so a
result never depends on the number of workers or their order.

Design: the start distances are the levels ``DISTANCE_LEVELS`` (m): the paper reports
success at 2.0, 2.4 and 3.0 m. The issue asked for 0.5 m at the low end, but no
admissible pose exists there in these scenes (every bowl sits 0.5 m behind its table's
front edge and the robot's footprint radius is 0.34 m, so its centre stays >= 0.84 m from
a bowl in front of a table); the lowest level is 1.0 m. Target placements and chair
configurations are balanced: every level holds every (target, configuration) pair equally
often, and heading errors are stratified over [0, pi] within each level.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from sgbench.sim.episode import DISTANCE_LEVELS, StartPoseError, sample_start_pose
from sgbench.sim.robot import ROBOT_RADIUS
from sgbench.sim.spec import TaskSpec
from sgbench.sim.tasks import TASKS_DIR, get_task_spec

PROTOCOL_VERSION = "1"
"""The paper's fixed scenes. Bumped whenever episode sets, success rules or metrics change:
records of different versions are never compared."""
PROTOCOL_V2 = "2"
"""Layouts that vary (:mod:`sgbench.sim.layouts`), train / val / test splits on disjoint layouts."""
PROTOCOL_VERSIONS = (PROTOCOL_VERSION, PROTOCOL_V2)
EVAL_SPLITS = ("val", "test")
"""The splits with frozen episode sets; ``train`` layouts are for training only."""
V2_LAYOUTS = {"val": 40, "test": 50}
"""Layouts per frozen v2 set: the first ids of the split's range, one episode per distance level each
(val 240 episodes on 40 layouts, test 300 on 50)."""
GENERATOR_SEEDS_V2 = {"pole": 20261216, "two-wall": 20261217, "random-chairs": 20261218}

SCORING_MARGIN = 0.25
"""Metres beyond the success distance that a start must lie for its episode to be *scored*: an
episode that starts inside the success distance is won by turning on the spot (the ``spin``
agent), so it says nothing about finding the goal. Protocol v2's verdicts and headline numbers
count scored episodes only (its 1.0 m starts are not; 1.5 m and beyond are, with a 1.1 m
success distance). Protocol v1 stays the paper's: its boards count every episode and flag its
unscored starts."""


def min_scored_distance(success_distance: float) -> float:
    """The start distance (m) an episode must exceed to be scored (:data:`SCORING_MARGIN`)."""
    return float(success_distance) + SCORING_MARGIN


def is_scored(start_distance, success_distance: float):
    """Whether episodes starting ``start_distance`` m from the goal are scored (array-friendly)."""
    return np.asarray(start_distance, dtype=float) > min_scored_distance(success_distance) + 1e-9


def success_distance_of(task: str, protocol: str | int = PROTOCOL_V2) -> float:
    """The task's success distance (m); the default 1.1 m for a task this checkout does not know."""
    try:
        return float(get_task_spec(task, int(protocol)).episode.success_distance)
    except (ValueError, KeyError, OSError):
        from sgbench.sim.spec import EpisodeSpec

        return float(EpisodeSpec().success_distance)


def scored_episodes(frame):
    """The records of ``frame`` (a DataFrame of episode records, any protocols and tasks) that count,
    as the boards count them: on protocol v2 the episodes whose start lies beyond the task's success
    distance plus :data:`SCORING_MARGIN` (m); every episode on v1."""
    if "start_distance" not in frame:
        return frame
    keep = np.ones(len(frame), dtype=bool)
    v2 = (frame["protocol_version"].astype(str) == str(PROTOCOL_V2)).to_numpy()
    for task in frame.loc[v2, "task"].unique():
        rows = v2 & (frame["task"] == task).to_numpy()
        keep[rows] = is_scored(frame.loc[rows, "start_distance"], success_distance_of(str(task)))
    return frame[keep]


MIN_EPISODES = 300
GENERATOR_SEEDS = {"pole": 20250301, "two-wall": 20250302, "random-chairs": 20250303}
"""The recorded seeds the shipped episode sets were generated from."""


class ProtocolError(ValueError):
    """An episode set, record store or run that does not match the protocol."""


def episode_seed(episode_id: str) -> int:
    """The seed (0 <= s < 2**31) of everything random in episode ``episode_id``."""
    return int.from_bytes(hashlib.sha256(episode_id.encode()).digest()[:4], "little") & 0x7FFFFFFF


@dataclass(frozen=True)
class Episode:
    id: str
    seed: int
    target_index: int
    chair_config: int | None
    distance: float
    heading_error: float
    start_pose: tuple[float, float, float]
    layout: int | None = None
    """Protocol v2: the layout id (:func:`sgbench.sim.layouts.make_layout`); ``None`` in v1."""

    @property
    def reset_options(self) -> dict:
        out = dict(target_index=self.target_index, chair_config=self.chair_config, start_pose=list(self.start_pose))
        if self.layout is not None:
            out["layout"] = self.layout
        return out


@dataclass(frozen=True)
class EpisodeSet:
    task: str
    protocol_version: str
    task_spec_hash: str
    generator_seed: int
    distance_levels: tuple[float, ...]
    episodes: tuple[Episode, ...]
    split: str | None = None
    """Protocol v2: ``val`` or ``test``; ``None`` in v1."""

    def __len__(self) -> int:
        return len(self.episodes)

    @property
    def content_hash(self) -> str:
        return hashlib.sha256(_dumps(self).encode()).hexdigest()[:16]


def _dumps(episode_set: EpisodeSet) -> str:
    """The set as JSON; v2's fields (``split``, ``layout``) only where set, so v1's sets keep their bytes and hashes."""
    data = asdict(episode_set)
    data["episodes"] = [{k: v for k, v in asdict(e).items() if not (k == "layout" and v is None)}
                        for e in episode_set.episodes]
    if data["split"] is None:
        data.pop("split")
    return json.dumps(data, indent=1, sort_keys=True)


def check_split(protocol: str, split: str | None) -> str | None:
    """The split of an episode set: ``None`` for v1, ``val``/``test`` (default ``test``) for v2."""
    if protocol == PROTOCOL_VERSION:
        if split not in (None, "test"):
            raise ProtocolError(f"protocol 1 has one episode set per task (the paper's scenes): no split {split!r}; "
                                f"splits are protocol 2's (--protocol 2 --split val|test)")
        return None
    split = "test" if split is None else split
    if split not in EVAL_SPLITS:
        raise ProtocolError(f"unknown split {split!r} for evaluation; valid: {', '.join(EVAL_SPLITS)} "
                            f"(train layouts are for training only)")
    return split


def generate_episode_set(task: str, seed: int | None = None, levels=DISTANCE_LEVELS,
                         min_episodes: int = MIN_EPISODES, protocol: str = PROTOCOL_VERSION,
                         split: str | None = None) -> EpisodeSet:
    """Generate a task's episode set from ``seed`` (default: its recorded seed).

    Protocol 2 (``split`` ``val`` or ``test``): the first ``V2_LAYOUTS[split]`` layouts of the
    split's range, one episode per distance level on each; targets rotate so that every level
    holds every target equally often (up to one); heading errors are stratified over [0, pi]
    within each level; a start pose is redrawn until the oracle's planner reaches the target.
    """
    protocol = str(protocol)
    if protocol == PROTOCOL_V2:
        return _generate_v2(task, seed, levels, check_split(protocol, split))
    spec: TaskSpec = get_task_spec(task)
    seed = GENERATOR_SEEDS.get(spec.name, 0) if seed is None else seed
    configs = list(range(len(spec.chair_configs))) if spec.chair_configs else [None]
    pairs = [(t, c) for t in range(len(spec.targets)) for c in configs]
    repeats = math.ceil(min_episodes / (len(levels) * len(pairs)))
    order = np.random.default_rng(seed)
    episodes = []
    for level in levels:
        cells = [p for p in pairs for _ in range(repeats)]
        strata = order.permutation(len(cells))  # which heading stratum each cell gets
        for k, (target_index, chair_config) in enumerate(cells):
            eid = f"{spec.name}-{len(episodes):04d}"
            s = episode_seed(f"{spec.name}/{eid}/{seed}")
            rng = np.random.RandomState(s)
            phi = float((strata[k] + rng.uniform()) / len(cells) * math.pi)
            plan = spec.floor_plan(chair_config)
            try:
                start = sample_start_pose(plan, spec.targets[target_index].position[:2], level, phi, rng,
                                          ROBOT_RADIUS, spec.episode.max_start_tries)
            except StartPoseError as exc:
                raise ProtocolError(f"task {spec.name!r}: distance level {level} m is not admissible for target "
                                    f"{target_index} (chair configuration {chair_config}): {exc}") from None
            episodes.append(Episode(eid, episode_seed(eid), target_index, chair_config, float(level), phi,
                                    (round(start.x, 6), round(start.y, 6), round(start.yaw, 6))))
    return EpisodeSet(spec.name, PROTOCOL_VERSION, spec.content_hash, seed, tuple(levels), tuple(episodes))


def _generate_v2(task: str, seed: int | None, levels, split: str) -> EpisodeSet:
    from sgbench.sim.layouts import LAYOUT_SPLITS

    spec: TaskSpec = get_task_spec(task, 2)
    if not spec.has_layouts:
        raise ProtocolError(f"task {spec.name!r}: a protocol-2 task needs [layouts] in its spec")
    seed = GENERATOR_SEEDS_V2.get(spec.name, 0) if seed is None else seed
    first = LAYOUT_SPLITS[split][0]
    layouts = [first + j for j in range(V2_LAYOUTS[split])]
    episodes = _v2_episodes(spec, layouts, seed, levels, f"{spec.name}-{split}")
    return EpisodeSet(spec.name, PROTOCOL_V2, spec.content_hash, seed, tuple(levels), episodes, split)


def _v2_episodes(spec: TaskSpec, layouts: list[int], seed: int, levels, prefix: str) -> tuple[Episode, ...]:
    """One episode per distance level on each layout (the frozen sets' recipe; ids ``<prefix>-NNNN``)."""
    from sgbench.planning.grid import planner_for
    from sgbench.sim.layouts import make_layout

    order = np.random.default_rng(seed)
    episodes = []
    for i, level in enumerate(levels):
        strata = order.permutation(len(layouts))
        for j, layout_id in enumerate(layouts):
            layout = make_layout(spec, layout_id)
            target_index = (j + i) % len(layout.targets)
            chair_config = 0 if layout.chair_configs else None
            eid = f"{prefix}-{len(episodes):04d}"
            rng = np.random.RandomState(episode_seed(f"{spec.name}/{eid}/{seed}"))
            phi = float((strata[j] + rng.uniform()) / len(layouts) * math.pi)
            plan = layout.floor_plan(chair_config)
            planner = planner_for(layout, chair_config)
            target_xy = layout.targets[target_index].position[:2]
            for _ in range(50):
                try:
                    start = sample_start_pose(plan, target_xy, level, phi, rng, ROBOT_RADIUS,
                                              spec.episode.max_start_tries)
                except StartPoseError as exc:
                    raise ProtocolError(f"task {spec.name!r}, layout {layout_id}: distance level {level} m is not "
                                        f"admissible for target {target_index}: {exc}") from None
                if planner.is_reachable((start.x, start.y), target_index):
                    break
            else:
                raise ProtocolError(f"task {spec.name!r}, layout {layout_id}: no reachable start at {level} m "
                                    f"from target {target_index}")
            episodes.append(Episode(eid, episode_seed(eid), target_index, chair_config, float(level), phi,
                                    (round(start.x, 6), round(start.y, 6), round(start.yaw, 6)), layout_id))
    return tuple(episodes)


def fresh_split_label(split: str, k: int, seed: int) -> str:
    """The split its records carry for ``k`` fresh layouts of ``split``'s range drawn with ``seed``:
    e.g. ``test-fresh20-seed0``; never ``val`` or ``test``, so they never land on a frozen board."""
    return f"{split}-fresh{int(k)}-seed{int(seed)}"


def is_fresh_split(label) -> bool:
    """Whether a records split label is a fresh set's (:func:`fresh_split_label`): its own board."""
    import re

    return isinstance(label, str) and re.fullmatch(r"(val|test)-fresh\d+-seed\d+", label) is not None


def fresh_episode_set(task: str, k: int, seed: int = 0, split: str = "test", levels=DISTANCE_LEVELS) -> EpisodeSet:
    """An episode set on ``k`` layouts drawn (with ``seed``) from ``split``'s id range but outside its
    frozen set, made as the frozen sets are (one episode per distance level on each). Seeded: the
    same (task, k, seed, split) always gives the same episodes. Its ``split`` is
    :func:`fresh_split_label`'s."""
    from sgbench.sim.layouts import LAYOUT_SPLITS

    spec: TaskSpec = get_task_spec(task, 2)
    if not spec.has_layouts:
        raise ProtocolError(f"task {spec.name!r} has one fixed scene (protocol 1): there are no fresh layouts; "
                            f"fresh layouts are protocol 2's (--protocol 2)")
    split = check_split(PROTOCOL_V2, split)
    if isinstance(k, bool) or not isinstance(k, int) or k < 1:
        raise ProtocolError(f"--fresh-layouts must be a whole number of at least 1, got {k!r}")
    start, stop = LAYOUT_SPLITS[split]
    pool = stop - (start + V2_LAYOUTS[split])
    if k > pool:
        raise ProtocolError(f"--fresh-layouts {k}: the {split} range holds {pool} layouts outside its frozen set")
    rng = np.random.default_rng([GENERATOR_SEEDS_V2.get(spec.name, 0), int(seed), 1])
    layouts = sorted(int(v) for v in start + V2_LAYOUTS[split] + rng.choice(pool, size=k, replace=False))
    label = fresh_split_label(split, k, seed)
    episodes = _v2_episodes(spec, layouts, int(rng.integers(2**31 - 1)), levels, f"{spec.name}-{label}")
    return EpisodeSet(spec.name, PROTOCOL_V2, spec.content_hash, int(seed), tuple(levels), episodes, label)


def episode_set_path(task: str, protocol: str = PROTOCOL_VERSION, split: str | None = None) -> Path:
    """Where a task's episode set lies. A task name: v1 ``tasks/<task>.episodes.json``, v2
    ``tasks/v2/<task>.<split>.episodes.json``. A spec file (``path/to/my.toml``): beside it,
    ``path/to/my.episodes.json`` (v1) or ``path/to/my.<split>.episodes.json`` (v2)."""
    if str(task).endswith(".toml"):
        spec = Path(task)
        folder, stem = spec.parent, spec.stem
    else:
        folder, stem = (TASKS_DIR / "v2" if str(protocol) == PROTOCOL_V2 else TASKS_DIR), str(task)
    if str(protocol) == PROTOCOL_V2:
        return folder / f"{stem}.{split}.episodes.json"
    return folder / f"{stem}.episodes.json"


def write_episode_set(episode_set: EpisodeSet, path: Path | None = None) -> Path:
    """Write atomically (temporary file, then rename)."""
    path = Path(path) if path else episode_set_path(episode_set.task, episode_set.protocol_version, episode_set.split)
    tmp = path.with_suffix(path.suffix + ".tmp")
    tmp.write_text(_dumps(episode_set) + "\n")
    os.replace(tmp, path)
    return path


def _set_owner(task: str, spec, protocol: str) -> str:
    """What names a task's episode set (:func:`episode_set_path`): a spec file's own path (its set lies
    beside it), unless it is a built-in task's spec word for word (then the built-in's name)."""
    if not str(task).endswith(".toml"):
        return spec.name
    from sgbench.sim.tasks import BUILTIN_TASKS

    if spec.name in BUILTIN_TASKS and get_task_spec(spec.name, int(protocol)).content_hash == spec.content_hash:
        return spec.name
    return str(task)


def load_episode_set(task: str, path: Path | None = None, protocol: str = PROTOCOL_VERSION,
                     split: str | None = None) -> EpisodeSet:
    """Load and check a task's committed episode set against the protocol and the spec."""
    protocol = str(protocol)
    split = check_split(protocol, split)
    spec = get_task_spec(task, int(protocol))
    named = _set_owner(task, spec, protocol)
    path = Path(path) if path else episode_set_path(named, protocol, split)
    flags = f" --protocol 2 --split {split}" if split else ""
    if not path.exists():
        raise ProtocolError(f"{path}: no episode set for task {spec.name!r}; make one with "
                            f"`sgbench episodes --task {named}{flags}`")
    data = json.loads(path.read_text())
    if data.get("protocol_version") != protocol:
        raise ProtocolError(f"{path}: episode set of protocol version {data.get('protocol_version')!r}, "
                            f"expected {protocol!r}")
    if data.get("split") != split:
        raise ProtocolError(f"{path}: an episode set of split {data.get('split')!r}, expected {split!r}")
    if data.get("task_spec_hash") != spec.content_hash:
        raise ProtocolError(f"{path}: made for another version of the task spec (hash {data.get('task_spec_hash')}, "
                            f"spec now {spec.content_hash}); regenerate it with `sgbench episodes --task {named}"
                            f"{flags}` and bump the protocol version")
    episodes = tuple(Episode(**{**e, "start_pose": tuple(e["start_pose"])}) for e in data["episodes"])
    return EpisodeSet(data["task"], data["protocol_version"], data["task_spec_hash"], data["generator_seed"],
                      tuple(data["distance_levels"]), episodes, data.get("split"))


# ---------------------------------------------------------------------------- metrics
def wilson_interval(successes: int, n: int, z: float = 1.959964) -> tuple[float, float]:
    """95% Wilson score interval of a success rate."""
    if n == 0:
        return (0.0, 1.0)
    p = successes / n
    denom = 1 + z * z / n
    centre = (p + z * z / (2 * n)) / denom
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denom
    return (max(0.0, centre - half), min(1.0, centre + half))


def spl(success: bool, shortest: float, taken: float) -> float:
    """Success weighted by path length (Anderson et al., 2018): S * l / max(p, l)."""
    if not success:
        return 0.0
    if shortest <= 0:
        return 1.0
    return shortest / max(taken, shortest)


# ---------------------------------------------------------------------------- subsets
_GOLDEN = 0.6180339887498949


def _stratified_order(episodes: list, limit: int | None = None) -> list:
    """``episodes`` (the first ``limit`` of them) in an order whose every prefix is a
    stratified sample of the set.

    Greedy, one episode at a time, from the cell (start distance, layout, target, chair
    configuration) that keeps these shares closest to the whole set's, in this order of
    priority: the start distance; the layout within it; the layout overall; the (target,
    chair configuration) pair overall and within the distance. Inside the cell, the episode
    whose heading error (its quantile among the distance's episodes) is nearest to the next
    point of a golden-ratio sequence, so headings spread over [0, pi] at every distance.
    """
    from collections import Counter, defaultdict

    def dist(e):
        return float(e.distance)

    def layout(e):
        value = getattr(e, "layout", None)
        return -1 if value is None else int(value)

    def pair(e):
        return (e.target_index, -1 if e.chair_config is None else e.chair_config)

    keys = {"d": lambda e: dist(e), "dl": lambda e: (dist(e), layout(e)), "l": layout,
            "p": pair, "dp": lambda e: (dist(e), pair(e))}
    size = {k: Counter(f(e) for e in episodes) for k, f in keys.items()}
    quantile = {}
    for d in size["d"]:
        level = sorted((e for e in episodes if dist(e) == d), key=lambda e: (e.heading_error, e.id))
        quantile.update({e.id: (i + 0.5) / len(level) for i, e in enumerate(level)})
    cells: dict = defaultdict(list)
    for e in episodes:
        cells[(dist(e), layout(e), pair(e))].append(e)
    taken = {k: Counter() for k in keys}
    distances = sorted(size["d"])
    order = []
    for _ in range(len(episodes) if limit is None else min(limit, len(episodes))):
        def share(cell):
            e = cells[cell][0]
            return tuple((taken[k][f(e)] + 1) / size[k][f(e)] for k, f in keys.items()) + (cell,)

        cell = min((c for c in cells if cells[c]), key=share)
        d = cell[0]
        u = (distances.index(d) * _GOLDEN + taken["d"][d] * _GOLDEN) % 1.0
        pick = min(cells[cell], key=lambda e: (abs(quantile[e.id] - u), e.id))
        cells[cell].remove(pick)
        for k, f in keys.items():
            taken[k][f(pick)] += 1
        order.append(pick)
    return order


def representative_subset(episodes, k: int) -> list:
    """``k`` episodes of ``episodes`` that stand for the whole set: stratified over the start
    distance, then the layout (where episodes have a ``layout``), then the (target, chair
    configuration) pair, each in proportion to its share of the set, and spread over the
    heading error (see :func:`_stratified_order`). Deterministic: the same ``k`` always gives the same episodes, and a smaller
    ``k``'s episodes are among a larger one's (a run extended to more episodes keeps its
    records). Returned in the set's order.

    :raises ValueError: for ``k`` < 1 or more than the set holds.
    """
    episodes = list(episodes)
    if isinstance(k, bool) or not isinstance(k, (int, np.integer)):
        raise ValueError(f"--episodes must be a whole number, got {k!r}")
    if k < 1:
        raise ValueError(f"--episodes must be at least 1, got {k}; leave it out to run the whole set of "
                         f"{len(episodes)} episodes")
    if k > len(episodes):
        raise ValueError(f"--episodes {k}: the episode set has only {len(episodes)} episodes; give at most "
                         f"{len(episodes)}, or leave it out to run them all")
    chosen = {e.id for e in _stratified_order(episodes, int(k))}
    return [e for e in episodes if e.id in chosen]
