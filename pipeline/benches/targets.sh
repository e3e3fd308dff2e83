#!/usr/bin/env bash
# Every speed target of the earlier issues in one run, for before/after comparisons of a
# build change (issue 12): analyze (< 100 ms, .rrd < 200 ms), readers (CSV >= 150 MB/s,
# MCAP >= 300 MB/s), report rendering, controller run (< 20 ms) and 32 x 32 sweep (< 30 s),
# simulation (< 5 s), a batch of N synthetic trials (< 60 s for 1000 on 2 cores), and
# tracking a trial video (>= 200 frames/s on 2 cores, decoding included).
#
# Usage: pipeline/benches/targets.sh [N=1000]  (uses $CARGO_TARGET_DIR like .ci/run)
# Each benchmark prints its own medians; this script only runs them in a fixed order on an
# otherwise idle machine and keeps the raw output in $BENCH_LOG (default: a temp file).
set -euo pipefail
cd "$(dirname "$0")/../.."
export CARGO_TARGET_DIR="${CARGO_TARGET_DIR:-$HOME/.cache/peristalsis-target}"
n=${1:-1000}
log=${BENCH_LOG:-$(mktemp /tmp/peristalsis-bench.XXXXXX)}
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | xargs)" | tee "$log"
echo "commit: $(git rev-parse --short HEAD)$(git diff --quiet || echo ' (modified)')" | tee -a "$log"
# Build everything first so that no benchmark below waits for the compiler. Every bench
# is selected with --workspace: `-p <crate>` resolves other features and rebuilds polars.
cargo build --workspace --all-targets --locked --quiet
for name in analyze ingest render controller sim; do
  echo "== $name" | tee -a "$log"
  cargo bench --locked --quiet --workspace --profile dev --bench "$name" 2>&1 | tee -a "$log"
done
echo "== batch of $n" | tee -a "$log"
pipeline/benches/batch.sh "$n" "$CARGO_TARGET_DIR/debug/peristalsis" 2>&1 | tee -a "$log"
echo "== track (issue 16)" | tee -a "$log"
pipeline/benches/track.sh 3 "$CARGO_TARGET_DIR/debug/peristalsis" 2>&1 | tee -a "$log"
echo "log: $log"
