#!/usr/bin/env bash
# Cost of a variability study against its size (issue 9): a speed-only study of the paper's
# vehicle (K = 4 baseline passes, 3 damage cases) at 1x, 2x and 4x the realisations and null
# pairs, then the 2x study on 1 and on 2 threads. Prints passes simulated, the simulation
# phase's time (manifest timings_s) and ratios to the 1x run / the 1-thread run; with
# `--plot FILE.png` also draws the cost against the size (matplotlib).
#
#     cargo build --release && benches/variability_scaling.sh [--plot docs/robustness/cost_vs_size.png]
set -euo pipefail
plot=""
if [ "${1:-}" = "--plot" ]; then
  plot="$(realpath -m "${2:?--plot needs a file name}")"
fi
cd "$(dirname "$0")/.."
bin=target/release/driveby
work="$(mktemp -d)"
trap 'rm -rf "$work"' EXIT
study() { # realisations null_pairs
  cat <<TOML
name = "scaling"
seed = 9
realisations = $1
null_pairs = $2
[damage]
levels = [0.0, 0.1, 0.2]
locations = [[22, 23]]
[noise]
levels = [0.01]
[wavelet]
scales = { start = 10, end = 50, step = 4 }
backend = "cpu"
method = "direct"
[variability]
baseline_passes = 4
speed_kmh = { mean = 120, std = 2 }
[outputs]
plots = false
TOML
}
run() { # name realisations null_pairs threads
  study "$2" "$3" >"$work/$1.toml"
  /usr/bin/time -f "%U %S" -o "$work/$1.cpu" \
    "$bin" run "$work/$1.toml" --out "$work/$1" --threads "$4" --quiet
  python3 - "$work/$1/manifest.json" "$work/$1.cpu" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
user, system = map(float, open(sys.argv[2]).read().split()[-2:])
print(m["passes_simulated"], m["timings_s"]["simulation"], m["timings_s"]["total"],
      user + system)
PY
}
# The ratios are of CPU time (user + system of the whole process), which a shared machine's
# load disturbs far less than the wall times.
printf '%-10s %8s %12s %10s %8s %8s\n' run passes simulation_s total_s cpu_s ratio
base=""
points=""
for k in 1 2 4; do
  read -r passes sim total cpu < <(run "x$k" $((8 * k)) $((20 * k)) 2)
  base="${base:-$cpu}"
  points="$points $k,$passes,$cpu,$total"
  printf '%-10s %8s %12.2f %10.2f %8.2f %8.2f\n' "${k}x" "$passes" "$sim" "$total" "$cpu" \
    "$(python3 -c "print($cpu / $base)")"
done
if [ -n "$plot" ]; then
  python3 - "$plot" $points <<'PY'
import sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt
out, rows = sys.argv[1], [tuple(map(float, r.split(","))) for r in sys.argv[2:]]
k, passes, cpu, total = zip(*rows)
fig, ax = plt.subplots(figsize=(4.5, 3.2), dpi=150)
ax.plot(passes, cpu, "o", color="#0072B2", label="CPU time (user + system)")
ax.plot(passes, total, "s", color="#D55E00", mfc="none", label="wall time, 2 threads")
for series, colour in ((cpu, "#0072B2"), (total, "#D55E00")):
    slope = series[0] / passes[0]
    ax.plot([0, max(passes)], [0, slope * max(passes)], "--", color=colour, lw=0.8)
for kk, p, c in zip(k, passes, cpu):
    ax.annotate(f"{int(kk)}x: {c / cpu[0]:.2f}", (p, c), textcoords="offset points",
                xytext=(4, -12), fontsize=8)
ax.set_xlabel("passes simulated")
ax.set_ylabel("time (s)")
ax.set_xlim(left=0)
ax.set_ylim(bottom=0)
ax.set_title("Variability study: cost vs size (dashed: proportional to 1x)", fontsize=8)
ax.legend(fontsize=8, frameon=False)
fig.tight_layout()
fig.savefig(out)
print(f"wrote {out}")
PY
fi
read -r passes sim1 _ cpu1 < <(run t1 16 40 1)
read -r passes sim2 _ cpu2 < <(run t2 16 40 2)
printf '2x on 1 thread: %.2f s, on 2 threads: %.2f s, scaling %.2fx\n' "$sim1" "$sim2" \
  "$(python3 -c "print($sim1 / $sim2)")"
# On a shared machine the wall-time scaling says little; the CPU time of the same work on 1
# and on 2 threads shows the parallel overhead (2 x their ratio bounds the idle scaling).
printf '2x CPU time on 1 thread: %.2f s, on 2 threads: %.2f s, efficiency %.3f\n' "$cpu1" \
  "$cpu2" "$(python3 -c "print($cpu1 / $cpu2)")"
