"""``collect --resume``: a killed or interrupted collection goes on from its last durable batch and ends with
the bytes of a run that never stopped; without ``--resume`` a rerun starts over."""

import re
import signal
import subprocess
import sys
import time
from pathlib import Path

import pyarrow.parquet as pq
import pytest

from collect import resume
from collect.collector import CollectRequest, collect, resume_key
from pomdp_datasets import schema, v3_writer
from pomdp_datasets.manifest import content_hash, hash_files
from pomdp_datasets.store import RESUMABLE_PREFIX, STAGING, LocalStore
from pomdp_datasets.v3_writer import V3Writer
from pomdp_datasets.verify import folder_data_hash
from pomdp_datasets.write_journal import BATCHES_DIR, durable_episodes

EPISODES = 2000
REQUEST = CollectRequest(env="memory-s7", episodes=EPISODES, seed=3, name="long")
ARGS = ["--env", "memory-s7", "--episodes", str(EPISODES), "--seed", "3", "--name", "long", "--quiet"]
BATCH = v3_writer.WRITE_BATCH_EPISODES


@pytest.fixture(scope="module")
def uninterrupted_hash(tmp_path_factory) -> str:
    store = LocalStore(tmp_path_factory.mktemp("reference"))
    return collect(REQUEST, store, progress=False).content_hash


