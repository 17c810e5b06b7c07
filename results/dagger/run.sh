#!/usr/bin/env bash
# DAgger with the full-state dp expert as the labeller, on the BabyAI levels where dp's demonstrations
# fail a partially observing learner (results/babyai/): does the learner's own data, labelled by dp, close
# the gap to the exploring bot's demonstrations without the bot? Per level: `pomdp dagger` (ROUNDS rounds
# of EPISODES episodes, the train layouts, seed 0, LSTM with the default recipe, EPOCHS epochs a round),
# every round's learner judged on EVAL_EPISODES test-layout episodes (seeds from 100, as in
# results/babyai/); and, as the control with as many episodes, dp's demonstrations alone (ROUNDS x
# EPISODES of them) trained the same way. Writes the runs under OUT (default outputs/dagger), the records
# under results/dagger/runs/LEVEL/ (runs/LEVEL-seedS/ for a SEED other than 0), then table.md. Skips
# what is recorded there.
#   results/dagger/run.sh [OUT]
#   LEVELS="babyai-keycorridor-s3-r3" SEED=1 results/dagger/run.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-outputs/dagger}
ROUNDS=${ROUNDS:-3}
EPISODES=${EPISODES:-1000}
EPOCHS=${EPOCHS:-10}
EVAL_EPISODES=${EVAL_EPISODES:-500}
LEVELS=${LEVELS:-"babyai-gotoobjmaze-s4 babyai-keycorridor-s3-r3 babyai-keycorridor-s3-r2"}
SEED=${SEED:-0}
STORE=$OUT/store
export OMP_NUM_THREADS=1
P=.venv/bin/pomdp
evaluate() {  # policy, level, file: EVAL_EPISODES test-layout episodes from seed 100
  [ -f "$3" ] || $P eval --policy "$1" --env "$2" --layouts test --episodes "$EVAL_EPISODES" --seed 100 \
    --store "$STORE" --quiet --json "$3" > /dev/null
}
for level in $LEVELS; do
  tag=$level
  [ "$SEED" = 0 ] || tag=$level-seed$SEED
  keep=results/dagger/runs/$tag
  mkdir -p "$keep"
  run=$OUT/$tag
  if [ ! -f "$keep/rounds.jsonl" ]; then
    rm -rf "$run"
    $P dagger --env "$level" --rounds "$ROUNDS" --episodes "$EPISODES" --epochs "$EPOCHS" --seed "$SEED" \
      --layouts train --name "$tag-dagger" --out "$run" --store "$STORE" --quiet > /dev/null
    cp "$run/rounds.jsonl" "$keep/"
  fi
  for ((k = 0; k < ROUNDS; k++)); do
    evaluate "$run/round-$k/final" "$level" "$keep/eval-round-$k.json"
  done
  $P datasets show "$tag-dagger@r$ROUNDS" --store "$STORE" --json > "$keep/dataset-dagger.json"
  # The control: dp's demonstrations alone, as many episodes as the DAgger run's last version holds.
  name=$tag-dp-$((ROUNDS * EPISODES))
  if [ ! -f "$keep/eval-dp-only.json" ]; then
    $P datasets show "$name@r1" --store "$STORE" > /dev/null 2>&1 || $P collect --env "$level" --expert dp \
      --episodes $((ROUNDS * EPISODES)) --seed "$SEED" --layouts train --store "$STORE" --quiet --name "$name"
    [ -f "$OUT/$name/final/train_config.json" ] || $P train --policy lstm --dataset "$name@r1" \
      --epochs "$EPOCHS" --eval-every 0 --seed "$SEED" --out "$OUT/$name" --store "$STORE" --quiet
    $P datasets show "$name@r1" --store "$STORE" --json > "$keep/dataset-dp-only.json"
    evaluate "$OUT/$name/final" "$level" "$keep/eval-dp-only.json"
  fi
done
.venv/bin/python results/dagger/table.py > results/dagger/table.md
