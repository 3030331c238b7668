#!/usr/bin/env bash
# The leaderboard's baseline grid, from nothing to leaderboard/: every number in it comes from here.
#
#   bash scripts/baselines.sh                    # everything (63 dagger runs + oracle + random)
#   TASKS=pole CONFIGS="ground-truth:scene" SEEDS="0 1 2" bash scripts/baselines.sh
#   AGENT=sac-cirl CONFIGS="ground-truth:scene ground-truth:none" bash scripts/baselines.sh   # the paper's method
#
# Each run of AGENT (default dagger; or sac-cirl) for (task, builder, encoder, seed) trains under
# the task's standard budget (baselines/$AGENT.toml), or takes the shipped checkpoint of
# baselines/checkpoints/$AGENT/ where one matches, then plays the task's frozen episode set. JOBS runs go side by side (default 2: one
# per core). Everything resumes: rerun the same command after an interruption and finished
# trainings and recorded episodes are kept. Records: runs/grid/<task>/<run>/records.sqlite.
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
TASKS=${TASKS:-"pole two-wall random-chairs"}
SEEDS=${SEEDS:-"0 1 2"}
JOBS=${JOBS:-2}
AGENT=${AGENT:-dagger}
# the shipped configuration first, then the other graph encoders, the graph-free baseline, noisy graphs
CONFIGS=${CONFIGS:-"ground-truth:scene ground-truth:target ground-truth:none ground-truth:attention noisy:scene noisy:target noisy:attention"}
OUT=${OUT:-runs/grid}

for task in $TASKS; do
  for agent in oracle random; do
    "$SGBENCH" evaluate --task "$task" --agent "$agent" --workers "$JOBS" --out "$OUT/$task/$agent" --quiet
  done
done

for task in $TASKS; do
  for config in $CONFIGS; do
    for seed in $SEEDS; do
      echo "$task ${config%%:*} ${config##*:} $seed"
    done
  done
done | SGBENCH="$SGBENCH" OUT="$OUT" AGENT="$AGENT" xargs -r -P "$JOBS" -L 1 sh -c '
  log="$OUT/$1/logs/$AGENT-$2-$3-seed$4.log"; mkdir -p "$(dirname "$log")"  # appended: a rerun keeps the training log
  echo "$AGENT $1 $2 $3 seed $4 (log: $log)"
  "$SGBENCH" evaluate --task "$1" --agent "$AGENT" --builder "$2" --encoder "$3" --seeds "$4" \
      --out "$OUT/$1/$AGENT-$2-$3-seed$4" --quiet >> "$log" 2>&1 || { echo "FAILED: see $log"; exit 255; }
' _

# ship the scene-encoder checkpoints (policy weights only) so that evaluate and the demo need no training
for task in $TASKS; do
  for seed in $SEEDS; do
    run="$task-ground-truth-scene-state-seed$seed"
    src="$OUT/$task/$AGENT-ground-truth-scene-seed$seed/checkpoints/$AGENT-$run/model.zip"
    if [ -f "$src" ] && [ "$src" -nt "baselines/checkpoints/$AGENT/$run/model.zip" ]; then  # new or retrained only
      "$(dirname "$SGBENCH")/python" -c 'import sys; from sgbench.train import export_checkpoint; print(export_checkpoint(*sys.argv[1:]))' \
          "$src" "baselines/checkpoints/$AGENT/$run"
    fi
  done
done

"$SGBENCH" leaderboard "$OUT" --no-committed --out leaderboard
