"""Seed- and layout-aware statistics for the leaderboard, on rliable's estimators (Agarwal et al., NeurIPS 2021).

The Wilson interval of a leaderboard row pools the episodes of all its training seeds as
independent trials. They are not: every seed of a row plays the same episodes, and on
protocol v2 the episodes cluster in layouts (one episode per start distance on each). This
module adds, per row (one configuration on one task, track and split):

- ``SR`` with a **seed- and layout-aware 95% interval**: a two-way (crossed) bootstrap that
  resamples the training seeds and, independently, the layouts;
- the **IQM** over seeds (25%-trimmed mean of the per-seed success rates; rliable's
  ``aggregate_iqm``, which is ``scipy.stats.trim_mean``) with the same bootstrap's interval;
- for each graph-encoder row, the **probability of improvement** over the graph-free
  ``none`` row of the same task, track and split (rliable's), with its interval.

All success rates are fractions in [0, 1]; probabilities too.

The data of one row
-------------------
From its per-episode records, the 0/1 success matrix ``x`` of shape ``(S, E)``: S training
seeds (ascending) by the E episodes that every seed played (by episode id). Each episode
belongs to one **cluster**: its layout (protocol v2), or itself where records carry no
layout (protocol v1: one fixed scene). Clusters lie in **strata**: one stratum of all
layouts on v2 (every layout holds one episode of every start distance, so resampling whole
layouts keeps the distances balanced); on v1 the start-distance bins (each episode its own
cluster, resampled within its bin, as before).

The bootstrap, exactly
----------------------
One replicate:

1. draw S seed slots uniformly with replacement from the S seeds;
2. independently, inside every stratum of L_h clusters, draw L_h clusters uniformly with
   replacement (their multiplicities ``w``);
3. per seed slot, its success rate over the drawn clusters' episodes:
   ``sum_e w[c(e)] x[s, e] / sum_e w[c(e)]``; with equal-size strata (v1's equal bins, v2's one
   stratum) this is the mean over strata of the per-stratum rates, as the point estimate is.

SR* = mean of the S per-seed rates (equal weight per seed; on complete runs the point
estimate equals the pooled SR beside the Wilson interval); IQM* = the trimmed mean of the
same. ``REPS`` = 2000 replicates; the 95% interval is the 2.5th and 97.5th percentile (the
percentile method, rliable's default). This is the "pigeonhole" bootstrap for crossed
random effects (Owen 2007, Ann. Appl. Stat. 1(2)), mildly conservative; rliable's
``StratifiedBootstrap`` has no crossed design (its ``task_bootstrap`` resamples the runs
anew inside each task), so the draws are numpy's and the estimators rliable's. With one
seed step 1 is trivial and the interval covers layouts (v2) or episodes (v1) only:
:class:`SeedAware` says so (``basis``). With fewer than 4 seeds the 25% trim removes nothing
and IQM equals the mean. A row whose every episode succeeded (or failed) gives the point
interval [1, 1] ([0, 0]): the bootstrap cannot see beyond its data; read Wilson's there.

Shared layout draws: step 2 is seeded by the clusters alone (:func:`cluster_seed`), so every
row played on the same episodes sees the same layout draws in its r-th replicate; step 1 by
the row's key (:func:`row_seed`). A row's numbers depend only on its own records and its
episode set, never on which other rows are on the board.

Probability of improvement of row X over row Y:
``rliable.metrics.probability_of_improvement`` on the per-seed success rates: the
probability that a random training seed of X scores a higher SR than a random seed of Y,
ties counting 1/2 (Mann-Whitney U / (S_x S_y)). Its interval: the same statistic on the
pairs of replicates (X's r-th with Y's r-th: the same layout draws where both played the
same episodes, independent seed draws, as the two rows' seeds are separate training runs),
percentiles 2.5 and 97.5.

Splits: records of protocol v2 carry ``split`` ("val" / "test"); protocol v1 has none (the
column missing or NULL: one set). Every grouping here includes the split, so val rows are
never compared or ranked with test rows.
"""

from __future__ import annotations

import zlib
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


