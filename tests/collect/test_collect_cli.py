"""`collect` and `pomdp datasets` end to end: real envs, real expert, real files, LeRobot loading."""

import json
import subprocess
import sys

import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from collect.cli import main as collect_main
from pomdp_cli import main as pomdp_main
from pomdp_datasets.store import STAGING, LocalStore

SMALL = ["--env", "memory-s11", "--expert", "dp", "--start", "left_room", "--episodes", "12", "--quiet"]


def run_collect(capsys, *extra: str) -> tuple[int, list[str], str]:
    code = collect_main([*SMALL, *extra])
    out, err = capsys.readouterr()
    return code, out.strip().splitlines(), err


def test_collect_prints_the_new_ref_last_and_lerobot_loads_it(capsys, store):
    code, lines, _ = run_collect(capsys, "--seed", "0")
    assert code == 0
    assert lines[-1] == "memory-s11-dp-left_room@r1"
    manifest = store.manifest(lines[-1])
    assert manifest.episodes == 12 and manifest.success_rate == 1.0
    dataset = LeRobotDataset(manifest.name, root=store.path(lines[-1]))
    assert dataset.num_episodes == 12
    assert dataset.num_frames == manifest.frames
    assert dataset[0]["observation.grid"].shape == (7, 7, 3)
    assert dataset.meta.info.codebase_version == "v3.0"


def test_same_seed_same_hash_across_stores_and_workers(capsys, tmp_path):
    hashes = {}
    for label, extra in {
        "a": ["--seed", "0", "--store", str(tmp_path / "a")],
        "b": ["--seed", "0", "--store", str(tmp_path / "b")],
        "workers": ["--seed", "0", "--workers", "2", "--store", str(tmp_path / "c")],
        "other-seed": ["--seed", "1", "--store", str(tmp_path / "d")],
    }.items():
        code, lines, _ = run_collect(capsys, *extra)
        assert code == 0
        hashes[label] = LocalStore(extra[-1]).manifest(lines[-1]).content_hash
    assert hashes["a"] == hashes["b"] == hashes["workers"]
    assert hashes["other-seed"] != hashes["a"]


def test_each_collection_of_other_content_is_a_new_version(capsys, store):
    refs = [run_collect(capsys, "--seed", str(seed))[1][-1] for seed in (0, 0, 3)]
    # the rerun of seed 0 made the same bytes: it reuses r1 (tests/collect/test_collect_reuse.py)
    assert refs == [f"memory-s11-dp-left_room@r{n}" for n in (1, 1, 2)]
    assert store.manifest(refs[0]).content_hash != store.manifest(refs[2]).content_hash
    assert store.verify(refs[2]) == []


def test_pomdp_collect_and_datasets_show_and_list(capsys, store):
    assert pomdp_main(["collect", *SMALL, "--name", "demo"]) == 0
    assert capsys.readouterr().out.strip().splitlines()[-1] == "demo@r1"
    assert pomdp_main(["datasets", "show", "demo", "--json"]) == 0
    shown = json.loads(capsys.readouterr().out)
    assert shown["ref"] == "demo@r1" and shown["root"] == str(store.path("demo@r1"))
    assert shown["episodes"] == 12 and shown["command"][:2] == ["pomdp", "collect"]
    assert pomdp_main(["datasets", "show", "demo@r1"]) == 0
    text = capsys.readouterr().out
    assert "success rate" in text and "mean length" in text and str(store.path("demo@r1")) in text
    assert pomdp_main(["datasets", "list"]) == 0
    assert "demo" in capsys.readouterr().out
    assert pomdp_main(["datasets", "verify", "demo@r1"]) == 0


def test_console_script_runs_with_a_progress_bar(tmp_path):
    collect = [sys.executable, "-m", "collect.cli"]
    args = ["--env", "doorkey-8x8", "--episodes", "5", "--store", str(tmp_path / "s")]
    result = subprocess.run([*collect, *args], capture_output=True, text=True, timeout=300)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip().splitlines()[-1] == "doorkey-8x8-dp-default@r1"
    assert "ep/s" in result.stderr


BAD_INPUTS = {
    "unknown-env": (["--env", "memory-s99"], ["'memory-s99'", "nearest valid: memory-s9", "pomdp tasks"]),
    "unknown-start": (["--env", "memory-s11", "--start", "corner"], ["'corner'", "left_room", "aisle"]),
    "start-not-of-task": (["--env", "doorkey-8x8", "--start", "left_room"], ["'left_room'", "default"]),
    "unknown-expert": (["--env", "memory-s11", "--expert", "oracle"], ["'oracle'", "dp"]),
    "zero-episodes": (["--env", "memory-s11", "--episodes", "0"], ["--episodes", "0"]),
    "negative-episodes": (["--env", "memory-s11", "--episodes", "-3"], ["-3"]),
    "non-integer-episodes": (["--env", "memory-s11", "--episodes", "ten"], ["'ten'"]),
    "zero-workers": (["--env", "memory-s11", "--workers", "0"], ["--workers", "0"]),
    "bad-name": (["--env", "memory-s11", "--name", "Bad Name"], ["'Bad Name'"]),
    "missing-env": ([], ["--env"]),
}


@pytest.mark.parametrize("case", list(BAD_INPUTS), ids=list(BAD_INPUTS))
def test_bad_input_is_one_line_exit_2_and_writes_nothing(capsys, store, case):
    args, expected = BAD_INPUTS[case]
    code = collect_main([*args, "--quiet"])
    err = capsys.readouterr().err
    assert code == 2
    assert len(err.strip().splitlines()) == 1, err
    assert "Traceback" not in err
    for text in expected:
        assert text in err, (text, err)
    assert store.names() == []
    assert not (store.root / STAGING).exists() or list((store.root / STAGING).iterdir()) == []


def test_unwritable_store_is_exit_2_naming_the_path(capsys, tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("x")
    code = collect_main(["--env", "memory-s11", "--quiet", "--store", str(blocker / "store")])
    err = capsys.readouterr().err
    assert code == 2 and "cannot be written" in err and str(blocker / "store") in err


@pytest.mark.parametrize("task", ["memory-s11", "memory-s17-random", "doorkey-8x8"], ids=str)
def test_fast_grid_encoding_equals_minigrids(task):
    import numpy as np

    from collect.envs import make_env
    from collect.recorder import encode_grid

    env = make_env(task)
    for seed in range(30):
        env.reset(seed=seed)
        for action in (2, 3, 5, 1, 2, 2, 3, 5):  # pickups and toggles change DoorKey's grid
            env.step(action)
            np.testing.assert_array_equal(encode_grid(env.unwrapped.grid), env.unwrapped.grid.encode())


@pytest.mark.parametrize("episodes, workers", [(1, 1), (10, 2), (4000, 2), (1001, 3)])
def test_tasks_cover_every_episode_once_and_shrink_towards_the_end(episodes, workers):
    from collect.collector import MAX_CHUNK, MIN_CHUNK, chunk_bounds

    bounds = chunk_bounds(episodes, workers)
    assert bounds[0][0] == 0 and bounds[-1][1] == episodes
    assert all(end == first for (_, end), (first, _) in zip(bounds[:-1], bounds[1:], strict=True))
    sizes = [end - first for first, end in bounds]
    assert max(sizes) <= MAX_CHUNK and sizes == sorted(sizes, reverse=True)
    assert all(size <= MIN_CHUNK for size in sizes[-workers:])  # no worker is left with a long last task
