"""sac-cirl's switchable curriculum details (the authors' code's and the rule's literal reading):
each changes what it should, and the defaults train as before. No training here."""

from __future__ import annotations

import math
from collections import deque

import gymnasium as gym
import numpy as np
import pytest

from sgbench.curriculum import Curriculum, CurriculumConfig, CurriculumWrapper
from sgbench.training.config import CURRICULUM_FIXES, TrainSettings, resolve_hyper

STANDARD = dict(r_start=1.0, r_step=0.5, r_max=3.0, phi_step=math.pi / 3, phi_max=math.pi)


def _standard(**kw) -> Curriculum:
    return Curriculum(CurriculumConfig(**STANDARD), **kw)


def _old_rule_levels(config: CurriculumConfig, stream) -> list[tuple[int, int]]:
    """The rule as implemented before the options existed (a copy of its arithmetic)."""
    r_levels = int(math.floor((config.r_max - config.r_start) / config.r_step + 1e-6))
    phi_levels = int(math.floor((config.phi_max - config.phi_start) / config.phi_step + 1e-6))
    r = phi = 0
    results: deque = deque(maxlen=config.window)
    trace = []
    for success, demo in stream:
        if not demo:
            results.append(success)
            if len(results) == config.window and sum(results) / len(results) > config.threshold:
                changed = True
                if phi < phi_levels:
                    phi += 1
                elif r < r_levels:
                    phi, r = 0, r + 1
                else:
                    changed = False
                if changed and config.clear_on_change:
                    results.clear()
        trace.append((r, phi))
    return trace


@pytest.mark.parametrize("clear", [True, False])
def test_the_default_curriculum_moves_exactly_as_before(clear):
    config = CurriculumConfig(**STANDARD, clear_on_change=clear)
    rng = np.random.default_rng(3)
    stream = [(bool(rng.random() < 0.93), bool(rng.random() < 0.3)) for _ in range(3000)]
    c = Curriculum(config)
    trace = []
    for k, (success, demo) in enumerate(stream):
        assert c.start(seed=0, episode_index=k) == (*c.level, False)  # never a replay
        c.record(success, demo=demo)
        trace.append((c.r_index, c.phi_index))
    assert trace == _old_rule_levels(config, stream)
    assert c.r_index > 0  # the stream climbed
    assert set(c.state_dict()) == {"config", "r_index", "phi_index", "results", "changes"}  # the old state's keys


def test_the_standard_resolves_to_the_curriculum_it_trained_with_before_but_the_literal_rule():
    hyper, cur = resolve_hyper(TrainSettings(task="pole"))
    # the rule's literal reading was chosen on val (leaderboard/v2/sac-cirl-ablation.md); every other detail as before
    assert {k: hyper[k] for k in CURRICULUM_FIXES} == dict(CURRICULUM_FIXES, curriculum_rule="literal")
    assert cur == CurriculumConfig(r_start=1.0, r_step=0.5, r_max=3.0, phi_step=math.radians(60.0),
                                   phi_max=math.radians(180.0))


def _r_ladder(cur: CurriculumConfig) -> list[float]:
    c = Curriculum(cur)
    return [round(cur.r_start + k * cur.r_step, 6) for k in range(c.r_levels + 1)]


def test_the_authors_start_puts_r_at_1_2_m_and_keeps_the_far_end_and_the_level_count():
    _, cur = resolve_hyper(TrainSettings(task="pole", hyper=dict(curriculum_start="authors")))
    assert _r_ladder(cur) == [1.2, 1.65, 2.1, 2.55, 3.0]
    assert cur.phi_step == pytest.approx(math.pi / 3)  # phi untouched


def test_the_authors_steps_are_4_60_m_and_30_degrees():
    _, cur = resolve_hyper(TrainSettings(task="pole", hyper=dict(curriculum_steps="authors")))
    assert cur.r_start == 1.0 and cur.r_step == pytest.approx(4 / 60) and cur.phi_step == pytest.approx(math.pi / 6)
    c = Curriculum(cur)
    assert (c.r_levels, c.phi_levels) == (30, 6)
    _, both = resolve_hyper(TrainSettings(task="pole", hyper=dict(curriculum_start="authors", curriculum_steps="authors")))
    ladder = _r_ladder(both)
    assert ladder[0] == 1.2 and ladder[-1] == pytest.approx(3.0) and len(ladder) == 28


