#!/usr/bin/env bash
# The other target: on Memory S11 from `default`, a 2,000-episode version holds every layout there is, so
# `pomdp eval --held-out-from` it has nothing to evaluate on and says so (exit 2).
set -uo pipefail
cd "$(dirname "$0")/../.."
STORE=${STORE:-outputs/memory-held-out/store-s11}
.venv/bin/collect --env memory-s11 --start default --episodes 2000 --seed 0 --store "$STORE" --quiet
.venv/bin/pomdp datasets show memory-s11-dp-default@r1 --store "$STORE" | grep layouts
.venv/bin/pomdp eval --policy dp --env memory-s11 --start default --episodes 500 --store "$STORE" \
  --held-out-from memory-s11-dp-default@r1
echo "exit $?"
