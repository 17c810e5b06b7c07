"""Missions as LeRobot tasks, on real GoToDoor episodes written by the collector's recorder and writer:
``meta/tasks.parquet`` and ``task_index`` as LeRobot reads them, ``task`` in ``LeRobotDataset`` items, the
fast samplers' token ids, and the same loss from either.
"""

import os
import subprocess
import sys
from pathlib import Path

import pandas as pd
import pytest
import torch
from lerobot.datasets.dataset_metadata import LeRobotDatasetMetadata
from lerobot.datasets.lerobot_dataset import LeRobotDataset
from lerobot.policies.factory import get_policy_class, make_pre_post_processors
from torch.utils.data import default_collate

from policies.common.configuration_mission import build_vocabulary
from policies.common.mission import TASK_TOKENS, token_table
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.sampling import EpisodeSampler, WindowSampler
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import TASKS_PATH
from tests.fixtures.missions import planned_actions, publish_missions, record
from tests.fixtures.policies import task_features, tiny_config


@pytest.fixture(scope="module")
def missions(tmp_path_factory):
    """(recorded batch, LeRobot root) of 12 GoToDoor-5x5 episodes of the shortest-path expert."""
    store = LocalStore(tmp_path_factory.mktemp("missions-store"))
    batch = record(planned_actions, 12)
    ref = publish_missions(store, batch, "go-to-door")
    return batch, store.path(ref)


def test_tasks_parquet_and_task_index_are_lerobots(missions):
    batch, root = missions
    tasks = pd.read_parquet(root / TASKS_PATH)
    first_seen = list(dict.fromkeys(batch.tasks))  # the writer numbers missions as they first come
    assert tasks.index.name == "task" and list(tasks.index) == first_seen
    assert list(tasks["task_index"]) == list(range(len(first_seen)))  # row i is task i: LeRobot's iloc
    meta = LeRobotDatasetMetadata("local/go-to-door", root=root)
    assert meta.total_tasks == len(first_seen) and list(meta.tasks.index) == first_seen
    dataset = LeRobotDataset("local/go-to-door", root=root)
    data = EpisodeTensors.from_folder(root)
    assert data.tasks == tuple(first_seen)
    for i in range(dataset.num_frames):
        item = dataset[i]
        episode = int(item["episode_index"])
        assert item["task"] == batch.tasks[episode]
        assert int(item["task_index"]) == int(data.task_index[i]) == first_seen.index(batch.tasks[episode])


def test_sampler_token_ids_are_each_items_mission(missions):
    batch, root = missions
    data = EpisodeTensors.from_folder(root)
    config = tiny_config("pomdp_lstm", task_features(5), mission={"vocabulary": build_vocabulary(data.tasks)})
    table = token_table(config.mission, data.tasks)
    tokenizer = get_policy_class("pomdp_lstm")(config).mission_encoder.tokenizer
    frames = torch.arange(data.num_frames)
    windows = WindowSampler(data, k=3, task_tokens=table, shuffle=False).batch(frames)
    episode_of_frame = data.episode_index.tolist()
    expected = tokenizer([batch.tasks[e] for e in episode_of_frame])
    assert torch.equal(windows[TASK_TOKENS][:, : expected.shape[1]], expected)
    episodes = EpisodeSampler(data, task_tokens=table, shuffle=False).batch(torch.arange(len(batch)))
    assert torch.equal(
        episodes[TASK_TOKENS][:, : len(tokenizer.encode(batch.tasks[0]))][0],
        torch.tensor(tokenizer.encode(batch.tasks[0])),
    )
    with pytest.raises(ValueError, match="task_tokens must be"):
        WindowSampler(data, task_tokens=table[:1])


@pytest.mark.parametrize("policy_type", ["pomdp_single", "pomdp_framestack"], ids=["single", "framestack"])
def test_lerobot_items_with_task_strings_give_our_token_batches_loss(missions, policy_type):
    """``make_policy`` gives ``dataset_meta``: the vocabulary comes from its tasks; LeRobot's items carry the
    mission as text (``task``), ours as token ids, and the loss is the same."""
    _, root = missions
    meta = LeRobotDatasetMetadata("local/go-to-door", root=root)
    config = tiny_config(policy_type, task_features(5))
    torch.manual_seed(0)
    policy = get_policy_class(policy_type)(config, dataset_meta=meta).train()
    assert config.mission.vocabulary == build_vocabulary(meta.tasks.index)
    k = config.n_obs_steps
    deltas = [i / meta.fps for i in range(1 - k, 1)] if k > 1 else None
    keys = ("observation.grid", "observation.direction")
    dataset = LeRobotDataset(
        "local/go-to-door", root=root, delta_timestamps=dict.fromkeys(keys, deltas) if deltas else None
    )
    preprocessor, _ = make_pre_post_processors(config, dataset_stats=None)
    frames = list(range(dataset.num_frames))
    theirs = preprocessor(default_collate([dataset[i] for i in frames]))
    assert isinstance(theirs["task"], list) and TASK_TOKENS not in theirs
    data = EpisodeTensors.from_folder(root)
    ours = WindowSampler(data, k=k, shuffle=False, task_tokens=token_table(config.mission, data.tasks))
    assert torch.equal(policy.forward(theirs)[0], policy.forward(ours.batch(torch.tensor(frames)))[0])


@pytest.mark.slow
def test_lerobot_train_saves_the_vocabulary_of_its_datasets_tasks(missions, tmp_path):
    _, root = missions
    output = tmp_path / "train"
    command = [
        str(Path(sys.executable).parent / "lerobot-train"),
        "--discover_packages_path=policies",
        "--policy.type=pomdp_single",
        "--dataset.repo_id=local/go-to-door",
        f"--dataset.root={root}",
        "--policy.push_to_hub=false",
        "--policy.belief.weight=0",
        "--wandb.enable=false",
        "--steps=2",
        "--batch_size=4",
        "--save_freq=2",
        "--num_workers=0",
        "--policy.device=cpu",
        f"--output_dir={output}",
    ]
    env = {**os.environ, "HF_HUB_OFFLINE": "1", "HF_LEROBOT_HOME": str(tmp_path / "home")}
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=300)
    assert result.returncode == 0, result.stderr[-3000:]
    policy = get_policy_class("pomdp_single").from_pretrained(
        output / "checkpoints" / "last" / "pretrained_model"
    )
    tasks = LeRobotDatasetMetadata("local/go-to-door", root=root).tasks.index
    assert policy.config.mission.vocabulary == build_vocabulary(tasks)
    assert policy.mission_encoder is not None
