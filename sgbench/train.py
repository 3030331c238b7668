"""``sgbench train``'s public names, from :mod:`sgbench.training` (where each piece lives).

Checkpoints written before the split name ``sgbench.train.SceneGraphReplayBuffer`` in their
pickles, so it and the rest stay importable from here.
"""

from sgbench.training.checkpoints import (CHECKPOINT_VERSION, SHIPPED_DIR, check_identity, checkpoint_agent,
                                          export_checkpoint, read_sidecar, shipped_checkpoint, shipped_seeds,
                                          sidecar_path)
from sgbench.training.cirl_sac import CirlSAC, Distillation
from sgbench.training.config import (BASELINE_FILE, BASELINE_FILES, HYPER_ADDED, TRAIN_DEFAULTS, TRAINED_AGENTS,
                                     TrainSettings, expert_options, graph_encoder_options, load_baseline,
                                     policy_net_arch, resolve_hyper, standard_budget, standard_switches)
from sgbench.training.imitation import ImitationWrapper
from sgbench.training.logs import CSV_COLUMNS, plot_training
from sgbench.training.replay import POOLED_KEYS, SceneGraphReplayBuffer
from sgbench.training.run import make_env, run_training

__all__ = ["BASELINE_FILE", "BASELINE_FILES", "TRAINED_AGENTS", "checkpoint_agent", "graph_encoder_options",
           "CHECKPOINT_VERSION", "CSV_COLUMNS", "HYPER_ADDED", "POOLED_KEYS", "SHIPPED_DIR",
           "TRAIN_DEFAULTS", "CirlSAC", "Distillation", "ImitationWrapper", "SceneGraphReplayBuffer",
           "TrainSettings", "check_identity", "expert_options", "export_checkpoint", "load_baseline", "make_env",
           "plot_training", "policy_net_arch", "read_sidecar", "resolve_hyper", "run_training", "shipped_checkpoint",
           "shipped_seeds", "sidecar_path", "standard_budget", "standard_switches"]
