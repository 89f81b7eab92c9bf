#!/bin/sh
# Between sessions, for scenarios/nets-training.sh: `sh scenarios/nets-training-keep.sh save` copies
# its training runs' small state ($DATA/arm-*, round-*: log.jsonl, each epoch's weights, and, while
# the run is unfinished, its checkpoint in parts under 20 MB) into results/flying-nets/training/runs/
# to be committed; `... restore` puts them back under $DATA, where `sh scenarios/nets-training.sh` resumes them (its
# datasets it records again, byte for byte). DATA= as the script's (default out/training). Save
# while no `simrun train` is running, or right after an epoch ends (a stopped run writes its
# checkpoint on SIGINT: kill -INT the train process and wait for it to exit).
set -eu
D=${DATA:-out/training}
K=results/flying-nets/training/runs
case "${1:-}" in
save)
  for run in "$D"/arm-* "$D"/round-*; do
    [ -d "$run" ] || continue
    n=$(basename "$run")
    rm -rf "${K:?}/$n"
    mkdir -p "$K/$n"
    for f in "$run"/log.jsonl "$run"/epoch*.bin; do
      [ -f "$f" ] && cp "$f" "$K/$n/"
    done
    # A finished run needs no checkpoint: an arm with both epochs' weights, a round with its own.
    done_run=""
    case "$n" in
    arm-*) [ -f "$run/epoch16.bin" ] && done_run=1 ;;
    round-*) [ -f "$run/weights.bin" ] && done_run=1 ;;
    esac
    if [ -f "$run/checkpoint.bin" ] && [ -z "$done_run" ]; then
      split -b 18M -d "$run/checkpoint.bin" "$K/$n/checkpoint.bin.part-"
    fi
    echo "saved $run -> $K/$n"
  done
  ;;
restore)
  [ -d "$K" ] || { echo "nothing saved under $K"; exit 0; }
  for k in "$K"/*; do
    [ -d "$k" ] || continue
    n=$(basename "$k")
    mkdir -p "$D/$n"
    for f in "$k"/log.jsonl "$k"/epoch*.bin; do
      [ -f "$f" ] && cp "$f" "$D/$n/"
    done
    if ls "$k"/checkpoint.bin.part-* > /dev/null 2>&1; then
      cat "$k"/checkpoint.bin.part-* > "$D/$n/checkpoint.bin"
    fi
    echo "restored $k -> $D/$n"
  done
  ;;
*)
  echo "usage: sh scenarios/nets-training-keep.sh save|restore" >&2
  exit 2
  ;;
esac
