"""One training run of a SAC-based agent (sac-cirl, dagger): the env stack, the SAC model, progress, logs,
checkpoints and resume."""

from __future__ import annotations

import csv
import math
import pickle
import time
from dataclasses import asdict

from sgbench.curriculum import Curriculum, CurriculumWrapper
from sgbench.training import logs
from sgbench.training.checkpoints import (CHECKPOINT_VERSION, check_identity, check_same_run, read_sidecar,
                                          restore_rng_state, rng_state, run_difference, save_checkpoint,
                                          sidecar_path)
from sgbench.training.cirl_sac import CirlSAC
from sgbench.training.config import (TrainSettings, expert_options, graph_encoder_options, policy_net_arch,
                                     resolve_hyper, standard_budget)
from sgbench.training.imitation import ImitationWrapper
from sgbench.training.replay import SceneGraphReplayBuffer
from sgbench.training.snapshots import SnapshotCallback, check_snapshots, taken


def make_env(settings: TrainSettings, hyper: dict, curriculum: Curriculum | None, episode_index: int = 0,
             prefetch: bool = True):
    """The training env: the task, the progress shaping, the scene-graph observation, the
    imitation (the control module's episodes and labels), the curriculum and the action map,
    from the inside out. ``episode_index``: where a resumed run's episode count stands.
    ``prefetch`` (v2, the layout store on): the coming episodes' layouts are generated ahead
    in a helper process (:mod:`sgbench.sim.layout_prefetch`), stopped when the env closes."""
    from sgbench.sim.gym_env import NavigationGymEnv
    from sgbench.sim.layout_prefetch import LayoutPrefetcher, prefetching
    from sgbench.sim.tasks import get_task_spec
    from sgbench.wrappers import SceneGraphObservation

    prefetcher = None  # v2: a helper process generates the coming episodes' layouts (sgbench/sim/layout_prefetch.py)
    if prefetch and LayoutPrefetcher.wanted(get_task_spec(settings.task, settings.protocol)):
        prefetcher = LayoutPrefetcher(settings.task, settings.protocol, settings.seed, episode_index)
    grace = int(hyper.get("contact_grace", 0))  # the authors' early-contact grace (physics steps), training only
    try:
        env = NavigationGymEnv(task=settings.task, track=settings.track, text_encoder=settings.text_encoder,
                               protocol=settings.protocol, split="train",  # v2: train layouts only
                               sim_options=dict(contact_grace_physics_steps=grace) if grace else None)
    except BaseException:
        if prefetcher is not None:
            prefetcher.close()
        raise
    distance_weight, angle_weight = float(hyper["shaping_distance"]), float(hyper["shaping_angle"])
    if settings.shaping and (distance_weight > 0 or angle_weight > 0):
        from sgbench.shaping import ProgressShaping

        env = ProgressShaping(env, distance_weight=distance_weight, angle_weight=angle_weight)
    env = SceneGraphObservation(env, builder=settings.builder, builder_options=settings.builder_options)
    share = float(hyper["imitation_share"])
    env = ImitationWrapper(env, share=share if settings.imitation else 0.0, seed=settings.seed,
                           expert_options=expert_options(hyper), starts=str(hyper["demo_starts"]),
                           labels=str(hyper["expert_labels"]))
    env = CurriculumWrapper(env, curriculum, seed=settings.seed, episode_index=episode_index)
    if prefetcher is not None:
        env = prefetching(env, prefetcher)
    action_map = str(hyper["action_map"])
    if action_map != "paper":
        from sgbench.action_maps import AgentAction

        env = AgentAction(env, action_map)
    return env


def run_training(settings: TrainSettings, progress: bool = True, log=print, callback=None) -> str:
    """Train (or resume, or return the finished checkpoint of) one run; returns the final ``model.zip``.

    ``callback``: an SB3 callback run after the run's own at every step (``sgbench bench train``
    times a bare SAC beside the training with one); the networks train on ``settings.device``.

    A run that fails before its first checkpoint leaves no run folder behind (nothing a rerun
    would take for progress); a plugin's failure names the step and episode."""
    import torch

    torch.set_num_threads(1)
    hyper, cur_config = resolve_hyper(settings)
    budget = int(settings.budget if settings.budget is not None else standard_budget(settings.task, settings.agent))
    if budget <= 0:
        raise ValueError(f"budget must be positive, got {budget}")
    check_snapshots(settings.snapshots, budget, hyper)  # before any folder is made
    run_dir = settings.run_dir()
    made = [d for d in (run_dir, *run_dir.parents) if not d.exists()]  # a run that dies before its first
    run_dir.mkdir(parents=True, exist_ok=True)                         # checkpoint leaves no folder behind
    try:
        return _run_training(settings, progress, log, hyper, cur_config, budget, run_dir, callback)
    except BaseException:
        if made and not (run_dir / "resume" / "state.pkl").exists() and not (run_dir / "model.zip").exists():
            import shutil

            shutil.rmtree(run_dir, ignore_errors=True)
            for folder in made[1:]:  # the (now empty) folders made for it
                try:
                    folder.rmdir()
                except OSError:
                    break
        raise


