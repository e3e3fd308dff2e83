#!/usr/bin/env bash
# Before/after comparison of two builds (issue 12, docs/build.md): every speed-target
# benchmark and the 1000-trial batch, run interleaved (old, new, old, new, ...) so that the
# host's drift of 10 to 30 % over minutes hits both builds alike.
#
# Usage: pipeline/benches/ab.sh OLD_TARGET_DIR NEW_TARGET_DIR [ROUNDS=2] [N=1000]
# Both target dirs must hold a `cargo build --workspace --all-targets` (the bench binaries
# are taken from <dir>/debug/deps, newest first). N=0 skips the batch.
set -euo pipefail
old=$1 new=$2 rounds=${3:-2} n=${4:-1000}
bench_bin() { # <target dir> <bench name>: the newest bench executable of that name
  local f
  f=$(ls -t "$1/debug/deps/" | grep -E "^$2-[0-9a-f]{16}$" | head -1)
  [ -n "$f" ] || { echo "no $2 bench in $1 (build with --all-targets)" >&2; exit 2; }
  echo "$1/debug/deps/$f"
}
for r in $(seq "$rounds"); do
  for name in analyze ingest render controller sim; do
    for t in "$old" "$new"; do
      echo "== round $r $name $t"
      "$(bench_bin "$t" "$name")"
    done
  done
done
[ "$n" -gt 0 ] || exit 0
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
# The archive of batch.sh, written once by the new build and read by both.
"$(dirname "$0")/archive.sh" "$n" "$work/archive" "$new/debug/peristalsis"
for r in $(seq "$rounds"); do
  for flags in "--no-report" ""; do
    for t in "$old" "$new"; do
      rm -rf "$work/out"
      # shellcheck disable=SC2086 # $flags is one flag or none
      /usr/bin/time -f "batch of $n, 2 jobs ${flags:-with reports}, $t: wall %e s, peak RSS %M KiB" \
        "$t/debug/peristalsis" batch "$work/archive" --out "$work/out" --jobs 2 $flags >/dev/null
    done
  done
done
