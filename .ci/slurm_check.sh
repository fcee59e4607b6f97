#!/usr/bin/env bash
# CI (issue 10): a sharded run on a real single-node Slurm cluster. Needs Debian's slurm-wlm
# and munge installed (.ci/run installs them) and root (slurmd runs jobs as root here).
#
#     .ci/slurm_check.sh [DRIVEBY_BINARY]     (default: target/release/driveby)
#
# Starts munged, slurmctld and slurmd on localhost, each with its files in one temporary
# folder (private munge socket, ports 16817/16818, one node with this machine's cores, no
# cgroups: it works in a container without systemd), generates the array and merge jobs of
# studies/quick.toml with `driveby slurm --shards 4`, submits them with the generated
# submit.sh as a user would, waits for the merge job, and checks with pyarrow that the
# merged dataset equals an unsharded run bit for bit (tests/compare_datasets.py), and with
# DuckDB that the shards' chunk files read as one table. Then it resubmits one array task
# after deleting that shard's folder (a lost or killed task): it must recompute exactly its
# own chunks, and a second merge must again equal the unsharded run. Every daemon it started
# is stopped by the pid it wrote, on any exit.
set -euo pipefail
cd "$(dirname "$0")/.."
bin="$(realpath "${1:-target/release/driveby}")"
study="$(realpath studies/quick.toml)"
shards=4

