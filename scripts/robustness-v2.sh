#!/usr/bin/env bash
# Issue 19's robustness sweeps: dagger's graph encoders, trained on ground-truth or on noisy graphs,
# each checkpoint played on protocol v2's test set at every noise level of the `noisy` builder
# (per-layout noise: one detector graph per layout), then published and compiled.
#
#   bash scripts/robustness-v2.sh                  # sweep (resumable), then publish
#   PUBLISH_ONLY=1 bash scripts/robustness-v2.sh   # copy the finished sweeps and recompile only
#
# Ground-truth-trained checkpoints are the shipped ones (baselines/checkpoints/dagger/; one the grid
# trained but scripts/publish.sh has not shipped yet is shipped first, as publish.sh would);
# noisy-trained ones come from the v2 grid's runs (GRID, `CONFIGS="noisy:target ..." bash
# scripts/baselines.sh`); a missing one is skipped with a line. Each sweep is
# OUT/<task>/dagger-<train builder>-<encoder>-seed<S>/ (records.sqlite),
# JOBS side by side. A sweep whose test records are complete at every level is copied to
# leaderboard/robustness/records/; the board (leaderboard/robustness/) is compiled from those and
# the committed ground-truth `none` rows of leaderboard/v2/records/, the reference line.
set -euo pipefail
cd "$(dirname "$0")/.."
. scripts/lib/records.sh
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
PYTHON=${PYTHON:-.venv/bin/python}
TASKS=${TASKS:-"two-wall random-chairs"}
SEEDS=${SEEDS:-"1 2"}
ENCODERS=${ENCODERS:-"target scene attention"}
TRAIN_BUILDERS=${TRAIN_BUILDERS:-"ground-truth noisy"}
LEVELS=${LEVELS:-0,0.5,1,1.5,2,3,5,10}
JOBS=${JOBS:-2}
GRID=${GRID:-runs/v2-grid}
OUT=${OUT:-runs/robustness}
DEST=${DEST:-leaderboard/robustness}
MD=${MD:-leaderboard/robustness.md}
EPISODES=${EPISODES:-}   # a subset of the test set (stratified), for a quick look; empty: all of it

if [ "${PUBLISH_ONLY:-0}" != 1 ]; then
  for seed in $SEEDS; do
    for task in $TASKS; do
      for train in $TRAIN_BUILDERS; do
        for enc in $ENCODERS; do
          run=$task-$train-$enc-state-v2-seed$seed
          ckpt=$GRID/$task/dagger-$train-$enc-seed$seed/checkpoints/dagger-$run/model.zip
          if [ "$train" = ground-truth ]; then
            shipped=baselines/checkpoints/dagger/$run/model.zip
            if [ ! -f "$shipped" ] && [ -f "$ckpt" ]; then  # trained, not yet published: ship it as publish.sh would
              ship_checkpoint "$ckpt" "$(dirname "$shipped")" > /dev/null
            fi
            ckpt=$shipped
          fi
          if [ ! -f "$ckpt" ]; then echo "skip $task $train $enc seed $seed: no checkpoint $ckpt" >&2; continue; fi
          echo "$task $train $enc $seed $ckpt"
        done
      done
    done
  done | SGBENCH="$SGBENCH" OUT="$OUT" LEVELS="$LEVELS" EPISODES="$EPISODES" xargs -r -P "$JOBS" -L 1 sh -c '
    dir="$OUT/$1/dagger-$2-$3-seed$4"; mkdir -p "$OUT/$1"
    echo "$(date -u +%H:%M) start $1 dagger trained on $2, $3, seed $4 (log: $dir.log)"
    "$SGBENCH" robustness --task "$1" --agent dagger --encoder "$3" --seeds "$4" --checkpoint "$5" \
        --levels "$LEVELS" ${EPISODES:+--episodes "$EPISODES"} --out "$dir" --quiet >> "$dir.log" 2>&1 || { echo "FAILED: see $dir.log"; exit 255; }
    echo "$(date -u +%H:%M) done $1 dagger trained on $2, $3, seed $4"
  ' _
fi

mkdir -p "$DEST/records"
levels=$(echo "$LEVELS" | tr ',' '\n' | grep -c .)
for db in "$OUT"/*/*/records.sqlite; do
  [ -f "$db" ] && complete "$db" || continue
  name=${db#"$OUT/"}; name=${name%/records.sqlite}
  if [ "$(sqlite3 "$db" "SELECT COUNT(*) FROM runs")" -ge "$levels" ] \
      && ! published "$db" "$DEST/records/$name/records.sqlite.gz"; then  # every level, every test episode; new
    publish_records "$db" "$DEST/records/$name/records.sqlite.gz"
  fi
done
refs=()
for task in $TASKS; do
  for r in leaderboard/v2/records/"$task"/dagger-ground-truth-none-seed*/records.sqlite.gz; do [ -f "$r" ] && refs+=("$r"); done
done
"$SGBENCH" leaderboard "$DEST/records" "${refs[@]}" --no-committed --out "$DEST"
# the issue's leaderboard/robustness.md: the board's, with its plot's path from leaderboard/ (MD), then
# what the curves say ($DEST/NOTES.md, hand-written; the board's README.md ends with it too)
if [ -f "$DEST/robustness.md" ]; then
  { sed 's#(robustness\.png)#(robustness/robustness.png)#g; s#(robustness\.csv)#(robustness/robustness.csv)#g' \
        "$DEST/robustness.md"
    if [ -f "$DEST/NOTES.md" ]; then echo; cat "$DEST/NOTES.md"; fi
  } > "$MD.partial"
  mv -f "$MD.partial" "$MD"
fi
