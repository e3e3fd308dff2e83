#!/usr/bin/env bash
# Whole-process instruction counts of two `peristalsis` binaries (callgrind), for changes
# meant to keep the speed: wall-clock medians on these hosts drift by 10 to 30 %, the
# instruction count of the same binary does not. Runs, each binary in turn, in a scratch
# folder holding a copy of fixtures/:
#   analyze fixtures/p2-semicolon-mm/trial.csv --no-rrd --no-report
#   controller run --preset closed-loop --no-noise
#   inspect big.mcap / big.csv   (synth --duration-s 300 --fps 100: 30 000 frames x 12 markers)
# Usage: pipeline/benches/instructions.sh OLD_BIN NEW_BIN   (needs valgrind)
set -euo pipefail
[ $# -eq 2 ] || { echo "usage: $0 OLD_BIN NEW_BIN" >&2; exit 2; }
command -v valgrind >/dev/null || { echo "valgrind is not installed" >&2; exit 2; }
old=$(realpath "$1"); new=$(realpath "$2")
root=$(cd "$(dirname "$0")/../.." && pwd)
work=$(mktemp -d); trap 'rm -rf "$work"' EXIT
cp -r "$root/fixtures" "$work/"
cd "$work"
"$new" synth --out big.mcap --duration-s 300 --fps 100 >/dev/null 2>&1
"$new" synth --out big.csv --duration-s 300 --fps 100 >/dev/null 2>&1

count() { # BIN LABEL ARGS...: prints the instruction count
  local bin=$1 label=$2; shift 2
  valgrind --tool=callgrind --callgrind-out-file="$work/$label.cg" "$bin" "$@" \
    >"$work/$label.log" 2>&1 || { echo "$label failed, see $work/$label.log" >&2; exit 1; }
  awk '/^summary:/ {print $2}' "$work/$label.cg"
}

printf '| run | old | new | change |\n|---|---|---|---|\n'
run() { # NAME ARGS...
  local name=$1; shift
  local a b
  a=$(count "$old" "old-$name" "$@")
  b=$(count "$new" "new-$name" "$@")
  awk -v n="$*" -v a="$a" -v b="$b" \
    'BEGIN { printf "| `%s` | %\047d | %\047d | %+.1f %% |\n", n, a, b, 100 * (b - a) / a }'
}
run analyze analyze fixtures/p2-semicolon-mm/trial.csv --no-rrd --no-report --out out
run controller controller run --preset closed-loop --no-noise --out out
run inspect-mcap inspect big.mcap
run inspect-csv inspect big.csv
