"""The standards of the SAC-based agents (``baselines/<agent>.toml``) and one run's settings.

Two agents share this training code, each with its own baseline file: ``sac-cirl``
(``baselines/sac-cirl.toml``: the paper's method as closely as these machines allow) and
``dagger`` (``baselines/dagger.toml``: the strong imitation recipe, DAgger labels from the
planner, a cloning loss and a distilled actor). :class:`TrainSettings` names a run (agent,
task, builder, encoder, track, seed, switches and overrides); :func:`resolve_hyper` merges
its overrides into its agent's ``[hyper]`` and ``[curriculum]`` tables and checks them
before any file is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from sgbench.curriculum import CurriculumConfig
from sgbench.sim.spec import tomllib
from sgbench.text import DEFAULT_TEXT_ENCODER

BASELINES_DIR = Path(__file__).resolve().parents[2] / "baselines"
BASELINE_FILES = {"sac-cirl": BASELINES_DIR / "sac-cirl.toml", "dagger": BASELINES_DIR / "dagger.toml"}
"""Each trained agent's baseline file (standard switches, hyper-parameters, curriculum, budgets)."""
TRAINED_AGENTS = tuple(BASELINE_FILES)
DEFAULT_AGENT = "sac-cirl"
"""What :class:`TrainSettings` and ``sgbench train`` train unless told otherwise: the paper's method."""
BASELINE_FILE = BASELINE_FILES["sac-cirl"]
EXPERT_LABELS = ("demos", "all")
"""Which transitions carry the expert's action: demonstration steps only, or every step."""
GRAPH_FRAMES = ("robot", "map")


def check_agent(agent: str) -> str:
    if agent not in BASELINE_FILES:
        raise ValueError(f"unknown trained agent {agent!r}; these train with sgbench train: {', '.join(TRAINED_AGENTS)}")
    return agent


def check_device(device: str) -> str:
    """``device`` if training can run there: ``cpu``, or ``cuda`` / ``cuda:N`` where torch sees that
    CUDA device; else a ValueError that says what to do."""
    device = str(device).strip().lower()
    if device == "cpu":
        return device
    kind, _, index = device.partition(":")
    if kind != "cuda" or (index and not index.isdigit()):
        raise ValueError(f"unknown device {device!r}: use cpu, cuda or cuda:N")
    import torch

    if not torch.cuda.is_available():
        raise ValueError(f"device {device!r}: torch {torch.__version__} sees no CUDA device on this machine "
                         f"(no NVIDIA driver, or a CPU-only torch build: scripts/setup.sh step 3 installs the CUDA "
                         f"build where a driver exists); train with --device cpu")
    if index and int(index) >= torch.cuda.device_count():
        raise ValueError(f"device {device!r}: this machine has {torch.cuda.device_count()} CUDA device(s) "
                         f"(cuda:0 to cuda:{torch.cuda.device_count() - 1})")
    return device


def baseline_file(agent: str = DEFAULT_AGENT) -> Path:
    return BASELINE_FILES[check_agent(agent)]


def load_baseline(agent_or_path: str | Path = DEFAULT_AGENT) -> dict:
    """The parsed baseline file of an agent (``"sac-cirl"``, ``"dagger"``) or at a path:
    ``train``, ``hyper``, ``curriculum`` and ``budgets`` tables."""
    path = BASELINE_FILES[agent_or_path] if isinstance(agent_or_path, str) and agent_or_path in BASELINE_FILES \
        else Path(agent_or_path)
    if not path.exists():
        raise FileNotFoundError(f"baseline file {path} is missing")
    with path.open("rb") as f:
        data = tomllib.load(f)
    for table in ("train", "hyper", "curriculum", "budgets"):
        data.setdefault(table, {})
    unknown = set(data["train"]) - set(TRAIN_DEFAULTS)
    if unknown:
        raise ValueError(f"{path}: unknown [train] keys {sorted(unknown)}; valid: {sorted(TRAIN_DEFAULTS)}")
    return data


TRAIN_DEFAULTS = {"curriculum": True, "imitation": True, "shaping": True}
"""``[train]`` switches of a baseline file (what ``sgbench train`` does unless told otherwise), and
their value where the file does not set them."""


def standard_switches(agent: str = DEFAULT_AGENT) -> dict:
    """An agent's standard training switches: :data:`TRAIN_DEFAULTS` with the ``[train]`` table of its baseline file."""
    return dict(TRAIN_DEFAULTS, **load_baseline(agent)["train"])


