"""Checkpoints of the SAC-based agents (sac-cirl, dagger): sidecars, the identity a checkpoint must
match (its agent first), export and the shipped ones."""

from __future__ import annotations

import json
import random
from dataclasses import asdict
from pathlib import Path

import numpy as np

from sgbench.training.cirl_sac import CirlSAC
from sgbench.training.config import (BASELINES_DIR, DEFAULT_AGENT, HYPER_ADDED, TrainSettings, resolve_hyper,
                                     standard_budget)

CHECKPOINT_VERSION = 1
"""The sidecar format this sgbench reads and writes (``checkpoint_version``)."""

RUN_KEYS = ("seed", "curriculum", "imitation", "shaping", "hyper")
"""What a finished or interrupted run in the same directory must share with a new request."""


def run_difference(found: dict, wanted: dict, before_distill: bool = False) -> str | None:
    """The first of :data:`RUN_KEYS` on which a checkpoint's sidecar ``found`` and ``wanted``
    differ (hyper-parameters it predates count with their :data:`HYPER_ADDED` value), or None.

    ``before_distill``: ``found`` is a resume checkpoint, taken before the distillation, so
    the ``distill_*`` hyper-parameters do not tell it apart: a run whose distillation
    settings changed resumes from it and distils again, without a new environment step.
    """
    for key in RUN_KEYS:
        have = dict(HYPER_ADDED, **found.get(key, {})) if key == "hyper" else found.get(key)
        want = wanted[key]
        if key == "hyper" and before_distill:
            have, want = ({k: v for k, v in h.items() if not k.startswith("distill_")} for h in (have, want))
        if have != want:
            return key
    return None


def check_same_run(found: dict, wanted: dict, where: str, before_distill: bool = False) -> None:
    key = run_difference(found, wanted, before_distill)
    if key is not None:
        raise ValueError(f"{where} has {key}={found.get(key)!r}, this run {wanted[key]!r}: "
                         f"use another --out or delete it")


def sidecar_path(checkpoint: str | Path) -> Path:
    p = Path(checkpoint)
    return p.with_suffix(".json") if p.suffix == ".zip" else Path(str(p) + ".json")


def read_sidecar(checkpoint: str | Path) -> dict:
    path = sidecar_path(checkpoint)
    if not Path(checkpoint).exists():
        raise FileNotFoundError(f"checkpoint {checkpoint} does not exist")
    if not path.exists():
        raise ValueError(f"checkpoint {checkpoint} has no sidecar {path.name}: not a sac-cirl or dagger checkpoint")
    try:
        meta = json.loads(path.read_text())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise ValueError(f"{path}: the sidecar of checkpoint {checkpoint} is not valid JSON ({exc}): a truncated or "
                         f"edited file; restore it, train again (--retrain) or give another --checkpoint") from None
    if not isinstance(meta, dict):
        raise ValueError(f"{path}: the sidecar of checkpoint {checkpoint} is not a JSON object; restore it or "
                         f"train again (--retrain)")
    return meta


def checkpoint_agent(meta: dict) -> str | None:
    """The agent that trained a checkpoint (its sidecar's ``agent``).

    Before the split into ``sac-cirl`` and ``dagger`` every sidecar said ``sac-cirl`` and every
    checkpoint was trained by the code that is now ``dagger``'s (its recipe, or one of its
    ablations such as the earlier "paper's reading": shaping, gamma 0.95, a cloning loss). Those
    sidecars are told apart by their ``[hyper]`` table, which predates ``graph_frame``: they are
    ``dagger``'s."""
    agent = meta.get("agent")
    if agent in (None, "sac-cirl") and "graph_frame" not in (meta.get("hyper") or {}):
        return "dagger"
    return agent


def check_archive(checkpoint: str | Path) -> None:
    """Refuse a checkpoint whose zip is truncated or whose bytes are corrupt, before anything is
    written: every member is read back and checked against its CRC (a deflated member whose bytes
    were changed fails inside zlib, a stored one on its CRC).

    :raises ValueError: one line naming the file and what to do.
    """
    import zipfile
    import zlib

    try:
        with zipfile.ZipFile(checkpoint) as archive:
            bad = archive.testzip()
        if bad is not None:
            bad = f"member {bad!r} fails its CRC check"
    except (zipfile.BadZipFile, zlib.error, EOFError, OSError, ValueError, NotImplementedError) as exc:
        bad = f"{type(exc).__name__}: {exc}"
    if bad is not None:
        raise ValueError(f"checkpoint {checkpoint} is truncated or corrupt ({bad}); train it again (--retrain) or "
                         f"give another --checkpoint")


def check_identity(meta: dict, expected: dict, where: str) -> None:
    if "agent" in expected and checkpoint_agent(meta) != expected["agent"]:
        raise ValueError(f"{where} was trained by agent {checkpoint_agent(meta)!r}, not {expected['agent']!r}: "
                         f"evaluate it with --agent {checkpoint_agent(meta)}, or train one for {expected['agent']}")
    if meta.get("checkpoint_version") != CHECKPOINT_VERSION:
        raise ValueError(f"{where}: checkpoint format version {meta.get('checkpoint_version')!r}, "
                         f"this sgbench reads {CHECKPOINT_VERSION}")
    if meta.get("protocol", "1") != expected.get("protocol", "1"):
        raise ValueError(f"{where} was trained on protocol {meta.get('protocol', '1')}'s scenes, but this run uses "
                         f"protocol {expected.get('protocol', '1')} (--protocol)")
    for key, want in expected.items():
        if key == "agent":
            continue
        got = meta.get(key)
        if got != want:
            raise ValueError(f"{where} was trained for {key} {got!r}, but this run uses {key} {want!r}")


