"""Render a trained policy's Hub card (README.md with YAML front matter) from its run."""

import json
import shlex
from importlib import resources
from string import Template

from .data import TrainingData

# (label, log key, format) of the card's metrics table, in order; rows without a value are left out.
METRIC_ROWS = (
    ("training loss (last epoch)", "loss", "{:.4f}"),
    ("training accuracy (last epoch)", "accuracy", "{:.1%}"),
    ("belief loss (last epoch)", "belief_loss", "{:.4f}"),
    ("belief accuracy, all targets (last epoch)", "belief_accuracy", "{:.1%}"),
    ("eval success rate", "eval_success_rate", "{:.1%}"),
    ("eval mean reward", "eval_mean_reward", "{:.4f}"),
    ("eval mean length", "eval_mean_length", "{:.2f} steps"),
    ("eval episodes", "eval_episodes", "{}"),
    ("success rate on the training seeds", "train_seeds_success_rate", "{:.1%}"),
    ("mean reward on the training seeds", "train_seeds_mean_reward", "{:.4f}"),
    ("mean length on the training seeds", "train_seeds_mean_length", "{:.2f} steps"),
)


def metrics_rows(metrics: dict) -> str:
    """Markdown table rows of the final metrics that were recorded."""
    rows = [
        f"| {label} | {fmt.format(metrics[key])} |"
        for label, key, fmt in METRIC_ROWS
        if metrics.get(key) is not None
    ]
    return "\n".join(rows) or "| (none recorded) | |"


def belief_section(policy_config: dict, metrics: dict) -> str:
    """The card's belief paragraph: the weight, and each target's training accuracy in the last epoch."""
    belief = policy_config.get("belief") or {}
    weight, targets = belief.get("weight") or 0, belief.get("targets") or []
    if not weight or not targets:
        return "Trained by plain behaviour cloning (`belief.weight=0`): no belief head."
    accuracy = metrics.get("belief_target_accuracy", {})
    rows = [
        f"| `{t['name']}` | {t['index']} | {', '.join(map(str, t['classes']))} | "
        + (f"{accuracy[t['name']]:.1%} |" if t["name"] in accuracy else "— |")
        for t in targets
    ]
    seen = " each from the step its cells were first in view," if belief.get("seen_only") else ""
    reads = (
        "The action head reads the step's view and these beliefs, not the encoder's memory; it never "
        "reads the full state."
        if belief.get("head_reads_belief")
        else "Actions never read it or the full state."
    )
    return "\n".join(
        [
            f"Trained with the belief loss, weight `belief.weight={weight:g}`: a training-only head decodes "
            f"these {len(targets)} entries of `observation.environment_state` (the agent's and the objects' "
            f"that vary in the training data; objects: `{belief.get('objects')}`){seen} from each step's "
            f"features. {reads}",
            "",
            "| target | entry | classes | training accuracy (last epoch) |",
            "|---|---|---|---|",
            *rows,
        ]
    )


def render_model_card(
    *,
    data: TrainingData,
    policy_class: str,
    policy_config: dict,
    run: dict,
    metrics: dict,
    load_path: str,
    eval_seed_root: int,
) -> str:
    """The card of a run's ``final/`` folder.

    Args:
        data: The dataset it was trained on.
        policy_class: The policy's class name, e.g. ``FramestackPolicy``.
        policy_config: The saved ``config.json`` content.
        run: The run description (``train_config.json``).
        metrics: The final metrics (the last epoch's log record, eval included where there was one).
        load_path: The folder to show in the loading snippet.
        eval_seed_root: Root seed of the eval seeds.
    """
    manifest = data.manifest
    template = Template(resources.files("cards").joinpath("model_card.md").read_text())
    datasets_block = f"datasets:\n- {data.hub_repo}\n" if data.hub_repo else ""
    return template.substitute(
        policy_type=policy_config["type"],
        encoder=policy_config["type"].removeprefix("pomdp_"),
        datasets_block=datasets_block,
        package_version=run.get("package_version", "unknown"),
        dataset_ref=manifest.ref,
        dataset_source=data.source,
        content_hash=manifest.content_hash,
        episodes=manifest.episodes,
        frames=manifest.frames,
        expert=manifest.expert,
        expert_params=json.dumps(manifest.expert_params, sort_keys=True),
        env=manifest.env,
        env_id=manifest.env_id,
        start=manifest.start,
        epochs=metrics.get("epoch", 0),
        steps=metrics.get("step", 0),
        wall_time=f"{metrics.get('wall_time', 0.0):.1f}",
        eval_seed_root=eval_seed_root,
        metrics_rows=metrics_rows(metrics),
        belief_section=belief_section(policy_config, metrics),
        policy_config=json.dumps(policy_config, indent=2),
        train_config=json.dumps(run["train"], indent=2),
        policy_class=policy_class,
        load_path=load_path,
        command=shlex.join(run.get("command") or ["pomdp", "train"]),
    )
