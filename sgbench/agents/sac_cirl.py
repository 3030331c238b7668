"""SAC over scene-graph features: ``sac-cirl`` (SGN-CIRL, the paper's method) and, on the same code,
``dagger`` (:mod:`sgbench.agents.dagger`, the imitation recipe); each reads its own baseline file."""

from __future__ import annotations

import numpy as np

from sgbench.action_maps import to_task
from sgbench.agents import register_agent

TRAIN_OPTIONS = ("curriculum", "imitation", "imitation_share", "shaping")
"""``agent_options`` keys that only training reads (``--agent-opt curriculum=false``)."""


def batch_shapes(observation_space) -> dict:
    """Per key of a Dict observation space, the shape of a batch of one: (1, *space's shape)."""
    return {key: (1,) + tuple(space.shape) for key, space in observation_space.spaces.items()}


def observation_batch(obs, shapes: dict) -> dict:
    """One observation as the policy's batch of one: float32 tensors of :func:`batch_shapes`' shapes."""
    import torch

    return {k: torch.as_tensor(np.asarray(obs[k])).reshape(shape).float() for k, shape in shapes.items()}


def _switch(options: dict, key: str):
    return None if options.get(key) is None else bool(options[key])


def _settings(config, seed: int, budget: int | None, out_dir, agent: str = "sac-cirl"):
    from sgbench.training.config import TrainSettings

    options = dict(config.agent_options or {})
    _check_train_options(options, agent)
    return TrainSettings(task=config.task, builder=config.builder, builder_options=dict(config.builder_options),
                         encoder=config.encoder, encoder_options=dict(config.encoder_options),
                         text_encoder=config.text_encoder, track=config.track, seed=int(seed), budget=budget,
                         out=str(out_dir), curriculum=_switch(options, "curriculum"),
                         imitation=_switch(options, "imitation"), imitation_share=options.get("imitation_share"),
                         shaping=_switch(options, "shaping"), hyper=dict(getattr(config, "hyper", None) or {}),
                         protocol=int(getattr(config, "protocol", 1)), agent=agent)


def _check_train_options(options: dict, agent: str = "sac-cirl") -> None:
    unknown = sorted(set(options) - set(TRAIN_OPTIONS))
    if not unknown:
        return
    from sgbench.training.config import load_baseline

    hyper = [k for k in unknown if k in load_baseline(agent)["hyper"]]
    hint = (f"; {', '.join(hyper)} {'is a' if len(hyper) == 1 else 'are'} training hyper-parameter"
            f"{'' if len(hyper) == 1 else 's'}: pass --hyper {hyper[0]}=VALUE") if hyper else ""
    raise ValueError(f"{agent}: unknown --agent-opt {', '.join(unknown)}; its options: {', '.join(TRAIN_OPTIONS)}"
                     f"{hint}")