def start_collect(store: Path, *extra: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "collect.cli", *ARGS, "--store", str(store), *extra]
    return subprocess.Popen(command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def journal_dir(store: Path) -> Path:
    """The journal of the collection's resumable staging (found, not derived: the key's code digest is
    the subprocess's)."""
    found = sorted((store / STAGING).glob(f"{RESUMABLE_PREFIX}*/journal"))
    return found[0] if found else store / STAGING / "none"


def wait_for_durable(process: subprocess.Popen, store: Path, episodes: int, timeout: float = 120) -> None:
    """Until the collector has made at least ``episodes`` episodes durable."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        if process.poll() is not None:
            pytest.fail(f"collect ended early: {process.stderr.read()}")
        if durable_episodes(journal_dir(store)) >= episodes:
            return
        time.sleep(0.02)
    pytest.fail(f"collect never made {episodes} episodes durable")


def kill_midway(store: Path, *extra: str, sig: int = signal.SIGKILL) -> tuple[int, str]:
    """Start a collection, stop it with ``sig`` once 2 batches are durable: (durable episodes, stderr)."""
    process = start_collect(store, *extra)
    wait_for_durable(process, store, 2 * BATCH)
    process.send_signal(sig)
    _, err = process.communicate(timeout=60)
    return durable_episodes(journal_dir(store)), err


def run_to_end(store: Path, *extra: str) -> tuple[str, str]:
    """``(content hash, stderr)`` of a collection run to its end."""
    result = subprocess.run(
        [sys.executable, "-m", "collect.cli", *ARGS, "--store", str(store), *extra],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert result.returncode == 0, result.stderr
    ref = result.stdout.strip().splitlines()[-1]
    return LocalStore(store).manifest(ref).content_hash, result.stderr


def resumed_at(stderr: str) -> int | None:
    match = re.search(rf"resumed at episode (\d+) of {EPISODES}\b", stderr)
    return int(match[1]) if match else None


def test_sigkill_then_resume_redoes_at_most_one_batch_and_gives_the_uninterrupted_hash(
    tmp_path, uninterrupted_hash
):
    durable, _ = kill_midway(tmp_path, "--workers", "2")
    assert durable >= 2 * BATCH and durable % BATCH == 0
    assert LocalStore(tmp_path).names() == []
    # Another worker count changes no byte, so it may resume too.
    resumed_hash, err = run_to_end(tmp_path, "--resume", "--workers", "1")
    # Every durable batch is used: what runs again is what the killed run had not written yet, which
    # is less than one batch of episodes (the writer makes every full batch durable as it writes it).
    assert resumed_at(err) == durable, err
    assert resumed_hash == uninterrupted_hash
    manifest = LocalStore(tmp_path).manifest("long")
    assert manifest.extra["resumed_at_episode"] == durable and manifest.episodes == EPISODES
    assert LocalStore(tmp_path).verify("long") == []
    assert list((tmp_path / STAGING).iterdir()) == [], "the resumed staging is gone once published"


def test_ctrl_c_keeps_the_durable_batches_and_says_to_resume(tmp_path, uninterrupted_hash):
    durable, err = kill_midway(tmp_path, sig=signal.SIGINT)
    last = err.strip().splitlines()[-1]
    assert f"interrupted at episode {durable} of {EPISODES}" in last and "--resume" in last, err
    assert "Traceback" not in err
    assert durable_episodes(journal_dir(tmp_path)) == durable, "the staging was kept"
    resumed_hash, err = run_to_end(tmp_path, "--resume")
    assert resumed_at(err) == durable
    assert resumed_hash == uninterrupted_hash


def test_a_rerun_without_resume_starts_over_with_the_same_hash(tmp_path, uninterrupted_hash):
    kill_midway(tmp_path)
    rerun_hash, err = run_to_end(tmp_path)
    assert resumed_at(err) is None
    assert rerun_hash == uninterrupted_hash
    assert LocalStore(tmp_path).manifest("long").extra.get("resumed_at_episode") is None
    assert list((tmp_path / STAGING).iterdir()) == []


def test_resume_with_nothing_to_resume_collects_it_all(tmp_path, uninterrupted_hash):
    content, err = run_to_end(tmp_path, "--resume")
    assert "nothing to resume" in err and resumed_at(err) is None
    assert content == uninterrupted_hash


def test_a_tampered_durable_batch_is_detected_and_collected_again(tmp_path, uninterrupted_hash):
    kill_midway(tmp_path)
    second = sorted((journal_dir(tmp_path) / BATCHES_DIR).glob("*.npz"))[1]
    data = bytearray(second.read_bytes())
    data[len(data) // 2] ^= 0xFF
    second.write_bytes(bytes(data))
    resumed_hash, err = run_to_end(tmp_path, "--resume")
    assert f"durable batch {second.name} is damaged" in err
    assert resumed_at(err) == BATCH, "only the batch before the tampered one is kept"
    assert resumed_hash == uninterrupted_hash


def test_a_request_being_collected_is_not_resumed_twice(tmp_path, uninterrupted_hash):
    store = LocalStore(tmp_path)
    resume._code_digest.cache_clear()  # the sources as the subprocess will read them
    with store.resumable_staging(resume_key(REQUEST)) as held:
        result = subprocess.run(
            [sys.executable, "-m", "collect.cli", *ARGS, "--store", str(tmp_path), "--resume"],
            capture_output=True,
            text=True,
            timeout=300,
        )
        assert result.returncode == 2 and "being collected by another process" in result.stderr
        # Without --resume it collects a copy in a staging folder of its own and leaves this one alone.
        content, _ = run_to_end(tmp_path)
        assert content == uninterrupted_hash and held.is_dir()


# The writer alone: several complete data files, so the journal and a tampered complete file are exercised.


def write_some(root: Path, journal: Path | None, episodes: list, end: int) -> V3Writer:
    writer = V3Writer(root, schema.episode_features(11, 11), data_files_size_in_mb=0.02, journal_dir=journal)
    for first in range(writer.total_episodes, end, 3):
        writer.add(episodes[first : min(first + 3, end)])
        if journal is not None:  # what a kill now would make run again: less than one batch
            assert writer.total_episodes + writer._pending_episodes - writer.durable_episodes < 4
    return writer


@pytest.fixture
def episodes(make_episode, monkeypatch):
    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 4)
    return [make_episode(2 + i % 5, seed=i, task=f"task {i % 3}") for i in range(60)]


def finished_hash(writer: V3Writer, episodes: list) -> tuple[str, str]:
    """The content hash and the writer's data hash, which must be the one its files decode to."""
    for first in range(writer.total_episodes, len(episodes), 3):
        writer.add(episodes[first : first + 3])
    writer.finalize()
    assert writer.data_hash == folder_data_hash(writer.root)
    return content_hash(hash_files(writer.root)), writer.data_hash


def test_a_writer_resumes_across_complete_files_with_the_same_bytes(tmp_path, episodes):
    expected = finished_hash(write_some(tmp_path / "ref", None, episodes, 0), episodes)
    assert len(list((tmp_path / "ref/meta/episodes").rglob("*.parquet"))) > 2, "several complete files"
    write_some(tmp_path / "ds", tmp_path / "journal", episodes, 41)
    resumed = write_some(tmp_path / "ds", tmp_path / "journal", episodes, 0)
    assert resumed.total_episodes == 40 and resumed.resume_notes == []
    assert finished_hash(resumed, episodes) == expected


def test_a_writer_writes_a_tampered_complete_file_again(tmp_path, episodes):
    expected = finished_hash(write_some(tmp_path / "ref", None, episodes, 0), episodes)
    write_some(tmp_path / "ds", tmp_path / "journal", episodes, 41)
    data_file = tmp_path / "ds/data/chunk-000/file-001.parquet"
    data_file.write_bytes(data_file.read_bytes()[:-1] + b"!")
    resumed = write_some(tmp_path / "ds", tmp_path / "journal", episodes, 0)
    assert "data/chunk-000/file-001.parquet is missing or differs" in resumed.resume_notes[0]
    first_file = pq.read_metadata(tmp_path / "ds/meta/episodes/chunk-000/file-000.parquet")
    assert resumed.total_episodes == first_file.num_rows
    assert finished_hash(resumed, episodes) == expected
