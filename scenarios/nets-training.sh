#!/bin/sh
# Issue 50 part 3: the training experiment. Do the learned nets fly once they are trained on the
# states the measuring protocol visits, and in a near-range depth encoding? `sh
# scenarios/nets-training.sh` (resumable: every step continues with --resume or is skipped when
# done; SIMRUN= picks the binary, DATA= where the datasets and runs go, not committed). Its results
# go to results/flying-nets/training/ and results/flying-nets/arms.md.
#
# PRE-REGISTERED: this file is committed before any of its samples is recorded and before its first
# training step; it is read as it stands. A change to it is a later commit that says why, made
# before the step it changes.
#
# Protocol: the measuring protocol issue 51 chose (scenarios/primitives.toml: the primitives rule
# at 5 m/s, metric depth, `ceiling`).
#
# Network: `ours` (P+A+S, 128x128, ngf 16, batch 8, Adam 2e-4 / beta1 0.5, seed 1), every arm
# warm-started with --init from results/models/ours.bin (14 epochs, linear encoding) and trained 2
# epochs more on 9000 training samples, 2250 steps, all arms the same steps and seed.
#
# Data, all on the training seed 4242 (never an evaluation seed; whole flights, a sample every 5th
# control tick, at most 80 a flight, quotas shared by the four maps; the label is always the ideal
# camera's true depth):
# - `maxsum`: the dataset today's weights were trained on (`simrun dataset`: depth255 under the
#   paper's max-sum planner on the built-in dataset suite), 9000 / 1000 / 1000;
# - `expert`: depth255 flying the protocol (--suite primitives), 9000 train / 1000 val;
# - `onpolicy-val`: today's `ours` flying the protocol with --takeover (the ideal camera flies
#   while the true clearance ahead is below the stopping distance), 1000 validation samples: the
#   checkpoint rule's split (flights i % 10 == 8; issue 50's diagnosis split primitives-onpolicy
#   is the test flights i % 10 == 9 of the same routes).
#
# Arms (the 2x2):
#   A (the control: more of the same)  maxsum  linear
#   B                                  expert  linear
#   C                                  maxsum  log
#   D                                  expert  log
#
# Checkpoint rule, fixed here: per arm, of its two epochs' weights (epochs 15 and 16), the one with
# the higher delta2 (all valid pixels) on `onpolicy-val` (simrun openloop --split val, cruise 5
# m/s); a tie goes to the earlier epoch. The issue named the clearance rule's section agreement on
# an on-policy split, the study's best predictor on the max-sum split. Issue 51 moved the protocol
# since, and the diagnosis (results/flying-nets/diagnosis/rho.md, 3 m/s measuring design: the
# design whose failure rates exist for the study's 29 estimators) found the clearance agreement on
# the on-policy split a weaker predictor than on the max-sum split (rho +0.548 against +0.658;
# difference -0.110 [-0.132, -0.000]), and "1 - delta2" the strongest on it (rho +0.750 [+0.702,
# +0.781]; section near-distance error +0.739 next). No flight chooses a checkpoint.
#
# Flights (scenarios/nets-arms-grid.toml): primitives-ci (seed 7, 150 routes per map, 600 flights),
# depth255, today's `ours` and the four arms' chosen weights, all on the same flights.
#
# Hypotheses, one-sided McNemar exact on failures, maps pooled, p < 0.05 each (predictions,
# reported as they come out, nothing tuned toward them):
# - H1, data: B fails less than A, and D less than C;
# - H2, encoding: C fails less than A, and D less than B;
# - H3: every arm fails less than today's `ours`.
#
# The best arm: the lowest pooled failure on primitives-ci; a tie goes to the higher delta2 on
# `onpolicy-val`. (primitives-ci is not the final evaluation's routes: the primitives suite, seed
# 2023, which only the final weights fly.)
#
# Then DAgger on the best arm, 3 rounds r = 1, 2, 3 (the steps after the arms' flights; their
# commands are added to this file before round 1, as they need `simrun train` to read several
# datasets, not built at this commit; nothing else here changes):
# - round r's weights (round 1: the best arm's) fly the protocol on training seed 4242 + r with
#   --takeover, recording 3000 training samples;
# - the data is the best arm's plus every round's so far; training continues from round r's
#   weights for 1125 steps (one epoch of 9000 samples spread evenly over the aggregate) with the
#   best arm's encoding, seed 1;
# - each round's weights fly primitives-ci, paired with today's `ours` and the round before.
# The final weights: of the best arm and the three rounds, the lowest pooled failure on
# primitives-ci (a tie: the later). They fly the measured grid (1600 flights, scenarios/
# measured-grid.toml's routes) and the envelope; they replace results/models/ours.bin only if they
# fail less than today's `ours` there (paired, p < 0.01).
#
# Aim, a prediction and not a pass mark: the final `ours` at or below 15 % failure under the
# protocol.
#
# Budget, estimated before any of it (one core; the other flies issue 51's grids): datasets 0.75 h
# (maxsum about 10 min, expert 15 min, onpolicy-val 20 min: `ours` hovers); training 8 epochs at
# about 40 min (20 min an epoch on 2 cores), 5.3 h; checkpoint scoring 8 x 3 min, 0.4 h; the arms'
# flights at most 10 h (a net that hovers flies every flight to its timeout, about 2 h per 600);
# DAgger 3 x 3 h; the final 1600 flights up to 6 h. About 31 h in all.
set -eu
S=${SIMRUN:-target/release/simrun}
D=${DATA:-out/training}
R=results/flying-nets/training
mkdir -p "$D" "$R"
INIT=results/models/ours.bin

