#!/usr/bin/env bash
# Copy the finished runs of the v2 grid (val and test both recorded) and the reference agents'
# records into leaderboard/v2/records/, ship the ground-truth runs' checkpoints (actor only, as
# `sgbench evaluate` finds them) in baselines/checkpoints/<agent>/, then compile leaderboard/v2/.
#
# A shipped checkpoint is the trained one less its critics and optimizer state (export_checkpoint:
# it acts identically); the published records name it, with its SHA-256, so a user who evaluates
# the shipped checkpoint adds to the same run.  SHIP_ENCODERS, SHIP_BUILDERS: whose checkpoints
# ship (default: every encoder's on ground truth; deflated, 0.2-0.7 MB each; the issue caps all
# shipped ones at 40 MB); SHIP_BUILDERS="" ships none. A run published before its checkpoint
# shipped gets it shipped on the next publish.
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
PYTHON=${PYTHON:-.venv/bin/python}
GRID=${GRID:-runs/v2-grid}
SHIP_BUILDERS=${SHIP_BUILDERS:-ground-truth}
SHIP_ENCODERS=${SHIP_ENCODERS:-"none target scene attention"}
DEST=leaderboard/v2/records
mkdir -p "$DEST"
for db in "$GRID"/*/*/records.sqlite runs/validity/*/records.sqlite; do
  [ -f "$db" ] || continue
  n=$(sqlite3 "$db" "SELECT COUNT(*) FROM episodes")
  want=$(sqlite3 "$db" "SELECT COALESCE(SUM(set_size), 0) FROM runs")
  if [ "$n" -gt 0 ] && [ "$n" -ge "$want" ]; then  # a whole run (every split it has) only
    name=$(echo "${db%/records.sqlite}" | sed "s#^$GRID/##; s#^runs/validity/#reference/#")
    IFS='|' read -r ckpt builder agent encoder < <(sqlite3 "$db" \
        "SELECT COALESCE(checkpoint, ''), builder, agent, encoder FROM runs ORDER BY checkpoint IS NULL LIMIT 1")
    ship=""
    if [ -n "$ckpt" ] && [ -f "$ckpt" ] && [[ " $SHIP_BUILDERS " == *" $builder "* ]] \
        && [[ " $SHIP_ENCODERS " == *" $encoder "* ]]; then
      run=$(basename "$(dirname "$ckpt")"); run=${run#"$agent-"}   # <task>-<builder>-<encoder>-<track>-v2-seed<S>
      ship="baselines/checkpoints/$agent/$run"
    fi
    published=0
    if [ -f "$DEST/$name/records.sqlite" ] && [ "$(sqlite3 "$DEST/$name/records.sqlite" \
        "SELECT COUNT(*) FROM episodes")" = "$n" ]; then published=1; fi
    if [ "$published" = 1 ] && { [ -z "$ship" ] || [ -f "$ship/model.zip" ]; }; then continue; fi  # keep its bytes
    if [ "$published" = 0 ]; then
      mkdir -p "$DEST/$name"
      sqlite3 "$db" ".backup '$DEST/$name/records.sqlite'"
      sqlite3 "$DEST/$name/records.sqlite" "PRAGMA journal_mode=DELETE; VACUUM;" > /dev/null
    fi
    if [ -n "$ship" ]; then  # published before its checkpoint shipped, or new: ship it and name it in the records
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
