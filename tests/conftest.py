"""Shared fixtures: every test gets its own empty local store."""

import signal

import numpy as np
import pytest

from pomdp_datasets.allocator import keep_freed_memory
from pomdp_datasets.episode import Episode
from pomdp_datasets.store import STORE_ENV, LocalStore
from tests.fixtures.leftovers import become_subreaper

pytest_plugins = ["tests.fixtures.hub", "tests.fixtures.leftovers", "tests.fixtures.disk"]


def pytest_configure(config):
    keep_freed_memory()  # what every command's entry does (pomdp_datasets.cliutil.setup_process)
    become_subreaper()  # orphans of a test come back to this process, where the leftover check sees them
    # A shell starts a background job (`make test &`, nohup) with SIGINT ignored, and an ignored signal
    # stays ignored through exec: every command the tests start would then ignore the Ctrl-C they test.
    # A handler here is reset to the default in each child, so each one's Python takes SIGINT as usual.
    if signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        signal.signal(signal.SIGINT, signal.default_int_handler)


@pytest.fixture(autouse=True)
def store(tmp_path, monkeypatch) -> LocalStore:
    """A fresh local store, also the default (``$POMDP_STORE``) for code under test."""
    root = tmp_path / "store"
    monkeypatch.setenv(STORE_ENV, str(root))
    return LocalStore(root)


@pytest.fixture
def make_episode():
    """Factory for synthetic episodes of a given length on an 11x11 grid (369-long full state)."""

    def factory(length: int, seed: int = 0, task: str = "go") -> Episode:
        rng = np.random.default_rng(seed)
        last = np.arange(length) == length - 1
        return Episode(
            seed=seed,
            task=task,
            grid=rng.integers(0, 11, (length, 7, 7, 3), dtype=np.uint8),
            direction=rng.integers(0, 4, length),
            env_state=rng.integers(0, 11, (length, 369), dtype=np.uint8),
            action=rng.integers(0, 7, length),
            reward=np.where(last, 0.5, 0.0).astype(np.float32),
            done=last,
            success=last,
        )

    return factory
