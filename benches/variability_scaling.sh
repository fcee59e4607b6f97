#!/usr/bin/env bash
# Cost of a variability study against its size (issue 9): a speed-only study of the paper's
# vehicle (K = 4 baseline passes, 3 damage cases) at 1x, 2x and 4x the realisations and null
# pairs, then the 2x study on 1 and on 2 threads. Prints passes simulated, the simulation
# phase's time (manifest timings_s) and ratios to the 1x run / the 1-thread run.
#
#     cargo build --release && benches/variability_scaling.sh
set -euo pipefail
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
  "$bin" run "$work/$1.toml" --out "$work/$1" --threads "$4" --quiet
  python3 - "$work/$1/manifest.json" <<'PY'
import json, sys
m = json.load(open(sys.argv[1]))
print(m["passes_simulated"], m["timings_s"]["simulation"], m["timings_s"]["total"])
PY
}
printf '%-10s %8s %12s %10s %8s\n' run passes simulation_s total_s ratio
base=""
for k in 1 2 4; do
  read -r passes sim total < <(run "x$k" $((8 * k)) $((20 * k)) 2)
  base="${base:-$sim}"
  printf '%-10s %8s %12.2f %10.2f %8.2f\n' "${k}x" "$passes" "$sim" "$total" \
    "$(python3 -c "print($sim / $base)")"
done
read -r passes sim1 _ < <(run t1 16 40 1)
read -r passes sim2 _ < <(run t2 16 40 2)
printf '2x on 1 thread: %.2f s, on 2 threads: %.2f s, scaling %.2fx\n' "$sim1" "$sim2" \
  "$(python3 -c "print($sim1 / $sim2)")"
