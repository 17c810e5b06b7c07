"""Killed or interrupted collection loses nothing, leaves nothing half-written, and re-runs identically."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pomdp_datasets.store import STAGING, LocalStore

LONG = ["--env", "memory-s7", "--episodes", "4000", "--seed", "3", "--name", "long"]


def start_collect(store: Path, *extra: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "collect.cli", *LONG, "--store", str(store), *extra]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def wait_until_collecting(process: subprocess.Popen, store: Path, timeout: float = 120) -> None:
    """Until the collector has a staging folder with data being written (episodes are running)."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"collect ended early: {process.stderr.read()}")
        staged = list((store / STAGING).glob("*/*")) if (store / STAGING).exists() else []
        if staged:
            time.sleep(0.3)
            return
        time.sleep(0.05)
    pytest.fail("collect never started writing")


def assert_only_resumable_staging(store: Path, message: str) -> None:
    """What a stopped collection may leave: its durable batches, for ``--resume``, and a message saying so."""
    kept = list((store / STAGING).iterdir())
    assert all(folder.name.startswith("resume-") for folder in kept), kept
    assert ("--resume" in message) == bool(kept), (kept, message)


def run_to_end(store: Path) -> str:
    result = subprocess.run(
        [sys.executable, "-m", "collect.cli", *LONG, "--store", str(store), "--quiet"],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    return result.stdout.strip().splitlines()[-1]


def test_sigkill_leaves_no_version_and_a_rerun_gives_the_uninterrupted_content(tmp_path):
    killed_store = tmp_path / "killed"
    process = start_collect(killed_store)
    wait_until_collecting(process, killed_store)
    process.send_signal(signal.SIGKILL)
    process.wait(timeout=30)
    store = LocalStore(killed_store)
    assert store.names() == []
    assert list((killed_store / STAGING).iterdir()), "the killed writer's staging folder is what remains"
    rerun = run_to_end(killed_store)
    assert rerun == "long@r1"
    assert list((killed_store / STAGING).iterdir()) == [], "the stale staging folder was cleaned up"
    reference = LocalStore(tmp_path / "reference")
    expected = reference.manifest(run_to_end(tmp_path / "reference")).content_hash
    assert store.manifest(rerun).content_hash == expected
    assert store.verify(rerun) == []


@pytest.mark.parametrize("workers", ["1", "2"], ids=["one-process", "two-workers"])
def test_ctrl_c_stops_cleanly_and_says_how_to_resume(tmp_path, workers):
    process = start_collect(tmp_path / "s", "--workers", workers)
    wait_until_collecting(process, tmp_path / "s")
    process.send_signal(signal.SIGINT)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 130, err
    last = err.strip().splitlines()[-1]
    assert "interrupted" in last and "same command again" in last and "Traceback" not in err
    assert LocalStore(tmp_path / "s").names() == []
    assert_only_resumable_staging(tmp_path / "s", last)


def test_two_concurrent_writers_get_distinct_valid_versions(tmp_path):
    args = ["--env", "memory-s7", "--episodes", "600", "--name", "shared", "--quiet"]
    processes = [
        subprocess.Popen(
            [sys.executable, "-m", "collect.cli", *args, "--seed", str(seed), "--store", str(tmp_path)],
            stdout=subprocess.PIPE,
            stderr=subprocess.PIPE,
            text=True,
        )
        for seed in (0, 1)
    ]
    refs = []
    for process in processes:
        out, err = process.communicate(timeout=300)
        assert process.returncode == 0, err
        refs.append(out.strip().splitlines()[-1])
    assert sorted(refs) == ["shared@r1", "shared@r2"]
    store = LocalStore(tmp_path)
    assert all(store.verify(ref) == [] for ref in refs)
    assert len({store.manifest(ref).seed for ref in refs}) == 2
    assert os.listdir(tmp_path / STAGING) == []
