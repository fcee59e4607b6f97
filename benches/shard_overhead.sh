#!/bin/bash
# CPU time (user + sys) of an unsharded run against the sum over N shards, one thread each.
set -euo pipefail
# Run in a folder holding bowe2015.toml (studies/) and var3.toml (studies/variability.toml with
# realisations = 3, null_pairs = 3, false_alarm_rate = 0.25: the same 7 configurations and 14
# chunks), with D the driveby binary.
cd "${WORK:-.}"
D="${D:-target/release/driveby}"
cpu() { /usr/bin/time -f "%U %S %e" -o "${TMPDIR:-/tmp}/shard_time.txt" "$@" >/dev/null 2>&1; awk '{printf "%.2f %.2f\n", $1+$2, $3}' "${TMPDIR:-/tmp}/shard_time.txt"; }
for st in bowe2015 var3; do
  rm -rf "out-$st"
  read c w < <(cpu $D run $st.toml --out out-$st/full --threads 1 --backend cpu --quiet)
  echo "$st unsharded cpu $c wall $w"
  if [ "$st" = bowe2015 ]; then counts="2 4 16"; else counts="16 64"; fi
  for n in $counts; do
    tot=0
    for i in $(seq 1 $n); do
      read c w < <(cpu $D run $st.toml --shard $i/$n --out out-$st/s$n/$i --threads 1 --backend cpu --quiet)
      tot=$(echo "$tot + $c" | bc)
    done
    echo "$st $n shards cpu $tot"
    read c w < <(cpu $D merge out-$st/s$n/* --out out-$st/merged$n --threads 1 --backend cpu --quiet)
    echo "$st merge of $n shards cpu $c wall $w"
    python3 "${REPO:-.}/tests/compare_datasets.py" --rows-only out-$st/full out-$st/merged$n | tail -1
  done
done