def one_of(what: str, value, valid: tuple):
    """``value`` if it is in ``valid``; else a ValueError naming ``what``."""
    if value not in valid:
        raise ValueError(f"{what} must be one of {valid}, got {value!r}")
    return value


HYPER_ADDED = {"bc_q_filter": True, "demo_starts": "level", "action_map": "paper", "expert_labels": "demos",
               "bc_steps": 1, "bc_batch_size": 0, "distill_steps": 0, "distill_batch_size": 256,
               "distill_learning_rate": 1e-3, "distill_fresh": False, "actor_net_arch": [],
               "distill_net_arch": [], "distill_standardize": False, "distill_whiten": False, "graph_frame": "robot"}
"""``[hyper]`` keys added after checkpoints were shipped, with the value those checkpoints were trained under."""
CURRICULUM_FIXES = {"curriculum_start": "ours", "curriculum_steps": "ours", "curriculum_rule": "phi-then-r",
                    "easier_replays": 0, "contact_grace": 0}
"""``[hyper]`` keys of the authors' code's curriculum details and the rule's literal reading (issue
29's ablation), each at the value that trains as before it existed; any agent takes them:

- ``curriculum_start``: ``"ours"`` (the ``[curriculum]`` table's ``r_start``) or ``"authors"``
  (R = 1.2 m + the radius term: ``r_start`` = 1.2 m, the R steps re-spaced to end at ``r_max`` in
  as many steps as before, 0.45 m for the standard's four);
- ``curriculum_steps``: ``"ours"`` or ``"authors"`` (R by 4/60 m, phi by pi/6: the authors'
  code's finer steps);
- ``curriculum_rule``: ``"phi-then-r"`` or ``"literal"`` (:data:`sgbench.curriculum.RULES`);
- ``easier_replays``: every N-th reset replays an easier task (0: off; the authors' code: 5);
- ``contact_grace``: contacts in the first N physics steps of an episode are not collisions
  (0: none; the authors' code: 8, two control steps)."""
HYPER_ADDED.update(CURRICULUM_FIXES)
AUTHORS_R_START = 1.2
"""The authors' code's base start distance (m), added to a radius term that starts at 0."""
AUTHORS_R_STEP = 4.0 / 60.0
"""The authors' code's radius step (m)."""
AUTHORS_PHI_STEP_DEG = 30.0
"""The authors' code's heading step (pi/6), degrees."""


@dataclass
class TrainSettings:
    """One training run of a SAC-based agent (``agent``: ``sac-cirl`` or ``dagger``): what it learns
    on (task, track, builder, encoder, text encoder and their options), its seed and budget
    (environment steps; None: the task's standard budget), its output folder and switches, and its
    overrides of the agent's baseline file. Switches left at None take the agent's ``[train]`` table."""

    task: str
    builder: str = "ground-truth"
    builder_options: dict = field(default_factory=dict)
    encoder: str = "scene"
    encoder_options: dict = field(default_factory=dict)
    text_encoder: str = DEFAULT_TEXT_ENCODER
    track: str = "state"
    seed: int = 0
    budget: int | None = None
    out: str = "runs/train"
    curriculum: bool | None = None
    """The (R, phi) curriculum on or off; None: the baseline file's ``[train] curriculum``."""
    imitation: bool | None = None
    """The control module's episodes (``imitation_share`` of them); None: ``[train] imitation``."""
    imitation_share: float | None = None
    shaping: bool | None = None
    """Train on the paper's reward plus :mod:`sgbench.shaping`'s progress term (weights in ``[hyper]``);
    None: ``[train] shaping``."""
    hyper: dict = field(default_factory=dict)
    """Overrides of the ``[hyper]`` table of the agent's baseline file."""
    curriculum_options: dict = field(default_factory=dict)
    """Overrides of the ``[curriculum]`` table."""
    protocol: int = 1
    """``2``: train on the task's v2 layouts (``train`` split only; ``tasks/v2/``)."""
    agent: str = DEFAULT_AGENT
    """``sac-cirl`` (the paper's method, ``baselines/sac-cirl.toml``) or ``dagger`` (``baselines/dagger.toml``)."""
    device: str = "cpu"
    """Where the networks train: ``cpu`` or ``cuda`` (``cuda:N``), where torch sees a CUDA device
    (:func:`check_device`). Not part of the run's identity: a run resumes on either."""
    snapshots: tuple[int, ...] = ()
    """Step counts at which the run also saves an evaluable checkpoint of its policy
    (:mod:`sgbench.training.snapshots`: ``<run dir>/snapshots/<steps>/model.zip``). Not part of the
    run's identity: snapshots change nothing in the training."""

    def __post_init__(self):
        check_agent(self.agent)
        self.device = check_device(self.device)
        switches = standard_switches(self.agent)
        for key in TRAIN_DEFAULTS:
            if getattr(self, key) is None:
                setattr(self, key, bool(switches[key]))

    @property
    def protocol_version(self) -> str:
        from sgbench.sim.tasks import get_task_spec

        return "2" if get_task_spec(self.task, self.protocol).has_layouts else "1"

    def identity(self) -> dict:
        """What a checkpoint must match to be evaluated or resumed under these settings: the agent
        that trained it (:func:`sgbench.training.checkpoints.checkpoint_agent`), what it learned on
        (``protocol`` only for v2, so v1's checkpoints keep theirs)."""
        from sgbench.sim.tasks import get_task_spec

        out = dict(agent=self.agent, task=get_task_spec(self.task, self.protocol).name, track=self.track,
                   builder=self.builder, builder_options=self.builder_options, encoder=self.encoder,
                   encoder_options=self.encoder_options, text_encoder=self.text_encoder)
        if self.protocol_version != "1":
            out["protocol"] = self.protocol_version
        return out

    def run_name(self) -> str:
        """``<task>-<builder>-<encoder>-<track>[-v2]-seed<S>``: the run without its agent (the name of
        a shipped checkpoint's folder under ``baselines/checkpoints/<agent>/``)."""
        from sgbench.sim.tasks import get_task_spec

        return safe_name(f"{get_task_spec(self.task, self.protocol).name}-{self.builder}-{self.encoder}-{self.track}"
                         f"{'-v2' if self.protocol_version == '2' else ''}-seed{self.seed}")

    def run_dir(self) -> Path:
        """``out/<agent>-<run name>``: a dagger and a sac-cirl run of one configuration never share a folder."""
        return Path(self.out) / f"{self.agent}-{self.run_name()}"


