#!/usr/bin/env bash
# The 15-minute budget check of issue 16: wall time of one seed of the two slowest standard v2
# configurations (`sac-cirl` `scene` on random-chairs, `dagger` `attention` on two-wall), side by
# side (one core each, as the grid runs them), each with an empty layout store (a fresh machine's
# first run of its seed and task). Run it on an otherwise idle host.
#
#   bash scripts/time-budget.sh          # about 15 minutes; OUT=/tmp/time-budget (removed first)
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
OUT=${OUT:-/tmp/time-budget}
rm -rf "$OUT"; mkdir -p "$OUT"
run() {  # name, then sgbench train arguments
  local name=$1; shift
  local start rc=0; start=$(date +%s)
  SGBENCH_LAYOUT_STORE="$OUT/store-$name" "$SGBENCH" train "$@" --protocol 2 --seed 0 \
      --out "$OUT/$name" --quiet > "$OUT/$name.log" 2>&1 || rc=$?
  echo "$name: $(( $(date +%s) - start )) s wall (rc $rc); $(tail -n 2 "$OUT/$name.log" | head -n 1)" >> "$OUT/summary.txt"
}
run sac-cirl-scene-random-chairs --agent sac-cirl --task random-chairs --encoder scene &
run dagger-attention-two-wall --agent dagger --task two-wall --encoder attention &
wait
cat "$OUT/summary.txt"
