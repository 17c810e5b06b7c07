#!/usr/bin/env bash
# The defaults, as a new user runs them (no --policy-arg, no --belief-weight): BC on Memory S11 from the
# start room (lstm, transformer; single and frame stack as the bound), BC on DoorKey-8x8 (every encoder),
# and pomdp a2d on Memory S11 from the env's own start. Seeds 0-2 each. Writes the runs under OUT
# (default outputs/defaults), their logs and evaluations under results/defaults/runs/, then table.md.
#   results/defaults/run.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-outputs/defaults}
KEEP=results/defaults/runs
STORE=$OUT/store
export OMP_NUM_THREADS=1
P=.venv/bin/pomdp
mkdir -p "$KEEP"
keep_train() {  # the run's log and training config, for the table
  mkdir -p "$KEEP/$1"
  cp "$OUT/$1/log.jsonl" "$OUT/$1/final/train_config.json" "$KEEP/$1/"
}
$P datasets show s11-left_room@r1 --store "$STORE" > /dev/null 2>&1 || $P collect --env memory-s11 --expert dp \
  --start left_room --episodes 500 --seed 0 --store "$STORE" --quiet --name s11-left_room
$P datasets show doorkey-8x8@r1 --store "$STORE" > /dev/null 2>&1 || $P collect --env doorkey-8x8 --expert dp \
  --episodes 1000 --seed 0 --store "$STORE" --quiet --name doorkey-8x8
for seed in ${SEEDS:-0 1 2}; do
  for policy in lstm transformer single framestack; do
    run=s11-left_room-$policy-s$seed
    [ -f "$KEEP/$run/train_config.json" ] && continue  # recorded: delete runs/RUN to run it again
    [ -f "$OUT/$run/final/train_config.json" ] || $P train --policy $policy --dataset s11-left_room@r1 \
      --epochs 10 --eval-every 1 --eval-episodes 100 --seed $seed --out "$OUT/$run" --store "$STORE" --quiet
    keep_train $run
  done
  for policy in lstm transformer single framestack; do
    run=doorkey-8x8-$policy-s$seed
    [ -f "$KEEP/$run/train_config.json" ] && continue
    [ -f "$OUT/$run/final/train_config.json" ] || $P train --policy $policy --dataset doorkey-8x8@r1 \
      --epochs 20 --eval-every 5 --eval-episodes 300 --seed $seed --out "$OUT/$run" --store "$STORE" --quiet
    keep_train $run
  done
  run=s11-a2d-s$seed
  [ -f "$KEEP/$run/eval-aisle.json" ] && continue
  if [ ! -f "$OUT/$run/final.json" ]; then
    rm -rf "$OUT/$run" "$OUT/store-$run"
    $P a2d --env memory-s11 --seed $seed --out "$OUT/$run" --store "$OUT/store-$run" --quiet
  fi
  mkdir -p "$KEEP/$run"
  cp "$OUT/$run/rounds.jsonl" "$OUT/$run/final.json" "$KEEP/$run/"
  for start in default aisle; do
    $P eval --policy "$OUT/$run/final" --env memory-s11 --start $start --episodes 500 --seed $seed \
      --store "$OUT/store-$run" --quiet --json "$KEEP/$run/eval-$start.json" > /dev/null
  done
done
.venv/bin/python results/defaults/table.py > results/defaults/table.md
