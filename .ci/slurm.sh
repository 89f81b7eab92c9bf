#!/usr/bin/env bash
# CI: a real single-node Slurm cluster (Debian's slurm-wlm) runs a sharded simrun job; the merged
# result must equal the same run made without shards, apart from perf, also when one array task
# is cancelled mid-flight (simrun slurm, and --no-wait's follow-up job, submit it again and it
# continues from its journal). The cluster is torn down even when a step fails.
#
#   .ci/slurm.sh [path/to/simrun]      (default: target/release/simrun)
set -euo pipefail
cd "$(dirname "$0")/.."
simrun=$(realpath "${1:-target/release/simrun}")

if ! command -v sbatch >/dev/null || ! command -v munged >/dev/null; then
  echo "== installing slurm-wlm"
  apt-get update -qq
  DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends slurm-wlm >/dev/null
fi

host=$(hostname -s)
work=$(mktemp -d /tmp/simrun-slurm.XXXXXX)
state="$work/state"
mkdir -p "$state/ctld" "$state/spool" "$state/log"
export SLURM_CONF="$work/slurm.conf"
cpus=$(nproc)
mem=$(( $(awk '/MemTotal/ {print $2}' /proc/meminfo) / 1024 / 2 ))
cat >"$SLURM_CONF" <<EOF
ClusterName=simrun-ci
SlurmctldHost=${host}(127.0.0.1)
SlurmUser=root
SlurmdUser=root
AuthType=auth/munge
ProctrackType=proctrack/linuxproc
TaskPlugin=task/none
JobAcctGatherType=jobacct_gather/none
SelectType=select/cons_tres
SelectTypeParameters=CR_Core
MailProg=/bin/true
SchedulerParameters=batch_sched_delay=0
StateSaveLocation=$state/ctld
SlurmdSpoolDir=$state/spool
SlurmctldPidFile=$state/slurmctld.pid
SlurmdPidFile=$state/slurmd.pid
SlurmctldLogFile=$state/log/slurmctld.log
SlurmdLogFile=$state/log/slurmd.log
ReturnToService=2
NodeName=${host} NodeAddr=127.0.0.1 CPUs=${cpus} RealMemory=${mem} State=UNKNOWN
PartitionName=ci Nodes=${host} Default=YES MaxTime=INFINITE State=UP
EOF

pids=()
teardown() {
  local rc=$?
  for p in "${pids[@]}"; do kill "$p" 2>/dev/null || true; done
  for p in "${pids[@]}"; do wait "$p" 2>/dev/null || true; done
  if [ "$rc" -ne 0 ]; then
    echo "== slurm test failed (rc $rc); daemon logs:"
    tail -n 30 "$state/log/"*.log 2>/dev/null || true
  fi
  rm -rf "$work"
  exit "$rc"
}
trap teardown EXIT

echo "== starting munged, slurmctld and slurmd"
mkdir -p /run/munge /var/log/munge /var/lib/munge /etc/munge
chown munge:munge /run/munge /var/log/munge /var/lib/munge /etc/munge 2>/dev/null || true
if [ ! -s /etc/munge/munge.key ]; then
  dd if=/dev/urandom bs=1 count=1024 of=/etc/munge/munge.key 2>/dev/null
  chown munge:munge /etc/munge/munge.key
  chmod 400 /etc/munge/munge.key
fi
runuser -u munge -- /usr/sbin/munged --foreground >"$state/log/munged.out" 2>&1 &
pids+=($!)
for _ in $(seq 50); do [ -S /run/munge/munge.socket.2 ] && break; sleep 0.1; done
slurmctld -D -f "$SLURM_CONF" >"$state/log/slurmctld.out" 2>&1 &
pids+=($!)
slurmd -D -N "$host" -f "$SLURM_CONF" >"$state/log/slurmd.out" 2>&1 &
pids+=($!)
for _ in $(seq 100); do
  sinfo -h -o %t 2>/dev/null | grep -q idle && break
  sleep 0.2
done
sinfo

cd "$work"
args=(--shards 4 --suite "$OLDPWD/scenarios/ci.toml" --map all --method depth255 --flights 12 --poll 0.5
      --out sharded.json)
