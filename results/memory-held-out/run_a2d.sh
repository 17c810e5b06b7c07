#!/usr/bin/env bash
# A2D on random-length Memory from the env's own start, train layouts only: `pomdp a2d --layouts train`
# (its collections, evaluations and reward updates never start from a test layout), the learner trained by
# behaviour cloning with the belief loss on the objects' entries (`belief_entries=BELIEF_ENTRIES`, objects
# unless set; weight BELIEF_WEIGHT, 2 unless set: the default; see README.md) for EPOCHS a round (20 unless
# set), the expert's `--unseen-handover UNSEEN_HANDOVER` (learned unless set) and the loop's `--target
# TARGET` (0.95 unless set; above 1: every round) and the learner's `head_input=HEAD_INPUT` (features
# unless set; belief: the action head reads the belief head; belief_relations: and whether it gives two
# objects the same type), with SEEN_ONLY=1 the learner's
# `belief_seen_only=true` (each target asked for only once the agent has seen it) and with UNSEEN_CLASS=1
# its `belief_unseen_class=true` as well (before that, asked for as "not seen yet"), then `pomdp eval
# --layouts test` of each run's last learner on 500 episodes. Records go to KEEP (runs/; runs-relations/
# for BELIEF_ENTRIES=relations, runs-relations-e40/ with EPOCHS=40 as well, runs-guess/ for
# UNSEEN_HANDOVER=guess, runs-...-t1.01/ for TARGET=1.01, runs-...-head-belief/ for HEAD_INPUT=belief,
# runs-...-seen/ for SEEN_ONLY=1, runs-...-seen-unseen-class/ with UNSEEN_CLASS=1).
#   TASKS="memory-s13-random memory-s17-random" POLICIES="lstm transformer" SEEDS="0 1 2" run_a2d.sh
#   BELIEF_ENTRIES=relations POLICIES=lstm run_a2d.sh
#   BELIEF_ENTRIES=relations EPOCHS=40 POLICIES=lstm run_a2d.sh
#   UNSEEN_HANDOVER=guess POLICIES=lstm run_a2d.sh
#   UNSEEN_HANDOVER=guess BELIEF_ENTRIES=relations EPOCHS=40 [TARGET=1.01] POLICIES=lstm run_a2d.sh
#   UNSEEN_HANDOVER=guess BELIEF_ENTRIES=relations EPOCHS=40 HEAD_INPUT=belief POLICIES=lstm run_a2d.sh
#   UNSEEN_HANDOVER=guess BELIEF_ENTRIES=types EPOCHS=40 HEAD_INPUT=belief SEEN_ONLY=1 run_a2d.sh
#   UNSEEN_HANDOVER=guess BELIEF_ENTRIES=relations EPOCHS=40 HEAD_INPUT=belief SEEN_ONLY=1 POLICIES=lstm \
#     [SEEDS="3 4 5"] run_a2d.sh
#   UNSEEN_HANDOVER=guess BELIEF_ENTRIES=types EPOCHS=40 HEAD_INPUT=belief_relations SEEN_ONLY=1 \
#     [UNSEEN_CLASS=1] POLICIES=lstm run_a2d.sh
set -euo pipefail
cd "$(dirname "$0")/../.."
export OMP_NUM_THREADS=1
BELIEF_WEIGHT=${BELIEF_WEIGHT:-2}
BELIEF_ENTRIES=${BELIEF_ENTRIES:-objects}
EPOCHS=${EPOCHS:-20}
UNSEEN_HANDOVER=${UNSEEN_HANDOVER:-learned}
TARGET=${TARGET:-0.95}
HEAD_INPUT=${HEAD_INPUT:-features}
SEEN_ONLY=${SEEN_ONLY:-0}
UNSEEN_CLASS=${UNSEEN_CLASS:-0}
# The objects runs are the main ones (runs/); other settings keep theirs apart (runs-relations-e40/).
suffix=$([ "$BELIEF_ENTRIES" = objects ] || echo "-$BELIEF_ENTRIES")$([ "$EPOCHS" = 20 ] || echo "-e$EPOCHS")
suffix=$suffix$([ "$UNSEEN_HANDOVER" = learned ] || echo "-$UNSEEN_HANDOVER")$([ "$TARGET" = 0.95 ] || echo "-t$TARGET")
suffix=$suffix$([ "$HEAD_INPUT" = features ] || echo "-head-$HEAD_INPUT")$([ "$SEEN_ONLY" = 0 ] || echo "-seen")
suffix=$suffix$([ "$UNSEEN_CLASS" = 0 ] || echo "-unseen-class")
OUTROOT=${OUTROOT:-outputs/memory-held-out$suffix}
KEEP=${KEEP:-results/memory-held-out/runs$suffix}
for task in ${TASKS:-memory-s13-random memory-s17-random}; do
  for policy in ${POLICIES:-lstm transformer}; do
    for seed in ${SEEDS:-0 1 2}; do
      run=$task-$policy-s$seed
      out=$OUTROOT/$run
      keep=$KEEP/$run
      store=$OUTROOT/store-$task
      extra=()
      if [ "$HEAD_INPUT" != features ]; then extra+=(--policy-arg head_input="$HEAD_INPUT"); fi
      if [ "$SEEN_ONLY" != 0 ]; then extra+=(--policy-arg belief_seen_only=true); fi
      if [ "$UNSEEN_CLASS" != 0 ]; then extra+=(--policy-arg belief_unseen_class=true); fi
      # The transformer attends to the whole episode: its max_len must cover the env's max_steps (5 * 17^2).
      if [ "$policy" = transformer ]; then extra+=(--policy-arg max_len=1536); fi
      if [ ! -f "$out/wall.json" ]; then
        rm -rf "$out"
        began=$EPOCHREALTIME
        .venv/bin/pomdp a2d --env "$task" --start default --eval-starts default --layouts train \
          --policy "$policy" --epochs "$EPOCHS" --belief-weight "$BELIEF_WEIGHT" --policy-arg belief_entries="$BELIEF_ENTRIES" \
          --unseen-handover "$UNSEEN_HANDOVER" --target "$TARGET" "${extra[@]}" --seed "$seed" \
          --name "$task-a2d-$policy-s$seed" --out "$out" --store "$store" --quiet
        .venv/bin/python -c "import json; print(json.dumps({'wall_s': round($EPOCHREALTIME - $began, 1)}))" \
          > "$out/wall.json"
      fi
      mkdir -p "$keep"
      cp "$out/rounds.jsonl" "$out/config.json" "$out/wall.json" "$keep/"
      last=$(tail -n 1 "$out/rounds.jsonl" | .venv/bin/python -c 'import json, sys; print(json.load(sys.stdin)["policy"])')
      .venv/bin/pomdp eval --policy "$last" --env "$task" --episodes 500 --layouts test --store "$store" \
        --quiet --json "$keep/eval-test.json" > "$keep/eval-test.txt"
    done
  done
done
