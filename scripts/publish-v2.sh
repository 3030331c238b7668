#!/usr/bin/env bash
# Copy the finished runs of the v2 grid (val and test both recorded) and the reference agents'
# records into leaderboard/v2/records/, ship the ground-truth runs' checkpoints (actor only, as
# `sgbench evaluate` finds them) in baselines/checkpoints/<agent>/, then compile leaderboard/v2/.
#
# A shipped checkpoint is the trained one less its critics and optimizer state (export_checkpoint:
# it acts identically); the published records name it, with its SHA-256, so a user who evaluates
# the shipped checkpoint adds to the same run.  SHIP_ENCODERS: whose checkpoints ship (the graph
# encoders, 1.26 MB each; `none` retrains in 5 minutes, and the issue caps all shipped ones at 40 MB);
# SHIP_BUILDERS="" ships none.
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
PYTHON=${PYTHON:-.venv/bin/python}
GRID=${GRID:-runs/v2-grid}
SHIP_BUILDERS=${SHIP_BUILDERS:-ground-truth}
SHIP_ENCODERS=${SHIP_ENCODERS:-"target scene attention"}
DEST=leaderboard/v2/records
mkdir -p "$DEST"
for db in "$GRID"/*/*/records.sqlite runs/validity/*/records.sqlite; do
  [ -f "$db" ] || continue
  n=$(sqlite3 "$db" "SELECT COUNT(*) FROM episodes")
  want=$(sqlite3 "$db" "SELECT COALESCE(SUM(set_size), 0) FROM runs")
  if [ "$n" -gt 0 ] && [ "$n" -ge "$want" ]; then  # a whole run (every split it has) only
    name=$(echo "${db%/records.sqlite}" | sed "s#^$GRID/##; s#^runs/validity/#reference/#")
    if [ -f "$DEST/$name/records.sqlite" ] && [ "$(sqlite3 "$DEST/$name/records.sqlite" \
        "SELECT COUNT(*) FROM episodes")" = "$n" ]; then continue; fi   # published already: keep its bytes
    mkdir -p "$DEST/$name"
    sqlite3 "$db" ".backup '$DEST/$name/records.sqlite'"
    sqlite3 "$DEST/$name/records.sqlite" "PRAGMA journal_mode=DELETE; VACUUM;" > /dev/null
    IFS='|' read -r ckpt builder agent encoder < <(sqlite3 "$db" \
        "SELECT COALESCE(checkpoint, ''), builder, agent, encoder FROM runs ORDER BY checkpoint IS NULL LIMIT 1")
    if [ -n "$ckpt" ] && [ -f "$ckpt" ] && [[ " $SHIP_BUILDERS " == *" $builder "* ]] \
        && [[ " $SHIP_ENCODERS " == *" $encoder "* ]]; then
      run=$(basename "$(dirname "$ckpt")"); run=${run#"$agent-"}   # <task>-<builder>-<encoder>-<track>-v2-seed<S>
      ship="baselines/checkpoints/$agent/$run"
      sha=$("$PYTHON" - "$ckpt" "$ship" <<'PY'
import sys
from pathlib import Path
from sgbench.records import checkpoint_sha256
from sgbench.training.checkpoints import export_checkpoint
src, ship = sys.argv[1], Path(sys.argv[2])
print(checkpoint_sha256(ship / "model.zip" if (ship / "model.zip").exists() else export_checkpoint(src, ship)))
PY
)
      sqlite3 "$DEST/$name/records.sqlite" "UPDATE runs SET checkpoint='$ship/model.zip', checkpoint_sha256='$sha'; VACUUM;"
    fi
  fi
done
"$SGBENCH" leaderboard "$DEST" --no-committed --out leaderboard/v2