def safe_name(name: str) -> str:
    """``name`` as a portable file or folder name: every character but letters, digits, ``.``, ``_``
    and ``-`` becomes ``_``, and 8 hex digits of the original's hash keep two names apart
    (``pole-my_mod:Enc-...`` -> ``pole-my_mod_Enc-...-3f2a9c1d``); names without such characters stay."""
    import hashlib
    import re

    safe = re.sub(r"[^A-Za-z0-9._-]", "_", name)
    return safe if safe == name else f"{safe}-{hashlib.sha256(name.encode()).hexdigest()[:8]}"


def standard_budget(task: str, agent: str = DEFAULT_AGENT) -> int:
    """The task's standard training budget (environment steps) for ``agent`` from its ``[budgets]`` table."""
    from sgbench.sim.tasks import get_task_spec

    budgets = load_baseline(agent)["budgets"]
    name = get_task_spec(task).name
    if name not in budgets:
        raise ValueError(f"no {agent} budget for task {name!r} in {baseline_file(agent)}; pass --budget")
    return int(budgets[name])


def expert_options(hyper: dict) -> dict:
    """The control module's :class:`sgbench.agents.oracle.OracleAgent` options from the ``[hyper]`` table."""
    return dict(speed=float(hyper["expert_speed"]),
                follower_options=dict(turn_gain=float(hyper["expert_turn_gain"]),
                                      slowdown_distance=float(hyper["expert_slowdown_distance"])))


