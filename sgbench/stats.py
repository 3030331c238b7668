"""Seed-aware statistics for the leaderboard, with rliable (Agarwal et al., NeurIPS 2021).

The Wilson interval of a leaderboard row pools the episodes of all its training seeds as
independent trials, so it leaves out how much one training run differs from the next.
This module adds, per row (one configuration on one task, track and split):

- ``SR`` with a **seed-aware 95% interval**: a two-level stratified bootstrap that
  resamples the training seeds and, inside each resampled seed, its episodes;
- the **IQM** over seeds (25%-trimmed mean of the per-seed success rates) with the same
  bootstrap's interval;
- for each graph-encoder row, the **probability of improvement** over the graph-free
  ``none`` row of the same task, track and split, with its interval.

All success rates are fractions in [0, 1]; probabilities too.

The score array
---------------
rliable's estimators take a score array of shape ``(num_runs, num_tasks, ...)`` whose first
axis is resampled independently inside each cell of the others (``StratifiedBootstrap``),
and, with ``task_bootstrap=True``, whose second axis is resampled too (one draw of columns
shared by all rows). For one row we build, from its per-episode records, the 0/1 success
array of shape ``(K, S, B)``:

- axis 0 (rliable's "runs"): the K episodes of one distance bin, sorted by episode id;
- axis 1 (rliable's "tasks"): the S training seeds, sorted;
- axis 2: the B start-distance bins (strata; never resampled).

This needs every (seed, bin) cell to hold the same K episodes. Only episodes that every
seed of the row played are used (all of them for complete runs); where the bins then hold
unequal counts the array is ``(E, S, 1)``: one stratum of all E episodes.

The bootstrap, exactly
----------------------
One replicate (``rliable.library.StratifiedBootstrap(scores, task_bootstrap=True)``):

1. draw S seed indices uniformly with replacement from the S seeds;
2. for each drawn seed slot and each distance bin, independently, draw K episode indices
   with replacement from that seed's K episodes of that bin;
3. the statistic is the vector of S per-seed success rates of the resampled seed slots
   (mean over the resampled episodes and the bins).

From each replicate: SR* = mean of the S per-seed rates (equal weight per seed; on complete
runs the point estimate equals the pooled SR beside the Wilson interval), IQM* =
``rliable.metrics.aggregate_iqm`` of the per-seed rates. ``REPS`` = 2000 replicates; the
95% interval is the 2.5th and 97.5th percentile of the replicates (arch's ``percentile``
method, the one rliable uses by default). With one seed step 1 is trivial and the interval
covers the episodes only: :class:`SeedAware` says so (``basis``). With fewer than 4 seeds the
25% trim removes nothing and IQM equals the mean. A row whose every episode succeeded (or
failed) gives the point interval [1, 1] ([0, 0]): the bootstrap cannot see beyond its data;
read the Wilson interval there.

Probability of improvement of row X over its ``none`` row Y:
``rliable.metrics.probability_of_improvement(x[:, None], y[:, None])`` on the per-seed
success rates: the probability that a random training seed of X scores a higher SR than a
random seed of Y, ties counting 1/2 (Mann-Whitney U / (S_x S_y)). Its interval: the same
statistic on the pairs of replicates (X's r-th with Y's r-th) of the two rows' bootstraps,
which are drawn independently (X's seeds and Y's are separate training runs), percentiles
2.5 and 97.5.

Reproducibility: records are sorted (seed, bin, episode id) before anything, so the order
of the records never matters. rliable 1.2.0's ``StratifiedBootstrap`` draws its indices from
numpy's global generator (it ignores ``random_state``), so each bootstrap runs under a
temporarily seeded global generator, restored afterwards; the seed is ``BOOTSTRAP_SEED``
plus a CRC-32 of the row's key (config hash and split), so a row's numbers depend only on
its own records, never on which other rows are on the board.

Splits: records of protocol v2 carry ``split`` ("val" / "test"); protocol v1 has none (the
column missing or NULL: one set). Every grouping here includes the split, so val rows are
never compared or ranked with test rows.
"""

