#!/bin/bash
# Merge cost: the release binary before the bank summary (driveby-old, main at 7541582) against after
# (driveby-new), in a folder WORK holding var3.toml (studies/variability.toml with realisations = 3,
# null_pairs = 3, false_alarm_rate = 0.25) and bowe2015.toml; shards of the old binary, then both
# binaries merging alternately; the new merge must equal the old unsharded run. Each binary runs
# the study unsharded and in N shards (64 for var3, 4 for bowe2015), one thread each.
set -euo pipefail
cd "${WORK:-.}"
cpu() { /usr/bin/time -f "%U %S %e" -o t.txt "$@" >/dev/null 2>&1; awk '{printf "%.2f %.2f\n", $1+$2, $3}' t.txt; }
for st in var3 bowe2015; do
 for D in old new; do
  rm -rf $D-$st
  read c w < <(cpu ./driveby-$D run $st.toml --out $D-$st/full --threads 1 --backend cpu --quiet)
  echo "$D $st unsharded cpu $c wall $w"
  if [ $st = var3 ]; then n=64; else n=4; fi
  tot=0
  for i in $(seq 1 $n); do
    read c w < <(cpu ./driveby-$D run $st.toml --shard $i/$n --out $D-$st/s/$i --threads 1 --backend cpu --quiet)
    tot=$(echo "$tot + $c" | bc)
  done
  echo "$D $st $n shards cpu $tot"
 done
 for D in old new old new; do
  if [ $st = var3 ]; then n=64; else n=4; fi
  rm -rf $D-$st/merged1 $D-$st/merged2
  read c w < <(cpu ./driveby-$D merge $D-$st/s/* --out $D-$st/merged1 --threads 1 --backend cpu --quiet)
  echo "$D $st merge of $n shards, 1 thread: cpu $c wall $w"
  read c w < <(cpu ./driveby-$D merge $D-$st/s/* --out $D-$st/merged2 --threads 2 --backend cpu --quiet)
  echo "$D $st merge of $n shards, 2 threads: cpu $c wall $w"
 done
 python3 "${REPO:-.}/tests/compare_datasets.py" --rows-only old-$st/full new-$st/merged1 | tail -1
done