def save_checkpoint(model, path: Path, meta: dict) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    model.save(path)
    sidecar_path(path).write_text(json.dumps(meta, indent=2, sort_keys=True))
    return path


SHIPPED_DIR = BASELINES_DIR / "checkpoints"
"""Where the repository ships trained checkpoints (``baselines/checkpoints/<agent>/<run name>/model.zip``)."""


def deflate_zip(path: str | Path) -> None:
    """Rewrite the zip at ``path`` with its members deflated (SB3 stores them uncompressed; a
    shipped actor's weights and observation space deflate to about half). The members' bytes,
    and so the loaded model, are unchanged; the file is replaced in one rename."""
    import os
    import zipfile

    path = Path(path)
    tmp = path.with_name(path.name + ".deflating")
    with zipfile.ZipFile(path) as src, zipfile.ZipFile(tmp, "w", compression=zipfile.ZIP_DEFLATED,
                                                        compresslevel=9) as dst:
        for info in src.infolist():
            data = src.read(info)
            info.compress_type = zipfile.ZIP_DEFLATED  # names, dates and attributes as they were
            dst.writestr(info, data)
    os.replace(tmp, path)


def export_checkpoint(checkpoint: str | Path, out_dir: str | Path) -> Path:
    """Write ``checkpoint`` (a final ``model.zip``) to ``out_dir/model.zip`` with the actor's
    weights only (no critics, no optimizer state: a tenth of the size), deflated (half again),
    its sidecar and its training log (``episodes.csv``: the board's training curves are drawn from
    it; the run's PNGs are not copied, 50 KB a run against the shipped checkpoints' 40 MB cap).

    The result acts exactly like the original (acting reads the actor alone); it cannot
    resume training (its critics load as new). This is how ``baselines/checkpoints/`` is
    written.
    """
    import shutil

    src = Path(checkpoint)
    meta = read_sidecar(src)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    model = CirlSAC.load(src, device="cpu")
    full = model.get_parameters

    def actor_only():  # acting reads the actor alone: no critics, no optimizer state
        return {"policy": {k: v for k, v in full()["policy"].items() if k.startswith("actor.")}}

    model.get_parameters = actor_only
    model._get_torch_save_params = lambda: (["policy"], [])
    dst = out / "model.zip"
    # not the overrides themselves, nor the last training observations (a fifth of the file; acting never reads them)
    model.save(dst, exclude=["get_parameters", "_get_torch_save_params", "_last_obs", "_last_original_obs",
                             "_last_episode_starts", "ep_info_buffer", "ep_success_buffer"])
    deflate_zip(dst)
    sidecar_path(dst).write_text(json.dumps(dict(meta, exported_from=str(src)), indent=2, sort_keys=True))
    if (src.parent / "episodes.csv").exists():
        shutil.copy2(src.parent / "episodes.csv", out / "episodes.csv")
    return dst


def shipped_checkpoint(settings: TrainSettings, budget: int) -> Path | None:
    """The checkpoint shipped in :data:`SHIPPED_DIR` for these settings and budget, or None.

    It lies in its agent's folder (``baselines/checkpoints/<agent>/<run name>/``) and must have
    been trained by that agent with the same identity (task, track, builder, encoder, text
    encoder and their options), seed, switches, number of steps and the hyper-parameters and
    curriculum of the agent's baseline file today: a checkpoint made under other settings is
    not used.
    """
    path = SHIPPED_DIR / settings.agent / settings.run_name() / "model.zip"
    if not path.exists():
        return None
    meta = read_sidecar(path)
    try:
        check_identity(meta, settings.identity(), f"shipped checkpoint {path}")
    except ValueError:
        return None
    hyper, cur = resolve_hyper(settings)
    wanted = dict(seed=settings.seed, curriculum=settings.curriculum, imitation=settings.imitation,
                  shaping=settings.shaping, hyper=hyper)
    same = (run_difference(meta, wanted) is None and meta.get("steps_done") == budget
            and meta.get("curriculum_config") == asdict(cur))
    return path if same else None


def shipped_seeds(task: str, builder: str = "ground-truth", encoder: str = "scene", max_seed: int = 10,
                  agent: str = DEFAULT_AGENT) -> list[int]:
    """The seeds (of 0 .. max_seed - 1) with a usable shipped checkpoint of ``agent`` for (task, builder,
    encoder) at its standard budget."""
    budget = standard_budget(task, agent)
    return [seed for seed in range(max_seed)
            if shipped_checkpoint(TrainSettings(task=task, builder=builder, encoder=encoder, seed=seed, agent=agent),
                                  budget)]


def rng_state() -> dict:
    """The torch, NumPy and Python RNG states (a resume checkpoint's)."""
    import torch

    return dict(torch=torch.get_rng_state(), numpy=np.random.get_state(), python=random.getstate())


def restore_rng_state(state: dict) -> None:
    """Set the RNGs to a :func:`rng_state`."""
    import torch

    torch.set_rng_state(state["torch"])
    np.random.set_state(state["numpy"])
    random.setstate(state["python"])