def resolve_hyper(settings: TrainSettings) -> tuple[dict, CurriculumConfig]:
    """The run's ``[hyper]`` table (the baseline file's, with ``settings.hyper`` and the
    imitation share applied) and its curriculum configuration; a ValueError naming the
    first bad value."""
    base = load_baseline(settings.agent)
    hyper = dict(CURRICULUM_FIXES, **base["hyper"])
    unknown = set(settings.hyper) - set(hyper)
    if unknown:
        raise ValueError(f"unknown {settings.agent} hyper-parameters {sorted(unknown)}; valid: {sorted(hyper)}")
    one_of("graph_frame", settings.hyper.get("graph_frame", hyper["graph_frame"]), GRAPH_FRAMES)
    hyper.update(settings.hyper)
    if int(hyper["bc_steps"]) < 1 or int(hyper["bc_batch_size"]) < 0:
        raise ValueError(f"need bc_steps >= 1 and bc_batch_size >= 0 (0: SAC's batch size), "
                         f"got bc_steps={hyper['bc_steps']}, bc_batch_size={hyper['bc_batch_size']}")
    one_of("expert_labels", hyper["expert_labels"], EXPERT_LABELS)  # before any file is written
    if int(hyper["distill_steps"]) < 0 or int(hyper["distill_batch_size"]) < 1 or float(hyper["distill_learning_rate"]) <= 0:
        raise ValueError(f"need distill_steps >= 0, distill_batch_size >= 1 and distill_learning_rate > 0, got "
                         f"distill_steps={hyper['distill_steps']}, distill_batch_size={hyper['distill_batch_size']}, "
                         f"distill_learning_rate={hyper['distill_learning_rate']}")
    for key, empty in (("actor_net_arch", "net_arch"), ("distill_net_arch", "the actor's")):
        arch = hyper[key]
        if not (isinstance(arch, list) and all(isinstance(n, int) and n > 0 for n in arch)):
            raise ValueError(f"{key} must be a list of positive layer widths ([]: {empty}), got {arch!r}")
    if hyper["distill_net_arch"] and int(hyper["distill_steps"]) > 0 and not hyper["distill_fresh"]:
        raise ValueError(f"distill_net_arch={hyper['distill_net_arch']} needs distill_fresh=true: "
                         f"an actor of new widths starts from new weights")
    if hyper["distill_whiten"] and not hyper["distill_standardize"]:
        raise ValueError("distill_whiten=true needs distill_standardize=true: it projects the standardized features")
    if settings.imitation_share is not None:
        hyper["imitation_share"] = float(settings.imitation_share)
    check_curriculum_fixes(hyper)
    cur = CurriculumConfig.from_dict({**curriculum_table(base["curriculum"], hyper), **settings.curriculum_options})
    return hyper, cur


def check_curriculum_fixes(hyper: dict) -> None:
    """A ValueError naming the first bad :data:`CURRICULUM_FIXES` value of ``hyper``."""
    from sgbench.curriculum import RULES

    one_of("curriculum_start", hyper["curriculum_start"], ("ours", "authors"))
    one_of("curriculum_steps", hyper["curriculum_steps"], ("ours", "authors"))
    one_of("curriculum_rule", hyper["curriculum_rule"], RULES)
    for key in ("easier_replays", "contact_grace"):
        value = hyper[key]
        if isinstance(value, bool) or not isinstance(value, int) or value < 0:
            raise ValueError(f"{key} must be a whole number >= 0 (0: off), got {value!r}")
    if hyper["easier_replays"] == 1:
        raise ValueError("easier_replays=1 would replay every reset (no episode at the level): use 0 (off) or >= 2")


def curriculum_table(table: dict, hyper: dict) -> dict:
    """A ``[curriculum]`` table with ``curriculum_start`` and ``curriculum_steps`` applied: ``"authors"``
    start puts ``r_start`` at 1.2 m and re-spaces ``r_step`` to reach ``r_max`` in the table's number of
    R steps; ``"authors"`` steps set ``r_step`` = 4/60 m and phi's step to 30 degrees."""
    out = dict(table)
    cur = CurriculumConfig.from_dict(dict(table))
    if hyper["curriculum_start"] == "authors":
        steps = max(int(math.floor((cur.r_max - cur.r_start) / cur.r_step + 1e-6)), 1)
        out["r_start"] = AUTHORS_R_START
        out["r_step"] = (cur.r_max - AUTHORS_R_START) / steps
    if hyper["curriculum_steps"] == "authors":
        out["r_step"] = AUTHORS_R_STEP
        out.pop("phi_step", None)
        out["phi_step_deg"] = AUTHORS_PHI_STEP_DEG
    return out


def graph_encoder_options(settings: TrainSettings, hyper: dict) -> dict:
    """The options the policy's graph encoder is built with: the run's ``encoder_options``, and
    ``frame`` = ``[hyper] graph_frame`` for an encoder that takes a ``frame`` option (``target``,
    ``scene``) where the run gives none (an explicit ``--encoder-opt frame=...`` wins)."""
    import inspect

    from sgbench.encoders import ENCODERS

    options = dict(settings.encoder_options)
    if "frame" not in options:
        try:
            takes_frame = "frame" in inspect.signature(ENCODERS.get(settings.encoder)).parameters
        except (TypeError, ValueError):
            takes_frame = False
        if takes_frame:
            options["frame"] = str(hyper["graph_frame"])
    return options


def policy_net_arch(hyper: dict):
    """SB3's ``net_arch``: ``net_arch`` for actor and critics, or ``actor_net_arch`` for the actor where set."""
    if list(hyper["actor_net_arch"]):
        return dict(pi=list(hyper["actor_net_arch"]), qf=list(hyper["net_arch"]))
    return list(hyper["net_arch"])
