"""Our collected versions through LeRobot itself: ``lerobot-train`` runs on them, and ``LeRobotDataset``
items built from a policy config's own delta indices give the same batches (and losses) as ``pomdp train``.

The loader tests check ``WindowSampler`` against ``delta_timestamps`` on synthetic episodes; these use a
real DP collection and the ``delta_timestamps`` lerobot-train derives from each config.
"""

import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch
from lerobot.datasets.factory import resolve_delta_timestamps
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from torch.utils.data import default_collate

from collect.collector import CollectRequest, collect
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.sampling import EpisodeSampler, WindowSampler
from pomdp_datasets.schema import ACTION, DIRECTION, GRID
from pomdp_datasets.store import LocalStore

NAME = "memory-s11-dp-left_room"


@pytest.fixture(scope="module")
def version(tmp_path_factory) -> tuple[str, Path]:
    """A real DP collection: (dataset name, LeRobot root)."""
    store = LocalStore(tmp_path_factory.mktemp("interop-store"))
    manifest = collect(
        CollectRequest(env="memory-s11", start="left_room", episodes=6, seed=3), store, progress=False
    )
    return manifest.name, store.path(manifest.ref)


@pytest.mark.slow
def test_lerobot_train_runs_offline_on_a_collected_version(tmp_path, version):
    name, root = version
    output = tmp_path / "train"
    command = [
        str(Path(sys.executable).parent / "lerobot-train"),
        "--discover_packages_path=policies",
        "--policy.type=pomdp_framestack",
        f"--dataset.repo_id={name}",
        f"--dataset.root={root}",
        "--policy.push_to_hub=false",
        "--wandb.enable=false",
        "--steps=3",
        "--batch_size=4",
        "--save_freq=3",
        "--num_workers=0",
        "--policy.device=cpu",
        f"--output_dir={output}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "home")}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    checkpoint = output / "checkpoints" / "last" / "pretrained_model"
    assert (checkpoint / "model.safetensors").is_file()
    policy = get_policy_class("pomdp_framestack").from_pretrained(checkpoint)
    assert policy.config.n_obs_steps == 5 and sorted(policy.config.input_features) == [DIRECTION, GRID]


def lerobot_batch(dataset: LeRobotDataset, frames: list[int], preprocessor) -> dict[str, torch.Tensor]:
    """Items collated as lerobot-train's DataLoader does, then through the policy's preprocessor."""
    return preprocessor(default_collate([dataset[i] for i in frames]))


@pytest.mark.parametrize("policy_type", ["pomdp_single", "pomdp_framestack"], ids=["single", "framestack"])
def test_lerobot_windows_equal_ours(make_policy, version, policy_type):
    name, root = version
    policy = make_policy(policy_type).train()
    config = policy.config
    probe = LeRobotDataset(name, root=root)
    dataset = LeRobotDataset(name, root=root, delta_timestamps=resolve_delta_timestamps(config, probe.meta))
    preprocessor, _ = make_pre_post_processors(config, dataset_stats=None)
    ours = WindowSampler(EpisodeTensors.from_folder(root), k=config.n_obs_steps, shuffle=False)
    frames = list(range(dataset.num_frames))  # every episode's start, middle and end
    theirs = lerobot_batch(dataset, frames, preprocessor)
    batch = ours.batch(torch.tensor(frames))
    k = config.n_obs_steps
    assert torch.equal(theirs[GRID].reshape(len(frames), k, 7, 7, 3), batch[GRID])
    assert torch.equal(theirs[DIRECTION].reshape(len(frames), k), batch[DIRECTION])
    assert torch.equal(theirs[ACTION].reshape(-1), batch[ACTION].reshape(-1))
    if k > 1:
        assert torch.equal(theirs[f"{GRID}_is_pad"], batch[f"{GRID}_is_pad"])
    assert torch.equal(policy.forward(theirs)[0], policy.forward(batch)[0])


@pytest.mark.parametrize("policy_type", ["pomdp_lstm", "pomdp_transformer"], ids=["lstm", "transformer"])
def test_whole_episodes_give_lerobot_trains_loss(make_policy, version, policy_type):
    """A lerobot-train window that ends at an episode's last frame holds the whole episode (padded at the
    start): its loss is the loss ``pomdp train`` computes on that episode (padded at the end)."""
    name, root = version
    policy = make_policy(policy_type).train()
    config = policy.config
    probe = LeRobotDataset(name, root=root)
    dataset = LeRobotDataset(name, root=root, delta_timestamps=resolve_delta_timestamps(config, probe.meta))
    preprocessor, _ = make_pre_post_processors(config, dataset_stats=None)
    data = EpisodeTensors.from_folder(root)
    assert int(data.lengths.max()) <= config.n_obs_steps
    last_frames = (data.starts + data.lengths - 1).tolist()
    theirs = lerobot_batch(dataset, last_frames, preprocessor)
    assert theirs[GRID].shape[1] == config.n_obs_steps and bool(theirs[f"{GRID}_is_pad"].any())
    ours = EpisodeSampler(data, batch_size=data.num_episodes, shuffle=False).batch(
        torch.arange(data.num_episodes)
    )
    loss_theirs, info_theirs = policy.forward(theirs)
    loss_ours, info_ours = policy.forward(ours)
    torch.testing.assert_close(loss_theirs, loss_ours, rtol=1e-5, atol=1e-6)
    assert info_theirs["accuracy"] == info_ours["accuracy"]
