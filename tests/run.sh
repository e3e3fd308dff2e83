#!/usr/bin/env bash
# The README's test command: the whole test suite on a fresh machine, with nothing
# installed by hand first.
#
# 1. Installs what the tests need when it is missing: Debian's `chromium` (the report
#    test opens the HTML reports headless), Debian's `ffmpeg` (the video tests) and a venv
#    with `rerun-sdk==0.36.3` (the `.rrd` files are checked by Rerun's own
#    `rerun rrd verify`) and `playwright==1.66.1` (the page-width test drives that chromium
#    with it; no browser is downloaded).
# 2. Runs `cargo test --workspace --locked`, reusing the build of the README's first
#    command (same target dir, same features: no second dependency build).
# 3. Puts `peristalsis` on the PATH with the README's install line (into a temporary
#    CARGO_INSTALL_ROOT, so the user's ~/.cargo/bin is left alone) and runs the README's
#    first command and every line of every block tagged `sh readme-example` through it:
#    README.md first, then every Markdown file under docs/ sorted by path, in one scratch
#    folder that sees `fixtures/` (so an example may use what an earlier one wrote).
# 4. Prints one closing line: `summary: N passed, N failed, N skipped`.
#
# A check that cannot run is never counted as passed: without chromium and without a way
# to install it (not root, no sudo) the browser test is skipped and shown as skipped, and
# under CI (CI=true) that is a failure.
set -euo pipefail
cd "$(dirname "$0")/.."
root=$PWD
log_dir=$(mktemp -d /tmp/peristalsis-tests.XXXXXX)
passed=0 failed=0 skipped=0
skipped_notes=()
failed_notes=()

# --- 1. what the tests need -------------------------------------------------------
# `sudo -n`: never wait for a password prompt (CI has no standard input).
as_root() { if [ "$(id -u)" -eq 0 ]; then "$@"; else sudo -n "$@"; fi; }
can_install() { [ "$(id -u)" -eq 0 ] || sudo -n true 2>/dev/null; }

skip_browser=()
if ! command -v chromium >/dev/null 2>&1; then
  if can_install && command -v apt-get >/dev/null 2>&1; then
    echo "== installing Debian's chromium (the report test needs it)"
    as_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq chromium >/dev/null
  elif [ "${CI:-}" = true ]; then
    echo "error: chromium is missing and cannot be installed here (no root, no sudo, no apt-get)" >&2
    exit 1
  else
    echo "warning: no chromium and no way to install it: the browser test is SKIPPED" >&2
    skip_browser=(--skip browser::)
    skipped=$((skipped + 1))
    skipped_notes+=("browser test (no chromium: apt-get install chromium)")
  fi
fi
command -v chromium >/dev/null 2>&1 && chromium --version

# The video tests encode and decode MP4 and AVI files with the ffmpeg CLI, as
# `peristalsis track` does; without it they fail (they are not skipped).
if ! command -v ffmpeg >/dev/null 2>&1; then
  if can_install && command -v apt-get >/dev/null 2>&1; then
    echo "== installing Debian's ffmpeg (the video tests need it)"
    as_root apt-get update -qq
    DEBIAN_FRONTEND=noninteractive as_root apt-get install -y -qq ffmpeg >/dev/null
  else
    echo "error: ffmpeg is missing and cannot be installed here (no root, no sudo, no apt-get):" \
      "install it (apt-get install ffmpeg, brew install ffmpeg) and run again" >&2
    exit 1
  fi
fi
ffmpeg -version | head -1

venv="${PERISTALSIS_VENV:-$HOME/.cache/peristalsis-venv}"
if [ ! -x "$venv/bin/rerun" ]; then
  echo "== installing rerun-sdk==0.36.3 into $venv (for rerun rrd verify)"
  python3 -m venv "$venv"
  "$venv/bin/pip" install --quiet rerun-sdk==0.36.3
fi
# The page-width test (tests/browser/fit_page.py) drives Debian's chromium with Playwright
# for Python: the package only, `playwright install` (a browser download) is not needed.
if ! "$venv/bin/python" -c 'import playwright' 2>/dev/null; then
  echo "== installing playwright==1.66.1 into $venv (for the page-width browser test)"
  "$venv/bin/pip" install --quiet playwright==1.66.1
fi
# The tests find the venv where this script put it.
export PERISTALSIS_VENV="$venv"

# --- 2. the test suite --------------------------------------------------------------
echo "== cargo test --workspace --locked"
start=$(date +%s)
set +e
cargo test --workspace --locked -- "${skip_browser[@]}" 2>&1 | tee "$log_dir/cargo-test.log"
cargo_rc=${PIPESTATUS[0]}
set -e
read -r p f i < <(grep -E '^test result:' "$log_dir/cargo-test.log" |
  awk '{p += $4; f += $6; i += $8} END {print p + 0, f + 0, i + 0}')
