"""A collection that fails keeps what it made durable and says how to resume: a full disk (one line naming
the store, exit 1) and a folder in the way of the publish; the resumed run has the uninterrupted bytes."""

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from collect.cli import main as collect_main
from collect.collector import CollectRequest, collect
from pomdp_datasets.store import LOCKS, RESUMABLE_PREFIX, STAGING, LocalStore
from pomdp_datasets.write_journal import durable_episodes
from tests.fixtures.disk import resize

EPISODES = 2000
ARGS = ["--env", "memory-s7", "--episodes", str(EPISODES), "--seed", "5", "--name", "full", "--quiet"]
REQUEST = CollectRequest(env="memory-s7", episodes=EPISODES, seed=5, name="full")


@pytest.fixture(scope="module")
def uninterrupted_hash(tmp_path_factory) -> str:
    return collect(REQUEST, LocalStore(tmp_path_factory.mktemp("reference")), progress=False).content_hash


def run_collect(store: Path, *extra: str) -> subprocess.CompletedProcess:
    command = [sys.executable, "-m", "collect.cli", *ARGS, "--store", str(store), *extra]
    return subprocess.run(command, capture_output=True, text=True, timeout=300)


def kept_episodes(store: Path) -> int:
    journals = sorted((store / STAGING).glob(f"{RESUMABLE_PREFIX}*/journal"))
    return durable_episodes(journals[0]) if journals else 0


def test_a_full_disk_is_one_line_keeps_the_durable_batches_and_resumes_to_the_same_bytes(
    small_disk, uninterrupted_hash
):
    disk = small_disk(3)  # room for a few durable batches, not for the whole collection
    store = disk / "store"
    failed = run_collect(store)
    assert failed.returncode == 1, failed.stderr
    assert "Traceback" not in failed.stderr and "Exception ignored" not in failed.stderr, failed.stderr
    [line] = failed.stderr.strip().splitlines()
    assert "disk full" in line and str(store) in line and "--resume" in line, line
    kept = kept_episodes(store)
    assert 0 < kept < EPISODES and f"continue from episode {kept}" in line, (kept, line)
    assert LocalStore(store).names() == []

    resize(disk, 64)
    resumed = run_collect(store, "--resume")
    assert resumed.returncode == 0, resumed.stderr
    assert f"resumed at episode {kept} of {EPISODES}" in resumed.stderr
    assert LocalStore(store).manifest("full@r1").content_hash == uninterrupted_hash
    assert list((store / STAGING).iterdir()) == []


def test_a_folder_in_the_way_of_the_publish_keeps_the_collection(store, capsys, uninterrupted_hash):
    stray = store.root / "full" / "r1"
    stray.mkdir(parents=True)
    (stray / "notes.txt").write_text("not a version")
    assert collect_main([*ARGS, "--store", str(store.root)]) == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert str(stray) in line and "in the way" in line and "--resume" in line, line
    assert kept_episodes(store.root) == EPISODES
    assert (stray / "notes.txt").read_text() == "not a version", "the stray folder is left as it was"

    shutil.move(stray, store.root / "notes-r1")
    assert collect_main([*ARGS, "--store", str(store.root), "--resume"]) == 0
    assert store.manifest("full@r1").content_hash == uninterrupted_hash
    assert store.verify("full@r1") == []


def test_a_full_disk_before_anything_is_durable_keeps_nothing_and_says_so(small_disk):
    store = small_disk(0.1) / "store"  # not even the first batch fits
    failed = run_collect(store)
    assert failed.returncode == 1, failed.stderr
    [line] = failed.stderr.strip().splitlines()
    assert "disk full" in line and "nothing was stored" in line and "--resume" not in line, line
    assert list((store / STAGING).iterdir()) == []


def test_lock_files_do_not_pile_up_in_the_store(store):
    for seed in range(3):
        collect(CollectRequest(env="memory-s7", episodes=2, seed=seed, name="few"), store, progress=False)
    leftovers = [path.name for path in (store.root / LOCKS).iterdir() if path.name.startswith(".")]
    assert leftovers == [], "each collection's resume lock goes with it"
