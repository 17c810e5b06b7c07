"""A2D's final pass: the policy to deploy, trained on the last round's version (``OUT/final/``)."""

import json
import os
import shutil
import time
from collections.abc import Sequence
from pathlib import Path

from collect.experts.learnable_env import LearnedReward
from methods.a2d.config import A2DConfig
from methods.a2d.learner_rollouts import evaluate_learner
from methods.a2d.resume import FINAL_FILE
from policies.loading import load_policy
from policies.train import train
from pomdp_datasets.store import LocalStore

FINAL = "final"  # OUT/final/: the policy to deploy


def describe_final(final: dict) -> str:
    """One line: the deployed policy, what it was trained on, its success per start."""
    evals = ", ".join(f"{start} {m['success_rate']:.1%}" for start, m in final["eval"].items())
    return f"final: {final['policy']} (behaviour cloning on {final['dataset']}): {evals}"


def final_pass(
    config: A2DConfig, store: LocalStore, last: dict, out: Path, progress: bool, command: Sequence[str]
) -> dict:
    """Train the policy to deploy on the last round's version (:meth:`A2DConfig.final_config`), copy its
    ``final/`` to ``OUT/final/`` whole (written beside it, then renamed), evaluate it on the last round's
    evaluation seeds, and record it in ``OUT/final.json``."""
    began = time.perf_counter()
    k = last["round"]
    learner = config.final_config(last["dataset"], str(out / "final-bc"))
    shutil.rmtree(out / "final-bc", ignore_errors=True)  # a stopped pass keeps no checkpoint (save_every=0)
    result = train(learner, store, progress=progress, command=command)
    staged = out / f".{FINAL}.partial"
    shutil.rmtree(staged, ignore_errors=True)
    shutil.copytree(result.final, staged)
    os.replace(staged, out / FINAL)
    policy = load_policy(out / FINAL)
    reward_file = out / f"round-{k}" / "reward.json"
    reward = LearnedReward.from_dict(json.loads(reward_file.read_text()))
    params = config.expert_params(k, reward_file)
    metrics, _ = evaluate_learner(policy, config, reward, params, k)
    final = {
        "policy": str(out / FINAL),
        "dataset": last["dataset"],
        "training_run": str(out / "final-bc"),
        "epochs": learner.epochs,
        "train_loss": result.metrics.get("loss"),
        "eval": metrics,
        "seconds": round(time.perf_counter() - began, 1),
    }
    (out / FINAL_FILE).write_text(json.dumps(final, indent=2) + "\n")
    return final