def _missed_snapshots(steps, run_dir, steps_done: int, log) -> None:
    """Say which of the snapshots ``steps`` a run past them (at ``steps_done``) can no longer take."""
    missed = [s for s in steps if s not in taken(run_dir, tuple(steps))]
    if missed:
        log(f"snapshots at {', '.join(map(str, missed))} steps not taken: {run_dir} had trained {steps_done} steps "
            f"before they were asked for (a run cannot go back; delete {run_dir} to train again with them)")


def _plugins(settings: TrainSettings) -> dict:
    from sgbench.builders import BUILDERS
    from sgbench.encoders import ENCODERS
    from sgbench.plugins import provenance
    from sgbench.text import TEXT_ENCODERS

    roles = (("builder", BUILDERS, settings.builder), ("encoder", ENCODERS, settings.encoder),
             ("text_encoder", TEXT_ENCODERS, settings.text_encoder))
    return {role: info for role, registry, name in roles if (info := provenance(registry.entry(name)))}


def _run_training(settings: TrainSettings, progress, log, hyper, cur_config, budget, run_dir, extra_callback=None) -> str:
    import torch
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.logger import configure
    from stable_baselines3.common.vec_env import DummyVecEnv
    from tqdm import tqdm

    from sgbench.encoders.extractor import SceneGraphExtractor
    from sgbench.registry import PluginError

    identity = settings.identity()
    final = run_dir / "model.zip"
    resume_dir = run_dir / "resume"
    meta = dict(identity, checkpoint_version=CHECKPOINT_VERSION, protocol_version=settings.protocol_version,
                seed=settings.seed, budget=budget, curriculum=settings.curriculum, imitation=settings.imitation,
                shaping=settings.shaping, hyper=hyper, curriculum_config=asdict(cur_config))
    plugins = _plugins(settings)
    if plugins:  # third-party plugins: a run resumes only with the same versions
        meta["plugins"] = plugins
    if final.exists():
        done = read_sidecar(final)
        check_identity(done, identity, f"checkpoint {final}")
        if run_difference(done, meta) is not None and run_difference(done, meta, before_distill=True) is None \
                and (resume_dir / "state.pkl").exists():
            raise ValueError(f"checkpoint {final} was distilled with other distill_* settings than this run's: "
                             f"delete {final.name} (and {sidecar_path(final).name}) to distil again from {resume_dir}, "
                             f"without new environment steps, or use another --out")
        check_same_run(done, meta, f"checkpoint {final}")
        if done.get("steps_done", 0) >= budget:
            log(f"{final} already trained for {done['steps_done']} steps: nothing to do")
            _missed_snapshots(settings.snapshots, run_dir, int(done["steps_done"]), log)
            return str(final)

    curriculum = Curriculum(cur_config, rule=str(hyper["curriculum_rule"]),
                            replay_every=int(hyper["easier_replays"])) if settings.curriculum else None
    state = None
    state_path = resume_dir / "state.pkl"
    if state_path.exists():
        with state_path.open("rb") as f:
            state = pickle.load(f)
        check_identity(state["meta"], identity, f"resume checkpoint {resume_dir}")
        check_same_run(state["meta"], meta, f"resume checkpoint {resume_dir}", before_distill=True)
        if "plugins" in state["meta"] and state["meta"]["plugins"] != plugins:  # older states adopt
            raise ValueError(f"resume checkpoint {resume_dir} was trained with plugins {state['meta'].get('plugins', {})}, "
                             f"this run has {plugins}: a changed plugin cannot continue its training; delete "
                             f"{run_dir} to start again, or use another --out")
        if curriculum is not None:
            curriculum.load_state_dict(state["curriculum"])
    episode_index = state["episodes"] if state else 0
    env = DummyVecEnv([lambda: make_env(settings, hyper, curriculum, episode_index)])
    tb = logs.tensorboard_available()
    if not tb:
        log("tensorboard is not installed: logging CSV only (pip install tensorboard for TensorBoard events)")
    sb3_logger = configure(str(run_dir / "sb3"), ["csv"] + (["tensorboard"] if tb else []))

    if state:
        model = CirlSAC.load(resume_dir / "model.zip", env=env, device=settings.device)
        model.load_replay_buffer(resume_dir / "replay.pkl")
        restore_rng_state(state["rng"])
        steps_done = int(model.num_timesteps)
        log(f"resuming {run_dir} at step {steps_done}, episode {episode_index}")
    else:
        policy_kwargs = dict(features_extractor_class=SceneGraphExtractor,
                             features_extractor_kwargs=dict(encoder=settings.encoder,
                                                            encoder_options=graph_encoder_options(settings, hyper)),
                             net_arch=policy_net_arch(hyper))
        model = CirlSAC("MultiInputPolicy", env, learning_rate=float(hyper["learning_rate"]),
                        buffer_size=int(hyper["buffer_size"]), learning_starts=int(hyper["learning_starts"]),
                        batch_size=int(hyper["batch_size"]), tau=float(hyper["tau"]), gamma=float(hyper["gamma"]),
                        train_freq=int(hyper["train_freq"]), gradient_steps=int(hyper["gradient_steps"]),
                        ent_coef=hyper["ent_coef"], target_entropy=hyper["target_entropy"],
                        replay_buffer_class=SceneGraphReplayBuffer, policy_kwargs=policy_kwargs,
                        seed=settings.seed, device=settings.device, verbose=0)
        steps_done = 0
        logs.truncate_csv(run_dir / "episodes.csv", 0)
    model.bc_weight = float(hyper["bc_weight"])
    model.bc_q_filter = bool(hyper["bc_q_filter"])
    model.expert_labels = str(hyper["expert_labels"])
    model.bc_steps = int(hyper["bc_steps"])
    model.bc_batch_size = int(hyper["bc_batch_size"])
    model.set_logger(sb3_logger)
    csv_path = run_dir / "episodes.csv"
    logs.truncate_csv(csv_path, episode_index)
    new_file = not csv_path.exists() or csv_path.stat().st_size == 0
    columns = logs.CSV_COLUMNS if new_file else logs.csv_header(csv_path)  # a resumed older log keeps its columns
    csv_file = csv_path.open("a", newline="")
    writer = csv.writer(csv_file)
    if new_file:
        writer.writerow(logs.CSV_COLUMNS)
    every = int(hyper["checkpoint_every"])

    def save_resume(model, episodes: int, **done) -> None:
        resume_dir.mkdir(parents=True, exist_ok=True)
        model.save(resume_dir / "model.zip")
        model.save_replay_buffer(resume_dir / "replay.pkl")
        payload = dict(meta=dict(meta, steps_done=int(model.num_timesteps), **done), episodes=episodes, rng=rng_state(),
                       curriculum=curriculum.state_dict() if curriculum else None)
        tmp = state_path.with_suffix(".tmp")
        with tmp.open("wb") as f:
            pickle.dump(payload, f)
        tmp.replace(state_path)
        csv_file.flush()
        logs.plot_training(csv_path, run_dir, curriculum=cur_config)

    class Progress(BaseCallback):
        def __init__(self):
            super().__init__()
            self.bar = tqdm(total=budget, initial=steps_done, unit="step", disable=not progress, dynamic_ncols=True,
                            mininterval=0.5,
                            desc=f"{settings.agent} {identity['task']} seed {settings.seed}")
            self.last_save, self.save_due, self.episode_ended = steps_done, False, False
            self.episodes = episode_index
            self.recent: list[bool] = []
            self.t0, self.n0 = time.perf_counter(), steps_done

        def _on_step(self) -> bool:
            self.bar.update(self.training_env.num_envs)
            self.episode_ended = bool(any(self.locals["dones"]))
            for info, done in zip(self.locals["infos"], self.locals["dones"]):
                if not done or "episode_index" not in info:
                    continue
                row = dict(episode=info["episode_index"], steps=self.num_timesteps, length=info["episode_length"],
                           level_R=f"{info['level_R']:.4f}", level_phi=f"{info['level_phi']:.4f}",
                           demo=int(info["demo"]), success=int(info["success"]), collision=int(info["collision"]),
                           time_out=int(info["time_out"]), **{"return": f"{info['episode_return']:.3f}"},
                           replay=int(info.get("replay", False)), level=int(info.get("level", -1)))
                writer.writerow([row[c] for c in columns])
                self.episodes = info["episode_index"] + 1
                if not info["demo"]:
                    self.recent = (self.recent + [bool(info["success"])])[-30:]
                sr = sum(self.recent) / max(len(self.recent), 1)
                level = "" if curriculum is None else f" R {curriculum.distance:.2f} phi {math.degrees(curriculum.heading_error):.0f}"
                self.bar.set_postfix_str(f"ep {self.episodes}{level} SR {sr:.2f}")
                self.logger.record("train/success_rate", sr)
                if curriculum is not None:
                    self.logger.record("curriculum/R", curriculum.distance)
                    self.logger.record("curriculum/phi", curriculum.heading_error)
                if self.num_timesteps - self.last_save >= 2 * every:  # no episode end came at a rollout's end:
                    save_resume(self.model, self.episodes)            # here, without this step's update
                    self.last_save, self.save_due = self.num_timesteps, False
                elif self.num_timesteps - self.last_save >= every:
                    self.save_due = True
            return True

        def _on_rollout_start(self) -> None:
            # at an episode end that ends a rollout, after its last transition is stored and its update made:
            # a resumed run goes on from the very state (weights, buffer, random streams) of the uninterrupted
            # one, and replays no half-episode (train_freq > 1: the first episode end at a rollout's end)
            if self.save_due and self.episode_ended:
                save_resume(self.model, self.episodes)
                self.last_save, self.save_due = self.num_timesteps, False

        def _on_training_end(self) -> None:
            self.bar.close()
            dt = time.perf_counter() - self.t0
            self.steps_per_s = (self.num_timesteps - self.n0) / max(dt, 1e-9)

    callback = Progress()
    snapshots = None
    if settings.snapshots:  # first in the list: a resume checkpoint past a snapshot's step follows it
        _missed_snapshots([s for s in settings.snapshots if s < steps_done], run_dir, steps_done, log)

        def sidecar(steps: int) -> dict:  # the episodes finished so far: the progress callback counts them
            return dict(meta, budget=steps, steps_done=int(model.num_timesteps), episodes=callback.episodes,
                        curriculum_state=curriculum.state_dict() if curriculum else None, snapshot_of=budget)

        def save_soon() -> None:  # the next episode end (at a rollout's end) writes a resume checkpoint
            callback.save_due = True

        snapshots = SnapshotCallback(run_dir, tuple(s for s in settings.snapshots if s >= steps_done), sidecar,
                                     after_write=save_soon)
    callbacks = [c for c in (snapshots, callback, extra_callback) if c is not None]
    try:
        if steps_done < budget:
            try:
                model.learn(total_timesteps=budget - steps_done, reset_num_timesteps=False,
                            callback=callbacks if len(callbacks) > 1 else callback, progress_bar=False)
            except PluginError as exc:
                callback.bar.close()
                raise PluginError(f"{exc} (while training {run_dir.name}: step {model.num_timesteps}, episode "
                                  f"{callback.episodes})") from exc
            speed = round(callback.steps_per_s, 1)
            # before distilling: an interrupted (or re-configured) distillation starts again from here
            save_resume(model, callback.episodes, steps_per_s=speed)
        else:  # trained already; only the distillation is left (or its settings changed)
            callback.bar.close()
            speed = state["meta"].get("steps_per_s")
            log(f"{steps_done} environment steps done already: distilling only")
        meta_final = dict(meta, steps_done=int(model.num_timesteps), episodes=callback.episodes,
                          curriculum_state=curriculum.state_dict() if curriculum else None, steps_per_s=speed)
        if snapshots is not None:  # those at the budget: the final weights (no distillation with snapshots)
            snapshots.finish(model)
            if snapshots.written:
                log(f"snapshots at {', '.join(map(str, snapshots.written))} steps this session: {run_dir / 'snapshots'}")
        if int(hyper["distill_steps"]) > 0:
            t0 = time.perf_counter()
            fit = model.distill(
                int(hyper["distill_steps"]), int(hyper["distill_batch_size"]), float(hyper["distill_learning_rate"]),
                fresh=bool(hyper["distill_fresh"]), progress=progress,
                net_arch=list(hyper["distill_net_arch"]) or None, standardize=bool(hyper["distill_standardize"]),
                whiten=bool(hyper["distill_whiten"]))
            meta_final["distill_loss"] = round(fit.loss, 4)
            meta_final["distill_s"] = time.perf_counter() - t0  # unrounded: a short fit can take under a millisecond
            meta_final["distill_inputs"] = fit.inputs  # what the first layer is fitted on (bench train's bare fit)
            log(f"distilled the actor: {hyper['distill_steps']} steps in {meta_final['distill_s']:.0f} s, "
                f"squared error {meta_final['distill_loss']:.3f}")
        save_checkpoint(model, final, meta_final)
    finally:
        csv_file.close()
        env.close()
    logs.plot_training(csv_path, run_dir, curriculum=cur_config)
    pace = f"{callback.steps_per_s:.0f} steps/s this session" if steps_done < budget else "no new step this session"
    log(f"trained {model.num_timesteps} steps ({callback.episodes} episodes, {pace}): {final}")
    return str(final)