def row_seed(config_hash: str, split: str = NO_SPLIT) -> int:
    """The seed of one row's seed draws: fixed, and a function of the row's key only."""
    return (BOOTSTRAP_SEED + zlib.crc32(f"{config_hash}|{split}".encode())) % 2**32


def cluster_seed(clusters: np.ndarray, strata: np.ndarray) -> int:
    """The seed of the cluster (layout) draws: a function of the episode grouping only, so rows
    played on the same episodes share their layout draws."""
    blob = np.concatenate([np.asarray(clusters, dtype=np.int64), [-1], np.asarray(strata, dtype=np.int64)])
    return (BOOTSTRAP_SEED + zlib.crc32(blob.tobytes())) % 2**32


@dataclass(frozen=True)
class ScoreArray:
    """One row's 0/1 successes and their grouping (see the module docstring)."""

    scores: np.ndarray
    """float64 (S seeds, E episodes): seeds ascending, episodes by (stratum, cluster, episode id)."""
    clusters: np.ndarray
    """(E,) int: each episode's cluster (0..L-1), numbered in order of appearance."""
    strata: np.ndarray
    """(L,) int: each cluster's stratum."""
    seeds: tuple[int, ...]
    by_layout: bool
    """Clusters are layouts (protocol v2); else each episode is its own cluster, strata the distance bins."""
    levels: tuple[float, ...]
    """Start distances (m) of the strata where they are distance bins; empty otherwise."""
    common_episodes: int
    """Episodes used per seed: those that every seed played."""
    dropped_episodes: int
    """Records left out because not every seed played their episode."""

    @property
    def n_clusters(self) -> int:
        return len(self.strata)


def score_array(records: pd.DataFrame) -> ScoreArray:
    """The success matrix and grouping of one row's records (columns ``seed``, ``episode_id``,
    ``start_distance`` in m, ``success``, optionally ``layout``); independent of the records' order."""
    cols = ["seed", "episode_id", "start_distance", "success"]
    by_layout = "layout" in records and bool(records["layout"].notna().all()) and len(records) > 0
    g = records[cols + (["layout"] if by_layout else [])].copy()
    g["seed"] = g["seed"].astype(int)
    g["episode_id"] = g["episode_id"].astype(str)
    g["level"] = g["start_distance"].astype(float).round(6)
    if g.duplicated(["seed", "episode_id"]).any():
        raise ValueError("one seed has two records of one episode: give the records of one configuration")
    seeds = tuple(sorted(g["seed"].unique()))
    per_seed = g.groupby("episode_id")["seed"].nunique()
    common = set(per_seed.index[per_seed == len(seeds)])
    kept = g[g["episode_id"].isin(common)]
    if kept.empty:
        raise ValueError("no episode was played by every seed of this row")
    if by_layout:
        kept = kept.assign(cluster_key=kept["layout"].astype(np.int64), stratum_key=0)
    else:
        kept = kept.assign(cluster_key=kept["episode_id"], stratum_key=kept["level"])
    kept = kept.sort_values(["seed", "stratum_key", "cluster_key", "episode_id"], kind="mergesort")
    first = kept[kept["seed"] == seeds[0]]
    success = kept["success"].astype(float).to_numpy().reshape(len(seeds), -1)  # (S, E), same episode order per seed
    cluster_codes, cluster_of = np.unique(first["cluster_key"].to_numpy(), return_inverse=True)
    order = pd.unique(cluster_of)  # number clusters in order of appearance
    renumber = np.empty(len(cluster_codes), dtype=np.int64)
    renumber[order] = np.arange(len(order))
    clusters = renumber[cluster_of]
    stratum_of_cluster = pd.Series(first["stratum_key"].to_numpy()).groupby(clusters).first()
    stratum_codes, strata = np.unique(stratum_of_cluster.to_numpy(), return_inverse=True)
    levels = () if by_layout else tuple(float(v) for v in stratum_codes)
    return ScoreArray(np.ascontiguousarray(success), clusters.astype(np.int64), strata.astype(np.int64), seeds,
                      by_layout, levels, len(common), len(g) - len(kept))


