"""Out-of-core training: a version that does not fit a memory limit read into memory trains memory-mapped.

The limit stands for a version larger than RAM: ``RLIMIT_DATA`` counts what a process copies into private
memory, not the file pages of a read-only map (``tests/fixtures/train_under_limit.py`` says how). The same
limit, the same version: the in-memory loader runs out, the mapped one builds the column cache and trains.
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pomdp_datasets.episode import Episode
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.mapped import cache_folder, cache_root
from tests.fixtures.publish import publish_episodes

ROOT = Path(__file__).resolve().parents[2]
EPISODES, LENGTH = 3_000, 20  # 60,000 frames in row groups of 256 episodes, as collect writes them
# Private memory a run may add once everything is imported. Measured here (2 MB thread stacks, Memory
# S11's features): the mapped run, cache build included, 29-55 MB whatever the version's size; the
# in-memory run more than 140 MB for these 60,000 frames (the decoded columns, 553 B a frame, and the
# Arrow tables they are copied from), and more with every frame.
BUDGET_MB = 80
STACK_KB = 2048  # thread stacks count against the limit in full: 8 MB each would make it the thread count


def large_version(store) -> Manifest:
    """A published version of 60,000 frames with Memory S11's features; cheap to write (mostly constant)."""
    rng = np.random.default_rng(0)
    last = np.arange(LENGTH) == LENGTH - 1
    episodes = []
    for seed in range(EPISODES):
        grid = np.zeros((LENGTH, 7, 7, 3), np.uint8)
        grid[:, 3, 6, 0] = rng.integers(1, 11, LENGTH)
        state = np.zeros((LENGTH, 369), np.uint8)
        state[:, 363] = rng.integers(1, 10, LENGTH)  # the agent's x: something for the belief head
        episodes.append(
            Episode(
                seed=seed,
                task="go",
                grid=grid,
                direction=rng.integers(0, 4, LENGTH),
                env_state=state,
                action=rng.integers(0, 7, LENGTH),
                reward=np.where(last, 0.5, 0.0).astype(np.float32),
                done=last,
                success=last,
            )
        )
    return publish_episodes(store, episodes, "large")


def start(store, ref: str, *loaders: str) -> subprocess.Popen:
    command = [sys.executable, "-m", "tests.fixtures.train_under_limit", str(store.root), ref, str(BUDGET_MB)]
    return subprocess.Popen(
        ["bash", "-c", f'ulimit -s {STACK_KB} && exec "$0" "$@"', *command, *loaders],
        cwd=ROOT,
        env={**os.environ, "ARROW_DEFAULT_MEMORY_POOL": "system"},
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )


def finish(process: subprocess.Popen) -> list[dict]:
    out, err = process.communicate(timeout=300)
    if process.returncode != 0:
        raise AssertionError(f"train_under_limit failed ({process.returncode}): {err[-2000:]}")
    return [json.loads(line) for line in out.strip().splitlines()]


@pytest.mark.slow
def test_a_version_past_the_memory_limit_trains_memory_mapped_and_not_in_memory(store):
    manifest = large_version(store)
    # One process (the imports are most of its time): the mapped run first, from no cache, so that it
    # reuses nothing the in-memory run freed; each run's limit counts from what the process holds then.
    mapped, memory = finish(start(store, manifest.ref, "mapped", "memory"))
    assert mapped["ok"], mapped
    assert mapped["loader"] == "mapped" and mapped["arrow_pool"] == "system"
    assert mapped["frames"] == EPISODES * LENGTH and len(mapped["losses"]) == 3
    assert np.isfinite(mapped["losses"]).all()
    assert (cache_folder(cache_root(store.root), manifest.data_hash) / "cache.json").is_file()
    # The negative check: under the same limit, reading the version into memory fails for lack of memory.
    assert memory["loader"] == "memory" and not memory["ok"], memory
    assert any(word in memory["error"] for word in ("allocate", "Memory", "thread", "primitive")), memory
