# Shell helpers of the publishing scripts (sourced): a finished records database into a committed
# folder, as a compact gzip-compressed copy (records.sqlite.gz: about a third of the database's size;
# `sgbench leaderboard` reads both). Needs sqlite3 and gzip.

# sql DB QUERY: QUERY's result on DB, a records.sqlite or a records.sqlite.gz
sql() {
  case "$1" in
    *.gz) local tmp; tmp=$(mktemp); gzip -dc "$1" > "$tmp" && sqlite3 "$tmp" "$2"; local rc=$?; rm -f "$tmp"; return $rc ;;
    *) sqlite3 "$1" "$2" ;;
  esac
}

# episodes DB: how many episode records DB holds (0 for a missing file)
episodes() { if [ -f "$1" ]; then sql "$1" "SELECT COUNT(*) FROM episodes"; else echo 0; fi; }

# complete DB: whether DB holds every episode of every run in it (its runs' set sizes summed), at least one
complete() {
  local n want
  n=$(episodes "$1"); want=$(sql "$1" "SELECT COALESCE(SUM(set_size), 0) FROM runs")
  [ "$n" -gt 0 ] && [ "$n" -ge "$want" ]
}

# published SRC DEST: whether DEST already holds as many episodes as SRC (then its bytes are kept)
published() { [ -f "$2" ] && [ "$(episodes "$2")" = "$(episodes "$1")" ]; }

# snapshot SRC PLAIN: PLAIN becomes a compact single-file copy of the database SRC (a consistent
# snapshot, even while SRC is written)
snapshot() {
  rm -f "$2"
  sqlite3 "$1" ".backup '$2'"
  sqlite3 "$2" "PRAGMA journal_mode=DELETE; VACUUM;" > /dev/null
}

# unpack DEST PLAIN: the database of a published DEST (records.sqlite.gz) into PLAIN, to change it
unpack() { gzip -dc "$1" > "$2"; }

# pack PLAIN DEST: DEST (records.sqlite.gz) becomes PLAIN compressed (no name or time in the
# header: the same database, the same bytes), made beside it and moved into place, so an
# interrupted copy leaves DEST as it was; PLAIN is removed
pack() {
  mkdir -p "$(dirname "$2")"
  gzip -9 -n -c "$1" > "$2.partial"
  mv -f "$2.partial" "$2"
  rm -f "$1"
}

# publish_records SRC DEST: snapshot, then pack
publish_records() {
  local plain
  plain=$(mktemp)
  snapshot "$1" "$plain"
  pack "$plain" "$2"
}

# ship_checkpoint SRC DIR: DIR/model.zip becomes the trained checkpoint SRC less its critics and
# optimizer state (export_checkpoint: it acts identically), with its training log; one already
# there is kept. Prints its SHA-256, as the records name it. Uses $PYTHON (default .venv/bin/python).
ship_checkpoint() {
  "${PYTHON:-.venv/bin/python}" - "$1" "$2" <<'PY'
import sys
from pathlib import Path
from sgbench.records import checkpoint_sha256
from sgbench.training.checkpoints import export_checkpoint
src, ship = sys.argv[1], Path(sys.argv[2])
print(checkpoint_sha256(ship / "model.zip" if (ship / "model.zip").exists() else export_checkpoint(src, ship)))
PY
}
