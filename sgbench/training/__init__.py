"""Training of the SAC-based agents with resumable checkpoints: ``sgbench train --agent sac-cirl|dagger``.

``sac-cirl`` (SGN-CIRL, the paper's method: SAC + curriculum + the control module's episodes)
and ``dagger`` (the planner's imitation recipe: DAgger labels, cloning, a distilled actor) are one
code with two baseline files, ``baselines/sac-cirl.toml`` and ``baselines/dagger.toml``.

The pieces:

- :mod:`.config`: each agent's standard (its baseline file), a run's
  :class:`TrainSettings` and their checked ``[hyper]`` table (:func:`resolve_hyper`);
- :class:`ImitationWrapper` (:mod:`.imitation`): a share of episodes (``imitation_share``, 30% in the paper,
  drawn from each episode's seed) is driven by the control module (the oracle: grid
  Dijkstra path + Pure Pursuit); ``info`` carries ``demo`` and the ``executed_action``;
- :class:`SceneGraphReplayBuffer` (:mod:`.replay`): SB3's DictReplayBuffer with an ``is_demo`` flag per
  transition and the graph keys stored once per distinct graph (a pool), which keeps the
  buffer small although every observation carries a (max_nodes, 6 + D) graph;
- :class:`CirlSAC` (:mod:`.cirl_sac`): SAC that stores the executed (expert) action of demonstration steps
  and the control module's labels of the policy's own steps, clones them after each SAC
  update, and (:meth:`CirlSAC.distill`) fits a fresh actor head to all of them after the
  budget's environment steps;
- :mod:`.checkpoints`: sidecars, the identity a checkpoint must match (its agent first), export
  and the shipped checkpoints of ``baselines/checkpoints/<agent>/``;
- :mod:`.logs`: the per-episode CSV and the curriculum and success plots;
- :func:`run_training` (:mod:`.run`): env stack (the curriculum where ``[train] curriculum`` or
  ``--curriculum`` turns it on), tqdm bar, per-episode CSV, plots, TensorBoard when
  installed, periodic checkpoints (model, replay buffer, curriculum, RNG, counters) and
  resume: running the same command again continues from the last checkpoint, to the weights an
  uninterrupted run ends with.

Output folder (``out_dir/<agent>-<task>-<builder>-<encoder>-<track>[-v2]-seed<S>/``): ``model.zip`` +
``model.json`` (the final checkpoint and its sidecar), ``resume/`` (the last periodic
checkpoint), ``episodes.csv``, ``curriculum.png``, ``success.png``, ``sb3/`` (SB3's
progress CSV, and TensorBoard events when tensorboard is installed), and with ``--snapshots``
``snapshots/<steps>/`` (:mod:`.snapshots`: the policy at those step counts, each evaluable).
"""
