"""What a policy's belief head knows: its accuracy per target before and after the target was seen.

For every target of a policy trained with the belief loss, on a dataset version's episodes (held-out ones,
best): the accuracy over all steps, and for a full-grid cell, over the steps before the agent first saw
that cell and the steps from then on (:mod:`.replay`), and at the decision step on Memory. A cell the agent
has not seen yet can only be guessed (the data's share of its commonest value is the best guess); once
seen, a belief that keeps it stays right, one that forgets falls back to guessing.
"""

import re

import numpy as np
import torch

from policies.common.policy import PomdpPolicy
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.sampling import ACTION_IS_PAD, EpisodeSampler
from pomdp_datasets.schema import ENV_STATE

from .replay import replay_episodes

CELL = re.compile(r"cell\((\d+),(\d+)\)\.")


def _share(correct: np.ndarray, where: np.ndarray) -> dict:
    n = int(where.sum())
    return {"accuracy": float(correct[where].mean()) if n else None, "steps": n}


def belief_probe(policy: PomdpPolicy, manifest: Manifest, tensors: EpisodeTensors) -> dict:
    """The belief head's accuracy per target on every step of a version's episodes.

    Args:
        policy: A policy with a belief head (trained with the belief loss).
        manifest: The version the episodes come from (its env and start, for the replay).
        tensors: Its frames, full states included.

    Returns:
        ``{"dataset", "episodes", "steps", "targets": {name: {"all", "before_seen", "after_seen",
        "at_decision", "majority"}}}``, each an ``{"accuracy", "steps"}`` (the cell entries for full-grid
        cells only, ``at_decision`` on Memory only; ``majority`` is the best constant guess).

    Raises:
        ValueError: A policy without a belief head.
    """
    if policy.belief is None:
        raise ValueError(f"{policy.name} has no belief head: it was trained with belief.weight=0")
    targets = policy.config.belief.targets
    cells = {t.name: tuple(int(v) for v in m.groups()) for t in targets if (m := CELL.match(t.name))}
    replays = replay_episodes(manifest, tensors, list(cells.values()))
    (batch,) = list(EpisodeSampler(tensors, batch_size=tensors.num_episodes, shuffle=False, state=True))
    predicted, truth = _predict(policy, batch)
    valid = (~batch[ACTION_IS_PAD]).numpy()  # (E, T)
    correct = (predicted == truth).numpy()
    counted = (truth != -100).numpy()
    seen, decision = _seen_and_decision(replays, valid, len(cells))
    report = {}
    for k, target in enumerate(targets):
        flag = seen[..., list(cells).index(target.name)] if target.name in cells else None
        report[target.name] = _target_report(
            truth[..., k].numpy(), correct[..., k], valid & counted[..., k], flag, decision
        )
    return {
        "dataset": manifest.ref,
        "episodes": tensors.num_episodes,
        "steps": int(valid.sum()),
        "targets": report,
    }


def _predict(policy: PomdpPolicy, batch: dict) -> tuple[torch.Tensor, torch.Tensor]:
    """The belief head's predicted classes and the true ones, each (E, T, K); the policy's mode is kept."""
    was_training = policy.training
    policy.eval()
    with torch.no_grad():
        predicted = policy.predict_belief(batch).argmax(-1)  # (E, T, K)
        truth = policy.belief.classes_of(batch[ENV_STATE].long())  # (E, T, K)
    policy.train(was_training)
    return predicted, truth


def _seen_and_decision(replays: list, valid: np.ndarray, n_cells: int) -> tuple[np.ndarray, np.ndarray]:
    """Per step, whether each cell was seen by then (E, T, C), and whether it is the decision step (E, T);
    a cell seen at an episode's end stays seen over its padding."""
    t_max = valid.shape[1]
    seen = np.zeros((*valid.shape, n_cells), dtype=bool)
    decision = np.zeros_like(valid)
    for e, replay in enumerate(replays):
        length = replay.visible.shape[0]
        seen[e, :length] = replay.seen
        seen[e, length:] = replay.seen[-1] if length else False
        if replay.decision is not None and replay.decision < t_max:
            decision[e, replay.decision] = True
    return seen, decision


def _target_report(
    truth: np.ndarray, hits: np.ndarray, where: np.ndarray, seen: np.ndarray | None, decision: np.ndarray
) -> dict:
    """One target's entry over the steps ``where`` (E, T): all, majority, before/after ``seen`` (cells only),
    at the decision (if any)."""
    values = truth[where]
    row = {
        "all": _share(hits, where),
        "majority": float(np.bincount(values).max() / len(values)) if len(values) else None,
    }
    if seen is not None:
        row["before_seen"] = _share(hits, where & ~seen)
        row["after_seen"] = _share(hits, where & seen)
    if decision.any():
        row["at_decision"] = _share(hits, where & decision)
    return row


def probe_rows(probes: list[dict]) -> list[str]:
    """Markdown rows, the mean over several runs' probes of the same episodes: per target, the accuracy
    over all steps, before and after it was seen, at the decision (steps counted), the majority guess."""

    def cell(key: str, name: str) -> str:
        entries = [p["targets"][name].get(key) for p in probes]
        values = [e["accuracy"] for e in entries if e and e["accuracy"] is not None]
        if not values:
            return "—"
        return f"{sum(values) / len(values):.0%} ({entries[0]['steps']})"

    rows = []
    for name, row in probes[0]["targets"].items():
        majority = "—" if row["majority"] is None else f"{row['majority']:.0%}"
        cells = [cell(key, name) for key in ("all", "before_seen", "after_seen", "at_decision")]
        rows.append(f"| `{name}` | {' | '.join(cells)} | {majority} |")
    return rows
