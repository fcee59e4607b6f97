"""The figures of ROBUSTNESS.md from a results folder of studies/variability.toml.

    driveby run studies/variability.toml --out results/variability
    python3 docs/robustness/figures.py results/variability docs/robustness

Reads detectability.parquet and summary.parquet (pyarrow) and draws, with matplotlib:
pod_by_configuration.png (POD vs damage per configuration, one panel per noise level) and
localisation_by_configuration.png (localisation hit rate vs damage, noise-free).
"""
import sys
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import pyarrow.parquet as pq  # noqa: E402

src, dst = Path(sys.argv[1]), Path(sys.argv[2])
det = pq.read_table(src / "detectability.parquet").to_pylist()
configs = list(dict.fromkeys(r["variability"] for r in det))
noise = sorted({r["noise_level"] for r in det})
# Okabe-Ito: colour-blind safe; markers tell the series apart in grey print too.
colours = ["#000000", "#E69F00", "#56B4E9", "#009E73", "#F0E442", "#0072B2", "#D55E00"]
markers = ["o", "s", "^", "D", "v", "P", "X"]


def series(config, eps, key):
    rows = [r for r in det if r["variability"] == config and r["noise_level"] == eps]
    rows.sort(key=lambda r: r["damage_level"])
    return [100 * r["damage_level"] for r in rows], [r[key] for r in rows]


fig, axes = plt.subplots(1, len(noise), figsize=(4.2 * len(noise), 3.6), sharey=True)
for ax, eps in zip(axes, noise):
    for k, c in enumerate(configs):
        x, y = series(c, eps, "pod")
        ax.plot(x, y, marker=markers[k], color=colours[k], label=c, lw=1.4, ms=5)
    ax.axhline(0.9, color="grey", lw=0.8, ls="--")
    ax.set_title(f"noise {100 * eps:g} %")
    ax.set_xlabel("damage (loss of section depth), %")
axes[0].set_ylabel("probability of detection")
axes[-1].legend(fontsize=8, loc="lower right")
fig.tight_layout()
fig.savefig(dst / "pod_by_configuration.png", dpi=130)

fig, ax = plt.subplots(figsize=(5.5, 3.6))
for k, c in enumerate(configs):
    x, y = series(c, 0.0, "loc_hit_rate")
    ax.plot(x[1:], y[1:], marker=markers[k], color=colours[k], label=c, lw=1.4, ms=5)
ax.set_xlabel("damage (loss of section depth), %")
ax.set_ylabel("localisation hit rate (±1 m)")
ax.set_title("noise-free sensor, per configuration")
ax.legend(fontsize=8)
fig.tight_layout()
fig.savefig(dst / "localisation_by_configuration.png", dpi=130)
