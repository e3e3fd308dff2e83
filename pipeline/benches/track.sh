#!/usr/bin/env bash
# Tracking benchmark (issue 16): `peristalsis track` on synthetic trials of 960 x 360 grey
# frames at 100 fps, decoding included: a 60 s MP4 (H.264, the issue's "60 s trial in
# under 30 s", >= 200 frames/s on 2 cores), a 20 s AVI (MJPEG) and a 20 s PNG folder.
# The robot runs at 15 rpm so that the fixed camera sees the whole run at a trackable
# scale (at 54 rpm a 60 s run squeezes the markers together; synth refuses that).
# Prints the median wall time of RUNS runs (default 3) and frames per second.
# Usage: pipeline/benches/track.sh [RUNS=3] [path/to/peristalsis]
# (build first: cargo build --workspace; the dev profile optimises the workspace crates)
set -euo pipefail
runs=${1:-3}
bin=${2:-${CARGO_TARGET_DIR:-$HOME/.cache/peristalsis-target}/debug/peristalsis}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "machine: $(nproc) cores, $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | xargs)"
for spec in "mp4 trial.mp4 60" "avi trial.avi 20" "png frames 20"; do
  read -r format name seconds <<<"$spec"
  "$bin" synth --out "$work/$name" --format "$format" --duration-s "$seconds" --rpm 15 \
    --seed 7 >/dev/null
  frames=$((seconds * 100 + 1))
  times=()
  for _ in $(seq "$runs"); do
    start=$(date +%s.%N)
    "$bin" track "$work/$name" --out "$work/out" --no-rrd --no-report >/dev/null
    times+=("$(echo "$(date +%s.%N) - $start" | bc -l)")
  done
  median=$(printf '%s\n' "${times[@]}" | sort -g | awk '{a[NR] = $1} END {print a[int((NR + 1) / 2)]}')
  printf '%-4s %5d frames  median %6.2f s of %d runs  %5.0f frames/s  (runs: %s)\n' \
    "$format" "$frames" "$median" "$runs" "$(echo "$frames / $median" | bc -l)" "${times[*]}"
  rm -rf "$work/$name" "$work/out"
done
