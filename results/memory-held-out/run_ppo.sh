#!/usr/bin/env bash
# PPO from scratch (a fresh frame-stack actor, `pomdp ppo --init none`) on random-length Memory from the
# env's own start, on every layout (it is given the test layouts too, which only helps it), then
# `pomdp eval --layouts test` of its final actor on 500 episodes. STEPS: env steps per seed.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STEPS=${STEPS:-300000}
for task in ${TASKS:-memory-s13-random memory-s17-random}; do
  out=outputs/memory-held-out/ppo-$task
  keep=results/memory-held-out/runs/ppo-$task
  if [ ! -f "$out/summary.json" ]; then
    rm -rf "$out"
    began=$EPOCHREALTIME
    .venv/bin/pomdp ppo --init none --env "$task" --start default --steps "$STEPS" --seeds "${SEEDS:-1}" \
      --eval-episodes 0 --out "$out" --quiet > /dev/null
    .venv/bin/python -c "import json; print(json.dumps({'wall_s': round($EPOCHREALTIME - $began, 1)}))" \
      > "$out/wall.json"
  fi
  mkdir -p "$keep"
  cp "$out/summary.json" "$out/wall.json" "$keep/"
  for seed_dir in "$out"/seed*; do
    seed=$(basename "$seed_dir")
    cp "$seed_dir/log.csv" "$keep/log-$seed.csv"
    .venv/bin/pomdp eval --policy "$seed_dir/policy" --env "$task" --episodes 500 --layouts test --quiet \
      --json "$keep/eval-test-$seed.json" > "$keep/eval-test-$seed.txt"
  done
done
