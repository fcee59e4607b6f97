#!/usr/bin/env python3
"""Share of a `driveby run`'s CPU samples per code path, from `perf script` output.

    perf record -F 1999 --call-graph dwarf,32768 -o run.data \
        target/release/driveby run STUDY --out OUT --backend cpu
    perf script -i run.data -F comm,tid,ip,sym > run.txt
    python3 benches/perf_phases.py run.txt

A sample counts for a path when any frame of its call stack matches the path's pattern (and
none matches its exclusion, where it has one), so
the paths overlap (the bank's simulation is inside `simulate` too) and the shares are of the
run's own samples: a same-run ratio that the machine's load does not enter (BENCHMARKS.md).
"""

import re
import sys

PATHS = [
    ("bounds (matched filter, Neyman-Pearson)", r"study::run::bounds|detect::bound"),
    ("roc", r"detect::roc"),
    ("handbook fits", r"handbook|pod_model"),
    ("bounds figures", r"output::plot::bounds"),
    ("bounds tables", r"output::bounds"),
    ("simulate (every pass)", r"solver::"),
    ("scan bank (its passes)", r"template_passes"),
    ("scan statistic (outside the bank)", r"run::bank|detect::scan", r"template_passes"),
    ("noise", r"noise_pairs|unit_noise"),
    ("cwt fused reduction", r"combination_peaks|wavelet::combine"),
    ("figures (all)", r"output::plot"),
]


def stacks(path):
    """Yields each sample's frames (the lines after its header line)."""
    frames = []
    with open(path, encoding="utf-8", errors="replace") as f:
        for line in f:
            if line.strip():
                frames.append(line)
            elif frames:
                yield frames[1:]
                frames = []
    if frames:
        yield frames[1:]


def main():
    if len(sys.argv) != 2:
        sys.exit("usage: perf_phases.py PERF_SCRIPT_OUTPUT")
    patterns = [
        (p[0], re.compile(p[1]), re.compile(p[2]) if len(p) > 2 else None) for p in PATHS
    ]
    counts = dict.fromkeys((p[0] for p in PATHS), 0)
    total = 0
    for frames in stacks(sys.argv[1]):
        total += 1
        text = "".join(frames)
        for name, rx, exclude in patterns:
            if rx.search(text) and not (exclude and exclude.search(text)):
                counts[name] += 1
    if total == 0:
        sys.exit(f"{sys.argv[1]}: no samples")
    print(f"samples {total}")
    for name, *_ in PATHS:
        print(f"{name:42s} {counts[name]:8d} {100 * counts[name] / total:7.2f} %")


if __name__ == "__main__":
    main()
