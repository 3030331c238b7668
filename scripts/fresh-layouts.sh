#!/usr/bin/env bash
# Frozen test set against fresh test-range layouts, for the top rows of every task (v2 notes):
#
#   bash scripts/fresh-layouts.sh      # resumable; K=20 fresh layouts (120 episodes, 100 scored) per task
#
# Plays the shipped checkpoints of dagger's ground-truth attention, target, scene and none rows (seeds 1 and 2,
# the shipped ones) and the reference agents on K layouts of the test id range outside the frozen
# set (`sgbench evaluate --fresh-layouts K --fresh-seed 0`), into runs/fresh/<task>/<row>/, then
# writes leaderboard/v2/fresh-layouts.md (frozen vs fresh, scored episodes, seed- and layout-aware
# 95% intervals) and the blocked share of random-chairs' fresh layouts.
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
PYTHON=${PYTHON:-.venv/bin/python}
K=${K:-20}
OUT=${OUT:-runs/fresh}
TASKS=${TASKS:-"pole two-wall random-chairs"}
common=(--protocol 2 --split test --fresh-layouts "$K" --fresh-seed 0 --quiet)
for task in $TASKS; do
  for encoder in ${ENCODERS:-attention target scene none}; do
    echo "[fresh-layouts] $task dagger $encoder"
    "$SGBENCH" evaluate --task "$task" --agent dagger --encoder "$encoder" --seeds 1,2 "${common[@]}" \
      --out "$OUT/$task/dagger-ground-truth-$encoder" > /dev/null
  done
  for agent in prior-search spin; do
    opts=$("$PYTHON" -c "from sgbench.validity import REFERENCE_SETTINGS as S; print(' '.join(f'--agent-opt {k}={v}' for k, v in S.get('$task', {}).get('$agent', {}).items()))")
    echo "[fresh-layouts] $task $agent $opts"
    # shellcheck disable=SC2086
    "$SGBENCH" evaluate --task "$task" --agent "$agent" $opts "${common[@]}" --out "$OUT/$task/$agent" > /dev/null
  done
done
"$PYTHON" scripts/fresh_layouts_table.py --fresh "$OUT" --k "$K" --out leaderboard/v2/fresh-layouts.md
