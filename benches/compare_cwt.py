#!/usr/bin/env python3
"""driveby CPU CWT vs fCWT and PyWavelets, timed in one run on one machine.

    python3 benches/compare_cwt.py [--batch B] [--reps R] [--quick]

Needs `pip install fcwt PyWavelets numpy` (fCWT also needs libfftw3-single3 and matplotlib
for its import). Builds and runs `examples/cwt_throughput.rs` (driveby, `sampled`, f32 and
f64, 1 thread and all threads) and, for the same N and scale count, times
- fCWT (Morlet — it has no Mexican hat — complex output, single thread, FFTW
  estimate plans, log-spaced scales; as fCWT's own benchmark uses it), one signal per call;
- PyWavelets `pywt.cwt(x, scales, 'mexh', method='fft')`, one signal per call.
Throughput = scales × N / seconds per signal (best of R). Prints a table and ratios
driveby / fCWT. fCWT and PyWavelets run one signal per call into a reused output; driveby
runs both that way (batch 1, the like-for-like ratio; through `transform`, f64
coefficients, and through `transform_f32`, f32 coefficients) and with a batch of B signals
per call (whose f64 output, B × S × N × 8 bytes, no longer fits a cache).
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SHAPES = [(2048, "int"), (4096, "int"), (16384, "int"), (2048, 256), (4096, 256), (16384, 256)]


def scale_count(s):
    return 41 if s == "int" else s


def best_of(fn, reps):
    fn()
    best = float("inf")
    for _ in range(reps):
        t = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t)
    return best


def time_fcwt(n, count, reps):
    import fcwt

    x = np.random.default_rng(1).standard_normal(n).astype(np.float32)
    morlet = fcwt.Morlet(2.0)
    # scales 10..50 samples: fs = 1, frequencies 1/50 .. 1/10 (log-spaced)
    scales = fcwt.Scales(morlet, fcwt.FCWT_LOGSCALES, 1, 1 / 50, 1 / 10, count)
    engine = fcwt.FCWT(morlet, 1, False, False)
    out = np.zeros((count, n), dtype=np.complex64)
    dt = best_of(lambda: engine.cwt(x, scales, out), reps)
    return count * n / dt


def time_pywt(n, count, reps):
    import pywt

    x = np.random.default_rng(1).standard_normal(n)
    scales = np.arange(10, 51) if count == 41 else np.geomspace(10, 50, count)
    dt = best_of(lambda: pywt.cwt(x, scales, "mexh", method="fft"), max(1, reps // 2))
    return count * n / dt


def driveby(n, scales, batch, threads, bits, reps, out_bits=64):
    exe = os.path.join(
        os.environ.get("CARGO_TARGET_DIR", os.path.join(ROOT, "target")),
        "release",
        "examples",
        "cwt_throughput",
    )
    out = subprocess.run(
        [exe, str(n), str(scales), str(batch), str(threads), str(bits), str(reps), str(out_bits)],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    return json.loads(out)["coef_per_s"]


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--batch", type=int, default=100)
    ap.add_argument("--reps", type=int, default=5)
    ap.add_argument("--quick", action="store_true", help="N = 4096 × 41 only")
    args = ap.parse_args()
    subprocess.run(
        ["cargo", "build", "--release", "--example", "cwt_throughput"], cwd=ROOT, check=True
    )
    shapes = [(4096, "int")] if args.quick else SHAPES
    rows = []
    for n, s in shapes:
        count = scale_count(s)
        r = {
            "n": n,
            "scales": count,
            "fcwt": time_fcwt(n, count, args.reps),
            "pywt": time_pywt(n, count, args.reps),
            # one signal per call, output reused: fCWT's conditions
            "cpu1_f32_b1": driveby(n, s, 1, 1, 32, 4 * args.reps),
            "cpu1_f64_b1": driveby(n, s, 1, 1, 64, 4 * args.reps),
            # f32 arithmetic into f32 coefficients (transform_f32)
            "cpu1_f32o_b1": driveby(n, s, 1, 1, 32, 4 * args.reps, 32),
            # a batch: the f64 output of B signals streams to memory
            "cpu1_f32": driveby(n, s, args.batch, 1, 32, args.reps),
            "cpuall_f32": driveby(n, s, args.batch, 0, 32, args.reps),
        }
        rows.append(r)
        print(json.dumps(r), file=sys.stderr)
    print(f"M coefficients / s, best of {args.reps} (driveby batch 1: {4 * args.reps}); "
          f"'batch' columns: {args.batch} signals per call")
    print(
        "| N | scales | fCWT 1 thr (Morlet, c64) | PyWavelets (mexh, fft) | "
        "driveby 1 thr f32 | driveby 1 thr f32, f32 out | driveby 1 thr f64 | "
        "driveby 1 thr f32 batch | driveby all thr f32 batch | f32 / fCWT | "
        "f32 f32-out / fCWT | f64 / fCWT | f32 batch / fCWT |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    for r in rows:
        m = {k: v / 1e6 for k, v in r.items() if isinstance(v, float)}
        print(
            f"| {r['n']} | {r['scales']} | {m['fcwt']:.0f} | {m['pywt']:.1f} | "
            f"{m['cpu1_f32_b1']:.0f} | {m['cpu1_f32o_b1']:.0f} | {m['cpu1_f64_b1']:.0f} | "
            f"{m['cpu1_f32']:.0f} | {m['cpuall_f32']:.0f} | "
            f"{r['cpu1_f32_b1'] / r['fcwt']:.2f} | {r['cpu1_f32o_b1'] / r['fcwt']:.2f} | "
            f"{r['cpu1_f64_b1'] / r['fcwt']:.2f} | {r['cpu1_f32'] / r['fcwt']:.2f} |"
        )

if __name__ == "__main__":
    main()
