#!/usr/bin/env bash
# Proof of no change, part 1: runs one `peristalsis` binary over the committed fixtures.
#
#   tests/same-outputs/run.sh BIN OUT
#
# BIN: the binary (a copy; it is not modified). OUT: a new (or empty) folder. Every step runs
# with cwd = OUT and relative paths only, in a fixed order, in a fixed environment (env -i:
# TZ=UTC, LC_ALL=C, NO_COLOR=1, TERM=dumb, RUST_LOG unset, RUST_BACKTRACE=0, stdin
# /dev/null, stdout+stderr to a file, so no progress bars). Step <n>-<name> writes
#   OUT/<n>-<name>.log   stdout and stderr of the command
#   OUT/<n>-<name>.rc    its exit code
#   OUT/out/<n>-<name>/  whatever it writes (when it writes files)
# The inputs are copied first to OUT/fixtures and OUT/corpus (from this checkout's
# fixtures/ and tests/corpus/), so OUT is self-contained and two runs see identical paths.
# Then compare two OUT folders with compare.py (README.md beside this file).
# Prints the wall time of every step on stdout (not into OUT: times vary).
set -uo pipefail
# Globs below expand in C collation whatever the caller's locale (step numbers must match).
export LC_ALL=C
umask 022

if [ $# -ne 2 ]; then
  echo "usage: $0 BIN OUT" >&2
  exit 2
fi
here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
bin=$(realpath "$1")
[ -x "$bin" ] || { echo "error: $1: not an executable" >&2; exit 2; }
if [ -e "$2" ] && [ -n "$(ls -A "$2")" ]; then
  echo "error: $2 exists and is not empty; give a new folder" >&2
  exit 2
fi
mkdir -p "$2"
OUT=$(realpath "$2")
command -v ffmpeg >/dev/null || { echo "error: ffmpeg is needed (synth/track of videos)" >&2; exit 2; }

# The binary is always invoked as `peristalsis` through PATH (clap prints argv[0]'s name in
# usage errors), from a folder outside OUT.
bindir=$(mktemp -d /tmp/same-outputs-bin.XXXXXX)
trap 'rm -rf "$bindir"' EXIT
ln -s "$bin" "$bindir/peristalsis"

cd "$OUT"
cp -r "$repo/fixtures" fixtures
cp -r "$repo/tests/corpus" corpus
mkdir -p out

total_start=$(date +%s.%N)
n=0
# step NAME ARGS...: runs `peristalsis ARGS...` as step NNN-NAME.
step() {
  local name
  name=$(printf '%03d-%s' "$n" "$1")
  n=$((n + 1))
  shift
  local t0 t1
  t0=$(date +%s.%N)
  env -i PATH="$bindir:/usr/local/bin:/usr/bin:/bin" HOME="$HOME" TZ=UTC LC_ALL=C LANG=C \
    NO_COLOR=1 TERM=dumb RUST_BACKTRACE=0 \
    peristalsis "$@" </dev/null >"$name.log" 2>&1
  echo $? >"$name.rc"
  t1=$(date +%s.%N)
  awk -v a="$t0" -v b="$t1" -v rc="$(cat "$name.rc")" -v s="$name" \
    'BEGIN { printf "%7.2f s  rc %s  %s\n", b - a, rc, s }'
}
# o NAME: the output folder of the step about to run (out/NNN-NAME).
o() { printf 'out/%03d-%s' "$n" "$1"; }

# --- the command line itself ------------------------------------------------------------
step version --version
step help --help
for c in analyze track inspect batch convert open synth simulate compare reproduce; do
  step "help-$c" "$c" --help
done
step help-summary-merge summary merge --help
step help-summary-diff summary diff --help
step help-controller-run controller run --help
step help-controller-sweep controller sweep --help

# --- analyze: every fixture trial, all outputs (Parquet, JSON, Markdown, HTML, .rrd) ------
for d in fixtures/p2-*/; do
  d=${d%/}
  s="analyze-${d#fixtures/}"
  step "$s" analyze "$d/trial.csv" --out "$(o "$s")"
done
step analyze-p2-semicolon-mm-json analyze fixtures/p2-semicolon-mm/trial.csv --json \
  --variant both,slip --no-rrd --no-report --out "$(o analyze-p2-semicolon-mm-json)"
step analyze-p2-pixels-head-only analyze fixtures/p2-pixels/trial.csv --head-only \
  --variant both_clip --no-rrd --out "$(o analyze-p2-pixels-head-only)"
for f in fixtures/mcap-python/*.mcap; do
  s="analyze-mcap-$(basename "$f" .mcap)"
  step "$s" analyze "$f" --out "$(o "$s")"     # no_markers.mcap: exit 2
done
# Tracker files with a sidecar (fixtures/trackers/README.md: <stem>.toml beside the file).
for f in deeplabcut_single.csv deeplabcut_single.h5 deeplabcut_multi.csv sleap.analysis.csv \
  sleap.analysis.h5 tracker_osp.txt kinovea.csv dltdv8_xypts.csv; do
  s="analyze-trackers-$f"
  step "$s" analyze "fixtures/trackers/$f" --out "$(o "$s")"
done

# --- inspect: its stdout is the output ----------------------------------------------------
for f in fixtures/p2-*/trial.csv fixtures/mcap-python/*.mcap \
  fixtures/trackers/*.csv fixtures/trackers/*.h5 fixtures/trackers/tracker_osp*.txt; do
  s=${f#fixtures/}
  step "inspect-${s//\//-}" inspect "$f"
done
step inspect-kinovea-meta inspect fixtures/trackers/kinovea.csv --meta fixtures/trackers/kinovea.toml

# --- convert: to mcap (each compression, unchunked), csv, parquet, and back ---------------
c=$(o convert)
mkdir -p "$c"
step convert-csv-mcap convert fixtures/p2-semicolon-mm/trial.csv --to mcap --out "$c/trial.mcap"
step convert-csv-mcap-lz4 convert fixtures/p2-comma-decimal/trial.csv --to mcap \
  --mcap-compression lz4 --out "$c/comma-lz4.mcap"
step convert-csv-mcap-none-unchunked convert fixtures/p2-tab-frames/trial.csv --to mcap \
  --mcap-compression none --mcap-unchunked --out "$c/tab-unchunked.mcap"
step convert-mcap-csv convert "$c/trial.mcap" --to csv --out "$c/back.csv"
step convert-mcap-parquet convert "$c/trial.mcap" --to parquet --out "$c/from-mcap.parquet"
step convert-csv-parquet convert fixtures/p2-pixels/trial.csv --to parquet --out "$c/pixels.parquet"
step convert-parquet-csv convert "$c/pixels.parquet" --to csv --out "$c/pixels-back.csv"
step convert-parquet-mcap convert "$c/pixels.parquet" --to mcap --out "$c/pixels.mcap"
step convert-pymcap-csv convert fixtures/mcap-python/point3_per_marker.mcap --to csv \
  --out "$c/point3.csv"
step convert-tracker-mcap convert fixtures/trackers/deeplabcut_single.csv --to mcap \
  --out "$c/dlc.mcap"
step convert-tracker-parquet convert fixtures/trackers/sleap.analysis.h5 --to parquet \
  --out "$c/sleap.parquet"
step convert-exists convert fixtures/p2-semicolon-mm/trial.csv --to mcap --out "$c/trial.mcap"
step convert-force convert fixtures/p2-semicolon-mm/trial.csv --to mcap --force \
  --mcap-compression zstd --out "$c/trial.mcap"
step analyze-converted-mcap analyze "$c/trial.mcap" --no-rrd --no-report \
  --out "$(o analyze-converted-mcap)"

# --- synth: CSV, MCAP and videos (short), then track and analyze the videos ---------------
sy=$(o synth)
mkdir -p "$sy"
step synth-csv synth --out "$sy/s.csv" --duration-s 6 --fps 50 --q-strain 0.5 --q-slip 0.2 \
  --eps-floor 0.3 --noise-ar1 0.5 --dropouts 2 --seed 7
step synth-csv-comma synth --out "$sy/c.csv" --duration-s 4 --separator comma --unit px \
  --name-style underscore --no-time --crlf --bom --reverse-x --seed 8
step synth-mcap synth --out "$sy/m.mcap" --duration-s 4 --seed 9
step synth-mp4 synth --out "$sy/v.mp4" --format mp4 --duration-s 4 --seed 5
step synth-avi synth --out "$sy/v.avi" --format avi --duration-s 2 --seed 5
step synth-png synth --out "$sy/frames" --format png --duration-s 1 --seed 5
step synth-tiff synth --out "$sy/tiff" --format tiff --duration-s 0.5 --seed 5
step analyze-synth-csv analyze "$sy/s.csv" --out "$(o analyze-synth-csv)"
step analyze-synth-mcap analyze "$sy/m.mcap" --no-rrd --out "$(o analyze-synth-mcap)"
step inspect-synth-mp4 inspect "$sy/v.mp4"
step inspect-synth-png inspect "$sy/frames"
step track-mp4 track "$sy/v.mp4" --out "$(o track-mp4)"
step track-avi track "$sy/v.avi" --out "$(o track-avi)"
step track-png track "$sy/frames" --out "$(o track-png)"
step track-tiff track "$sy/tiff" --no-rrd --out "$(o track-tiff)"
step analyze-synth-mp4 analyze "$sy/v.mp4" --out "$(o analyze-synth-mp4)"

# --- batch: an archive of fixture trials, again (unchanged), shards and their merge -------
# The p2 fixtures all have trial_id "trial": in the archive each gets its folder's name
# (a batch refuses two trials with one id; archive-bad below keeps that case).
for d in fixtures/p2-*/; do
  d=${d%/}
  name=${d#fixtures/}
  mkdir -p "archive/$name"
  cp "$d/trial.csv" "archive/$name/"
  sed "s/^trial_id = \"trial\"/trial_id = \"$name\"/" "$d/trial.toml" >"archive/$name/trial.toml"
done
mkdir -p archive/mcap archive/trackers
cp fixtures/mcap-python/marker_frame_zstd.mcap archive/mcap/
cp fixtures/trackers/kinovea.csv fixtures/trackers/kinovea.toml archive/trackers/
mkdir -p archive-bad/a archive-bad/b archive-bad/bad
cp fixtures/p2-tab-frames/trial.csv fixtures/p2-tab-frames/trial.toml archive-bad/a/
cp fixtures/p2-pixels/trial.csv fixtures/p2-pixels/trial.toml archive-bad/b/
cp corpus/non_numeric.csv archive-bad/bad/
step batch batch archive --out "$(o batch)" --jobs 2
b=out/$(printf '%03d' $((n - 1)))-batch
step batch-again batch archive --out "$b" --jobs 2
step batch-shard-0 batch archive --out "$(o batch-shard-0)" --shard 0/2 --no-rrd --no-report
s0=out/$(printf '%03d' $((n - 1)))-batch-shard-0
step batch-shard-1 batch archive --out "$(o batch-shard-1)" --shard 1/2 --no-rrd --no-report \
  --jobs 1
s1=out/$(printf '%03d' $((n - 1)))-batch-shard-1
step batch-summary-merge summary merge "$s0" "$s1" --out "$(o batch-summary-merge)"
# The merged summary against the whole batch (exit 0), one shard against it (exit 1: the
# other shard's trials are missing), and a batch with the whole one as its baseline.
step summary-diff summary diff "$b" "out/$(printf '%03d' $((n - 1)))-batch-summary-merge" \
  --junit "$(o summary-diff)/junit.xml"
step summary-diff-shard summary diff "$b" "$s0" --junit "$(o summary-diff-shard)/junit.xml"
step batch-baseline batch archive --out "$(o batch-baseline)" --no-rrd --no-report \
  --baseline "$b" --junit "$(o batch-baseline)/junit.xml"
# --jobs 1: with two trials of one trial_id the one loaded first wins its folder, so in
# parallel which of them fails depends on thread timing (a nondeterminism; README.md).
step batch-bad batch archive-bad --out "$(o batch-bad)" --jobs 1 --no-rrd --no-report

# --- simulate, controller -----------------------------------------------------------------
step simulate simulate --waves 2 --segments 6 --duration 3 --out "$(o simulate)"
sim=out/$(printf '%03d' $((n - 1)))-simulate
step simulate-bad simulate --waves 4 --out "$(o simulate-bad)"
step controller-run controller run --preset open-loop --steps 400 --no-noise --id open \
  --out "$(o controller-run)"
ctl=out/$(printf '%03d' $((n - 1)))-controller-run
step controller-run-noise controller run --preset closed-loop --steps 300 --seed 3 --tube \
  --out "$(o controller-run-noise)"
step controller-sweep controller sweep --left 1:3:2 --right 6:8:2 --steps 400 --jobs 2 \
  --id sweep --out "$(o controller-sweep)"

# --- compare, open ------------------------------------------------------------------------
a1=$(ls -d out/*-analyze-p2-semicolon-mm | head -1)/trial
step compare compare "$a1" "$sim" "$ctl/open" --out "$(o compare)" --title "Same outputs"
step compare-batch compare "$b" --out "$(o compare-batch)" --no-rrd
step compare-bad compare fixtures --out "$(o compare-bad)"
step open-trial open "$a1"
step open-batch open "$b"
step open-compare open "$(ls -d out/*-compare | head -1)"
step open-controller open "$ctl/open"
step open-bad open fixtures

# --- reproduce (the thesis comparisons; short simulations, no recordings) -----------------
step reproduce reproduce --out "$(o reproduce)" --duration 3 --no-rrd

# --- bad input: every corpus file (exit 2 with the file, line and what was expected) ------
for f in corpus/*.csv; do
  step "analyze-bad-$(basename "$f" .csv)" analyze "$f" --no-rrd --no-report --out out/bad
done
step inspect-bad-binary inspect corpus/binary.csv
step inspect-bad-wrong-length inspect corpus/wrong_length.csv
step convert-bad convert corpus/non_numeric.csv --to mcap --out out/bad.mcap
step track-bad track fixtures/p2-semicolon-mm/trial.csv --out out/bad
step usage-no-args analyze
step usage-unknown-flag analyze fixtures/p2-semicolon-mm/trial.csv --no-such-flag
step usage-bad-variant analyze fixtures/p2-semicolon-mm/trial.csv --variant nope

awk -v a="$total_start" -v b="$(date +%s.%N)" 'BEGIN { printf "%7.2f s  total\n", b - a }'
