#!/usr/bin/env bash
# pomdp a2d with its defaults on random-length Memory, train layouts only, then its deployed policy
# (OUT/final/) on 500 episodes of test layouts. Fresh seeds 100-102; one store per run, so no run's
# versions become another's "latest". Usage: results/memory-held-out-defaults/run.sh [OUT]
#   TASKS="memory-s13-random memory-s17-random" SEEDS="100 101 102" POLICY=lstm run.sh outputs/held-out
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-outputs/memory-held-out-defaults}
KEEP=results/memory-held-out-defaults/runs
POLICY=${POLICY:-lstm}
for task in ${TASKS:-memory-s13-random memory-s17-random}; do
  for seed in ${SEEDS:-100 101 102}; do
    run=$task-$POLICY-s$seed
    if [ ! -f "$OUT/$run/final.json" ]; then
      rm -rf "$OUT/$run" "$OUT/store-$run"
      .venv/bin/pomdp a2d --env "$task" --layouts train --policy "$POLICY" --seed "$seed" \
        --out "$OUT/$run" --store "$OUT/store-$run" --quiet
    fi
    mkdir -p "$KEEP/$run"
    cp "$OUT/$run/rounds.jsonl" "$OUT/$run/final.json" "$OUT/$run/config.json" "$KEEP/$run/"
    .venv/bin/pomdp eval --policy "$OUT/$run/final" --env "$task" --episodes 500 --layouts test --seed "$seed" \
      --store "$OUT/store-$run" --quiet --json "$KEEP/$run/eval-test.json" > "$KEEP/$run/eval-test.txt"
  done
done