tmp="$(mktemp -d /tmp/driveby-slurm.XXXXXX)"
chmod 755 "$tmp"
pids=()
stop() {
  local rc=$?
  # Newest first: slurmd, slurmctld, then munged.
  for ((i = ${#pids[@]} - 1; i >= 0; i--)); do
    kill "${pids[i]}" 2>/dev/null || true
  done
  for p in "${pids[@]}"; do
    for _ in $(seq 50); do kill -0 "$p" 2>/dev/null || break; sleep 0.1; done
  done
  if [ "$rc" -ne 0 ]; then
    for log in "$tmp"/slurmctld.log "$tmp"/slurmd.log "$tmp"/res/shards/logs/*.log \
        "$tmp"/res/merge.log; do
      [ -f "$log" ] && { echo "== $log" >&2; tail -n 30 "$log" >&2; }
    done
  fi
  rm -rf "$tmp"
  exit "$rc"
}
trap stop EXIT
# The pid a daemon wrote to FILE, once it has written it.
pid_of() {
  for _ in $(seq 100); do
    [ -s "$1" ] && { cat "$1"; return; }
    sleep 0.1
  done
  echo "no pid in $1" >&2
  return 1
}

# munge: its own socket, key copy, pid, log and seed, run as the munge user.
mkdir -p "$tmp/munge"
install -m 400 -o munge -g munge /etc/munge/munge.key "$tmp/munge/munge.key"
chown munge:munge "$tmp/munge"
chmod 755 "$tmp/munge"
sock="$tmp/munge/munge.socket"
su -s /bin/sh munge -c "/usr/sbin/munged --socket=$sock --key-file=$tmp/munge/munge.key \
  --pid-file=$tmp/munge/munged.pid --log-file=$tmp/munge/munged.log \
  --seed-file=$tmp/munge/munged.seed"
pids+=("$(pid_of "$tmp/munge/munged.pid")")
munge --socket="$sock" -n | unmunge --socket="$sock" >/dev/null

host="$(hostname -s)"
mkdir -p "$tmp/state" "$tmp/spool"
export SLURM_CONF="$tmp/slurm.conf"
cat >"$SLURM_CONF" <<EOF
ClusterName=driveby-ci
SlurmctldHost=$host(127.0.0.1)
SlurmctldPort=16817
SlurmdPort=16818
AuthType=auth/munge
AuthInfo=socket=$sock
CredType=cred/munge
SlurmUser=root
SlurmdUser=root
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
AccountingStorageType=accounting_storage/none
JobAcctGatherType=jobacct_gather/none
JobCompType=jobcomp/none
MpiDefault=none
ReturnToService=2
StateSaveLocation=$tmp/state
SlurmdSpoolDir=$tmp/spool
SlurmctldPidFile=$tmp/slurmctld.pid
SlurmdPidFile=$tmp/slurmd.pid
SlurmctldLogFile=$tmp/slurmctld.log
SlurmdLogFile=$tmp/slurmd.log
NodeName=$host NodeAddr=127.0.0.1 CPUs=$(nproc) State=UNKNOWN
PartitionName=ci Nodes=ALL Default=YES MaxTime=INFINITE State=UP
EOF
slurmctld -f "$SLURM_CONF"
pids+=("$(pid_of "$tmp/slurmctld.pid")")
slurmd -f "$SLURM_CONF"
pids+=("$(pid_of "$tmp/slurmd.pid")")
for _ in $(seq 60); do
  state="$(sinfo -h -n "$host" -o %t 2>/dev/null || true)"
  [ "$state" = idle ] && break
  sleep 1
done
[ "$state" = idle ] || { echo "slurm node not idle: '$state'" >&2; exit 1; }

# A job's state while the controller remembers it (no accounting here).
job_state() {
  scontrol show job "$1" 2>/dev/null | grep -o 'JobState=[A-Z_]*' | sort -u | cut -d= -f2 \
    | tr '\n' ' '
}
# Waits until every task of job $1 has ended; fails unless all COMPLETED.
wait_job() {
  local s
  for _ in $(seq 600); do
    s="$(job_state "$1")"
    case "$s" in
      *PENDING* | *RUNNING* | *CONFIGURING* | *COMPLETING* | "") sleep 1 ;;
      "COMPLETED ") return 0 ;;
      *) echo "job $1 ended $s" >&2; return 1 ;;
    esac
  done
  echo "job $1 did not finish in 600 s" >&2
  return 1
}

# What a user does: generate, submit.
"$bin" slurm "$study" --shards "$shards" --out "$tmp/res" --cpus-per-task 1
out="$(sh "$tmp/res/slurm/submit.sh")"
echo "$out"
array="$(echo "$out" | sed -n 's/.*array job \([0-9]*\).*/\1/p')"
merge="$(echo "$out" | sed -n 's/.*merge job \([0-9]*\).*/\1/p')"
[ -n "$array" ] && [ -n "$merge" ] || { echo "submit.sh printed no job ids" >&2; exit 1; }
wait_job "$merge"
wait_job "$array"
for i in $(seq 0 $((shards - 1))); do
  grep -q "shard $((i + 1))/$shards from SLURM_ARRAY_TASK_ID=$i" \
    "$tmp/res/shards/logs/shard-$i.log"
done

# The reference: the same study unsharded, compared by pyarrow bit for bit.
"$bin" run "$study" --out "$tmp/full" --quiet
python3 tests/compare_datasets.py "$tmp/full" "$tmp/res/merged"
# The shards' chunks read as one table by DuckDB, a chunk's rows as many as its header says.
python3 tests/check_chunks.py "$tmp/res/shards"

# A lost array task (the last shard that owns chunks; cost balance may leave a shard of a
# study this small without any), resubmitted alone: it recomputes its own chunks only.
for i in $(seq "$shards" -1 1); do
  [ -d "$tmp/res/shards/$i-of-$shards/chunks" ] && break
done
keep="$(ls "$tmp/res/shards/$i-of-$shards/chunks")"
rm -rf "$tmp/res/shards/$i-of-$shards" "$tmp/res/merged"
retry="$(sbatch --parsable --array=$((i - 1)) "$tmp/res/slurm/shards.sbatch")"
wait_job "${retry%%;*}"
[ "$(ls "$tmp/res/shards/$i-of-$shards/chunks")" = "$keep" ] \
  || { echo "the resubmitted task $((i - 1)) wrote other chunks" >&2; exit 1; }
again="$(sbatch --parsable "$tmp/res/slurm/merge.sbatch")"
wait_job "${again%%;*}"
python3 tests/compare_datasets.py "$tmp/full" "$tmp/res/merged"
echo "slurm: $shards shards on a real Slurm merged into the unsharded dataset, bit for bit"