from __future__ import annotations

import zlib
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import pandas as pd

REPS = 2000
"""Bootstrap replicates per row."""
BOOTSTRAP_SEED = 20211206
"""Base seed of every bootstrap (see the module docstring)."""
CONFIDENCE = 0.95
NO_SPLIT = ""
"""The split label of records without one (protocol v1: one episode set)."""
GRAPH_FREE = ("none", "-")
"""Encoder names of rows that use no graph: no probability of improvement for them."""


def split_labels(frame: pd.DataFrame) -> pd.Series:
    """Each record's split: its ``split`` column with missing/NULL as :data:`NO_SPLIT`."""
    if "split" not in frame:
        return pd.Series(NO_SPLIT, index=frame.index, dtype=object)
    return frame["split"].astype(object).where(frame["split"].notna(), NO_SPLIT).astype(str)


def has_splits(frame: pd.DataFrame) -> bool:
    """Whether any record names a split (protocol v2)."""
    return "split" in frame and bool(frame["split"].notna().any())


@contextmanager
def _global_numpy_seed(seed: int):
    """numpy's global generator seeded for the block, its state restored after it."""
    state = np.random.get_state()
    np.random.seed(seed % 2**32)
    try:
        yield
    finally:
        np.random.set_state(state)


def row_seed(config_hash: str, split: str = NO_SPLIT) -> int:
    """The bootstrap seed of one row: fixed, and a function of the row's key only."""
    return (BOOTSTRAP_SEED + zlib.crc32(f"{config_hash}|{split}".encode())) % 2**32


@dataclass(frozen=True)
class ScoreArray:
    """One row's 0/1 successes arranged for rliable, shape ``(K, S, B)`` (see module docstring)."""

    scores: np.ndarray
    """float64 (K episodes per bin, S seeds, B bins); (E, S, 1) when bins are unequal."""
    seeds: tuple[int, ...]
    levels: tuple[float, ...]
    """Start distances (m) of the strata, ascending; empty when one stratum holds all episodes."""
    common_episodes: int
    """Episodes used per seed: those that every seed played."""
    dropped_episodes: int
    """Records left out because not every seed played their episode."""


def score_array(records: pd.DataFrame) -> ScoreArray:
    """The ``(K, S, B)`` array of one row's records (columns ``seed``, ``episode_id``,
    ``start_distance`` in m, ``success``); independent of the records' order."""
    g = records[["seed", "episode_id", "start_distance", "success"]].copy()
    g["seed"] = g["seed"].astype(int)
    g["episode_id"] = g["episode_id"].astype(str)
    g["level"] = g["start_distance"].astype(float).round(6)
    if g.duplicated(["seed", "episode_id"]).any():
        raise ValueError("one seed has two records of one episode: give the records of one configuration")
    seeds = tuple(sorted(g["seed"].unique()))
    per_seed = g.groupby("episode_id")["seed"].nunique()
    common = set(per_seed.index[per_seed == len(seeds)])
    kept = g[g["episode_id"].isin(common)].sort_values(["seed", "level", "episode_id"], kind="mergesort")
    if kept.empty:
        raise ValueError("no episode was played by every seed of this row")
    first = kept[kept["seed"] == seeds[0]]
    counts = first.groupby("level").size()
    success = kept["success"].astype(float).to_numpy().reshape(len(seeds), -1)  # (S, E), bins in order
    if counts.nunique() == 1:
        k, b = int(counts.iloc[0]), len(counts)
        scores = success.reshape(len(seeds), b, k).transpose(2, 0, 1)  # (K, S, B)
        levels = tuple(float(x) for x in counts.index)
    else:
        scores = success.T[:, :, None]  # (E, S, 1)
        levels = ()
    return ScoreArray(np.ascontiguousarray(scores), seeds, levels, len(common), len(g) - len(kept))


