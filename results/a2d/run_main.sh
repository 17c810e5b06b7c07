#!/usr/bin/env bash
# The main A2D runs behind README.md: `pomdp a2d` with its defaults (balanced layouts; an LSTM learner
# trained with the belief loss), collected from the env's own start, seeds 0, 1 and 2; then `pomdp eval`
# of each run's last learner on 500 episodes from `default` and from `aisle`. Records go to runs/.
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
STORE=${STORE:-outputs/a2d/store}
for seed in ${SEEDS:-0 1 2}; do
  out=outputs/a2d/main-s$seed
  keep=results/a2d/runs/main-s$seed
  if [ ! -f "$out/rounds.jsonl" ]; then
    began=$EPOCHREALTIME
    .venv/bin/pomdp a2d --env memory-s11 --start default --seed "$seed" --name "memory-s11-a2d-default-s$seed" \
      --out "$out" --store "$STORE" --quiet
    .venv/bin/python -c "import json; print(json.dumps({'wall_s': round($EPOCHREALTIME - $began, 1)}))" \
      > "$out/wall.json"
  fi
  mkdir -p "$keep"
  cp "$out/rounds.jsonl" "$out/config.json" "$out/wall.json" "$keep/"
  last=$(tail -n 1 "$out/rounds.jsonl" | .venv/bin/python -c 'import json, sys; print(json.load(sys.stdin)["policy"])')
  for start in default aisle; do
    .venv/bin/pomdp eval --policy "$last" --env memory-s11 --start "$start" --episodes 500 \
      --json "$keep/eval-$start.json" > "$keep/eval-$start.txt"
  done
done
