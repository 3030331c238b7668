#!/usr/bin/env bash
# The baseline grids: every committed row of the boards comes from here (then scripts/publish.sh).
#
#   bash scripts/baselines.sh                                           # v2: dagger, ground-truth scene/none/target, 3 tasks, 3 seeds
#   CONFIGS="ground-truth:attention noisy:scene" bash scripts/baselines.sh
#   AGENTS=sac-cirl CONFIGS="ground-truth:scene ground-truth:none" bash scripts/baselines.sh   # the paper's method
#   PROTOCOL=1 AGENTS="dagger sac-cirl" bash scripts/baselines.sh       # v1 (the paper's scenes): scene/none, beside the paper's tables
#   PROTOCOL=1 OUT=runs/grid SKIP_PUBLISHED=0 CONFIGS="ground-truth:scene ground-truth:target ground-truth:none \
#     ground-truth:attention noisy:scene noisy:target noisy:attention" bash scripts/baselines.sh   # v1's 63-run grid (leaderboard/)
#
# Each run of an agent (AGENTS: dagger, sac-cirl) for (task, builder:encoder of CONFIGS, seed) trains
# once under the agent's standard budget (baselines/<agent>.toml), or takes the shipped checkpoint of
# baselines/checkpoints/<agent>/ where one matches, then plays its episodes into one records database,
# OUT/<task>/<agent>-<builder>-<encoder>-seed<S>/records.sqlite (log: that folder's name + .log):
#   - protocol 2 (layouts that vary): trained on train layouts, played on val (to choose) and test
#     (to report); its reference agents' rows are runs/validity's (`sgbench validity`);
#   - protocol 1 (the paper's fixed scenes): the task's frozen episode set, after the reference
#     agents (oracle, random: OUT/<task>/<agent>/).
# Runs are seed-major (seed 0 of every task and configuration first), JOBS side by side (default 2:
# one per core), and resume: rerun the same command after an interruption and finished trainings and
# recorded episodes are kept. A run already published in leaderboard/v<PROTOCOL>/records/ is skipped,
# so the grid resumes on a fresh clone where runs/ is empty (SKIP_PUBLISHED=0 plays it again).
# Nothing here chooses a setting: the standard settings are fixed in baselines/<agent>.toml; any
# comparison that picks one reads the val rows (README, "Protocol v2").
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
PROTOCOL=${PROTOCOL:-2}
case "$PROTOCOL" in
  1) default_configs="ground-truth:scene ground-truth:none" splits="-" ;;
  2) default_configs="ground-truth:scene ground-truth:none ground-truth:target" splits="val test" ;;
  *) echo "scripts/baselines.sh: PROTOCOL=$PROTOCOL: no such protocol; use 1 or 2" >&2; exit 2 ;;
esac
TASKS=${TASKS:-"two-wall random-chairs pole"}
SEEDS=${SEEDS:-"0 1 2"}
JOBS=${JOBS:-2}
AGENTS=${AGENTS:-${AGENT:-dagger}}
CONFIGS=${CONFIGS:-$default_configs}
OUT=${OUT:-runs/v$PROTOCOL-grid}
SKIP_PUBLISHED=${SKIP_PUBLISHED:-1}
PUBLISHED=leaderboard/v$PROTOCOL/records

if [ "$PROTOCOL" = 1 ]; then
  for task in $TASKS; do
    for agent in oracle random; do
      "$SGBENCH" evaluate --task "$task" --protocol 1 --agent "$agent" --workers "$JOBS" --out "$OUT/$task/$agent" --quiet
    done
  done
fi
for seed in $SEEDS; do
  for task in $TASKS; do
    for agent in $AGENTS; do
      for config in $CONFIGS; do
        name="$agent-${config%%:*}-${config##*:}-seed$seed"
        if [ "$SKIP_PUBLISHED" = 1 ] && [ -f "$PUBLISHED/$task/$name/records.sqlite.gz" ]; then
          echo "skip $task $name: published in $PUBLISHED" >&2; continue
        fi
        echo "$task $agent ${config%%:*} ${config##*:} $seed"
      done
    done
  done
done | SGBENCH="$SGBENCH" OUT="$OUT" PROTOCOL="$PROTOCOL" SPLITS="$splits" xargs -r -P "$JOBS" -L 1 sh -c '
  dir="$OUT/$1/$2-$3-$4-seed$5"; log="$dir.log"; mkdir -p "$OUT/$1"   # appended: a rerun keeps the training log
  echo "$(date -u +%H:%M) start $2 $1 $3 $4 seed $5 (log: $log)"
  for split in $SPLITS; do
    [ "$split" = - ] && split_arg="" || split_arg="--split $split"
    "$SGBENCH" evaluate --task "$1" --protocol "$PROTOCOL" $split_arg --agent "$2" --builder "$3" --encoder "$4" \
        --seeds "$5" --out "$dir" --quiet >> "$log" 2>&1 || { echo "FAILED: see $log"; exit 255; }
  done
  echo "$(date -u +%H:%M) done $2 $1 $3 $4 seed $5"
' _