def _per_seed_rates(scores: np.ndarray) -> np.ndarray:
    """(K, S, B) successes -> (S,) per-seed success rates."""
    return scores.mean(axis=(0, 2))


def _iqm(per_seed: np.ndarray) -> float:
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(per_seed)[:, None]))


def _percentiles(values: np.ndarray) -> tuple[float, float]:
    tail = 100 * (1 - CONFIDENCE) / 2
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return float(lo), float(hi)


@dataclass(frozen=True)
class SeedAware:
    """Seed-aware statistics of one leaderboard row (success rates as fractions)."""

    SR: float
    """Mean of the per-seed success rates on the common episodes."""
    SR_lo: float
    SR_hi: float
    IQM: float
    """25%-trimmed mean of the per-seed success rates (the mean below 4 seeds)."""
    IQM_lo: float
    IQM_hi: float
    seeds: int
    basis: str
    """What the bootstrap resampled, e.g. ``seeds x episodes (stratified by 6 distance bins)``."""
    per_seed: np.ndarray = field(repr=False)
    """(S,) per-seed success rates, seeds ascending."""
    replicates: np.ndarray = field(repr=False)
    """(REPS, S) per-seed success rates of each bootstrap replicate."""

    @property
    def one_seed(self) -> bool:
        return self.seeds == 1


def seed_aware(records: pd.DataFrame, seed: int = BOOTSTRAP_SEED, reps: int | None = None) -> SeedAware:
    """SR and IQM with seed-aware 95% intervals for one row's records (one configuration,
    one split): the two-level stratified bootstrap of the module docstring (``reps``: REPS)."""
    from rliable.library import StratifiedBootstrap

    reps = REPS if reps is None else int(reps)
    arr = score_array(records)
    per_seed = _per_seed_rates(arr.scores)
    with _global_numpy_seed(seed):
        bs = StratifiedBootstrap(arr.scores, task_bootstrap=True)
        replicates = np.asarray(bs.apply(_per_seed_rates, reps), dtype=float).reshape(reps, len(arr.seeds))
    sr_lo, sr_hi = _percentiles(replicates.mean(axis=1))
    iqm_lo, iqm_hi = _percentiles(np.array([_iqm(r) for r in replicates]))
    strata = f"stratified by {len(arr.levels)} distance bins" if arr.levels else "one stratum: unequal distance bins"
    basis = ("episodes only (1 seed)" if len(arr.seeds) == 1 else "seeds x episodes") + f" ({strata})"
    if arr.dropped_episodes:
        basis += f"; on the {arr.common_episodes} episodes every seed played ({arr.dropped_episodes} records left out)"
    return SeedAware(SR=float(per_seed.mean()), SR_lo=sr_lo, SR_hi=sr_hi, IQM=_iqm(per_seed), IQM_lo=iqm_lo,
                     IQM_hi=iqm_hi, seeds=len(arr.seeds), basis=basis, per_seed=per_seed, replicates=replicates)


def probability_of_improvement(x: SeedAware, y: SeedAware) -> tuple[float, float, float]:
    """P(X > Y) over training seeds (rliable's, ties 1/2) with its 95% bootstrap interval,
    from two rows' seed-aware bootstraps: ``(P, lo, hi)``."""
    from rliable import metrics

    point = float(metrics.probability_of_improvement(x.per_seed[:, None], y.per_seed[:, None]))
    reps = min(len(x.replicates), len(y.replicates))
    values = np.array([metrics.probability_of_improvement(x.replicates[r][:, None], y.replicates[r][:, None])
                       for r in range(reps)])
    lo, hi = _percentiles(values)
    return point, lo, hi


def _base_name(name) -> str:
    """``scene (frame="map")`` -> ``scene``."""
    return str(name).split(" (")[0]


