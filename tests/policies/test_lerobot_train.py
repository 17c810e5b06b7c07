"""``lerobot-train`` itself trains a pomdp policy on a LeRobot-written dataset, offline."""

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from lerobot.policies.factory import get_policy_class, make_pre_post_processors

from policies.common.belief import find_belief_targets
from pomdp_datasets.loader import read_feature
from pomdp_datasets.schema import ENV_STATE, FPS, INDEX_COLUMNS, episode_features
from tests.policies.synthetic import random_episodes, step

OBJECT_CELL = (1 * 8 + 7) * 3  # cell (1,7)'s object channel in an 8x8 full state


def write_tiny_dataset(root: Path) -> None:
    """Three short episodes through LeRobot's own writer (no video)."""
    from lerobot.datasets import LeRobotDataset

    features = {k: v for k, v in episode_features(8, 8).items() if k not in INDEX_COLUMNS}
    dataset = LeRobotDataset.create("local/tiny", fps=FPS, features=features, root=root, use_videos=False)
    rng = np.random.default_rng(0)
    for length in (6, 9, 12):
        for t in range(length):
            # Structure (unseen, empty, wall) everywhere but cell (1,7), a key or a ball in every frame.
            state = rng.integers(0, 3, (198,)).astype(np.uint8)
            state[OBJECT_CELL] = rng.integers(5, 7)
            dataset.add_frame(
                {
                    "observation.grid": rng.integers(0, 3, (7, 7, 3)).astype(np.uint8),
                    "observation.direction": np.array([t % 4]),
                    "observation.environment_state": state,
                    "action": np.array([rng.integers(0, 7)]),
                    "next.reward": np.array([0.0], dtype=np.float32),
                    "next.done": np.array([t == length - 1]),
                    "next.success": np.array([False]),
                    "task": "go",
                }
            )
        dataset.save_episode()
    dataset.finalize()


def lerobot_train(tmp_path: Path, policy_type: str, *extra: str) -> tuple[Path, str]:
    """Run lerobot-train for 2 steps on the tiny dataset; returns the checkpoint and the output."""
    output = tmp_path / "train"
    command = [
        str(Path(sys.executable).parent / "lerobot-train"),
        "--discover_packages_path=policies",
        f"--policy.type={policy_type}",
        *extra,
        "--policy.feature_dim=16",
        "--policy.device=cpu",
        "--policy.push_to_hub=false",
        "--dataset.repo_id=local/tiny",
        f"--dataset.root={tmp_path / 'dataset'}",
        "--wandb.enable=false",
        "--steps=2",
        "--batch_size=4",
        "--save_freq=2",
        "--num_workers=0",
        f"--output_dir={output}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "home")}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    return output / "checkpoints" / "last" / "pretrained_model", result.stdout + result.stderr


@pytest.mark.slow
@pytest.mark.parametrize(
    "policy_type", ["pomdp_framestack", "pomdp_transformer"], ids=["framestack", "transformer"]
)
def test_lerobot_train_runs_offline(tmp_path, policy_type):
    write_tiny_dataset(tmp_path / "dataset")
    checkpoint, _ = lerobot_train(tmp_path, policy_type)
    policy = get_policy_class(policy_type).from_pretrained(checkpoint)
    assert sorted(policy.config.input_features) == ["observation.direction", "observation.grid"]
    preprocessor, postprocessor = make_pre_post_processors(policy.config, pretrained_path=str(checkpoint))
    episodes = random_episodes(batch=2, steps=1)
    action = postprocessor(policy.select_action(preprocessor(step(episodes, 0))))
    assert action.shape == (2, 1) and action.dtype == torch.int64


@pytest.mark.slow
@pytest.mark.parametrize("policy_type", ["pomdp_single", "pomdp_lstm"], ids=["single", "lstm"])
def test_lerobot_train_adds_the_belief_loss(tmp_path, policy_type):
    """--policy.belief.weight: the targets come from the dataset's full states, the loss is logged."""
    write_tiny_dataset(tmp_path / "dataset")
    checkpoint, output = lerobot_train(tmp_path, policy_type, "--policy.belief.weight=1.5", "--log_freq=1")
    assert "belief_loss" in output and "belief_accuracy" in output
    policy = get_policy_class(policy_type).from_pretrained(checkpoint)
    belief, sequence = policy.config.belief, policy_type == "pomdp_lstm"
    assert belief.weight == 1.5 and belief.objects == "types"
    assert belief.seen_only is sequence and belief.head_reads_belief is sequence
    states = read_feature(tmp_path / "dataset", ENV_STATE)
    assert belief.targets == find_belief_targets(states)
    # The object's cell (its three entries), the agent's six entries, the object's type, color and
    # state (its cell never moves): not the structure that varies everywhere else.
    cell, agent = ("object", "color", "state"), ("x", "y", "direction")
    assert [t.name for t in belief.targets] == [
        *(f"cell(1,7).{name}" for name in cell),
        *(f"agent.{name}" for name in agent),
        *(f"carried.{name}" for name in cell),
        *(f"object[0].{name}" for name in ("type", "color", "state")),
    ]
    assert [t.index for t in belief.targets][:9] == [*range(OBJECT_CELL, OBJECT_CELL + 3), *range(192, 198)]
    assert sorted(policy.config.input_features) == ["observation.direction", "observation.grid"]
    episodes = random_episodes(batch=2, steps=3)
    assert policy.predict_belief(episodes).shape[:3] == (2, 3, len(belief.targets))
