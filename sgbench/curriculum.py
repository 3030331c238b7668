"""The SGN-CIRL curriculum: start distance R and heading error phi grow with the success rate.

The paper's rule (Section III): the difficulty is the pair (R, phi). When the success
rate over the last ``window`` (30) non-imitation episodes exceeds ``threshold`` (85%)
and phi is below its maximum, phi += ``phi_step``; "otherwise, phi is set to zero, and R
is increased". The sentence has two readings, both here (``rule``):

- ``"phi-then-r"`` (this class's default): "otherwise" is "phi at its maximum": with the window
  passed and phi at its maximum, phi resets to 0 and R += ``r_step`` (up to ``r_max``; at
  (r_max, phi_max) the level stays); a window that fails changes nothing;
- ``"literal"``: "otherwise" is everything else: a full window that fails also resets phi
  to 0 and grows R (at ``r_max``: phi to 0 only), so R grows every ``window`` policy episodes
  whatever the success rate. ``sac-cirl``'s standard (``baselines/sac-cirl.toml``
  ``curriculum_rule``, chosen on val).

The levels: R = ``r_start`` + k ``r_step`` (k = 0 .. while R <= ``r_max``), phi =
``phi_start`` + j ``phi_step`` (up to ``phi_max``). The standard (``baselines/sac-cirl.toml``
``[curriculum]``) is R 1.0 to 3.0 m in 0.5 m steps and phi 0 to 180 degrees in 60 degree
steps: 5 x 4 = 20 levels. The authors' code writes the start distance as a base of 1.2 m
plus a radius term that grows from 0 by 4/60 m, and phi in pi/6 steps: here that is
``r_start`` = 1.2, ``r_step`` = 4/60, ``phi_step`` = pi/6 (``sgbench.training.config``'s
``curriculum_start`` / ``curriculum_steps`` = ``"authors"``).

``replay_every`` (0: off; the authors' code: 5): every ``replay_every``-th reset plays an
easier task instead of the level: the radius term (R - ``r_start``) and phi (phi -
``phi_start``) each scaled by its own U(0, 1) draw, seeded by (run seed, episode index).
Replays never enter the window (ours: the authors' code does not say; a replay is not
played at the level the window judges).

Choices of this implementation (recorded in ``baselines/sac-cirl.toml`` and ``baselines/dagger.toml``):

- time-outs (and collisions) count as failures: the authors' code lost time-outs from
  the window, a bug;
- demonstration (imitation) episodes never enter the window;
- the window is emptied on every level change (``clear_on_change``), so each level is
  judged on ``window`` episodes played at that level; with ``clear_on_change=False`` the
  window rolls on across levels.

:class:`CurriculumWrapper` is the Gymnasium side: it passes ``start_distance`` and
``heading_error`` in the reset options, seeds each reset from (seed, episode index) so
runs resume exactly, records each finished episode and reports the level in ``info``.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import asdict, dataclass

import gymnasium as gym
import numpy as np


@dataclass(frozen=True)
class CurriculumConfig:
    """The levels and the window (lengths in metres, angles in radians).

    The class defaults (R from 1.25 m in 0.25 m steps, phi in pi/6 steps) are not what an agent
    trains with: training reads its baseline file's ``[curriculum]`` table (sac-cirl and dagger:
    R 1.0 to 3.0 m by 0.5 m, phi 0 to pi by pi/3)."""

    r_start: float = 1.25
    r_step: float = 0.25
    r_max: float = 3.0
    phi_start: float = 0.0
    phi_step: float = math.pi / 6
    phi_max: float = math.pi
    window: int = 30
    threshold: float = 0.85
    clear_on_change: bool = True

    @classmethod
    def from_dict(cls, data: dict | None) -> "CurriculumConfig":
        data = dict(data or {})
        for key in ("phi_start", "phi_step", "phi_max"):  # "<key>_deg": the same in degrees
            if f"{key}_deg" in data:
                data[key] = math.radians(float(data.pop(f"{key}_deg")))
        unknown = set(data) - set(cls.__dataclass_fields__)
        if unknown:
            raise ValueError(f"unknown curriculum options {sorted(unknown)}; valid: {sorted(cls.__dataclass_fields__)}")
        return cls(**data)


RULES = ("phi-then-r", "literal")
"""The two readings of the paper's rule (the module's docstring)."""


class Curriculum:
    """The level (R, phi) and the success window; ``state_dict``/``load_state_dict`` for resume.

    :param rule: ``"phi-then-r"`` (R grows only after a passed window at phi's maximum) or
        ``"literal"`` (R grows after every full window that does not raise phi).
    :param replay_every: every ``replay_every``-th reset (episode index ``replay_every - 1``,
        ``2 replay_every - 1``, ...) is an easier replay (:meth:`start`); 0: never.

    ``rule`` and ``replay_every`` are not part of :class:`CurriculumConfig` (whose fields a
    checkpoint's sidecar records as ``curriculum_config``): a training run sets them from its
    ``[hyper]`` table (``curriculum_rule``, ``easier_replays``), which its sidecar records.
    """

    def __init__(self, config: CurriculumConfig | None = None, rule: str = "phi-then-r", replay_every: int = 0):
        self.config = config or CurriculumConfig()
        c = self.config
        if c.r_step <= 0 or c.phi_step <= 0 or c.window <= 0:
            raise ValueError("curriculum steps and window must be positive")
        if rule not in RULES:
            raise ValueError(f"curriculum rule must be one of {RULES}, got {rule!r}")
        if int(replay_every) != replay_every or replay_every < 0 or replay_every == 1:
            raise ValueError(f"easier replays every N-th reset need N = 0 (off) or an integer >= 2, got {replay_every!r}")
        self.rule = rule
        self.replay_every = int(replay_every)
        self.r_levels = int(math.floor((c.r_max - c.r_start) / c.r_step + 1e-6))
        self.phi_levels = int(math.floor((c.phi_max - c.phi_start) / c.phi_step + 1e-6))
        self.r_index = 0
        self.phi_index = 0
        self.results: deque[bool] = deque(maxlen=c.window)
        self.changes = 0

    # ------------------------------------------------------------------ level
    @property
    def distance(self) -> float:
        return min(self.config.r_start + self.r_index * self.config.r_step, self.config.r_max)

    @property
    def heading_error(self) -> float:
        return min(self.config.phi_start + self.phi_index * self.config.phi_step, self.config.phi_max)

    @property
    def level(self) -> tuple[float, float]:
        return self.distance, self.heading_error

    @property
    def level_index(self) -> int:
        """A single increasing number: r_index * (phi levels + 1) + phi_index."""
        return self.r_index * (self.phi_levels + 1) + self.phi_index

    @property
    def at_max(self) -> bool:
        return self.r_index >= self.r_levels and self.phi_index >= self.phi_levels

    @property
    def success_rate(self) -> float:
        return sum(self.results) / len(self.results) if self.results else 0.0

    def is_replay(self, episode_index: int) -> bool:
        """Whether the reset of episode ``episode_index`` (0-based) is an easier replay."""
        return self.replay_every > 0 and (int(episode_index) + 1) % self.replay_every == 0

    def start(self, seed: int, episode_index: int) -> tuple[float, float, bool]:
        """``(R, phi, replay)`` to reset episode ``episode_index`` of the run seeded ``seed`` at:
        the level, or for an easier replay (:meth:`is_replay`) R = r_start + u (R - r_start)
        and phi = phi_start + v (phi - phi_start), u and v ~ U(0, 1) drawn from (seed, episode
        index), so a resumed run replays the same tasks."""
        distance, heading = self.level
        if not self.is_replay(episode_index):
            return distance, heading, False
        u, v = np.random.default_rng([int(seed), int(episode_index), 0x5EA]).random(2)
        c = self.config
        return (c.r_start + float(u) * (distance - c.r_start), c.phi_start + float(v) * (heading - c.phi_start), True)

    # ------------------------------------------------------------------ the rule
    def record(self, success: bool, demo: bool = False, replay: bool = False) -> bool:
        """Count one finished episode (time-outs and collisions are ``success=False``).

        Demonstration episodes and easier replays (``replay``) are ignored. Returns True when
        the level changed.
        """
        if demo or replay:
            return False
        self.results.append(bool(success))
        if len(self.results) < self.config.window:
            return False
        passed = self.success_rate > self.config.threshold
        if not passed and self.rule == "phi-then-r":
            return False
        if passed and self.phi_index < self.phi_levels:
            self.phi_index += 1
        elif self.r_index < self.r_levels:
            self.phi_index = 0
            self.r_index += 1
        elif not passed and self.phi_index > 0:  # literal, at r_max: phi to zero, R stays
            self.phi_index = 0
        else:
            return False  # the hardest level passed (or, literal, failed at (r_max, phi 0)): stay
        self.changes += 1
        if self.config.clear_on_change:
            self.results.clear()
        return True

    # ------------------------------------------------------------------ resume
    def state_dict(self) -> dict:
        state = dict(config=asdict(self.config), r_index=self.r_index, phi_index=self.phi_index,
                     results=[bool(r) for r in self.results], changes=self.changes)
        if (self.rule, self.replay_every) != ("phi-then-r", 0):  # the default's state stays as it was
            state.update(rule=self.rule, replay_every=self.replay_every)
        return state

    def load_state_dict(self, state: dict) -> None:
        if CurriculumConfig(**state["config"]) != self.config:
            raise ValueError(f"curriculum state was saved with {state['config']}, this run uses {asdict(self.config)}")
        saved = (state.get("rule", "phi-then-r"), int(state.get("replay_every", 0)))
        if saved != (self.rule, self.replay_every):
            raise ValueError(f"curriculum state was saved with rule={saved[0]!r}, replay_every={saved[1]}; this run "
                             f"uses rule={self.rule!r}, replay_every={self.replay_every}")
        self.r_index, self.phi_index = int(state["r_index"]), int(state["phi_index"])
        self.results = deque((bool(r) for r in state["results"]), maxlen=self.config.window)
        self.changes = int(state.get("changes", 0))


class CurriculumWrapper(gym.Wrapper):
    """Resets at the curriculum's (R, phi); records episodes; adds episode statistics to ``info``.

    Every reset is seeded with ``(seed, episode index)`` (so a resumed run continues the
    same episode stream). At the end of an episode ``info`` gets ``episode_index``,
    ``episode_return``, ``episode_length``, ``level_R``, ``level_phi`` (the start it was
    played at: the level, or an easier replay's), ``level`` (the curriculum's
    :attr:`Curriculum.level_index` at its reset; -1 without a curriculum), ``replay`` (an easier
    replay, :meth:`Curriculum.start`) and ``demo`` (from an inner
    :class:`sgbench.training.imitation.ImitationWrapper`).

    :param curriculum: the level keeper, or ``None`` for no curriculum (the task's own
        start distribution; the level columns then read NaN).
    :param seed: the run's seed.
    """

    def __init__(self, env: gym.Env, curriculum: Curriculum | None, seed: int = 0, episode_index: int = 0):
        super().__init__(env)
        self.curriculum = curriculum
        self.seed = int(seed)
        self.episode_index = int(episode_index)
        self._return, self._length, self._level = 0.0, 0, (math.nan, math.nan)
        self._replay, self._level_index = False, -1
        self.last_episode: dict | None = None

    def _episode_seed(self) -> int:
        from sgbench.sim.layout_prefetch import reset_seed

        return reset_seed(self.seed, self.episode_index)

    def reset(self, *, seed=None, options=None):
        from sgbench.sim.episode import StartPoseError

        options = dict(options or {})
        self._return, self._length = 0.0, 0
        self._replay, self._level_index = False, -1
        if self.curriculum is None:
            self._level = (math.nan, math.nan)
            return self.env.reset(seed=self._episode_seed(), options=options)
        distance, heading, self._replay = self.curriculum.start(self.seed, self.episode_index)
        self._level_index = self.curriculum.level_index
        while True:  # an infeasible R for this scene: fall back to shorter ones
            try:
                obs, info = self.env.reset(seed=self._episode_seed(),
                                           options=dict(options, start_distance=distance, heading_error=heading))
                break
            except StartPoseError:
                if distance - self.curriculum.config.r_step < self.curriculum.config.r_start - 1e-9:
                    raise
                distance -= self.curriculum.config.r_step
        # the start actually played: a demonstration may have left the level (ImitationWrapper starts="task")
        self._level = (float(info.get("start_distance", distance)), float(info.get("start_heading_error", heading)))
        return obs, info

    def step(self, action):
        obs, reward, terminated, truncated, info = self.env.step(action)
        self._return += float(info.get("task_reward", reward))  # the paper's reward, not a training-only shaping
        self._length += 1
        if terminated or truncated:
            demo = bool(info.get("demo", False))
            info = dict(info, episode_index=self.episode_index, episode_return=self._return,
                        episode_length=self._length, level_R=self._level[0], level_phi=self._level[1], demo=demo,
                        replay=self._replay, level=self._level_index)
            if self.curriculum is not None:
                info["level_changed"] = self.curriculum.record(bool(info["success"]), demo=demo, replay=self._replay)
            self.last_episode = info
            self.episode_index += 1
        return obs, reward, terminated, truncated, info