complete() { [ -f "$1/manifest.json" ] && grep -q '"complete": *true' "$1/manifest.json"; }
record() { # NAME, then the run's options
  name=$1; shift
  complete "$D/$name" && return
  mkdir -p "$D/$name"
  "$S" dataset --out "$D/$name" --resume "$@"
}
record maxsum --train 9000 --val 1000 --test 1000
record expert --suite primitives --train 9000 --val 1000 --test 0
record onpolicy-val --suite primitives --method ours --takeover --train 0 --val 1000 --test 0

# One arm: NAME DATA ENCODING. Each epoch's weights are kept (epoch15.bin, epoch16.bin).
arm() {
  for e in 15 16; do
    [ -f "$D/arm-$1/epoch$e.bin" ] && continue
    "$S" train --model ours --data "$D/$2" --encoding "$3" --init "$INIT" --epochs "$e" \
      --seed 1 --batch 8 --lr 0.0002 --out "$D/arm-$1" --weights "$D/arm-$1/epoch$e.bin" --resume
  done
  cp "$D/arm-$1/log.jsonl" "$R/arm-$1.log.jsonl"
}
arm A maxsum linear
arm B expert linear
arm C maxsum log
arm D expert log

# The checkpoint rule: every arm's epochs scored on onpolicy-val, then the higher delta2 per arm.
"$S" openloop --data "$D/onpolicy-val" --split val --cruise-speed 5 \
  --estimators ours $(for a in A B C D; do for e in 15 16; do printf ' %s-%s=ours@%s' "$a" "$e" "$D/arm-$a/epoch$e.bin"; done; done) \
  --out "$R/checkpoints.json" --markdown "$R/checkpoints.md" --resume -q
