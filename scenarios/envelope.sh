#!/bin/sh
# Issue 51 part 4: the safe-speed envelope under the measuring protocol issue 51 chose (the
# primitives rule, metric depth, 3D under the 3 m ceiling; scenarios/primitives-ci.toml), at 3, 5,
# 8 and 10 m/s. `sh scenarios/envelope.sh` (resumable: `simrun envelope --resume`; SIMRUN= picks the
# binary, THREADS= the worker threads, default 1 so that it can fly beside other work).
# `REPORT_ONLY=1 sh scenarios/envelope.sh` writes both reports from the cells there, flying
# nothing: CI checks the committed reports against the committed cells so.
#
# PRE-REGISTERED: this file is committed before any flight of either envelope; it is read as it
# stands.
#
# Two envelopes, on the primitives-ci routes (seed 7), the same flights for every method at a speed:
# - results/envelope/: the ideal camera `depth255` (the reference), `depth10`, `depth10-clamp` and
#   the i.i.d. noise ladder (sigma 0.125, 0.25, 0.5, 1, 2), 100 flights per map (400 a cell). With
#   400 paired flights and the reference failing about 0.3 % (the confirmation, 5 m/s), an excess
#   of about 2 points is detected (one-sided McNemar exact, p < 0.05);
# - results/envelope-nets/: the reference and the four learned nets with their committed weights
#   (`ours`, `pix2pix`, `pix2pix-flow`, `cyclegan`), 10 flights per map (40 a cell). Sized by cost:
#   `ours` hovered to a timeout on all 25 flights of its gate at 5 m/s, so a net's flight runs to
#   the time limit (3 x distance / speed), about 90 s of CPU per route over the four speeds, about
#   1 h a net. 40 paired flights detect only a large excess (about 15 points or more); a pass there
#   says "not shown to fail more", nothing finer.
#
# What is reported (crates/report/src/envelope.rs, the rule as built): per method and speed the
# rates with Wilson intervals and the paired test; the safe speed, the largest flown speed s such
# that the method does not fail more than the reference (one-sided McNemar exact p >= 0.05) at any
# flown speed <= s; the 10 % speed, where the failure rate first reaches 10 %, linear between flown
# speeds. Nothing is chosen from it.
#
# Predictions, fixed before the flights (reported as they come out, nothing tuned toward them):
# - the reference's failure rate stays under 5 % at every speed (the speed study: primitives
#   succeeded >= 95 % on every map at 8 m/s and >= 90 % at 10 m/s on development routes);
# - `depth10` fails more than the reference at 10 m/s (its stopping distance plus the look-ahead
#   of the primitives exceeds 10 m there), so its safe speed is below 10 m/s: the mission's
#   comparison appears at speed;
# - the noise ladder's safe speed does not rise with sigma (a noisier rung is never safe faster);
# - each learned net's safe speed is `none` (it fails more already at 3 m/s).
#
# Budget, estimated before any flight: the first envelope about 2.5 h of one core (about 2.7 s of
# CPU per route over the four speeds, 8 methods, 400 routes), the second about 4 h.
set -eu
S=${SIMRUN:-target/release/simrun}
T=${THREADS:-1}
MODE=--resume
[ -n "${REPORT_ONLY:-}" ] && MODE="--report-only -q"
"$S" envelope --suite primitives-ci --flights 100 --speeds 3,5,8,10 --out results/envelope \
  --method depth10 --method depth10-clamp --method depth255:noise=0.125 \
  --method depth255:noise=0.25 --method depth255:noise=0.5 --method depth255:noise=1 \
  --method depth255:noise=2 --threads "$T" $MODE
"$S" envelope --suite primitives-ci --flights 10 --speeds 3,5,8,10 --out results/envelope-nets \
  --method ours --method pix2pix --method pix2pix-flow --method cyclegan --threads "$T" $MODE
