"""Data-parallel ``pomdp train`` under ``accelerate launch``: 2 CPU processes follow the 1-process curve."""

import json
import os
import socket
import subprocess
import sys
from pathlib import Path

import pytest
import torch

import pomdp_cli
from collect.collector import CollectRequest, collect
from policies.train.data import load_training_data
from policies.train.distributed import WORLD_SIZE_ENV, batch_targets, make_accelerator, shard_batches
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.sampling import EpisodeSampler, WindowSampler
from pomdp_datasets.store import LocalStore

BIN = Path(sys.executable).parent
# Window batches of 3 over 58 frames (two gather blocks, a last batch of one) and episode batches of 2
# over 5 episodes of 10-13 steps (slices with unequal valid steps, a last batch of one): every rank
# weighting case in three epochs.
BATCH = {"framestack": 3, "lstm": 2}
TINY = ["--policy-arg", "feature_dim=16", "--policy-arg", "cnn_channels=8"]
TINY_EXTRA = {"framestack": [], "lstm": ["--policy-arg", "lstm_hidden_dim=16"]}


@pytest.fixture(scope="module")
def dataset(tmp_path_factory) -> tuple[Path, str]:
    """Five Memory S11 episodes (10 to 13 steps) in a store of their own; returns (store root, ref)."""
    root = tmp_path_factory.mktemp("distributed-store")
    request = CollectRequest(env="memory-s11", start="left_room", episodes=5, seed=0)
    return root, collect(request, LocalStore(root), progress=False).ref


@pytest.mark.parametrize("sampler_type", [WindowSampler, EpisodeSampler], ids=["windows", "episodes"])
@pytest.mark.parametrize("world", [2, 3], ids=["2-ranks", "3-ranks"])
def test_shards_partition_the_single_process_batches(dataset, sampler_type, world):
    root, ref = dataset
    tensors = load_training_data(ref, LocalStore(root)).tensors
    sampler = sampler_type(tensors, batch_size=3, seed=4)
    ranks = [list(shard_batches(sampler, 1, rank, world)) for rank in range(world)]
    whole = list(sampler.batches(1))
    assert all(len(shards) == len(whole) == len(sampler) for shards in ranks)
    key = "index" if sampler_type is WindowSampler else "episode_index"
    for step, batch in enumerate(whole):
        items = batch[key]
        shards = [shards[step] for shards in ranks]
        assert {s.targets for s in shards} == {batch_targets(batch)}
        assert {s.samples for s in shards} == {items.shape[0]}
        assert sum(s.weight for s in shards) == batch_targets(batch)
        for rank, shard in enumerate(shards):
            mine = items[rank::world]
            if mine.shape[0] == 0:  # a stand-in slice: trained on with weight 0
                assert shard.weight == 0 and torch.equal(shard.batch[key], items[:1])
                continue
            expected = sampler.batch(mine)
            assert shard.batch.keys() == expected.keys()
            assert all(torch.equal(shard.batch[k], expected[k]) for k in expected)


def test_one_process_makes_no_accelerator(monkeypatch):
    for name in (*WORLD_SIZE_ENV, "ACCELERATE_USE_CPU", "MASTER_PORT"):
        monkeypatch.delenv(name, raising=False)
    assert make_accelerator("cpu") is None
    monkeypatch.setenv("WORLD_SIZE", "1")
    assert make_accelerator("cpu") is None
    monkeypatch.setenv("ACCELERATE_USE_CPU", "True")  # accelerate launch --cpu --num_processes 1
    assert make_accelerator("cpu") is None
    monkeypatch.setenv("MASTER_PORT", "29500")  # ... --num_processes 2: still one process
    with pytest.raises(BadInputError, match="--multi_gpu"):
        make_accelerator("cpu")


def free_port() -> int:
    with socket.socket() as sock:
        sock.bind(("127.0.0.1", 0))
        return sock.getsockname()[1]


def launch(argv: list[str], home: Path, processes: int = 2) -> str:
    """``accelerate launch`` of ``pomdp train`` on CPU, no config file (``home`` has none); returns stdout."""
    command = [
        str(BIN / "accelerate"),
        "launch",
        "--multi_gpu",  # accelerate's multi-process launcher (torchrun); --cpu alone starts one process
        "--num_processes",
        str(processes),
        "--num_machines",
        "1",
        "--mixed_precision",
        "no",
        "--dynamo_backend",
        "no",
        "--main_process_ip",
        "127.0.0.1",
        "--main_process_port",
        str(free_port()),
        str(BIN / "pomdp"),
        "train",
        *argv,
    ]
    env = {k: v for k, v in os.environ.items() if k not in WORLD_SIZE_ENV}
    env.update(OMP_NUM_THREADS="1", HF_HUB_OFFLINE="1", HF_HOME=str(home))
    result = subprocess.run(command, capture_output=True, text=True, env=env, timeout=240)
    assert result.returncode == 0, result.stderr[-3000:]
    return result.stdout


def records(out: Path) -> list[dict]:
    return [json.loads(line) for line in (out / "log.jsonl").read_text().splitlines()]


def assert_same_curve(single: list[dict], multi: list[dict]) -> None:
    assert [r["epoch"] for r in multi] == [r["epoch"] for r in single]
    for key in ("step", "samples", "frames"):
        assert [r[key] for r in multi] == [r[key] for r in single], key
    for key in ("loss", "accuracy"):
        assert [r[key] for r in multi] == pytest.approx([r[key] for r in single], rel=1e-4, abs=0), key


@pytest.mark.slow
@pytest.mark.parametrize("encoder", ["framestack", "lstm"])
def test_two_processes_follow_the_single_process_curve(capsys, tmp_path, dataset, encoder):
    root, ref = dataset
    argv = ["--policy", encoder, "--dataset", ref, "--batch-size", str(BATCH[encoder]), "--store", str(root)]
    argv += ["--eval-every", "0", "--save-every", "1", "--quiet", *TINY, *TINY_EXTRA[encoder]]
    assert pomdp_cli.main(["train", *argv, "--epochs", "3", "--out", str(tmp_path / "one")]) == 0
    capsys.readouterr()
    single = records(tmp_path / "one")

    out = tmp_path / "two"
    if encoder == "lstm":  # stopped after 2 epochs, resumed to 3: the same curve still
        launch([*argv, "--epochs", "2", "--out", str(out)], tmp_path)
        stdout = launch([*argv, "--epochs", "3", "--out", str(out), "--resume"], tmp_path)
    else:
        stdout = launch([*argv, "--epochs", "3", "--out", str(out)], tmp_path)
    assert_same_curve(single, records(out))

    assert stdout.splitlines().count(str(out / "final")) == 1  # the main process alone reports
    assert json.loads((out / "final" / "train_config.json").read_text())["processes"] == 2
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == [f"epoch-000{i}" for i in (1, 2, 3)]
