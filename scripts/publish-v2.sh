#!/usr/bin/env bash
# Copy the finished runs of the v2 grid (val and test both recorded) and the reference agents'
# records into leaderboard/v2/records/, then compile leaderboard/v2/ from them.
set -euo pipefail
cd "$(dirname "$0")/.."
SGBENCH=${SGBENCH:-.venv/bin/sgbench}
GRID=${GRID:-runs/v2-grid}
DEST=leaderboard/v2/records
mkdir -p "$DEST"
for db in "$GRID"/*/*/records.sqlite runs/validity/*/records.sqlite; do
  [ -f "$db" ] || continue
  n=$(sqlite3 "$db" "SELECT COUNT(*) FROM episodes")
  want=$(sqlite3 "$db" "SELECT COALESCE(SUM(set_size), 0) FROM runs")
  if [ "$n" -gt 0 ] && [ "$n" -ge "$want" ]; then  # a whole run (every split it has) only
    name=$(echo "${db%/records.sqlite}" | sed "s#^$GRID/##; s#^runs/validity/#reference/#")
    mkdir -p "$DEST/$name"
    sqlite3 "$db" ".backup '$DEST/$name/records.sqlite'"
    sqlite3 "$DEST/$name/records.sqlite" "PRAGMA journal_mode=DELETE; VACUUM;" > /dev/null
  fi
done
"$SGBENCH" leaderboard "$DEST" --no-committed --out leaderboard/v2
