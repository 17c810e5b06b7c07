"""The A2D runs this folder keeps, for its scripts (summarize.py, failures.py, looks.py): each records folder
(``run_a2d.sh``'s KEEP) and the outputs folder its stores are in (its OUTROOT), in the order the table
lists them."""

A2D_RUNS = {
    "runs": "outputs/memory-held-out",
    "runs-relations": "outputs/memory-held-out-relations",
    "runs-relations-e40": "outputs/memory-held-out-relations-e40",
    "runs-guess": "outputs/memory-held-out-guess",
    "runs-relations-e40-guess": "outputs/memory-held-out-relations-e40-guess",
    "runs-relations-e40-guess-t1.01": "outputs/memory-held-out-relations-e40-guess-t1.01",
    "runs-relations-e40-guess-head-belief": "outputs/memory-held-out-relations-e40-guess-head-belief",
    "runs-types-e40-guess-head-belief-seen": "outputs/memory-held-out-types-e40-guess-head-belief-seen",
    "runs-relations-e40-guess-head-belief-seen": (
        "outputs/memory-held-out-relations-e40-guess-head-belief-seen"
    ),
    "runs-types-e40-guess-head-belief_relations-seen-unseen-class": (
        "outputs/memory-held-out-types-e40-guess-head-belief_relations-seen-unseen-class"
    ),
    "runs-types-e40-guess-head-belief_relations-seen": (
        "outputs/memory-held-out-types-e40-guess-head-belief_relations-seen"
    ),
    "runs-belief-weight-8": "outputs/memory-held-out",  # BELIEF_WEIGHT=8 KEEP=...: the main runs' OUTROOT
}
