#!/usr/bin/env bash
# The settings of the graph-free reference agents, chosen on VAL only (never test):
#
#   bash scripts/tune-reference.sh        # every setting below on every task's val set, resumable
#
# Plays each (agent, setting) on the v2 val set of each task into runs/tune-reference/<task>/<name>/,
# then writes leaderboard/v2/reference-tuning.md (the scored-episode val SR of every setting, the chosen one marked).
# The best setting of each agent on a task's val set is the one `sgbench validity` plays on its test set.
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
OUT=${OUT:-runs/tune-reference}
TASKS=${TASKS:-"pole two-wall random-chairs"}
# name|agent|options (space-separated --agent-opt values)
SETTINGS=(
  "sweep-leg0.5|sweep|leg=0.5"
  "sweep-leg1.0|sweep|leg=1.0"
  "sweep-leg1.5|sweep|leg=1.5"
  "prior-search-p1|prior-search|points=1"
  "prior-search-p2|prior-search|points=2"
  "prior-search-p3|prior-search|points=3"
  "prior-search-p4|prior-search|points=4"
  "prior-search-p2-straight|prior-search|points=2 avoid=false"
  "prior-search-p3-fast|prior-search|points=3 speed=1.0"
)
for task in $TASKS; do
  for setting in "${SETTINGS[@]}"; do
    IFS='|' read -r name agent options <<<"$setting"
    args=()
    for o in $options; do args+=(--agent-opt "$o"); done
    echo "[tune-reference] $task $name"
    "$SGBENCH" evaluate --task "$task" --protocol 2 --split val --agent "$agent" "${args[@]}" \
      --out "$OUT/$task/$name" --quiet >"$OUT/$task.$name.log" 2>&1 || { echo "  failed: $OUT/$task.$name.log"; exit 1; }
  done
done
"${PYTHON:-.venv/bin/python}" scripts/tune_reference_table.py --records "$OUT" --out leaderboard/v2/reference-tuning.md
