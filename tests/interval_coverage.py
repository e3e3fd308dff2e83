#!/usr/bin/env python3
"""Coverage of the fit's 95 % intervals on synthetic trials with a known truth.

For each trial: `peristalsis synth` with AR(1) tracking noise (`--noise-ar1 RHO`) and a
default sidecar (`--estimate-rest-length`), then `peristalsis analyze`; counts how often
`value +- 1.96 std_error` and `[ci95_low, ci95_high]` contain the truth. Prints one line per
parameter. The coverage table of docs/science/fit.md was made with:

    python3 tests/interval_coverage.py --rho 0      --trials 100
    python3 tests/interval_coverage.py --rho 0.9    --trials 100
    python3 tests/interval_coverage.py --rho 0.95   --trials 100
    python3 tests/interval_coverage.py --rho 0.95   --trials 60 --eps-floor 0.35

Standard library only; the binary defaults to the one `cargo build` puts under
$CARGO_TARGET_DIR (or ./target).
"""

import argparse
import concurrent.futures
import json
import os
import subprocess
import sys
import tempfile


def default_binary():
    target = os.environ.get("CARGO_TARGET_DIR", os.path.join(os.path.dirname(__file__), "..", "target"))
    return os.path.join(target, "debug", "peristalsis")


def truth_of(i):
    """Q_strain in [0.4, 0.7] and Q_slip in [0.05, 0.30], spread over the trials."""
    return 0.4 + 0.3 * ((i * 37) % 11) / 10, 0.05 + 0.25 * ((i * 53) % 13) / 12


def one_trial(binary, work, args, i):
    q_strain, q_slip = truth_of(i)
    csv = os.path.join(work, f"t{i}.csv")
    synth = [binary, "synth", "--out", csv, "--q-strain", str(q_strain), "--q-slip", str(q_slip),
             "--noise-mm", str(args.noise_mm), "--noise-ar1", str(args.rho),
             "--seed", str(args.first_seed + i), "--estimate-rest-length"]
    if args.eps_floor is not None:
        synth += ["--eps-floor", str(args.eps_floor)]
    subprocess.run(synth, check=True, capture_output=True)
    out = os.path.join(work, f"out{i}")
    run = subprocess.run([binary, "analyze", csv, "--out", out, "--no-rrd", "--no-report"],
                         capture_output=True, text=True)
    if run.returncode != 0:
        return i, None, run.stderr
    with open(os.path.join(out, f"t{i}", "fit.json")) as f:
        return i, (q_strain, q_slip), json.load(f)


def main():
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--rho", type=float, default=0.95, help="AR(1) lag-one correlation (0: white)")
    p.add_argument("--trials", type=int, default=100)
    p.add_argument("--noise-mm", type=float, default=1.0)
    p.add_argument("--eps-floor", type=float, default=None, help="clipping plane of the truth")
    p.add_argument("--first-seed", type=int, default=100)
    p.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    p.add_argument("--binary", default=default_binary())
    args = p.parse_args()
    variant = "both" if args.eps_floor is None else "both_clip"
    counts = {}
    with tempfile.TemporaryDirectory() as work, concurrent.futures.ThreadPoolExecutor(args.jobs) as pool:
        results = pool.map(lambda i: one_trial(args.binary, work, args, i), range(args.trials))
        for i, truth, fit in results:
            if truth is None:
                print(f"trial {i} failed: {fit}", file=sys.stderr)
                continue
            q_strain, q_slip = truth
            wanted = {
                (variant, "q_strain"): q_strain,
                (variant, "q_slip"): q_slip,
                ("measured_strain", "q_slip"): q_strain * q_slip,
            }
            if args.eps_floor is not None:
                wanted[(variant, "eps_floor")] = args.eps_floor
            for (v, name), want in wanted.items():
                record = fit["variants"][v]
                c = counts.setdefault((v, name), [0, 0, 0])
                c[2] += 1
                if record["status"] != "converged":
                    continue
                e = record[name]
                if e["std_error"] is not None and abs(e["value"] - want) <= 1.96 * e["std_error"]:
                    c[0] += 1
                if e["ci95_low"] is not None and e["ci95_low"] <= want <= e["ci95_high"]:
                    c[1] += 1
    print(f"rho {args.rho}, {args.trials} trials, noise {args.noise_mm} mm")
    for (v, name), (naive, robust, n) in counts.items():
        print(f"{v:>16} {name:<10} value +- 1.96 se covers {naive}/{n}, ci95 covers {robust}/{n}")


if __name__ == "__main__":
    main()