def test_the_literal_rule_grows_r_whenever_a_full_window_fails():
    paper, literal = _standard(), _standard(rule="literal")
    for _ in range(30):  # a failed window
        paper.record(False)
        literal.record(False)
    assert paper.level == (1.0, 0.0)
    assert literal.level == (1.5, 0.0)
    for _ in range(30):  # a passed one raises phi in both readings
        literal.record(True)
    assert literal.level == pytest.approx((1.5, math.pi / 3))
    for _ in range(30):  # failed again: phi back to zero, R up
        literal.record(False)
    assert literal.level == (2.0, 0.0)
    for _ in range(30 * 3):
        literal.record(False)
    assert literal.level == (3.0, 0.0) and not literal.record(False)  # at r_max and failing: stays
    for _ in range(30):
        literal.record(True)
    assert literal.level == pytest.approx((3.0, math.pi / 3))
    for _ in range(30):  # failing at r_max with phi > 0: phi to zero
        literal.record(False)
    assert literal.level == (3.0, 0.0)


def test_the_literal_rule_still_needs_a_full_window():
    c = _standard(rule="literal")
    for _ in range(29):
        assert not c.record(False)
    assert c.level == (1.0, 0.0)


def _at(c: Curriculum, r_index: int, phi_index: int) -> Curriculum:
    c.r_index, c.phi_index = r_index, phi_index
    return c


def test_every_fifth_reset_replays_an_easier_task_seeded_by_the_episode():
    c = _at(_standard(replay_every=5), 3, 2)  # R 2.5 m, phi 120 degrees
    starts = [c.start(seed=7, episode_index=k) for k in range(50)]
    replays = [k for k, s in enumerate(starts) if s[2]]
    assert replays == [4, 9, 14, 19, 24, 29, 34, 39, 44, 49]
    for k, (r, phi, replay) in enumerate(starts):
        if replay:
            assert 1.0 <= r <= 2.5 and 0.0 <= phi <= 2 * math.pi / 3
        else:
            assert (r, phi) == pytest.approx((2.5, 2 * math.pi / 3))
    drawn = [s[:2] for s in starts if s[2]]
    assert len(set(drawn)) == len(drawn)  # a new task each time
    assert np.std([d[0] for d in drawn]) > 0.1 and np.std([d[1] for d in drawn]) > 0.1  # R and phi each drawn
    again = _at(_standard(replay_every=5), 3, 2)
    assert [again.start(seed=7, episode_index=k) for k in range(50)] == starts  # a resumed run replays the same
    assert _at(_standard(replay_every=5), 3, 2).start(seed=8, episode_index=4) != starts[4]


def test_replays_of_the_first_level_are_the_level_and_replays_never_count():
    c = _standard(replay_every=5)
    assert c.start(seed=0, episode_index=4) == (1.0, 0.0, True)
    for _ in range(100):
        assert not c.record(True, replay=True)
    assert len(c.results) == 0 and c.level == (1.0, 0.0)


def test_replay_settings_are_checked_and_survive_resume():
    with pytest.raises(ValueError, match="rule"):
        _standard(rule="loose")
    with pytest.raises(ValueError, match="replay"):
        _standard(replay_every=1)
    c = _standard(rule="literal", replay_every=5)
    for _ in range(30):
        c.record(False)
    d = _standard(rule="literal", replay_every=5)
    d.load_state_dict(c.state_dict())
    assert d.level == c.level == (1.5, 0.0)
    with pytest.raises(ValueError, match="rule="):
        _standard().load_state_dict(c.state_dict())


@pytest.mark.parametrize("key,value,word", [("curriculum_rule", "loose", "curriculum_rule"),
                                            ("curriculum_start", "paper", "curriculum_start"),
                                            ("curriculum_steps", "fine", "curriculum_steps"),
                                            ("easier_replays", 1, "easier_replays"),
                                            ("easier_replays", -5, "easier_replays"),
                                            ("contact_grace", 2.5, "contact_grace")])
