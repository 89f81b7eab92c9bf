#!/bin/sh
# Issue 50's diagnosis: on which states do the learned nets go wrong, and does a test split
# recorded under the measuring protocol predict closed-loop failure better than the max-sum split
# the study used? `sh scenarios/nets-diagnosis.sh` (resumable: every step continues with --resume;
# SIMRUN= picks the binary, DATA= where the datasets go, not committed). Its results go to
# results/flying-nets/diagnosis/.
#
# PRE-REGISTERED: this file is committed before any of its samples is recorded and before any of
# its numbers is computed; it is read as it stands.
#
# Splits: each the test split (flight i of a map with i % 10 == 9) of a dataset recorded on the
# training seed 4242 (never an evaluation seed), 1000 samples, every 5th control tick, at most 80 a
# flight, the quotas shared by the four maps; the label is always the ideal camera's true depth:
# - `max-sum`: the study's split (the ideal camera under the paper's max-sum planner on the
#   built-in dataset suite), recorded again so that every estimator is scored with the
#   error-by-distance profile; its rows must equal results/depth-vs-crashes/openloop.json's in
#   every metric of the study (the same samples: a check, reported);
# - `measuring-expert`: the ideal camera flying the 3 m/s clearance protocol
#   (scenarios/measuring-ci.toml: clearance rule, metric depth, ceiling);
# - `measuring-onpolicy`: `ours` flying it with --takeover (the ideal camera flies while the true
#   clearance ahead is below the stopping distance, and for 2 s after the method has moved the drone
#   less than 0.5 m in 2 s);
# - `primitives-expert` and `primitives-onpolicy`: the same under the measuring protocol issue 51
#   chose (scenarios/primitives-ci.toml: the primitives rule at 5 m/s), the protocol the nets are
#   to be trained for.
#
# Estimators: the study's 29 (results/depth-vs-crashes/openloop.json's rows, in its order); the
# open-loop metrics are simrun openloop's fixed list with the agreement's clearance rule at the
# split's cruise speed (3 m/s; 5 m/s for the primitives splits), the error-by-distance profile, and,
# on the on-policy splits, the same on the frames of the 2 s before each takeover, per cause.
#
# Outcomes: the study's flights (scenarios/depth-vs-crashes-grid.toml, 600 ci flights per
# estimator under `paper` and under `measuring`, all flown); no new flight.
#
# Primary hypothesis: under the `measuring` design, rho("1 - agreement, clearance rule", failure),
# the study's pre-registered best predictor, is larger from `measuring-expert` than from `max-sum`:
# the difference's 95 % paired bootstrap interval (simrun study --compare; 2000 resamples, seed
# 34, flights drawn once per resample for every split, each split's samples on their own) lies
# above 0. Secondary (the same test): the same for `measuring-onpolicy`, and for "RMSE < 10 m".
# Every other metric's difference, both designs, and the primitives splits' (whose failure rates
# are the 3 m/s ones: a design mismatch, reported as descriptive) are reported whatever their
# values. Once scenarios/measured-grid.toml is flown, the same comparison is made against its
# failure rates over the estimators it shares with the study (descriptive: its population is the
# ladder and the four final nets, not the study's 29).
#
# Budget, estimated before any of it from a 3-estimator timing on 90 samples (about 50 ms per
# estimator and sample, one thread): the five datasets about 15 min, each split's open-loop about
# 25 min, about 2.5 h in all on one core.
set -eu
S=${SIMRUN:-target/release/simrun}
D=${DATA:-out/diagnosis}
R=results/flying-nets/diagnosis
mkdir -p "$D" "$R"
ESTIMATORS="depth255 depth255:noise=0.125 depth255:noise=0.25 depth255:noise=0.5 depth255:noise=1
depth255:noise=2 depth255:holes=0.5 depth255:blur=4 depth255:lowres=16 depth255:scale=0.8
depth255:scale=1.25 depth10 constant pix2pix pix2pix-flow cyclegan ours
pix2pix-2ep=pix2pix@results/models/epoch2/pix2pix.bin
pix2pix-flow-2ep=pix2pix-flow@results/models/epoch2/pix2pix-flow.bin
ours-2ep=ours@results/models/epoch2/ours.bin
ours-none=ours@results/models/ablations/ours-none.bin ours-P=ours@results/models/ablations/ours-P.bin
ours-A=ours@results/models/ablations/ours-A.bin ours-S=ours@results/models/ablations/ours-S.bin
ours-PA=ours@results/models/ablations/ours-PA.bin ours-PS=ours@results/models/ablations/ours-PS.bin
ours-AS=ours@results/models/ablations/ours-AS.bin ours-PAS=ours@results/models/ablations/ours-PAS.bin
cyclegan-ngf16=cyclegan@results/models/cyclegan-ngf16.bin"
QUOTA="--train 0 --val 0 --test 1000 --resume"
record() { # NAME, then the run's options
  name=$1; shift
  [ -f "$D/$name/manifest.json" ] && grep -q '"complete": *true' "$D/$name/manifest.json" && return
  mkdir -p "$D/$name"
  "$S" dataset --out "$D/$name" $QUOTA "$@"
}
score() { # NAME CRUISE_SPEED
  # shellcheck disable=SC2086
  "$S" openloop --data "$D/$1" --split test --cruise-speed "$2" --estimators $ESTIMATORS \
    --out "$R/$1.json" --markdown "$R/$1.md" --resume -q
}
record max-sum
record measuring-expert --suite measuring-ci
record measuring-onpolicy --suite measuring-ci --method ours --takeover
record primitives-expert --suite primitives-ci
record primitives-onpolicy --suite primitives-ci --method ours --takeover
score measuring-expert 3
score measuring-onpolicy 3
score max-sum 3
score primitives-expert 5
score primitives-onpolicy 5
"$S" study scenarios/depth-vs-crashes-grid.toml -q --out "$R/rho.md" --compare \
  max-sum="$R/max-sum.json" measuring-expert="$R/measuring-expert.json" \
  measuring-onpolicy="$R/measuring-onpolicy.json" primitives-expert="$R/primitives-expert.json" \
  primitives-onpolicy="$R/primitives-onpolicy.json"
echo "simrun: the diagnosis is in $R (rho.md, and each split's .md)"
