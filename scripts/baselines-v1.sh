#!/usr/bin/env bash
# Protocol v1's rows beside the paper's Tables II/III: both agents, ground-truth `scene` and `none`,
# on the paper's three scenes, 3 seeds each, plus the reference agents (oracle, random).
#
#   bash scripts/baselines-v1.sh && PROTOCOL=1 bash scripts/publish.sh
#   AGENTS=sac-cirl TASKS=pole bash scripts/baselines-v1.sh
#
# Each run trains under its agent's standard v1 budget (baselines/<agent>.toml), or takes the shipped
# checkpoint of baselines/checkpoints/<agent>/ where one matches (dagger's `scene`), then plays the
# task's frozen v1 episode set: OUT/<task>/<agent>-ground-truth-<encoder>-seed<S>/records.sqlite.
# Runs are seed-major, JOBS side by side (default 2: one per core), resumable; a run already
# published whole in leaderboard/v1/records/ is skipped (SKIP_PUBLISHED=0 plays it again).
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
TASKS=${TASKS:-"pole two-wall random-chairs"}
SEEDS=${SEEDS:-"0 1 2"}
JOBS=${JOBS:-2}
AGENTS=${AGENTS:-"dagger sac-cirl"}
ENCODERS=${ENCODERS:-"scene none"}
OUT=${OUT:-runs/v1-grid}
SKIP_PUBLISHED=${SKIP_PUBLISHED:-1}
PUBLISHED=leaderboard/v1/records

for task in $TASKS; do
  for agent in oracle random; do
    "$SGBENCH" evaluate --task "$task" --protocol 1 --agent "$agent" --workers "$JOBS" --out "$OUT/$task/$agent" --quiet
  done
done
for seed in $SEEDS; do
  for task in $TASKS; do
    for agent in $AGENTS; do
      for enc in $ENCODERS; do
        name="$agent-ground-truth-$enc-seed$seed"
        if [ "$SKIP_PUBLISHED" = 1 ] && [ -f "$PUBLISHED/$task/$name/records.sqlite.gz" ]; then
          echo "skip $task $name: published in $PUBLISHED" >&2; continue
        fi
        echo "$task $agent $enc $seed"
      done
    done
  done
done | SGBENCH="$SGBENCH" OUT="$OUT" xargs -r -P "$JOBS" -L 1 sh -c '
  dir="$OUT/$1/$2-ground-truth-$3-seed$4"; log="$dir.log"; mkdir -p "$OUT/$1"
  echo "$(date -u +%H:%M) start $2 $1 ground-truth $3 seed $4 (log: $log)"
  "$SGBENCH" evaluate --task "$1" --protocol 1 --agent "$2" --builder ground-truth --encoder "$3" \
      --seeds "$4" --out "$dir" --quiet >> "$log" 2>&1 || { echo "FAILED: see $log"; exit 255; }
  echo "$(date -u +%H:%M) done $2 $1 ground-truth $3 seed $4"
' _