echo "== a 4-shard run of the ci suite (12 flights per map, depth255) as a job array; shard 2 made to fail"
mkdir -p sharded.shards/shard-2.json   # a folder where shard 2 must write its file
if "$simrun" slurm "${args[@]}" --retries 1 2>&1 | tee first.log; then
  echo "a failed shard was not reported as a failure"; exit 1
fi
grep -q "shard 2 failed with exit status 1; log: $work/sharded.shards/shard-2.log" first.log
grep -q "submitting them again, continuing from their journals (retry 1 of 1)" first.log
grep -q "1 of 4 shards did not finish .* after 1 retry;" first.log
rmdir sharded.shards/shard-2.json
echo "== simrun merge --missing names the shard"
if "$simrun" merge --missing sharded.shards/shard-{0,1,2,3}.json | tee missing.log; then
  echo "merge --missing found nothing missing"; exit 1
fi
grep -q "sharded.shards/shard-2.json: not written yet" missing.log
echo "== submitted again once the cause is gone: only shard 2 flies, then all are merged"
"$simrun" slurm "${args[@]}" 2>&1 | tee second.log
grep -q "shards 2 of 4" second.log
"$simrun" merge --missing sharded.shards/shard-{0,1,2,3}.json | grep -q "nothing is missing"

# Wait until shard $2's journal in folder $1 holds a flight, then cancel that array task ($3_$2).
cancel_mid_flight() {
  local journal="$1/shard-$2.jsonl"
  for _ in $(seq 2400); do
    [ -f "$journal" ] && [ "$(wc -l <"$journal")" -ge 2 ] && break
    sleep 0.05
  done
  [ -f "$1/shard-$2.json" ] && { echo "shard $2 finished before it could be cancelled"; exit 1; }
  echo "cancelling task ${3}_$2 with $(($(wc -l <"$journal") - 1)) flights in its journal"
  scancel "${3}_$2"
}
array_of() {
  for _ in $(seq 600); do
    id=$(sed -n 's/.*submitted job array \([0-9]*\).*/\1/p; s/^array \([0-9]*\),.*/\1/p' "$1" | head -1)
    [ -n "$id" ] && { echo "$id"; return; }
    sleep 0.05
  done
  echo "no job array id in $1" >&2; exit 1
}
echo "== a task cancelled mid-flight (scancel): submitted again, it continues from its journal"
"$simrun" slurm "${args[@]/sharded.json/killed.json}" >killed.out 2>killed.log &
waiter=$!
id=$(array_of killed.log)
cancel_mid_flight killed.shards 1 "$id"
wait "$waiter"
cat killed.log
grep -q "1 of 4 shards did not finish (shard 1 " killed.log
grep -q "retry 1 of 2" killed.log
echo "== the same run without shards"
"$simrun" --suite "$OLDPWD/scenarios/ci.toml" --map all --method depth255 --flights 12 --threads 1 \
  --out whole.json -q
echo "== --no-wait, one task cancelled mid-flight: the follow-up job (afterany) submits it again, then merges"
"$simrun" slurm "${args[@]/sharded.json/nowait.json}" --no-wait | tee nowait.log
grep -q "merge job" nowait.log
id=$(array_of nowait.log)
cancel_mid_flight nowait.shards 2 "$id"
for _ in $(seq 1200); do [ -f nowait.json ] && break; sleep 0.2; done
cat nowait.shards/merge.log
grep -q "submitted 1 shards again as job array" nowait.shards/merge.log
grep -q "merged 4 shards into" nowait.shards/merge.log
python3 - <<'EOF'
import json
def load(p):
    v = json.load(open(p))
    for r in v["runs"]:
        r.pop("perf")
    return v
a, b = load("sharded.json"), load("whole.json")
assert a == b, "the merged shards differ from the unsharded run"
assert load("killed.json") == b, "the run with a task cancelled mid-flight differs from the unsharded run"
assert load("nowait.json") == b, "the merge job's file differs from the unsharded run"
n = sum(len(r["flights"]) for r in a["runs"])
print(f"merged shards equal the unsharded run: {n} flights on {len(a['runs'])} maps")
EOF
echo "== submitting again: every shard is complete, so it only merges"
cp sharded.json first.json
"$simrun" slurm "${args[@]}" 2>&1 | tee again.log
grep -q "every shard is already complete" again.log
cmp first.json sharded.json
echo "== slurm: ok"
