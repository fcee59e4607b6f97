#!/usr/bin/env python3
"""An example analysis of a `driveby run` results folder with DuckDB and matplotlib: the POD
curves per noise level (with their 95 % intervals) and the d90 table, honest about censoring.

    python3 examples/analysis.py results/quick [--out FIGURE.png]

Needs `pip install duckdb matplotlib pyarrow`. CI runs it on the quick study (.ci/run).
The SQL reads the Parquet files directly; a glob such as 'results/*/summary.parquet' works the
same, since every table carries a `study` column.
"""
import argparse
import sys
from pathlib import Path

import duckdb
import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402


def main(argv):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("results", type=Path)
    ap.add_argument("--out", type=Path, help="figure file (default RESULTS/analysis_pod.png)")
    a = ap.parse_args(argv)
    det = str(a.results / "detectability.parquet")
    summ = str(a.results / "summary.parquet")
    con = duckdb.connect()

    # The d90 table: a number only when two damaged levels bracket it; otherwise the bound.
    rows = con.execute(
        f"""
        SELECT study, speed_kmh, damage_label, noise_level, d90_status, d90,
               d90_lower_level, d90_upper_level
        FROM read_parquet('{summ}')
        ORDER BY study, speed_kmh, damage_label, noise_level
        """
    ).fetchall()
    print(f"{'study':<10} {'km/h':>6} {'elements':<10} {'noise %':>8}  d90")
    for study, kmh, label, noise, status, d90, lo, hi in rows:
        if status == "interpolated":
            text = f"{100 * d90:.2f} % (between {100 * lo:g} and {100 * hi:g} %)"
        elif status == "below_grid":
            text = f"<= {100 * hi:g} % (below the grid)"
        else:
            text = f"> {100 * lo:g} % (above the grid)" if lo is not None else "not reached"
        print(f"{study:<10} {kmh:>6g} {label:<10} {100 * noise:>8g}  {text}")

    # POD curves: one line per noise level, markers and a distinct style each.
    curves = con.execute(
        f"""
        SELECT noise_level, damage_level, pod, pod_ci_low, pod_ci_high
        FROM read_parquet('{det}')
        WHERE speed_index = 0 AND location_index = 0 AND variability = 'none'
        ORDER BY noise_level, damage_level
        """
    ).fetchall()
    if not curves:
        print("no detectability rows", file=sys.stderr)
        return 1
    fig, ax = plt.subplots(figsize=(3.5, 2.6), dpi=200)
    markers = "osD^vP*X"
    for k, eps in enumerate(sorted({c[0] for c in curves})):
        pts = [c for c in curves if c[0] == eps]
        x = [100 * c[1] for c in pts]
        ax.plot(x, [c[2] for c in pts], marker=markers[k % len(markers)], ms=3, lw=1,
                label=f"{100 * eps:g} % noise")
        ax.fill_between(x, [c[3] for c in pts], [c[4] for c in pts], alpha=0.15)
    ax.axhline(0.9, color="0.4", lw=0.6, ls="--")
    ax.set_xlabel("damage (% depth loss)")
    ax.set_ylabel("POD")
    ax.set_ylim(0, 1.02)
    ax.legend(fontsize=6, frameon=False)
    fig.tight_layout()
    out = a.out or a.results / "analysis_pod.png"
    fig.savefig(out)
    print(f"wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
