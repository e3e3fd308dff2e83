#!/usr/bin/env bash
# Batch benchmark (issue 3): an archive of N synthetic trials (20 s, 100 fps, 12 markers;
# half MCAP with zstd chunks, half CSV in rotating dialects), analyzed by `peristalsis batch`
# with .rrd files: 1 and 2 jobs with the HTML reports, and 2 jobs without them. Reports wall
# time and peak RSS of each run.
# Usage: pipeline/benches/batch.sh [N=1000] [path/to/peristalsis]
# (build first: cargo build --workspace; the dev profile optimises the workspace crates)
set -euo pipefail
n=${1:-1000}
bin=${2:-${CARGO_TARGET_DIR:-$HOME/.cache/peristalsis-target}/debug/peristalsis}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "generating $n trials in $work/archive"
"$(dirname "$0")/archive.sh" "$n" "$work/archive" "$bin"
du -sh "$work/archive"
echo "$(find "$work/archive" -name '*.mcap' | wc -l) MCAP and $(find "$work/archive" -name '*.csv' | wc -l) CSV trials"
# The issue 3 target (< 60 s on 2 cores with .rrd files) predates the HTML reports of issue 6,
# so the last run measures that configuration: .rrd files, no reports.
for run in "1" "2" "2 --no-report"; do
  rm -rf "$work/out"
  read -r jobs extra <<<"$run"
  /usr/bin/time -f "jobs=$jobs ${extra:-(with reports)}: wall %e s, peak RSS %M KiB" \
    "$bin" batch "$work/archive" --out "$work/out" --jobs "$jobs" $extra | tail -1
done