def test_bad_curriculum_options_are_refused_by_name(key, value, word):
    with pytest.raises(ValueError, match=word):
        resolve_hyper(TrainSettings(task="pole", hyper={key: value}))


def test_the_curriculum_options_are_hyper_parameters_of_both_agents():
    for agent in ("sac-cirl", "dagger"):
        hyper, _ = resolve_hyper(TrainSettings(task="pole", agent=agent, hyper=dict(easier_replays=5, contact_grace=8,
                                                                                      curriculum_rule="literal")))
        assert (hyper["easier_replays"], hyper["contact_grace"], hyper["curriculum_rule"]) == (5, 8, "literal")


class _Recorder(gym.Env):
    """Records the reset options; every episode ends after one step, a success."""

    observation_space = gym.spaces.Box(-1, 1, (1,))
    action_space = gym.spaces.Box(-1, 1, (1,))

    def __init__(self):
        self.options = []

    def reset(self, *, seed=None, options=None):
        self.options.append(dict(options))
        return np.zeros(1, np.float32), dict(start_distance=options["start_distance"],
                                             start_heading_error=options["heading_error"])

    def step(self, action):
        return np.zeros(1, np.float32), 2.0, True, False, dict(success=True)


def test_the_wrapper_resets_replays_at_the_easier_task_and_logs_them():
    inner = _Recorder()
    c = _at(_standard(replay_every=5), 2, 1)
    env = CurriculumWrapper(inner, c, seed=3)
    infos = []
    for _ in range(10):
        env.reset()
        infos.append(env.step(np.zeros(1))[4])
    assert [i["replay"] for i in infos] == [k in (4, 9) for k in range(10)]
    assert all(i["level"] == c.level_index for i in infos)
    for k in (4, 9):
        r, phi, _ = _at(_standard(replay_every=5), 2, 1).start(3, k)
        assert (inner.options[k]["start_distance"], inner.options[k]["heading_error"]) == (r, phi)
        assert (infos[k]["level_R"], infos[k]["level_phi"]) == (r, phi) and r < 2.0
    assert len(c.results) == 8  # the replays stayed out of the window


def test_contact_grace_ignores_contacts_of_the_first_physics_steps(make_env):
    forward = np.array([1.0, 0.0], np.float32)

    def first_collision(**sim_options):
        env = make_env("two-wall", sim_options=sim_options or None)
        env.reset(seed=0, options=dict(start_pose=[4.0, 0.355, -math.pi / 2]))  # 15 mm from the south wall
        for step in range(1, 30):
            *_, term, _, info = env.step(forward)
            if info["collision"]:
                return step
        return None

    plain = first_collision()
    assert plain is not None and plain <= 2
    grace = first_collision(contact_grace_physics_steps=4 * plain)  # 4 physics steps a control step
    assert grace is not None and grace == plain + 1  # still pushing into the wall after the grace
    assert first_collision(contact_grace_physics_steps=0) == plain


def test_training_passes_the_contact_grace_to_the_simulator_only_when_set():
    from sgbench.training.run import make_env

    settings = TrainSettings(task="pole", text_encoder="hashing")
    for grace in (0, 8):
        hyper, cur = resolve_hyper(TrainSettings(task="pole", text_encoder="hashing", hyper=dict(contact_grace=grace)))
        env = make_env(settings, hyper, Curriculum(cur))
        try:
            assert env.unwrapped.sim.contact_grace_physics_steps == grace
        finally:
            env.close()


def test_every_action_map_names_its_source_and_the_deviations_say_so():
    from sgbench.action_maps import ACTION_MAP_SOURCES, ACTION_MAPS

    assert set(ACTION_MAP_SOURCES) == set(ACTION_MAPS)
    assert "authors' code" in ACTION_MAP_SOURCES["paper"]
    assert all("deviation" in ACTION_MAP_SOURCES[m] for m in ACTION_MAPS if m != "paper")
