#!/usr/bin/env bash
# Copy a grid's finished runs (every split of the run recorded) and the reference agents' records
# into leaderboard/v<PROTOCOL>/records/ (<task>/<run>/records.sqlite.gz, compressed), ship the
# chosen runs' checkpoints (actor only, as `sgbench evaluate` finds them) in
# baselines/checkpoints/<agent>/, then compile leaderboard/v<PROTOCOL>/.
#
#   bash scripts/publish.sh               # protocol v2: runs/v2-grid (scripts/baselines.sh) and runs/validity
#   PROTOCOL=1 bash scripts/publish.sh    # protocol v1, the paper's scenes: runs/v1-grid (PROTOCOL=1 bash scripts/baselines.sh)
#
# A shipped checkpoint is the trained one less its critics and optimizer state (export_checkpoint:
# it acts identically) with its training log (episodes.csv); the published records name it, with
# its SHA-256, so a user who evaluates the shipped checkpoint adds to the same run. Which ship:
# SHIP_BUILDERS (v2 default ground-truth; v1 default none), SHIP_ENCODERS (default all four) and
# SHIP_SEEDS (default "1 2"): the issue caps all shipped checkpoints at 40 MB, and two seeds of every
# v2 ground-truth row of both agents fit beside v1's `dagger` `scene` ones (README, "Shipped checkpoints").
# A run published before its checkpoint shipped gets it shipped on the next publish; a published
# run's records keep their bytes. Records made from uncommitted code (code_version "...dirty") are
# refused: commit, then evaluate again.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/records.sh
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
PYTHON=${PYTHON:-.venv/bin/python}
PROTOCOL=${PROTOCOL:-2}
GRID=${GRID:-runs/v$PROTOCOL-grid}
if [ "$PROTOCOL" = 2 ]; then v2_reference=runs/validity v2_ship=ground-truth; else v2_reference="" v2_ship=""; fi
REFERENCE=${REFERENCE-$v2_reference}   # its records are the reference/<agent>/ rows (v1: the grid's own oracle, random)
SHIP_BUILDERS=${SHIP_BUILDERS-$v2_ship}
SHIP_ENCODERS=${SHIP_ENCODERS:-"none target scene attention"}
SHIP_SEEDS=${SHIP_SEEDS:-"1 2"}
DEST=${DEST:-leaderboard/v$PROTOCOL/records}
BOARD=${BOARD:-leaderboard/v$PROTOCOL}
mkdir -p "$DEST"
for db in "$GRID"/*/*/records.sqlite ${REFERENCE:+"$REFERENCE"/*/records.sqlite}; do
  [ -f "$db" ] && complete "$db" || continue
  if [ "$(sql "$db" "SELECT COUNT(*) FROM runs WHERE code_version LIKE '%.dirty'")" != 0 ] && [ "${ALLOW_DIRTY:-0}" != 1 ]; then
    echo "scripts/publish.sh: $db was recorded from uncommitted code (code_version ends in .dirty): not published;" \
         "commit the code and evaluate again (ALLOW_DIRTY=1 publishes it, marked on the board)" >&2
    continue
  fi
  name=${db%/records.sqlite}
  if [ -n "$REFERENCE" ] && [ "${name#"$REFERENCE/"}" != "$name" ]; then name=reference/${name#"$REFERENCE/"}
  else
    name=${name#"$GRID/"}
    # a v2 grid run plays val, then test: not before both are in (the reference agents play test only)
    [ "$PROTOCOL" != 2 ] || [ "$(sqlite3 "$db" "SELECT COUNT(DISTINCT split) FROM runs")" = 2 ] || continue
  fi
  IFS='|' read -r ckpt builder agent encoder seed < <(sqlite3 "$db" \
      "SELECT COALESCE(checkpoint, ''), builder, agent, encoder, seed FROM runs ORDER BY checkpoint IS NULL LIMIT 1")
  ship=""
  if [ -n "$ckpt" ] && [ -f "$ckpt" ] && [ "${ckpt#baselines/checkpoints/}" = "$ckpt" ] \
      && [[ " $SHIP_BUILDERS " == *" $builder "* ]] && [[ " $SHIP_ENCODERS " == *" $encoder "* ]] \
      && [[ " $SHIP_SEEDS " == *" $seed "* ]]; then
    run=$(basename "$(dirname "$ckpt")"); run=${run#"$agent-"}   # <task>-<builder>-<encoder>-<track>[-v2]-seed<S>
    ship="baselines/checkpoints/$agent/$run"
  fi
  dest=$DEST/$name/records.sqlite.gz
  plain=$(mktemp)
  if published "$db" "$dest"; then
    if [ -z "$ship" ] || [ "$(sql "$dest" "SELECT checkpoint FROM runs LIMIT 1")" != "$ckpt" ]; then
      rm -f "$plain"; continue   # keep its bytes (and, once shipped, its checkpoint's name)
    fi
    unpack "$dest" "$plain"      # published before its checkpoint shipped
  else
    snapshot "$db" "$plain"
  fi
  if [ -n "$ship" ]; then  # ship it and name it, with its SHA-256, in the records
    sha=$(ship_checkpoint "$ckpt" "$ship")
    sqlite3 "$plain" "UPDATE runs SET checkpoint='$ship/model.zip', checkpoint_sha256='$sha'; VACUUM;"
  fi
  pack "$plain" "$dest"
done
"$SGBENCH" leaderboard "$DEST" --no-committed --html --out "$BOARD"
