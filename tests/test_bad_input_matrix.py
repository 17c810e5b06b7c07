"""One table of bad inputs across every command: one line, the bad value named, exit 2 (1 at runtime),
no traceback, and the store exactly as it was."""

import shutil

import pytest

from collect.cli import main as collect_main
from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from pomdp_datasets.store import LocalStore
from tests.fixtures.hub import fast_hub_retries

DEAD_HUB = "http://127.0.0.1:9"  # the discard port: nothing listens, connections are refused
M = ["--env", "memory-s11"]
A2D_OUT = ["--out", "{store}/a2d-run", "--store", "{store}"]  # inside the store: its snapshot sees any write
A_FILE = "{store}/demo/r1/manifest.json"  # a file that exists: not a folder to write into

# (command, arguments, exit code, texts the one error line must contain)
CASES = {
    "collect-unknown-env": ("collect", ["--env", "memory-s99"], 2, ["'memory-s99'", "memory-s9"]),
    "collect-unknown-start": ("collect", [*M, "--start", "corner"], 2, ["'corner'", "left_room"]),
    "collect-start-not-of-task": ("collect", ["--env", "doorkey-8x8", "--start", "aisle"], 2, ["'aisle'"]),
    "collect-unknown-expert": ("collect", [*M, "--expert", "oracle"], 2, ["'oracle'", "dp"]),
    "collect-zero-episodes": ("collect", [*M, "--episodes", "0"], 2, ["--episodes", "0"]),
    "collect-negative-episodes": ("collect", [*M, "--episodes=-3"], 2, ["-3"]),
    "collect-word-episodes": ("collect", [*M, "--episodes", "ten"], 2, ["'ten'"]),
    "collect-zero-workers": ("collect", [*M, "--workers", "0"], 2, ["--workers"]),
    "collect-bad-shard": ("collect", [*M, "--shard", "2/2"], 2, ["2/2"]),
    "collect-bad-name": ("collect", [*M, "--name", "Bad Name"], 2, ["'Bad Name'"]),
    "collect-unwritable-store": ("collect", [*M, "--store", "/proc/pomdp-store"], 2, ["/proc/pomdp-store"]),
    "show-name-at": ("pomdp", ["datasets", "show", "name@"], 2, ["'name@'", "NAME@rN"]),
    "show-at-version": ("pomdp", ["datasets", "show", "@r1"], 2, ["'@r1'"]),
    "show-hub-no-repo": ("pomdp", ["datasets", "show", "hub:x"], 2, ["'hub:x'", "ORG/REPO"]),
    "show-pep440-version": ("pomdp", ["datasets", "show", "demo@v3"], 2, ["'v3'", "r1"]),
    "show-missing-version": ("pomdp", ["datasets", "show", "demo@r9"], 2, ["'r9'", "r1"]),
    "show-unknown-dataset": ("pomdp", ["datasets", "show", "nothing"], 2, ["'nothing'", "demo"]),
    "verify-unknown": ("pomdp", ["datasets", "verify", "nothing@r1"], 2, ["'nothing'"]),
    "diff-missing-version": ("pomdp", ["datasets", "diff", "demo@r1", "demo@r2"], 2, ["'r2'"]),
    "merge-not-a-shard": ("pomdp", ["datasets", "merge", "demo@r1"], 2, ["demo@r1", "not a shard"]),
    "pull-not-hub": ("pomdp", ["datasets", "pull", "demo@r1"], 2, ["demo@r1", "hub:ORG/REPO"]),
    "pull-malformed-hub": ("pomdp", ["datasets", "pull", "hub:x@r1"], 2, ["'hub:x@r1'"]),
    "push-bad-repo": ("pomdp", ["datasets", "push", "demo@r1", "--repo", "noslash"], 2, ["'noslash'"]),
    "pull-dead-hub": (
        "pomdp",
        ["datasets", "pull", "hub:org/repo@r1", "--endpoint", DEAD_HUB],
        1,
        [DEAD_HUB, "reached"],
    ),
    "push-dead-hub": (
        "pomdp",
        ["datasets", "push", "demo@r1", "--repo", "org/repo", "--endpoint", DEAD_HUB],
        1,
        [DEAD_HUB],
    ),
    "train-unknown-policy": (
        "pomdp",
        ["train", "--policy", "cnn", "--dataset", "demo@r1"],
        2,
        ["'cnn'", "lstm"],
    ),
    "train-unknown-dataset": (
        "pomdp",
        ["train", "--policy", "lstm", "--dataset", "nothing@r1"],
        2,
        ["'nothing'"],
    ),
    "train-malformed-ref": ("pomdp", ["train", "--policy", "lstm", "--dataset", "demo@"], 2, ["'demo@'"]),
    "train-zero-epochs": (
        "pomdp",
        ["train", "--policy", "lstm", "--dataset", "demo", "--epochs", "0"],
        2,
        ["0"],
    ),
    "eval-unknown-env": (
        "pomdp",
        ["eval", "--policy", "random", "--env", "maze"],
        2,
        ["'maze'", "nearest valid: obstructedmaze-1dl"],
    ),
    "eval-unknown-start": ("pomdp", ["eval", "--policy", "random", *M, "--start", "x"], 2, ["'x'", "aisle"]),
    "eval-zero-episodes": ("pomdp", ["eval", "--policy", "random", *M, "--episodes", "0"], 2, ["0"]),
    "eval-missing-policy": (
        "pomdp",
        ["eval", "--policy", "/nonexistent/policy", *M],
        2,
        ["/nonexistent/policy"],
    ),
    "eval-hub-policy": ("pomdp", ["eval", "--policy", "hub:org/model", *M], 2, ["hub:org/model"]),
    # A run config is checked whole before any work: these would otherwise collect a round first.
    "a2d-unknown-policy": ("pomdp", ["a2d", "--policy", "nope", *A2D_OUT], 2, ["'nope'", "lstm"]),
    "a2d-unknown-policy-field": ("pomdp", ["a2d", "--policy-arg", "nope=1", *A2D_OUT], 2, ["nope"]),
    "a2d-bad-policy-value": (
        "pomdp",
        ["a2d", "--policy", "transformer", "--policy-arg", "dropout=2", *A2D_OUT],
        2,
        ["dropout"],
    ),
    "a2d-negative-seed": ("pomdp", ["a2d", "--seed=-1", *A2D_OUT], 2, ["-1"]),
    "a2d-out-is-a-file": ("pomdp", ["a2d", "--out", A_FILE, "--store", "{store}"], 2, ["is a file"]),
    "train-out-is-a-file": (
        "pomdp",
        ["train", "--policy", "lstm", "--dataset", "demo", "--out", A_FILE],
        2,
        ["out", "is a file"],
    ),
    "train-seed-past-torch": (
        "pomdp",
        ["train", "--policy", "lstm", "--dataset", "demo", "--seed", str(2**64)],
        2,
        [str(2**64), "2^63"],
    ),
    "eval-json-in-a-file": (
        "pomdp",
        ["eval", "--policy", "random", *M, "--json", A_FILE + "/result.json"],
        2,
        ["--json", "folder does not exist"],
    ),
    "ppo-out-is-a-file": ("pomdp", ["ppo", "--init", "none", "--out", A_FILE], 2, ["--out", "is a file"]),
    # merge provenance
    "merge-name-is-a-shard-name": (
        "pomdp",
        ["datasets", "merge", "demo@r1", "--name", "demo.shard-0-of-2"],
        2,
        ["'demo.shard-0-of-2'", "reserved"],
    ),
    "merge-bad-name": ("pomdp", ["datasets", "merge", "demo@r1", "--name", "Bad Name"], 2, ["'Bad Name'"]),
    "merge-unknown-shard": ("pomdp", ["datasets", "merge", "demo.shard-1-of-2@r1"], 2, ["demo.shard-1-of-2"]),
    "collect-name-is-a-shard-name": (
        "collect",
        [*M, "--name", "demo.shard-0-of-2"],
        2,
        ["'demo.shard-0-of-2'", "reserved"],
    ),
    "collect-shard-of-a-shard-name": (
        "collect",
        [*M, "--shard", "1/2", "--name", "demo.shard-0-of-2"],
        2,
        ["'demo.shard-0-of-2'", "reserved"],
    ),
    # faults round 2: empty names, unknown devices, counts past their limits (pomdp_datasets/limits.py)
    "collect-empty-store": ("collect", [*M, "--store", ""], 2, ["--store ''"]),
    "collect-empty-name": ("collect", [*M, "--name", ""], 2, ["''"]),
    "collect-workers-past-limit": ("collect", [*M, "--workers", "100000"], 2, ["100000", "1..256"]),
    "collect-episodes-past-limit": ("collect", [*M, "--episodes", str(2**63)], 2, [str(2**63)]),
    "collect-seed-past-limit": ("collect", [*M, "--seed", str(2**63)], 2, [str(2**63), "2^63"]),
    "list-empty-store": ("pomdp", ["datasets", "list", "--store", ""], 2, ["--store ''"]),
    "train-unknown-device": (
        "pomdp",
        ["train", "--policy", "lstm", "--dataset", "demo", "--device", "nope"],
        2,
        ["'nope'", "cpu"],
    ),
    "eval-unknown-device": (
        "pomdp",
        ["eval", "--policy", "random", *M, "--device", "gpu0"],
        2,
        ["'gpu0'", "cpu"],
    ),
    "eval-episodes-past-limit": (
        "pomdp",
        ["eval", "--policy", "random", *M, "--episodes", str(2**64)],
        2,
        ["10,000,000"],
    ),
    "eval-seed-past-limit": ("pomdp", ["eval", "--policy", "random", *M, "--seed", str(2**64)], 2, ["2^63"]),
    "ppo-negative-lr": (
        "pomdp",
        ["ppo", *M, "--init", "none", "--lr=-1", "--out", "{store}/ppo"],
        2,
        ["-1", "learning_rate"],
    ),
    "ppo-zero-seeds": (
        "pomdp",
        ["ppo", *M, "--init", "none", "--seeds", "0", "--out", "{store}/p"],
        2,
        ["--seeds"],
    ),
    "a2d-nan-gamma": ("pomdp", ["a2d", *M, "--gamma", "nan", *A2D_OUT], 2, ["nan", "gamma"]),
    "a2d-episodes-past-limit": ("pomdp", ["a2d", *M, "--episodes", str(2**40), *A2D_OUT], 2, ["10,000,000"]),
    # the tools users know (issue #16): view and export
    "view-episode-past-end": (
        "pomdp",
        ["datasets", "view", "demo@r1", "--episode", "3", "--gif", "{store}/x.gif"],
        2,
        ["--episode 3", "0..2"],
    ),
    "view-unknown": ("pomdp", ["datasets", "view", "nothing@r1", "--gif", "{store}/x.gif"], 2, ["'nothing'"]),
    "export-unknown-format": ("pomdp", ["datasets", "export", "demo@r1", "--format", "hdf5"], 2, ["'hdf5'"]),
    "export-out-is-a-file": (
        "pomdp",
        ["datasets", "export", "demo@r1", "--out", A_FILE],
        2,
        ["--out", "file"],
    ),
}


