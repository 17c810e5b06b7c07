"""What a trained policy folder is, read from its files alone (no torch, no weights loaded): its type,
the dataset version it was trained on, how it was trained, its belief targets and its final metrics."""

import json
from pathlib import Path

from pomdp_datasets.errors import BadInputError

CONFIG_FILE = "config.json"
TRAIN_CONFIG_FILE = "train_config.json"
CARD_FILE = "README.md"
# config.json fields that are LeRobot's bookkeeping, not how this policy was built.
LEROBOT_FIELDS = (
    "type",
    "input_features",
    "output_features",
    "device",
    "use_amp",
    "use_peft",
    "push_to_hub",
    "repo_id",
    "private",
    "tags",
    "license",
    "pretrained_path",
    "pretrained_revision",
    "normalization_mapping",
    "belief_targets",
)


def _read_json(path: Path) -> dict | None:
    if not path.is_file():
        return None
    try:
        return json.loads(path.read_text())
    except (OSError, json.JSONDecodeError) as err:
        raise BadInputError(f"cannot read {path}: {err}") from None


def describe_policy(path: str | Path) -> dict:
    """A ``save_pretrained`` policy folder's description, as plain JSON types.

    Returns:
        ``path``, ``type``, ``dataset`` (ref, content and data hash, env, start, counts; None when the
        folder has no ``train_config.json``, e.g. a PPO actor), ``training`` (the run's config),
        ``belief`` (weight, target names), ``policy_config`` (the config's own fields), ``metrics``
        (the last epoch's) and ``card`` (the model card's path, or None).

    Raises:
        BadInputError: No such folder, or one without a readable ``config.json``.
    """
    folder = Path(path)
    if not folder.is_dir():
        raise BadInputError(f"no policy folder {str(path)!r}")
    config = _read_json(folder / CONFIG_FILE)
    if config is None:
        raise BadInputError(f"{str(path)!r} holds no {CONFIG_FILE}: not a save_pretrained policy folder")
    trained = _read_json(folder / TRAIN_CONFIG_FILE) or {}
    return {
        "path": str(folder),
        "type": config.get("type"),
        "dataset": trained.get("dataset"),
        "training": trained.get("train"),
        "command": trained.get("command"),
        "belief": _belief(config),
        "policy_config": _own_fields(config),
        "metrics": trained.get("final_metrics"),
        "versions": {
            key: trained[key]
            for key in ("package_version", "torch_version", "lerobot_version")
            if key in trained
        },
        "card": str(folder / CARD_FILE) if (folder / CARD_FILE).is_file() else None,
    }


def _belief(config: dict) -> dict:
    """The belief settings (the ``belief`` sub-config; the flat ``belief_*`` fields of older folders),
    its targets by name."""
    belief = dict(config.get("belief") or {"weight": config.get("belief_weight"), "targets": None})
    targets = belief.pop("targets", None) or config.get("belief_targets") or []
    return {**belief, "targets": [target.get("name") for target in targets]}


def _own_fields(config: dict) -> dict:
    """The config's own fields, the belief's targets left to ``belief`` (they are long)."""
    fields = {key: value for key, value in config.items() if key not in LEROBOT_FIELDS}
    if isinstance(fields.get("belief"), dict):
        fields["belief"] = {key: value for key, value in fields["belief"].items() if key != "targets"}
    return fields


def summary_lines(described: dict) -> list[tuple[str, str]]:
    """``(label, value)`` rows of :func:`describe_policy`'s result, for a terminal."""
    rows = [("path", described["path"]), ("type", str(described["type"]))]
    rows += _dataset_rows(described["dataset"]) + _training_rows(described["training"])
    belief = described["belief"]
    settings = "".join(
        f", {key} {json.dumps(value)}" for key, value in belief.items() if key not in ("weight", "targets")
    )
    if belief["targets"]:
        targets = f"{len(belief['targets'])} targets: {', '.join(belief['targets'])}"
        rows.append(("belief", f"weight {belief['weight']}{settings}; {targets}"))
    else:
        rows.append(("belief", f"weight {belief['weight']}{settings}; no targets (plain behaviour cloning)"))
    if described["metrics"]:
        rows.append(("metrics", metrics_line(described["metrics"])))
    return [*rows, ("card", described["card"] or "-")]


def _dataset_rows(dataset: dict | None) -> list[tuple[str, str]]:
    if not dataset:
        return [("dataset", f"- (no {TRAIN_CONFIG_FILE}: not written by pomdp train)")]
    where = f"{dataset.get('env')}, start {dataset.get('start')}"
    counts = f"{dataset.get('episodes')} episodes, {dataset.get('frames')} frames"
    return [
        ("dataset", f"{dataset.get('ref')} ({where}, {counts})"),
        ("content hash", str(dataset.get("content_hash"))),
        ("data hash", str(dataset.get("data_hash") or "- (not recorded)")),
    ]


def _training_rows(training: dict | None) -> list[tuple[str, str]]:
    if not training:
        return []
    shown = ("epochs", "batch_size", "lr", "belief_weight", "seed")
    overrides = training.get("policy_overrides") or {}
    return [
        ("training", ", ".join(f"{key} {training.get(key)}" for key in shown)),
        ("policy args", " ".join(f"{k}={json.dumps(v)}" for k, v in overrides.items()) or "-"),
    ]


def metrics_line(metrics: dict) -> str:
    """A run's final metrics in one line: ``epoch E: loss L, accuracy A[, eval success S (N episodes)]``."""
    line = f"epoch {metrics.get('epoch')}: loss {metrics.get('loss', float('nan')):.4f}"
    line += f", accuracy {metrics.get('accuracy', float('nan')):.1%}"
    if "eval_success_rate" in metrics:
        line += f", eval success {metrics['eval_success_rate']:.1%} ({metrics['eval_episodes']} episodes)"
    return line