def graph_free_reference(table: pd.DataFrame, i) -> object | None:
    """The index of row ``i``'s graph-free reference in ``table`` (rows with columns agent,
    builder, encoder, budget, split): the ``none`` row of the same agent (with its options, but
    for what it was trained on: column ``agent_base`` where the table has it), budget and split;
    the one of the same builder if there is one, else builder ``-``, else the only one. None for
    graph-free rows and where no single reference exists."""
    row = table.loc[i]
    if _base_name(row["encoder"]) in GRAPH_FREE:
        return None
    agent = "agent_base" if "agent_base" in table else "agent"
    same = table[(table["encoder"].map(_base_name) == "none") & (table[agent] == row[agent])
                 & (table["budget"] == row["budget"]) & (table["split"] == row["split"])]
    for pick in (same[same["builder"] == row["builder"]], same[same["builder"] == "-"], same):
        if len(pick) == 1:
            return pick.index[0]
    return None


def seed_aware_columns(frame: pd.DataFrame, table: pd.DataFrame, reps: int | None = None) -> pd.DataFrame:
    """The seed-aware columns for the rows of one leaderboard table.

    ``frame``: the table's per-episode records (one protocol version, track and task);
    ``table``: its rows, with ``config_hash`` and ``split`` (:data:`NO_SPLIT` for none) beside
    agent, builder, encoder and budget. Returns a frame on ``table``'s index with
    ``SR_seed_lo``, ``SR_seed_hi``, ``seed_aware_basis``, ``IQM``, ``IQM_lo``, ``IQM_hi``,
    ``P_gt_none``, ``P_gt_none_lo``, ``P_gt_none_hi`` (NaN where no reference row) and
    ``none_config_hash`` (the reference row's)."""
    splits = split_labels(frame)
    results: dict = {}
    for i, row in table.iterrows():
        records = frame[(frame["config_hash"] == row["config_hash"]) & (splits == row["split"])]
        results[i] = seed_aware(records, seed=row_seed(row["config_hash"], row["split"]), reps=reps)
    out = []
    for i, row in table.iterrows():
        r = results[i]
        cols = dict(SR_seed_lo=r.SR_lo, SR_seed_hi=r.SR_hi, seed_aware_basis=r.basis, IQM=r.IQM, IQM_lo=r.IQM_lo,
                    IQM_hi=r.IQM_hi, P_gt_none=np.nan, P_gt_none_lo=np.nan, P_gt_none_hi=np.nan, none_config_hash="")
        ref = graph_free_reference(table, i)
        if ref is not None:
            p, lo, hi = probability_of_improvement(r, results[ref])
            cols.update(P_gt_none=p, P_gt_none_lo=lo, P_gt_none_hi=hi, none_config_hash=table.loc[ref, "config_hash"])
        out.append(cols)
    return pd.DataFrame(out, index=table.index)


def split_rank(splits: pd.Series) -> pd.Series:
    """Sort key of split labels: test (and v1's single set) first, then val, then any other."""
    return splits.map({"test": 0, NO_SPLIT: 0, "val": 1}).fillna(2).astype(int)


STATS_EXPLANATION = (
    "'SR [seed-aware 95%]' is a 95% interval of SR that respects training seeds: a stratified bootstrap "
    "(rliable, 2000 replicates) that resamples the seeds and, inside each resampled seed, the episodes of "
    "each distance bin, so it widens when seeds disagree, where the Wilson interval treats every episode "
    "of every seed as an independent trial; § marks a row of one seed, whose interval covers the episodes "
    "only (at 0% or 100% the bootstrap interval is a point: read Wilson's there). 'IQM' is the interquartile mean of the per-seed success rates (the plain mean below 4 seeds). "
    "'P(> none)' is, for a graph encoder, the probability that one of its training seeds scores a higher SR "
    "than one of the graph-free `none` row's (same agent, budget, task and split; rliable's probability of "
    "improvement, ties counting half: 0.5 means no difference), with its bootstrap interval. The exact "
    "procedure is in `sgbench/stats.py`.")
