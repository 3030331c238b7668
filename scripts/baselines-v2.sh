#!/usr/bin/env bash
# Protocol v2's baseline grid: trained on train layouts, evaluated on val (to choose) and test (to report).
#
#   bash scripts/baselines-v2.sh                                   # dagger: ground-truth scene/none/target, 3 tasks, 3 seeds
#   CONFIGS="ground-truth:attention noisy:scene" bash scripts/baselines-v2.sh
#   AGENT=sac-cirl CONFIGS="ground-truth:scene ground-truth:none" bash scripts/baselines-v2.sh   # the paper's method
#
# Runs are ordered seed-major (seed 0 of every task and configuration first), JOBS side by side
# (default 2: one per core). Each run trains once (resumable; checkpoints in its --out folder), then
# plays the val set and the test set into one records database: OUT/<task>/<agent>-<builder>-<encoder>-seed<S>/.
# A run already published whole in leaderboard/v2/records/ (scripts/publish.sh) is skipped, so the
# grid resumes on a fresh clone where runs/ is empty (SKIP_PUBLISHED=0 retrains it).
# Nothing here chooses a setting: the standard settings are fixed in baselines/$AGENT.toml; any
# comparison that picks one reads the val rows (see README, "Protocol v2").
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
TASKS=${TASKS:-"two-wall random-chairs pole"}
SEEDS=${SEEDS:-"0 1 2"}
JOBS=${JOBS:-2}
AGENT=${AGENT:-dagger}
CONFIGS=${CONFIGS:-"ground-truth:scene ground-truth:none ground-truth:target"}
OUT=${OUT:-runs/v2-grid}
SKIP_PUBLISHED=${SKIP_PUBLISHED:-1}
PUBLISHED=leaderboard/v2/records

for seed in $SEEDS; do
  for task in $TASKS; do
    for config in $CONFIGS; do
      name="$AGENT-${config%%:*}-${config##*:}-seed$seed"
      if [ "$SKIP_PUBLISHED" = 1 ] && [ -f "$PUBLISHED/$task/$name/records.sqlite.gz" ]; then
        echo "skip $task $name: published in $PUBLISHED" >&2; continue
      fi
      echo "$task ${config%%:*} ${config##*:} $seed"
    done
  done
done | SGBENCH="$SGBENCH" OUT="$OUT" AGENT="$AGENT" xargs -r -P "$JOBS" -L 1 sh -c '
  dir="$OUT/$1/$AGENT-$2-$3-seed$4"; log="$dir.log"; mkdir -p "$OUT/$1"
  echo "$(date -u +%H:%M) start $AGENT $1 $2 $3 seed $4 (log: $log)"
  for split in val test; do
    "$SGBENCH" evaluate --task "$1" --protocol 2 --split "$split" --agent "$AGENT" --builder "$2" --encoder "$3" \
        --seeds "$4" --out "$dir" --quiet >> "$log" 2>&1 || { echo "FAILED: see $log"; exit 255; }
  done
  echo "$(date -u +%H:%M) done $AGENT $1 $2 $3 seed $4"
' _