passed=$((passed + p)) failed=$((failed + f)) skipped=$((skipped + i))
[ "$i" -gt 0 ] && skipped_notes+=("$i #[ignore] tests (run with cargo test -- --ignored)")
if [ "$cargo_rc" -ne 0 ] && [ "$f" -eq 0 ]; then
  # A build error or a crashed test binary prints no failing `test result:` line.
  failed=$((failed + 1))
  failed_notes+=("cargo test exited $cargo_rc (see $log_dir/cargo-test.log)")
fi
echo "cargo test took $(($(date +%s) - start)) s"
shots=$(ls "${CARGO_TARGET_DIR:-$root/target}"/tmp/browser/*.png 2>/dev/null | tr '\n' ' ' || true)
echo "report screenshots (test artefacts): ${shots:-none}"

# --- 3. the documented examples through the installed `peristalsis` ----------------
# The install line is the README's (`cargo install ... --path pipeline`); it reuses the
# build above and copies the binary. The examples are the README's first command, then the
# `sh readme-example` blocks of README.md and of docs/**/*.md, in this fixed order: README.md,
# then the docs files sorted by path (C locale), each file's blocks top to bottom. They all
# run in one scratch folder, so a later example may read what an earlier one wrote
# (`peristalsis open out/trial` needs the first command's output).
install_line=$(grep -m1 -E '^cargo install .*--path pipeline' README.md || true)
scratch="$log_dir/readme"
mkdir -p "$scratch/bin"
ln -s "$root/fixtures" "$scratch/fixtures"
example() {
  local name=$1
  shift
  if (cd "$scratch" && PATH="$scratch/bin/bin:$PATH" bash -euo pipefail -c "$*") \
    >"$log_dir/$name.log" 2>&1; then
    passed=$((passed + 1))
    echo "readme example ok: $*"
  else
    failed=$((failed + 1))
    failed_notes+=("README example failed: $* (log: $log_dir/$name.log)")
    echo "readme example FAILED: $*"
    tail -20 "$log_dir/$name.log"
  fi
}
if [ -z "$install_line" ]; then
  failed=$((failed + 1))
  failed_notes+=("README.md has no 'cargo install ... --path pipeline' line")
else
  echo "== README install line: $install_line"
  if (CARGO_INSTALL_ROOT="$scratch/bin" bash -c "$install_line") >"$log_dir/install.log" 2>&1 &&
    [ -x "$scratch/bin/bin/peristalsis" ]; then
    passed=$((passed + 1))
    # The README's first command, run the way a user with `peristalsis` on the PATH would.
    main_args=$(grep -m1 -E '^cargo run .* -- analyze ' README.md | sed 's/^.* -- //')
    example main "peristalsis $main_args"
    mapfile -t example_files < <(
      echo README.md
      if [ -d docs ]; then find docs -type f -name '*.md' | LC_ALL=C sort; fi
    )
    n=0
    while IFS= read -r line; do
      n=$((n + 1))
      example "example-$n" "$line"
    done < <(for f in "${example_files[@]}"; do
      awk '/^```/ {inb = ($0 ~ /^```sh readme-example/); next} inb && NF' "$f"
    done | sed 's/[[:space:]]\+#.*$//')
    # Every .rrd the examples wrote is checked by Rerun itself.
    mapfile -t rrds < <(find "$scratch" -name '*.rrd' -not -path "$scratch/fixtures/*")
    if [ "${#rrds[@]}" -gt 0 ] && "$venv/bin/rerun" rrd verify "${rrds[@]}" >"$log_dir/rrd-verify.log" 2>&1; then
      passed=$((passed + 1))
      echo "rerun rrd verify ok: ${#rrds[@]} recordings"
    else
      failed=$((failed + 1))
      failed_notes+=("rerun rrd verify on the examples' ${#rrds[@]} recordings (log: $log_dir/rrd-verify.log)")
    fi
  else
    failed=$((failed + 1))
    failed_notes+=("the README install line failed (log: $log_dir/install.log)")
    tail -20 "$log_dir/install.log"
  fi
fi

# --- 4. summary ---------------------------------------------------------------------
for n in "${skipped_notes[@]}"; do echo "skipped: $n"; done
for n in "${failed_notes[@]}"; do echo "failed: $n"; done
echo "logs: $log_dir"
echo "summary: $passed passed, $failed failed, $skipped skipped"
[ "$failed" -eq 0 ]