def snapshot(root):
    return sorted((p.relative_to(root), p.stat().st_size) for p in root.rglob("*") if p.is_file())


@pytest.fixture(scope="module")
def demo_template(tmp_path_factory):
    """A store holding demo@r1 (3 memory-s11 episodes), collected once per module."""
    root = tmp_path_factory.mktemp("template") / "store"
    collect(CollectRequest(env="memory-s11", episodes=3, name="demo"), LocalStore(root), progress=False)
    return root


@pytest.fixture
def demo_store(store, hub_env, demo_template):
    """This test's own copy of the template store (a case must find it exactly as collected)."""
    shutil.copytree(demo_template, store.root, symlinks=True)
    return store


def test_the_matrix_has_at_least_25_cases():
    assert len(CASES) >= 25


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_bad_input(case, demo_store, capsys):
    command, args, code, texts = CASES[case]
    before = snapshot(demo_store.root)
    main = collect_main if command == "collect" else pomdp_main
    args = [arg.replace("{store}", str(demo_store.root)) for arg in args]
    barred = command == "collect" or args[:2] in (["datasets", "push"], ["datasets", "verify"])
    with fast_hub_retries():  # progress bars off: stderr holds the error line alone
        assert main([*args, "--quiet"] if barred else args) == code
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Traceback" not in out
    for text in texts:
        assert text in lines[0], (text, lines[0])
    assert snapshot(demo_store.root) == before
