#!/usr/bin/env bash
# The MiniGrid suite: per task, 1,000 dp episodes from the train layouts, three learners trained on them
# with the defaults (LSTM with the default recipe, the same LSTM as plain BC, single-state), each judged
# on 500 episodes of the test layouts (seeds from 100), beside the dp expert on the same episodes.
# Writes the runs under OUT (default outputs/minigrid-suite), the evaluations and logs under
# results/minigrid-suite/runs/, then table.md. TASKS (space-separated) picks the tasks; on BLIND_TASKS a
# fourth learner, the LSTM with the mission encoder off, shows what reading the mission is worth.
#   results/minigrid-suite/run.sh [OUT]
set -euo pipefail
cd "$(dirname "$0")/../.."
OUT=${1:-outputs/minigrid-suite}
KEEP=results/minigrid-suite/runs
STORE=$OUT/store
EPOCHS=${EPOCHS:-20}
TASKS=${TASKS:-"gotodoor-5x5 fetch-5x5-n2 gotoobject-6x6-n2 doorkey-5x5 unlock keycorridor-s3-r1 keycorridor-s3-r2 simplecrossing-s9-n1 redbluedoors-6x6 putnear-6x6-n2 memory-s7 unlockpickup multiroom-n2-s4"}
export OMP_NUM_THREADS=1
BLIND_TASKS=${BLIND_TASKS:-"gotodoor-5x5 fetch-5x5-n2"}
P=.venv/bin/pomdp
mkdir -p "$KEEP"
evaluate() {  # policy, task, file: 500 test-layout episodes from seed 100
  [ -f "$3" ] || $P eval --policy "$1" --env "$2" --layouts test --episodes 500 --seed 100 --store "$STORE" \
    --quiet --json "$3" > /dev/null
}
for task in $TASKS; do
  name=suite-$task
  $P datasets show "$name@r1" --store "$STORE" > /dev/null 2>&1 || $P collect --env "$task" --expert dp \
    --episodes 1000 --seed 0 --layouts train --store "$STORE" --quiet --name "$name"
  mkdir -p "$KEEP/$task"
  $P datasets show "$name@r1" --store "$STORE" --json > "$KEEP/$task/dataset.json"
  evaluate dp "$task" "$KEEP/$task/eval-dp.json"
  learners="lstm lstm-bc single"
  [[ " $BLIND_TASKS " == *" $task "* ]] && learners="$learners lstm-blind"
  for learner in $learners; do
    run=$OUT/$task-$learner
    case $learner in
      lstm) flags=(--policy lstm) ;;
      lstm-bc) flags=(--policy lstm --belief-weight 0) ;;
      single) flags=(--policy single) ;;
      lstm-blind) flags=(--policy lstm --policy-arg mission.enabled=false) ;;
    esac
    [ -f "$KEEP/$task/eval-$learner.json" ] && continue  # recorded: delete the file to run it again
    [ -f "$run/final/train_config.json" ] || $P train "${flags[@]}" --dataset "$name@r1" --epochs "$EPOCHS" \
      --eval-every 0 --seed 0 --out "$run" --store "$STORE" --quiet
    cp "$run/log.jsonl" "$KEEP/$task/log-$learner.jsonl"
    evaluate "$run/final" "$task" "$KEEP/$task/eval-$learner.json"
  done
done
.venv/bin/python results/minigrid-suite/table.py > results/minigrid-suite/table.md