for a in A B C D; do
  e=$(python3 -c '
import json, sys
rows = {r["estimator"]["label"]: r["summary"]["all"]["delta2"] for r in json.load(open(sys.argv[1]))}
a = sys.argv[2]
print(16 if rows[a + "-16"] > rows[a + "-15"] else 15)
' "$R/checkpoints.json" "$a")
  cp "$D/arm-$a/epoch$e.bin" "$R/arm-$a.bin"
  echo "arm $a: epoch $e chosen (the higher delta2 on onpolicy-val)"
done

# The arms' flights, paired (resumable cell by cell).
"$S" sweep scenarios/nets-arms-grid.toml

# --- DAgger, final weights: added before round 1 (the commit after ba86e24), as the header said;
# nothing above changes. Its flights are scenarios/nets-dagger-grid.toml (the rounds, beside the
# arms' shared cells) and scenarios/nets-final-grid.toml (the final weights on the measured grid's
# 1600 flights, beside its shared cells); results/flying-nets.md reads them all.
#
# The best arm, by the rule above: the lowest pooled failure on primitives-ci (the arms' cells), a
# tie to the higher delta2 on onpolicy-val (of its chosen epoch). Prints: ARM EPOCH DATA ENCODING.
set -- $(python3 -c '
import json, sys
R, cells = sys.argv[1], sys.argv[2]
rows = {r["estimator"]["label"]: r["summary"]["all"]["delta2"] for r in json.load(open(R + "/checkpoints.json"))}
def failed(a):
    runs = json.load(open(cells + "/arm-" + a + ".json"))["runs"]
    return sum(r["summary"]["flights"] - r["summary"]["reached"] for r in runs)
best = []
for a in "ABCD":
    e = 16 if rows[a + "-16"] > rows[a + "-15"] else 15
    best.append((failed(a), -rows[a + "-" + str(e)], a, e))
f, _, a, e = min(best)
print(a, e, {"A": "maxsum", "B": "expert", "C": "maxsum", "D": "expert"}[a],
      {"A": "linear", "B": "linear", "C": "log", "D": "log"}[a])
' "$R" results/flying-nets/arms/default)
BEST=$1 BEST_EPOCH=$2 BEST_DATA=$3 ENC=$4
echo "best arm: $BEST (epoch $BEST_EPOCH, $BEST_DATA data, $ENC encoding)"

# Round r = 1, 2, 3: the weights of the round before (round 1: the best arm's) fly the protocol on
# training seed 4242 + r with --takeover, recording 3000 training samples; training continues from
# them for one epoch of 9000 samples spread evenly over the aggregate (the best arm's data and
# every round's recording so far), 1125 steps, in the best arm's encoding, seed 1.
W="$R/arm-$BEST.bin"
ALSO=""
for r in 1 2 3; do
  record "dagger-$r" --suite primitives --method ours --weights "$W" --takeover \
    --seed $((4242 + r)) --train 3000 --val 0 --test 0
  ALSO="$ALSO --also-data $D/dagger-$r"
  if [ ! -f "$R/round-$r.bin" ]; then
    "$S" train --model ours --data "$D/$BEST_DATA" $ALSO --limit 9000 --encoding "$ENC" --init "$W" \
      --epochs $((BEST_EPOCH + r)) --seed 1 --batch 8 --lr 0.0002 --out "$D/round-$r" \
      --weights "$D/round-$r/weights.bin" --resume
    cp "$D/round-$r/weights.bin" "$R/round-$r.bin"
  fi
  cp "$D/round-$r/log.jsonl" "$R/round-$r.log.jsonl"
  W="$R/round-$r.bin"
done

# The rounds' flights, paired (resumable cell by cell; the arms' cells are shared).
"$S" sweep scenarios/nets-dagger-grid.toml

# The final weights: of the best arm and the three rounds, the lowest pooled failure on
# primitives-ci, a tie to the later; they fly the measured grid's flights and the envelope.
F=$(python3 -c '
import json, sys
cells, best = sys.argv[1], sys.argv[2]
def failed(label):
    runs = json.load(open(cells + "/" + label + ".json"))["runs"]
    return sum(r["summary"]["flights"] - r["summary"]["reached"] for r in runs)
stages = ["arm-" + best, "round-1", "round-2", "round-3"]
print(min(reversed(stages), key=failed))
' results/flying-nets/arms/default "$BEST")
echo "final weights: $F"
cp "$R/$F.bin" "$R/final.bin"
"$S" sweep scenarios/nets-final-grid.toml
"$S" envelope --suite primitives-ci --flights 10 --speeds 3,5,8,10 --out results/envelope-final \
  --method "ours-final=ours@$R/final.bin" --threads 1 --resume
