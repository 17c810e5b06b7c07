#!/usr/bin/env bash
# The runs behind README.md, from scratch: left_room DP data + the BC init (as results/ppo-finetune makes
# them), the midpoint DP expert data, the four `pomdp gail` configs (30k env steps per seed), the DP expert's
# and the BC init's own eval; then the small files of each run into results/gail/runs/ and the plot + table.
# Steps already done are kept (delete $OUT/<config> to redo one); torch runs on one thread throughout.
set -euo pipefail
cd "$(dirname "$0")/../.."
STEPS=${STEPS:-30000}
STORE=${STORE:-outputs/gail/store}
OUT=${OUT:-outputs/gail}
BC=${BC:-outputs/ppo-finetune/bc/memory-s7}
RUNS=results/gail/runs

[ -d "$STORE/memory-s7-dp-left_room" ] || \
  .venv/bin/collect --env memory-s7 --expert dp --start left_room --episodes 500 --seed 0 --store "$STORE" --quiet
[ -d "$BC" ] || \
  .venv/bin/python results/ppo-finetune/train_bc.py memory-s7-dp-left_room@r1 "$BC" --store "$STORE" --epochs 30
[ -d "$STORE/memory-s7-dp-midpoint" ] || \
  .venv/bin/collect --env memory-s7 --expert dp --start midpoint --episodes 200 --seed 0 --store "$STORE" --quiet

C=(--init "$BC" --env memory-s7 --start midpoint --expert memory-s7-dp-midpoint@r1 --store "$STORE"
   --steps "$STEPS" --quiet)
LIMIT=(--disc-max-accuracy 0.65 --disc-updates 1)
gail() {  # gail CONFIG ARGS...: one config, its seeds one after another, skipped when already summarized
  local name=$1
  shift
  [ -f "$OUT/$name/summary.json" ] || .venv/bin/pomdp gail "${C[@]}" "$@" --out "$OUT/$name"
}
gail plain --seeds 2
gail limited --seeds 2 "${LIMIT[@]}"
gail logit-plain --seeds 1 --reward logit
gail logit-limited --seeds 1 --reward logit "${LIMIT[@]}"

.venv/bin/python results/gail/eval_baselines.py "$BC" "$RUNS"  # the DP expert's and BC init's rows
for name in plain limited logit-plain logit-limited; do
  mkdir -p "$RUNS/$name"
  cp "$OUT/$name/summary.json" "$RUNS/$name/"
  for run in "$OUT/$name"/seed*/; do
    seed=$(basename "$run")
    mkdir -p "$RUNS/$name/$seed"
    cp "$run/args.json" "$run/log.jsonl" "$run/result.json" "$RUNS/$name/$seed/"  # no policy/ nor disc weights
  done
done
.venv/bin/python results/gail/plot.py
