"""``pomdp train`` when something goes wrong: a second run on the same folder is refused, a stopped run
names the checkpoint ``--resume`` continues from, a full disk while checkpointing is one line and leaves
no half-written checkpoint."""

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

import pomdp_cli
from collect.collector import CollectRequest, collect
from policies.train.run_folder import LOCK_FILE
from tests.fixtures.disk import resize
from tests.policies.test_train_cli import TINY_ARGS

BASE = ["--policy", "lstm", "--batch-size", "2", "--eval-every", "0", "--save-every", "1", "--quiet"]


@pytest.fixture
def ref(store) -> str:
    return collect(
        CollectRequest(env="memory-s11", start="left_room", episodes=5, seed=0), store, progress=False
    ).ref


def train_argv(ref: str, out: Path, epochs: int, *extra: str) -> list[str]:
    return ["train", *BASE, *TINY_ARGS, "--dataset", ref, "--out", str(out), "--epochs", str(epochs), *extra]


def start_train(argv: list[str]) -> subprocess.Popen:
    command = [sys.executable, "-m", "pomdp_cli", *argv]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def logged_epochs(out: Path) -> list[int]:
    text = (out / "log.jsonl").read_text() if (out / "log.jsonl").is_file() else ""
    return [json.loads(line)["epoch"] for line in text.splitlines() if line.strip()]


def wait_for_epoch(process: subprocess.Popen, out: Path, epoch: int, timeout: float = 120) -> None:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"train ended early: {process.stderr.read()}")
        if logged_epochs(out) and logged_epochs(out)[-1] >= epoch:
            return
        time.sleep(0.05)
    pytest.fail(f"train never logged epoch {epoch}")


def test_a_second_resume_of_one_run_folder_is_refused_and_sigterm_names_resume(tmp_path, store, ref, capsys):
    out = tmp_path / "run"
    assert pomdp_cli.main(train_argv(ref, out, 1)) == 0
    first = start_train(train_argv(ref, out, 10_000, "--resume", "--store", str(store.root)))
    try:
        wait_for_epoch(first, out, 2)
        assert (out / LOCK_FILE).exists()
        capsys.readouterr()
        assert pomdp_cli.main(train_argv(ref, out, 10_000, "--resume")) == 2
        [line] = capsys.readouterr().err.strip().splitlines()
        assert str(out) in line and "another process" in line, line
    finally:
        first.send_signal(signal.SIGTERM)
        _, err = first.communicate(timeout=60)
    assert first.returncode == 143, err
    last = err.strip().splitlines()[-1]
    assert "terminated" in last and "--resume" in last and "checkpoints/epoch-" in last, last
    assert "Traceback" not in err
    epochs = logged_epochs(out)
    assert epochs == sorted(set(epochs)), "no epoch logged twice"
    assert not (out / LOCK_FILE).exists(), "the lock file goes with its run"

    resumed_from = int(last.rsplit("epoch ", 1)[1])
    assert pomdp_cli.main(train_argv(ref, out, resumed_from + 1, "--resume")) == 0
    assert logged_epochs(out) == list(range(1, resumed_from + 2))


def test_a_fresh_run_stopped_before_its_first_checkpoint_keeps_nothing(tmp_path, store, ref):
    out = tmp_path / "run"
    argv = train_argv(ref, out, 10_000, "--save-every", "0", "--store", str(store.root))
    process = start_train(argv)
    wait_for_epoch(process, out, 1)
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "interrupted" in last and "nothing was kept" in last and "Traceback" not in err, last
    assert not out.exists(), "the run's own files went, and with them its folder"
    assert pomdp_cli.main(train_argv(ref, out, 1)) == 0, "the same command starts it again"


def _disk_bytes(folder: Path) -> int:
    """What the files under ``folder`` take on a tmpfs: whole pages."""
    sizes = [path.stat().st_size for path in folder.rglob("*") if path.is_file()]
    return sum(math.ceil(size / 4096) * 4096 for size in sizes)


def test_a_full_disk_while_checkpointing_is_one_line_and_resume_goes_on(
    tmp_path, store, ref, small_disk, capsys
):
    probe = tmp_path / "probe"
    assert pomdp_cli.main(train_argv(ref, probe, 1)) == 0
    checkpoint = _disk_bytes(probe / "checkpoints")
    # The run folder with its first checkpoint, and half of another: the second checkpoint cannot fit.
    room = _disk_bytes(probe) - _disk_bytes(probe / "final") + checkpoint // 2
    disk = small_disk(room / 2**20)
    out = disk / "run"
    capsys.readouterr()
    assert pomdp_cli.main(train_argv(ref, out, 2, "--keep-last", "1")) == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert "disk full writing" in line and str(out / "checkpoints" / "epoch-0002") in line, line
    assert "--resume to continue from epoch 1" in line, line
    assert sorted(p.name for p in (out / "checkpoints").iterdir()) == ["epoch-0001"], "nothing half-written"
    assert not (out / "final").exists() and not (out / LOCK_FILE).exists()

    resize(disk, 64)
    assert pomdp_cli.main(train_argv(ref, out, 2, "--keep-last", "1", "--resume")) == 0
    assert logged_epochs(out) == [1, 2]
    assert os.listdir(out / "checkpoints") == ["epoch-0002"]


@pytest.mark.parametrize(
    "name, size",
    [
        ("training_state.pt", 0),
        ("training_state.pt", 5000),
        ("model.safetensors", 0),
        ("model.safetensors", 300),
    ],
    ids=["state-empty", "state-truncated", "weights-empty", "weights-truncated"],
)
def test_a_truncated_checkpoint_on_resume_is_one_line_naming_the_one_before(
    tmp_path, ref, capsys, name, size
):
    out = tmp_path / "run"
    assert pomdp_cli.main(train_argv(ref, out, 2, "--keep-last", "2")) == 0
    damaged = out / "checkpoints" / "epoch-0002" / name
    damaged.write_bytes(damaged.read_bytes()[:size])
    log = (out / "log.jsonl").read_text()
    capsys.readouterr()
    assert pomdp_cli.main(train_argv(ref, out, 3, "--resume")) == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert f"its {name} is damaged" in line and "to resume from epoch-0001" in line, line
    assert (out / "log.jsonl").read_text() == log, "nothing was written"
    assert not (out / LOCK_FILE).exists()
