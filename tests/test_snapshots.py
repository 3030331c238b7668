"""Snapshots during training (``sgbench train --snapshots``): evaluable checkpoints at chosen step counts
that change nothing in the training, kept across a resume, written whole or not at all; and a resumed
run that ends with the weights of an uninterrupted one."""

from __future__ import annotations

import json

import pytest

TINY = dict(learning_starts=50, buffer_size=5000, checkpoint_every=150, batch_size=32, net_arch=[32, 32])
"""A tiny sac-cirl training (its SB3-default networks and batch are slow for a test)."""


def _settings(out, budget, snapshots=(), **kw):
    from sgbench.train import TrainSettings

    return TrainSettings(**dict(dict(task="pole", text_encoder="hashing", budget=budget, out=str(out), hyper=dict(TINY),
                                     snapshots=tuple(snapshots)), **kw))


def _weights(path) -> dict:
    from sgbench.training.cirl_sac import CirlSAC

    return CirlSAC.load(path, device="cpu").policy.state_dict()


def _same(a: dict, b: dict) -> bool:
    import torch

    return a.keys() == b.keys() and all(torch.equal(a[k], b[k]) for k in a)


def _die_at_the_first_resume_checkpoint(settings, monkeypatch) -> None:
    """Train ``settings`` until its first resume checkpoint is written (the training's plots follow it),
    then "die" there (a KeyboardInterrupt); the run is left to resume."""
    import sgbench.training.logs as training_logs
    from sgbench.train import run_training

    real_plot = training_logs.plot_training

    def crash(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(training_logs, "plot_training", crash)
    with pytest.raises(KeyboardInterrupt):
        run_training(settings, progress=False, log=lambda m: None)
    monkeypatch.setattr(training_logs, "plot_training", real_plot)


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """The same 300-step training without and with snapshots at 100, 200 and 300 steps."""
    from sgbench.train import run_training

    out = tmp_path_factory.mktemp("snapshots")
    plain, snapped = _settings(out / "plain", 300), _settings(out / "snapped", 300, (100, 200, 300))
    return {name: (s, run_training(s, progress=False, log=lambda m: None))
            for name, s in (("plain", plain), ("snapped", snapped))}


def test_snapshots_change_nothing_in_the_training(runs):
    (plain, plain_path), (snapped, snapped_path) = runs["plain"], runs["snapped"]
    assert _same(_weights(plain_path), _weights(snapped_path))  # the same updates from the same random streams
    assert (plain.run_dir() / "episodes.csv").read_text() == (snapped.run_dir() / "episodes.csv").read_text()
    assert not (plain.run_dir() / "snapshots").exists()


def test_a_snapshot_holds_what_a_run_of_its_budget_ends_with(runs, tmp_path):
    from sgbench.train import read_sidecar, run_training

    snapped, final = runs["snapped"]
    run = snapped.run_dir()
    assert sorted(p.name for p in (run / "snapshots").iterdir()) == ["100", "200", "300"]  # no leftover
    short = run_training(_settings(tmp_path, 200), progress=False, log=lambda m: None)
    assert _same(_weights(run / "snapshots" / "200" / "model.zip"), _weights(short))
    assert _same(_weights(run / "snapshots" / "300" / "model.zip"), _weights(final))  # the budget's: the final
    assert not _same(_weights(run / "snapshots" / "100" / "model.zip"), _weights(final))
    meta, whole = read_sidecar(run / "snapshots" / "200" / "model.zip"), read_sidecar(final)
    assert meta["budget"] == meta["steps_done"] == 200 and meta["snapshot_of"] == 300
    assert {k: v for k, v in meta.items() if k not in ("budget", "steps_done", "episodes", "curriculum_state",
                                                      "snapshot_of")} == \
        {k: v for k, v in whole.items() if k not in ("budget", "steps_done", "episodes", "curriculum_state",
                                                     "steps_per_s")}
    assert meta["episodes"] == read_sidecar(short)["episodes"]


def test_sgbench_evaluate_plays_a_snapshot_as_a_training_of_its_steps(runs, tmp_path):
    from sgbench.cli import main
    from sgbench.leaderboard import load_records

    snapped, _ = runs["snapped"]
    snapshot = snapped.run_dir() / "snapshots" / "100" / "model.zip"
    assert main(["evaluate", "--task", "pole", "--agent", "sac-cirl", "--encoder", "scene", "--text-encoder", "hashing",
                 "--checkpoint", str(snapshot), "--episodes", "2", "--out", str(tmp_path), "--quiet"]) == 0
    records = load_records([tmp_path / "records.sqlite"])
    assert len(records) == 2 and set(records["budget"]) == {100} and set(records["checkpoint"]) == {str(snapshot)}


def test_an_interrupted_run_keeps_its_snapshots_and_writes_the_later_ones(tmp_path, monkeypatch):
    from sgbench.train import read_sidecar, run_training

    settings = _settings(tmp_path, 320, (100, 300))
    _die_at_the_first_resume_checkpoint(settings, monkeypatch)
    run = settings.run_dir()
    first = run / "snapshots" / "100" / "model.zip"
    assert first.exists() and not (run / "snapshots" / "300").exists() and not (run / "model.zip").exists()
    before = first.read_bytes()
    logs = []
    run_training(settings, progress=False, log=logs.append)
    # the snapshot's resume checkpoint came at the first episode end after it: the run resumed past it
    step = next(int(m.split("at step ")[1].split(",")[0]) for m in logs if "resuming" in m)
    assert 100 <= step < 150
    assert first.read_bytes() == before
    assert read_sidecar(run / "snapshots" / "300" / "model.zip")["budget"] == 300
    assert sorted(p.name for p in (run / "snapshots").iterdir()) == ["100", "300"]


def test_a_snapshot_cut_short_leaves_nothing_and_is_written_on_resume(tmp_path, monkeypatch):
    import sgbench.training.checkpoints as checkpoints
    from sgbench.train import read_sidecar, run_training

    settings = _settings(tmp_path, 200, (130,), hyper=dict(TINY, checkpoint_every=50))
    real_save = checkpoints.save_checkpoint

    def die_after_the_zip(model, path, meta):  # killed between the snapshot's model.zip and its sidecar
        model.save(path)
        raise KeyboardInterrupt

    monkeypatch.setattr(checkpoints, "save_checkpoint", die_after_the_zip)
    with pytest.raises(KeyboardInterrupt):
        run_training(settings, progress=False, log=lambda m: None)
    monkeypatch.setattr(checkpoints, "save_checkpoint", real_save)
    run = settings.run_dir()
    assert (run / "resume" / "state.pkl").exists()  # an earlier resume checkpoint: the run is resumable
    assert not (run / "snapshots").exists() or list((run / "snapshots").iterdir()) == []
    run_training(settings, progress=False, log=lambda m: None)
    meta = read_sidecar(run / "snapshots" / "130" / "model.zip")
    assert meta["budget"] == 130 and [p.name for p in (run / "snapshots").iterdir()] == ["130"]


def test_snapshots_a_run_has_passed_are_named_not_taken(runs):
    from sgbench.train import TrainSettings, run_training

    snapped, _ = runs["snapped"]
    logs = []
    run_training(TrainSettings(**{**snapped.__dict__, "snapshots": (150, 200)}), progress=False, log=logs.append)
    assert any("nothing to do" in m for m in logs)
    assert any("snapshots at 150 steps not taken" in m for m in logs)
    assert not (snapped.run_dir() / "snapshots" / "150").exists()


@pytest.mark.parametrize("extra, word", [
    (["--snapshots", "100,400"], "outside 1..300"),
    (["--snapshots", "100,2k"], "comma-separated whole step counts"),
    (["--snapshots", "0"], "outside 1..300"),
    (["--snapshots", "100", "--agent", "dagger"], "distill_steps"),
])
def test_bad_snapshots_are_refused_in_one_line_before_anything_is_written(tmp_path, capsys, extra, word):
    from sgbench.cli import main

    out = tmp_path / "runs"
    assert main(["train", "--task", "pole", "--text-encoder", "hashing", "--budget", "300", "--out", str(out),
                 "--quiet", *extra]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and word in err[0]
    assert not out.exists()


def test_an_interrupted_run_ends_with_the_weights_of_an_uninterrupted_one(runs, tmp_path, monkeypatch):
    """A resume checkpoint is the whole state where it is taken (after the episode's last transition is
    stored and its update made): the resumed run replays nothing, loses nothing, draws the same numbers."""
    from sgbench.train import run_training

    plain, plain_path = runs["plain"]
    settings = _settings(tmp_path, 300)
    _die_at_the_first_resume_checkpoint(settings, monkeypatch)
    logs = []
    path = run_training(settings, progress=False, log=logs.append)
    assert any("resuming" in m for m in logs)
    assert _same(_weights(path), _weights(plain_path))
    assert (settings.run_dir() / "episodes.csv").read_text() == (plain.run_dir() / "episodes.csv").read_text()


def test_a_resumed_dagger_run_with_updates_every_4_steps_ends_as_an_uninterrupted_one(tmp_path, monkeypatch):
    """train_freq 4: the resume checkpoint waits for an episode end that ends a rollout."""
    from sgbench.train import run_training

    hyper = dict(TINY, distill_steps=40, distill_net_arch=[32, 32])
    plain = _settings(tmp_path / "plain", 300, agent="dagger", hyper=hyper)
    interrupted = _settings(tmp_path / "interrupted", 300, agent="dagger", hyper=hyper)
    plain_path = run_training(plain, progress=False, log=lambda m: None)
    _die_at_the_first_resume_checkpoint(interrupted, monkeypatch)
    path = run_training(interrupted, progress=False, log=lambda m: None)
    assert _same(_weights(path), _weights(plain_path))
    assert (interrupted.run_dir() / "episodes.csv").read_text() == (plain.run_dir() / "episodes.csv").read_text()
