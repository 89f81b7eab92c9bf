#!/usr/bin/env bash
# CI: a real single-node Slurm cluster (Debian's slurm-wlm) runs a sharded simrun job; the merged
# result must equal the same run made without shards, apart from perf. The cluster is torn down
# even when a step fails.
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
if "$simrun" slurm "${args[@]}" 2>&1 | tee first.log; then
  echo "a failed shard was not reported as a failure"; exit 1
fi
grep -q "shard 2 failed with exit status 1; log: $work/sharded.shards/shard-2.log" first.log
grep -q "1 of 4 shards did not finish" first.log
echo "== submitted again once the cause is gone: only shard 2 flies, then all are merged"
rmdir sharded.shards/shard-2.json
"$simrun" slurm "${args[@]}" 2>&1 | tee second.log
grep -q "shards 2 of 4" second.log
echo "== the same run without shards"
"$simrun" --suite "$OLDPWD/scenarios/ci.toml" --map all --method depth255 --flights 12 --threads 1 \
  --out whole.json -q
echo "== --no-wait: the merge is a job of its own that depends on the array (afterok)"
"$simrun" slurm "${args[@]/sharded.json/nowait.json}" --no-wait | tee nowait.log
grep -q "merge job" nowait.log
for _ in $(seq 600); do [ -f nowait.json ] && break; sleep 0.2; done
python3 - <<'EOF'
import json
def load(p):
    v = json.load(open(p))
    for r in v["runs"]:
        r.pop("perf")
    return v
a, b = load("sharded.json"), load("whole.json")
assert a == b, "the merged shards differ from the unsharded run"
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