def _cluster_weights(arr: ScoreArray, reps: int, rng: np.random.Generator) -> np.ndarray:
    """(reps, L) multiplicities of each cluster: inside each stratum, L_h draws with replacement."""
    weights = np.zeros((reps, arr.n_clusters))
    for h in np.unique(arr.strata):
        members = np.flatnonzero(arr.strata == h)
        weights[:, members] = rng.multinomial(len(members), np.full(len(members), 1 / len(members)), size=reps)
    return weights


def _cluster_sums(arr: ScoreArray) -> tuple[np.ndarray, np.ndarray]:
    """Per seed and cluster, the successes ``(S, L)``; per cluster, the episodes ``(L,)``."""
    members = np.zeros((len(arr.clusters), arr.n_clusters))
    members[np.arange(len(arr.clusters)), arr.clusters] = 1.0
    return arr.scores @ members, members.sum(axis=0)


def _per_seed_rates(arr: ScoreArray) -> np.ndarray:
    """(S,) per-seed success rates: the mean over strata of the per-stratum rates (equal strata: the plain mean)."""
    sums, sizes = _cluster_sums(arr)
    strata = np.unique(arr.strata)
    return np.mean([sums[:, arr.strata == h].sum(axis=1) / sizes[arr.strata == h].sum() for h in strata], axis=0)


def bootstrap_per_seed_rates(arr: ScoreArray, reps: int, seed: int) -> np.ndarray:
    """(reps, S) per-seed success rates of each replicate of the two-way bootstrap (module docstring).

    Vectorised: a replicate's rate for seed slot j is ``(w @ C[s_j]) / (w @ n)`` with ``C`` the
    per-cluster successes and ``n`` the per-cluster episode counts."""
    sums, sizes = _cluster_sums(arr)
    weights = _cluster_weights(arr, reps, np.random.default_rng(cluster_seed(arr.clusters, arr.strata)))
    seed_slots = np.random.default_rng(seed).integers(0, len(arr.seeds), size=(reps, len(arr.seeds)))
    strata = np.unique(arr.strata)
    rates = np.zeros((reps, len(arr.seeds)))
    for h in strata:  # mean over strata of the per-stratum rates, as the point estimate
        inside = arr.strata == h
        w = weights[:, inside]
        rates += (w @ sums[:, inside].T) / (w @ sizes[inside])[:, None]
    rates /= len(strata)
    return np.take_along_axis(rates, seed_slots, axis=1)


def _iqm(per_seed: np.ndarray) -> float:
    from rliable import metrics

    return float(metrics.aggregate_iqm(np.asarray(per_seed)[:, None]))


def _iqm_rows(replicates: np.ndarray) -> np.ndarray:
    """rliable's IQM (``scipy.stats.trim_mean(..., 0.25)``) of every replicate at once."""
    from scipy.stats import trim_mean

    return trim_mean(replicates, proportiontocut=0.25, axis=1)


def _percentiles(values: np.ndarray) -> tuple[float, float]:
    tail = 100 * (1 - CONFIDENCE) / 2
    lo, hi = np.percentile(values, [tail, 100 - tail])
    return float(lo), float(hi)


@dataclass(frozen=True)
class SeedAware:
    """Seed- and layout-aware statistics of one leaderboard row (success rates as fractions)."""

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
    """What the bootstrap resampled, e.g. ``seeds x layouts (50 layouts)``."""
    per_seed: np.ndarray = field(repr=False)
    """(S,) per-seed success rates, seeds ascending."""
    replicates: np.ndarray = field(repr=False)
    """(REPS, S) per-seed success rates of each bootstrap replicate."""

    @property
    def one_seed(self) -> bool:
        return self.seeds == 1