class SacAgent:
    """What ``sac-cirl`` and ``dagger`` share: a CirlSAC checkpoint of the agent ``name``, trained by
    :func:`sgbench.training.run.run_training` under ``baselines/<name>.toml``.

    Acting is the deterministic ``model.predict`` of the checkpoint; its JSON sidecar names the
    agent, task, track, builder, encoder and text encoder it was trained for, and a checkpoint
    of the other agent is refused.

    :param env: the env, wrapped in :class:`sgbench.wrappers.SceneGraphObservation`.
    :param checkpoint: the ``.zip`` to load (required).
    :param encoder: graph encoder (must match the checkpoint's).
    :param encoder_options: its options.
    """

    name = ""
    uses_graph = True
    trainable = True

    def __init__(self, env, seed: int = 0, checkpoint: str | None = None, encoder: str = "scene",
                 encoder_options: dict | None = None, **train_options):
        from sgbench.training.checkpoints import checkpoint_agent, read_sidecar
        from sgbench.training.cirl_sac import CirlSAC
        from sgbench.training.config import HYPER_ADDED

        if checkpoint is None:
            raise ValueError(f"{self.name} needs a checkpoint (train one with `sgbench train --agent {self.name}`)")
        _check_train_options(train_options, self.name)
        meta = read_sidecar(checkpoint)
        if checkpoint_agent(meta) != self.name:
            raise ValueError(f"checkpoint {checkpoint} was trained by agent {checkpoint_agent(meta)!r}, not "
                             f"{self.name!r}: evaluate it with --agent {checkpoint_agent(meta)}")
        if meta.get("encoder") != encoder or meta.get("encoder_options", {}) != dict(encoder_options or {}):
            raise ValueError(f"checkpoint {checkpoint} was trained for encoder {meta.get('encoder')!r} "
                             f"{meta.get('encoder_options')}, not {encoder!r} {encoder_options or {}}")
        self.meta = meta
        self.action_map = str(dict(HYPER_ADDED, **meta.get("hyper", {}))["action_map"])
        try:
            self.model = CirlSAC.load(checkpoint, device="cpu")
        except Exception as exc:  # a truncated or corrupt file
            raise ValueError(f"checkpoint {checkpoint} cannot be loaded ({type(exc).__name__}: {exc}): a truncated or "
                             f"corrupt file; train it again (--retrain) or give another --checkpoint") from None
        want, got = self.model.observation_space, env.observation_space
        for key, space in want.spaces.items():
            if key not in got.spaces or got[key].shape != space.shape:
                raise ValueError(f"checkpoint {checkpoint}: observation {key!r} has shape "
                                 f"{got[key].shape if key in got.spaces else None} here, {space.shape} in training")
        self.model.policy.set_training_mode(False)
        self._shapes = batch_shapes(want)

    @classmethod
    def standard_budget(cls, task: str) -> int:
        from sgbench.training.config import standard_budget

        return standard_budget(task, cls.name)

    @classmethod
    def check_options(cls, config) -> None:
        """``--agent-opt`` and ``--hyper`` checked before anything is written or trained."""
        from sgbench.training.config import resolve_hyper

        resolve_hyper(_settings(config, 0, None, ".", cls.name))

    @classmethod
    def train(cls, config, seed: int, budget: int, out_dir, progress: bool = True) -> str:
        """The shipped checkpoint of ``baselines/checkpoints/<agent>/`` for this configuration, seed and
        budget if there is one (unless ``config.retrain``), else a new (or resumed) training run."""
        from sgbench.training.checkpoints import shipped_checkpoint
        from sgbench.training.run import run_training

        settings = _settings(config, seed, budget, out_dir, cls.name)
        shipped = None if getattr(config, "retrain", False) else shipped_checkpoint(settings, budget)
        if shipped is not None:
            print(f"using the shipped checkpoint {shipped} (pass --retrain to train anew)")
            return str(shipped)
        return run_training(settings, progress=progress)

    @classmethod
    def checkpoint_run(cls, path) -> tuple[int, int, dict]:
        """What a record of this checkpoint must say: (training seed, training budget, settings).

        The settings are those in which the checkpoint's training differs from the standard
        ones of the agent's baseline file (``baselines/<agent>.toml``): ``[hyper]`` values, and
        ``curriculum``, ``imitation`` or ``shaping`` where they differ from its standard
        switches (``[train]``). A checkpoint of the standard settings gives ``{}``, so its
        records are the standard configuration's; any other is a configuration of its own on
        the leaderboard, e.g. ``dagger (curriculum=true, expert_labels="demos", ...)``.
        """
        from sgbench.training.checkpoints import read_sidecar
        from sgbench.training.config import HYPER_ADDED, load_baseline, standard_switches

        meta = read_sidecar(path)
        standard = dict(HYPER_ADDED, **load_baseline(cls.name)["hyper"])
        hyper = dict(HYPER_ADDED, **meta.get("hyper", {}))
        settings = {k: hyper[k] for k in sorted(standard) if k in hyper and hyper[k] != standard[k]}
        switches = standard_switches(cls.name)
        settings.update({k: meta[k] for k in ("curriculum", "imitation", "shaping")
                         if k in meta and meta[k] != switches[k]})
        return int(meta["seed"]), int(meta["budget"]), settings

    @classmethod
    def check_checkpoint(cls, path, config) -> None:
        from sgbench.training.checkpoints import check_archive, check_identity, read_sidecar

        meta = read_sidecar(path)
        check_archive(path)
        check_identity(meta, _settings(config, 0, None, ".", cls.name).identity(), f"checkpoint {path}")

    def reset(self, obs, info) -> None:
        pass

    def act(self, obs, info) -> np.ndarray:
        """The deterministic action: what SB3's ``model.predict(obs, deterministic=True)`` gives, bit
        for bit, without its per-call checks and mode switch (a third of its time on one observation)."""
        import torch

        policy = self.model.policy
        with torch.no_grad():
            action = policy.actor(observation_batch(obs, self._shapes), deterministic=True).numpy().reshape(2)
        action = policy.unscale_action(action)  # SAC squashes: from [-1, 1] to the action space
        return to_task(self.action_map, np.asarray(action, dtype=np.float32).reshape(2))


@register_agent("sac-cirl")
class SacCirlAgent(SacAgent):
    """SGN-CIRL, the paper's method: SB3 SAC with the (R, phi) curriculum and 30% control-module episodes.

    SAC (SB3's defaults where the paper is silent) over [velocity, pose, command, graph
    encoder output with centres in the map frame], trained on the paper's reward with the
    paper's curriculum and the control module's (oracle's) episodes in the one replay buffer:
    no cloning loss, no expert labels of the policy's steps, no distillation. Its standard
    and every remaining difference from the paper: ``baselines/sac-cirl.toml``.
    """

    name = "sac-cirl"
