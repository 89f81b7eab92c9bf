#!/usr/bin/env bash
# The scale model of a sharded run: the same run split into N = 1, 2, 4, 8, 16, 64 shards, flown one
# shard after another on one thread each, then merged. Prints, per N, the CPU time of all shards
# together (user + system), the slowest shard's wall time and the merge's wall time, and checks each
# merge against the N = 1 file (apart from perf). Writes the table to results/scale.md.
#
#   deploy/scale.sh [FLIGHTS_PER_MAP] [METHOD]      (default: 24 depth255; all four maps, paper suite)
set -euo pipefail
cd "$(dirname "$0")/.."
simrun=$(realpath target/release/simrun)
flights=${1:-24}
method=${2:-depth255}
work=$(mktemp -d /tmp/simrun-scale.XXXXXX)
trap 'rm -rf "$work"' EXIT
now() { date +%s.%N; }
cpu() { awk '{print $14 + $15 + $16 + $17}' "/proc/$$/stat"; }   # this shell's children, in ticks
tick=$(getconf CLK_TCK)
rows=""
for n in 1 2 4 8 16 64; do
  c0=$(cpu)
  slowest=0
  for k in $(seq 0 $((n - 1))); do
    t0=$(now)
    "$simrun" run --map all --method "$method" --flights "$flights" --threads 1 -q \
      --shard "$k/$n" --out "$work/n$n/shard-$k.json" >/dev/null
    slowest=$(echo "$slowest $(now) $t0" | awk '{d = $2 - $3; print (d > $1 ? d : $1)}')
  done
  c1=$(cpu)
  t0=$(now)
  "$simrun" merge "$work/n$n"/shard-*.json --out "$work/merged-$n.json" -q >/dev/null
  merge_s=$(echo "$(now) $t0" | awk '{print $1 - $2}')
  python3 - "$work/merged-1.json" "$work/merged-$n.json" <<'PY'
import json, sys
def load(p):
    v = json.load(open(p))
    for r in v["runs"]:
        r.pop("perf")
    return v
assert load(sys.argv[1]) == load(sys.argv[2]), "merged run differs from N = 1"
PY
  cpu_s=$(echo "$c1 $c0 $tick" | awk '{printf "%.1f", ($1 - $2) / $3}')
  row=$(printf "| %d | %s | %.1f | %.3f |" "$n" "$cpu_s" "$slowest" "$merge_s")
  echo "$row"
  rows+="$row"$'\n'
done
{
  echo "# Scale model of a sharded run"
  echo
  echo "\`deploy/scale.sh $flights $method\`: the paper suite's four maps, $flights flights per map ($((flights * 4)) flights),"
  echo "method \`$method\`, split into N shards flown one after another with \`--threads 1\` on $(nproc) cores"
  echo "($(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2 | sed 's/^ //')), then merged with \`simrun merge\`."
  echo "Every merge equals the N = 1 file apart from \`perf\`."
  echo
  echo "| shards N | CPU s, all shards | slowest shard wall s | merge wall s |"
  echo "|---|---|---|---|"
  printf "%s" "$rows"
} > results/scale.md
echo "written results/scale.md"