def seed_aware(records: pd.DataFrame, seed: int = BOOTSTRAP_SEED, reps: int | None = None) -> SeedAware:
    """SR and IQM with seed- and layout-aware 95% intervals for one row's records (one
    configuration, one split): the two-way bootstrap of the module docstring (``reps``: REPS)."""
    reps = REPS if reps is None else int(reps)
    arr = score_array(records)
    per_seed = _per_seed_rates(arr)
    replicates = bootstrap_per_seed_rates(arr, reps, seed)
    sr_lo, sr_hi = _percentiles(replicates.mean(axis=1))
    iqm_lo, iqm_hi = _percentiles(_iqm_rows(replicates))
    unit, detail = (("layouts", f"{arr.n_clusters} layouts") if arr.by_layout else
                    ("episodes", f"stratified by {len(arr.levels)} distance bins"))
    basis = f"{unit} only (1 seed; {detail})" if len(arr.seeds) == 1 else f"seeds x {unit} ({detail})"
    if arr.dropped_episodes:
        basis += f"; on the {arr.common_episodes} episodes every seed played ({arr.dropped_episodes} records left out)"
    return SeedAware(SR=float(per_seed.mean()), SR_lo=sr_lo, SR_hi=sr_hi, IQM=_iqm(per_seed), IQM_lo=iqm_lo,
                     IQM_hi=iqm_hi, seeds=len(arr.seeds), basis=basis, per_seed=per_seed, replicates=replicates)


def _improvement_rows(x: np.ndarray, y: np.ndarray) -> np.ndarray:
    """rliable's probability of improvement (ties 1/2) of every replicate pair at once: ``x`` (R, Sx), ``y`` (R, Sy)."""
    greater = (x[:, :, None] > y[:, None, :]).mean(axis=(1, 2))
    ties = (x[:, :, None] == y[:, None, :]).mean(axis=(1, 2))
    return greater + 0.5 * ties


def probability_of_improvement(x: SeedAware, y: SeedAware) -> tuple[float, float, float]:
    """P(X > Y) over training seeds (rliable's, ties 1/2) with its 95% bootstrap interval,
    from two rows' bootstraps: ``(P, lo, hi)``."""
    from rliable import metrics

    point = float(metrics.probability_of_improvement(x.per_seed[:, None], y.per_seed[:, None]))
    reps = min(len(x.replicates), len(y.replicates))
    lo, hi = _percentiles(_improvement_rows(x.replicates[:reps], y.replicates[:reps]))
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


PRIVILEGED_AGENTS = ("oracle", "greedy")
"""Agents that read the target (the ceiling and a smoke test): never part of the floor."""
MAP_AWARE_AGENTS = ("prior-goal",)
"""Graph-free agents that also know the floor plan: part of the floor, marked on the boards."""


def is_floor_candidate(row) -> bool:
    """Whether a board row sees no graph and no target (a reference agent or a learned ``none``) on a
    full episode set: the rows whose best is the floor."""
    agent = _base_name(row.get("agent_base", row["agent"]))
    return (_base_name(row["encoder"]) in GRAPH_FREE and agent not in PRIVILEGED_AGENTS
            and not bool(row.get("partial", False)))


def floor_columns(table: pd.DataFrame) -> pd.DataFrame:
    """The floor of each split of one board and every row's verdict against it.

    The floor is the floor candidate (:func:`is_floor_candidate`) with the highest SR in the row's
    split; a graph-encoder row is ``above`` it when its seed-aware interval lies wholly above the
    floor's (``SR_seed_lo > floor's SR_seed_hi``), ``below`` when wholly below, else ``not apart``.
    Returns, on ``table``'s index: ``floor`` (the floor row's agent, builder, encoder), ``floor_SR``,
    ``floor_lo``, ``floor_hi`` and ``vs_floor`` (empty for rows that see no graph, and where the
    split has no candidate)."""
    out = pd.DataFrame(index=table.index, data=dict(floor="", floor_SR=np.nan, floor_lo=np.nan, floor_hi=np.nan,
                                                    vs_floor=""))
    splits = table["split"] if "split" in table else pd.Series(NO_SPLIT, index=table.index)
    for split in splits.unique():
        rows = table[splits == split]
        candidates = rows[[is_floor_candidate(r) for _, r in rows.iterrows()]]
        if candidates.empty:
            continue
        best = candidates.sort_values(["SR", "SR_seed_lo"], ascending=False, kind="stable").iloc[0]
        label = " / ".join(str(best[k]) for k in ("agent", "builder", "encoder"))
        out.loc[rows.index, ["floor", "floor_SR", "floor_lo", "floor_hi"]] = [label, best["SR"], best["SR_seed_lo"],
                                                                              best["SR_seed_hi"]]
        for i, r in rows.iterrows():
            if _base_name(r["encoder"]) in GRAPH_FREE:
                continue
            out.loc[i, "vs_floor"] = ("above" if r["SR_seed_lo"] > best["SR_seed_hi"] else
                                      "below" if r["SR_seed_hi"] < best["SR_seed_lo"] else "not apart")
    return out


