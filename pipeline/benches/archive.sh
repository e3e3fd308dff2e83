#!/usr/bin/env bash
# The benchmark archive of batch.sh and ab.sh: N synthetic trials (20 s, 100 fps,
# 12 markers) in ten day folders, odd ones MCAP with zstd chunks, even ones CSV in rotating
# dialects (separator semicolon/tab/comma, decimal comma on every other non-comma file).
# Usage: pipeline/benches/archive.sh N DIR path/to/peristalsis
set -euo pipefail
n=$1 dir=$2 bin=$3
seps=(semicolon tab comma)
for ((i = 0; i < n; i++)); do
  day="$dir/day$((i % 10))"
  mkdir -p "$day"
  if [ $((i % 2)) -eq 1 ]; then
    "$bin" synth --out "$day/run$i.mcap" --trial-id "run$i" --seed "$i" --duration-s 20 --fps 100 \
      --eps-floor 0.3 --q-slip 0.1 >/dev/null
    continue
  fi
  sep=${seps[$((i / 2 % 3))]}
  extra=()
  [ "$sep" != comma ] && [ $((i / 2 % 2)) -eq 0 ] && extra=(--decimal-comma)
  "$bin" synth --out "$day/run$i.csv" --trial-id "run$i" --seed "$i" --duration-s 20 --fps 100 \
    --separator "$sep" "${extra[@]}" --eps-floor 0.3 --q-slip 0.1 >/dev/null
done
