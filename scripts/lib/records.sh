# Shell helpers of the publishing scripts (sourced): copying a finished records database into a
# committed folder. Needs sqlite3.

# episodes DB: how many episode records DB holds (0 for a missing file)
episodes() { if [ -f "$1" ]; then sqlite3 "$1" "SELECT COUNT(*) FROM episodes"; else echo 0; fi; }

# complete DB: whether DB holds every episode of every run in it (its runs' set sizes summed), at least one
complete() {
  local n want
  n=$(episodes "$1"); want=$(sqlite3 "$1" "SELECT COALESCE(SUM(set_size), 0) FROM runs")
  [ "$n" -gt 0 ] && [ "$n" -ge "$want" ]
}

# published SRC DEST: whether DEST already holds as many episodes as SRC (then its bytes are kept)
published() { [ -f "$2" ] && [ "$(episodes "$2")" = "$(episodes "$1")" ]; }

# publish_records SRC DEST: DEST becomes a compact single-file copy of SRC (a consistent snapshot,
# even while SRC is written), made beside it and moved into place: an interrupted copy leaves
# DEST as it was.
publish_records() {
  local tmp="$2.partial"
  mkdir -p "$(dirname "$2")"
  rm -f "$tmp"
  sqlite3 "$1" ".backup '$tmp'"
  sqlite3 "$tmp" "PRAGMA journal_mode=DELETE; VACUUM;" > /dev/null
  mv -f "$tmp" "$2"
}