def improvement_over(frame: pd.DataFrame, table: pd.DataFrame, rows: set, references: set,
                     reps: int | None = None) -> pd.Series:
    """``frame``: the records the table's numbers count (protocol v2: the scored episodes).

    For each row of ``table`` whose ``config_hash`` is in ``rows`` (a user's), P(> R) against every
    row R whose hash is in ``references`` (the committed ones): same split, same agent (with its
    options, but for what it was trained on) where the references hold one, else every reference
    row that does not read the target. A text per row, e.g. ``attention 0.00; target 0.50; none
    1.00`` (rliable's probability of improvement over training seeds, :func:`probability_of_improvement`);
    empty for other rows."""
    splits = split_labels(frame)
    cache: dict = {}

    def stats_of(i):
        if i not in cache:
            r = table.loc[i]
            records = frame[(frame["config_hash"] == r["config_hash"]) & (splits == r.get("split", NO_SPLIT))]
            cache[i] = seed_aware(records, seed=row_seed(r["config_hash"], r.get("split", NO_SPLIT)), reps=reps)
        return cache[i]

    agent = "agent_base" if "agent_base" in table else "agent"
    out = pd.Series("", index=table.index, dtype=object)
    for i, row in table.iterrows():
        if row["config_hash"] not in rows:
            continue
        same_split = table[(table.get("split", NO_SPLIT) == row.get("split", NO_SPLIT))
                           & table["config_hash"].isin(references) & (table.index != i)]
        refs = same_split[same_split[agent] == row[agent]]
        if refs.empty:
            refs = same_split[~same_split[agent].map(_base_name).isin(PRIVILEGED_AGENTS)]
        parts = []
        for j, ref in refs.iterrows():
            p, _, _ = probability_of_improvement(stats_of(i), stats_of(j))
            name = (ref["encoder"] if ref[agent] == row[agent] else
                    str(ref["agent"]) if _base_name(ref["encoder"]) == "-" else f"{ref['agent']} {ref['encoder']}")
            parts.append(f"{name} {p:.2f}")
        out[i] = "; ".join(parts)
    return out


def split_rank(splits: pd.Series) -> pd.Series:
    """Sort key of split labels: test (and v1's single set) first, then val, then any other."""
    return splits.map({"test": 0, NO_SPLIT: 0, "val": 1}).fillna(2).astype(int)


STATS_EXPLANATION = (
    "'SR [seed-aware 95%]' is a 95% interval of SR that respects how the episodes were sampled: a two-way "
    "bootstrap (2000 replicates) that resamples the training seeds and, independently, the layouts "
    "(protocol v2: every seed plays the same episodes, six to a layout) or the episodes of each distance bin "
    "(protocol v1: one fixed scene), so it widens when seeds or layouts disagree, where the Wilson interval "
    "treats every episode of every seed as an independent trial; § marks a row of one seed, whose interval "
    "covers the layouts (or episodes) only (at 0% or 100% the bootstrap interval is a point: read Wilson's "
    "there). 'IQM' is the interquartile mean of the per-seed success rates (the plain mean below 4 seeds). "
    "'P(> none)' is, for a graph encoder, the probability that one of its training seeds scores a higher SR "
    "than one of the graph-free `none` row's (same agent, budget, task and split; rliable's probability of "
    "improvement, ties counting half: 0.5 means no difference), with its bootstrap interval. 'vs floor' sets "
    "a graph encoder's seed-aware interval against the floor's: the best row of the split that sees no graph "
    "and no target (the graph-free reference agents and every learned `none`); *above* only when the two "
    "intervals are apart. On protocol v2 every number counts the scored episodes only: those that start "
    "more than the success distance plus 0.25 m from the goal (1.5 m and beyond), since a start inside the "
    "success distance is won by turning on the spot. The exact procedure is in `sgbench/stats.py`.")
