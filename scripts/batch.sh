#!/usr/bin/env bash
# Runs many transcodes from a manifest through GNU parallel, each row its own
# `dtm-retarget transcode`; a failing row is listed at the end and the others go on.
#
#   scripts/batch.sh MANIFEST.csv [-j N] [--sshloginfile FILE] [-- TRANSCODE-ARGS…]
#
# MANIFEST.csv: one row per job, `performer,subject,output[,config]` (no quoting: paths
# without commas); blank lines, lines starting with `#` and a header row starting with
# `performer` are skipped. `-j N` runs N jobs at once on this machine (default: one per
# core); `--sshloginfile FILE` spreads them over the machines listed there (GNU
# parallel's format), which must see the same paths (a shared file system) and have
# dtm-retarget on their PATH. Arguments after `--` go to every transcode.
# The binary is $DTM_RETARGET, else target/release/dtm-retarget, else dtm-retarget.
# Exit code: 0 when every row succeeded, 1 when some failed (listed), 2 on bad usage.
set -euo pipefail
usage() { echo "usage: scripts/batch.sh MANIFEST.csv [-j N] [--sshloginfile FILE] [-- TRANSCODE-ARGS…]" >&2; exit 2; }
[ $# -ge 1 ] || usage
manifest=$1
shift
[ -f "$manifest" ] || { echo "error: $manifest: no such manifest file" >&2; exit 2; }
par=()
while [ $# -gt 0 ]; do
  case $1 in
    -j) [ $# -ge 2 ] || usage; par+=(-j "$2"); shift 2 ;;
    --sshloginfile) [ $# -ge 2 ] || usage; par+=(--sshloginfile "$2"); shift 2 ;;
    --) shift; break ;;
    *) echo "error: unknown option $1" >&2; usage ;;
  esac
done
extra=("$@")
command -v parallel >/dev/null || { echo "error: GNU parallel is not installed (apt-get install parallel)" >&2; exit 2; }
here=$(cd "$(dirname "$0")/.." && pwd)
if [ -n "${DTM_RETARGET:-}" ]; then bin=$DTM_RETARGET
elif [ -x "$here/target/release/dtm-retarget" ]; then bin=$here/target/release/dtm-retarget
else bin=dtm-retarget; fi

rows=$(mktemp)
log=$(mktemp)
trap 'rm -f "$rows" "$log"' EXIT
grep -v -e '^[[:space:]]*$' -e '^[[:space:]]*#' -e '^performer,' "$manifest" > "$rows" || true
n=$(wc -l < "$rows")
[ "$n" -gt 0 ] || { echo "error: $manifest: no rows" >&2; exit 2; }

DTM_BIN=$bin
DTM_EXTRA=${extra[*]:-}
export DTM_BIN DTM_EXTRA
# One row: performer subject output [config].
run_row() {
  local cfg=()
  [ -n "${4:-}" ] && cfg=(--config "$4")
  # shellcheck disable=SC2086
  "$DTM_BIN" transcode --performer "$1" --subject "$2" --output "$3" "${cfg[@]}" --quiet $DTM_EXTRA
}
export -f run_row
set +e
parallel --will-cite --colsep ',' --joblog "$log" --halt never --env run_row --env DTM_BIN --env DTM_EXTRA \
  "${par[@]}" --tagstring 'row {#}:' run_row {1} {2} {3} {4} :::: "$rows"
set -e
# The job log: Seq Host Starttime JobRuntime Send Receive Exitval Signal Command.
failed=$(awk -F'\t' 'NR > 1 && ($7 != 0 || $8 != 0) { print $1 }' "$log" | sort -n)
ok=$((n - $(printf '%s' "$failed" | grep -c . || true)))
echo "batch: $ok of $n rows done" >&2
if [ -n "$failed" ]; then
  for k in $failed; do
    echo "failed: row $k: $(sed -n "${k}p" "$rows")" >&2
  done
  exit 1
fi
