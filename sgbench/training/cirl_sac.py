"""SAC with behaviour cloning of the control module's actions, and the distillation of the actor."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
from stable_baselines3 import SAC


class Distillation(NamedTuple):
    """What :meth:`CirlSAC.distill` did."""

    loss: float
    """The mean squared error of the last 10% of the steps (per transition, summed over the two
    action dimensions, in the actor's [-1, 1] action terms)."""
    inputs: int
    """The number of inputs the head's first layer was fitted on: the features, or with
    ``standardize`` those that vary, or with ``whiten`` their principal directions."""


class CirlSAC(SAC):
    """SAC that stores the executed (expert) action of demonstration steps in the replay buffer.

    With ``bc_weight`` > 0 every SAC gradient step is followed by ``bc_steps`` (default 1)
    behaviour-cloning steps of the actor on a batch of demonstration transitions (with
    ``expert_labels = "all"``: of every transition with an expert label), with the Q-filter of Nair
    et al. (2018, "Overcoming exploration in reinforcement learning with
    demonstrations"): the squared error between the actor's deterministic action and the
    expert's counts only where the critic rates the expert's action at least as high as
    the actor's own. ``bc_weight`` = 0 (the class default) is the paper's method:
    demonstrations reach the policy only through the shared replay buffer;
    ``baselines/dagger.toml`` sets 1.0 (``baselines/sac-cirl.toml`` keeps 0).

    :meth:`distill` (``[hyper] distill_steps`` > 0, run by :func:`run_training` after the
    budget's environment steps) fits the actor to every expert label of the replay buffer.
    """

    bc_weight: float = 0.0
    bc_q_filter: bool = True
    """Clone only where the critic prefers the expert's action (False: every demonstration step)."""
    bc_steps: int = 1
    """Behaviour-cloning steps after each SAC gradient step."""
    bc_batch_size: int = 0
    """Transitions per behaviour-cloning step (0: SAC's batch size)."""
    expert_labels: str = "demos"
    """Which transitions the cloning step reads: ``"demos"`` (demonstrations) or ``"all"``
    (every transition with an expert label: demonstrations and the policy's own labelled steps)."""

    def _setup_model(self) -> None:
        super()._setup_model()
        self._attach_pooling()

    def load_replay_buffer(self, path, truncate_last_traj: bool = True) -> None:
        super().load_replay_buffer(path, truncate_last_traj)
        self._attach_pooling()

    def _attach_pooling(self) -> None:
        """With a poolable graph encoder, the replay buffer pools each graph once and its samples
        carry the pooled rows (:meth:`SceneGraphReplayBuffer.set_pooling`)."""
        buffer, extractor = getattr(self, "replay_buffer", None), getattr(self.actor, "features_extractor", None)
        if callable(getattr(buffer, "set_pooling", None)) and getattr(extractor, "poolable", False):
            buffer.set_pooling(extractor.pool_rows)

    def set_parameters(self, load_path_or_dict, exact_match: bool = True, device="auto") -> None:
        # an exported checkpoint (export_checkpoint) holds the actor's weights only: the rest starts new
        if isinstance(load_path_or_dict, dict) and "actor.optimizer" not in load_path_or_dict:
            exact_match = False
        super().set_parameters(load_path_or_dict, exact_match=exact_match, device=device)

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        super().train(gradient_steps, batch_size)
        if self.bc_weight > 0:
            for _ in range(gradient_steps * self.bc_steps):
                self._behaviour_cloning_step(self.bc_batch_size or batch_size)

    def _behaviour_cloning_step(self, batch_size: int) -> None:
        import torch as th

        buffer = self.replay_buffer
        if self.expert_labels == "all":
            data = buffer.sample_labelled(batch_size, env=self._vec_normalize_env)
        else:
            data = buffer.sample_demonstrations(batch_size, env=self._vec_normalize_env)
        if data is None:
            return
        with th.no_grad():
            if self.bc_q_filter:
                own = self.actor(data.observations, deterministic=True)
                q_expert = th.cat(self.critic(data.observations, data.actions), dim=1).min(dim=1).values
                q_own = th.cat(self.critic(data.observations, own), dim=1).min(dim=1).values
                keep = (q_expert >= q_own).float()
            else:
                keep = th.ones(data.actions.shape[0], device=data.actions.device)
        mean = self.actor(data.observations, deterministic=True)
        error = ((mean - data.actions) ** 2).sum(dim=1)
        loss = self.bc_weight * (keep * error).sum() / keep.sum().clamp(min=1.0)
        self.actor.optimizer.zero_grad()
        loss.backward()
        self.actor.optimizer.step()
        self.logger.record("train/bc_loss", float(loss.detach()))
        self.logger.record("train/bc_kept", float(keep.mean()))

    def distill(self, steps: int, batch_size: int = 256, learning_rate: float = 1e-3, fresh: bool = False,
                progress: bool = False, net_arch: list[int] | None = None, standardize: bool = False,
                whiten: bool = False) -> Distillation:
        """Fit the actor's head to the expert's actions of the replay buffer, after the environment steps.

        ``steps`` Adam steps (``learning_rate``, batches of ``batch_size`` drawn uniformly with
        replacement) on the squared error between the actor's deterministic action and the
        expert's, over every transition with an expert label (``expert_labels = "all"``) or
        every demonstration step (``"demos"``), without the Q-filter: behaviour cloning of
        the DAgger data set that training collected. Uses no environment step.

        The actor's features extractor (the graph encoder and the state features) is kept as
        training left it, a learnable encoder included: the features of the data set are
        extracted once, and only the MLP head (hidden layers, mean and log-std) is fitted.
        ``fresh``: the head starts from new weights instead of the trained actor's.
        ``net_arch``: the head's hidden widths where they differ from the trained actor's
        (needs ``fresh``): a new actor of those widths, on the same extractor, replaces it, and
        the model saves and loads with them (``policy_kwargs``). The critics and the entropy
        coefficient are left as they are.

        ``standardize``: fit the head's first layer on the features standardized over the data
        set (zero mean, unit variance), leaving out the features that do not vary across it
        (on ``pole`` 772 of 780: the command and all but 2 graph features are the same in
        every episode), then fold the scaling back into that layer, which gets zero weight on
        the left-out features.
        The actor then takes the raw features as before. Better conditioned, and each step
        multiplies only the features that vary.

        ``whiten`` (needs ``standardize``): project the standardized features onto their
        principal directions, keeping those above the numerical rank's tolerance (singular
        values above the largest times max(rows, features) times float32's epsilon, as
        ``numpy.linalg.matrix_rank``), each scaled to unit variance; fold that projection back
        into the first layer too. The graph features of a task span few directions (9 of 771
        on ``two-wall``: 6 of the state, the rest the scene configuration), so each step
        multiplies a handful of inputs instead of hundreds, and correlated features no longer
        slow Adam down. Directions the data set never varies along get zero weight.

        :returns: the final loss and the number of fitted inputs (:class:`Distillation`).
        """
        import torch as th
        from tqdm import tqdm

        if steps <= 0 or batch_size <= 0 or learning_rate <= 0:
            raise ValueError(f"need steps, batch_size and learning_rate > 0, got {steps}, {batch_size}, {learning_rate}")
        if whiten and not standardize:
            raise ValueError("whiten projects the standardized features: needs standardize=True")
        buffer = self.replay_buffer
        rows, envs = buffer.flagged_transitions(labelled=self.expert_labels == "all")
        if rows.size == 0:
            raise ValueError("nothing to distill: the replay buffer holds no expert-labelled transition")
        if net_arch is not None and list(net_arch) != list(self.actor.net_arch):
            if not fresh:
                raise ValueError(f"a distilled actor of widths {list(net_arch)} (the trained one's: "
                                 f"{list(self.actor.net_arch)}) must start from new weights: needs fresh=True")
            self._replace_actor(list(net_arch))
        actor = self.actor
        head_modules = (actor.latent_pi, actor.mu, actor.log_std)
        if fresh:
            for part in head_modules:
                for module in part.modules():
                    if hasattr(module, "reset_parameters"):
                        module.reset_parameters()
        targets = th.as_tensor(buffer.expert_actions[rows, envs], device=self.device)
        actor.set_training_mode(False)
        with th.no_grad():  # the extractor is not fitted: each transition's features once
            features = th.cat([actor.extract_features(buffer._get_samples(rows[i:i + 1024], env_indices=envs[i:i + 1024],
                                                                          env=self._vec_normalize_env).observations,
                                                      actor.features_extractor)
                               for i in range(0, rows.size, 1024)])
        hidden, first = actor.latent_pi, None
        if standardize and len(actor.latent_pi) and isinstance(actor.latent_pi[0], th.nn.Linear):
            first = actor.latent_pi[0]
            mean, std = features.mean(dim=0), features.std(dim=0)
            varies = std > 1e-5 * (1.0 + mean.abs())
            scale = std[varies]
            features = (features[:, varies] - mean[varies]) / scale
            project = unproject = th.eye(features.shape[1], device=features.device)  # the standardized features -> the fitted inputs, and back
            if whiten:
                gram = features.double().T @ features.double()
                power, axes = th.linalg.eigh(gram)  # ascending; power = squared singular values of `features`
                singular = power.clamp(min=0.0).sqrt()
                keep = singular > singular[-1] * max(features.shape) * th.finfo(th.float32).eps
                spread = (singular[keep] / max(features.shape[0] - 1, 1) ** 0.5).float()  # each direction's std
                project, unproject = axes[:, keep].float() / spread, axes[:, keep].float() * spread
                features = features @ project
            inner = th.nn.Linear(int(features.shape[1]), first.out_features).to(features.device)  # fresh: its own init
            if not fresh:
                with th.no_grad():  # on this data set the same function of the features as `first`
                    inner.weight.copy_((first.weight[:, varies] * scale) @ unproject)
                    inner.bias.copy_(first.bias + first.weight @ mean)
            hidden = th.nn.Sequential(inner, *actor.latent_pi[1:])
        params = [p for part in (hidden, actor.mu, actor.log_std) for p in part.parameters()]
        optimizer = th.optim.Adam(params, lr=learning_rate)
        tail = []
        for k in tqdm(range(steps), desc="distilling the actor", unit="step", disable=not progress, mininterval=0.5):
            pick = th.as_tensor(np.random.randint(0, rows.size, size=batch_size), device=features.device)
            latent = hidden(features[pick])
            action = actor.action_dist.actions_from_params(actor.mu(latent), actor.log_std(latent), deterministic=True)
            loss = ((action - targets[pick]) ** 2).sum(dim=1).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
            if k >= steps - max(steps // 10, 1):
                tail.append(float(loss.detach()))
        if first is not None:  # fold the standardization into the first layer: it takes the raw features again
            with th.no_grad():
                weight = (inner.weight @ project.T) / scale
                first.weight.zero_()
                first.weight[:, varies] = weight
                first.bias.copy_(inner.bias - weight @ mean[varies])
        return Distillation(float(np.mean(tail)), int(features.shape[1]))

    def _replace_actor(self, net_arch: list[int]) -> None:
        """A new actor with hidden widths ``net_arch`` (and its own optimizer) on the trained
        actor's features extractor, in place of the trained actor; the critics keep theirs.
        Set in ``policy_kwargs`` so that saved models load with it."""
        policy = self.policy
        critic_arch = list(policy.critic_kwargs["net_arch"])
        policy.actor_kwargs["net_arch"] = list(net_arch)
        policy.net_arch = dict(pi=list(net_arch), qf=critic_arch)
        self.policy_kwargs["net_arch"] = dict(policy.net_arch)
        policy.actor = policy.make_actor(policy.actor.features_extractor)  # the trained encoder stays
        policy.actor.optimizer = policy.optimizer_class(policy.actor.parameters(), lr=self.lr_schedule(1),
                                                        **policy.optimizer_kwargs)
        self._create_aliases()

    def _store_transition(self, replay_buffer, buffer_action, new_obs, reward, dones, infos):
        buffer_action = np.array(buffer_action, copy=True)
        infos = list(infos)
        for i, info in enumerate(infos):
            if info.get("demo") and info.get("executed_action") is not None:
                buffer_action[i] = self.policy.scale_action(np.asarray(info["executed_action"], np.float32))
            if info.get("expert_action") is not None:
                infos[i] = dict(info, expert_action=self.policy.scale_action(
                    np.asarray(info["expert_action"], np.float32)))
        super()._store_transition(replay_buffer, buffer_action, new_obs, reward, dones, infos)
