"""A command's workers never outlive it: whatever signal ends the parent, its children are gone within
seconds, and SIGTERM stops a command as cleanly as Ctrl-C does (exit 143, nothing half-written kept)."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from pomdp_datasets.store import LocalStore
from tests.collect.test_interrupts import assert_only_resumable_staging
from tests.fixtures.leftovers import GRACE_SECONDS

COMMANDS = {
    "collect": ["-m", "collect.cli", "--env", "memory-s7", "--episodes", "40000", "--workers", "2"],
    "eval": ["-m", "pomdp_cli", "eval", "--policy", "random", "--env", "memory-s11", "--episodes", "200000"],
}
EVAL_WORKERS = ["--workers", "2", "--batch-size", "4"]


def parents() -> dict[int, int]:
    """pid -> ppid of every process."""
    table = {}
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            with open(f"/proc/{entry}/stat") as f:
                table[int(entry)] = int(f.read().rpartition(")")[2].split()[1])
        except OSError:
            continue
    return table


def descendants(pid: int) -> set[int]:
    table, found, frontier = parents(), set(), {pid}
    while frontier:
        frontier = {child for child, parent in table.items() if parent in frontier} - found
        found |= frontier
    return found


def alive(pids: set[int]) -> set[int]:
    left = set()
    for pid in pids:
        try:
            with open(f"/proc/{pid}/stat") as f:
                if f.read().rpartition(")")[2].split()[0] != "Z":
                    left.add(pid)
        except OSError:
            continue
    return left


def start(command: str, store: Path) -> tuple[subprocess.Popen, set[int]]:
    extra = EVAL_WORKERS if command == "eval" else []
    process = subprocess.Popen(
        [sys.executable, *COMMANDS[command], *extra, "--store", str(store)]
        if command == "collect"
        else [sys.executable, *COMMANDS[command], *extra],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        env={**os.environ, "POMDP_STORE": str(store)},
    )
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:  # until its workers run (two of them besides any helper)
        assert process.poll() is None, process.stderr.read()
        workers = descendants(process.pid)
        if len(workers) >= 3:
            time.sleep(2.0)
            return process, descendants(process.pid)
        time.sleep(0.1)
    pytest.fail(f"{command} never started its workers")


@pytest.mark.parametrize("command", list(COMMANDS))
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=lambda s: s.name)
def test_no_child_outlives_its_parent(command, signum, tmp_path):
    process, workers = start(command, tmp_path / "store")
    process.send_signal(signum)
    _, err = process.communicate(timeout=60)
    deadline = time.monotonic() + GRACE_SECONDS
    while alive(workers) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert alive(workers) == set(), f"{command} left {alive(workers)} after {signum.name}"
    if signum != signal.SIGKILL:
        assert process.returncode == 128 + signum, err
        assert "Traceback" not in err
        last = err.strip().splitlines()[-1]
        assert "terminated" in last if signum == signal.SIGTERM else "interrupted" in last, err


def test_sigterm_stops_a_collection_cleanly(tmp_path):
    process, _ = start("collect", tmp_path / "store")
    process.send_signal(signal.SIGTERM)
    _, err = process.communicate(timeout=60)
    assert process.returncode == 143, err
    assert "terminated" in err and "Traceback" not in err
    assert LocalStore(tmp_path / "store").names() == []
    assert_only_resumable_staging(tmp_path / "store", err.strip().splitlines()[-1])
