"""`pomdp datasets export --format minari`: real collections, the real minari package reading them back."""

import os
import shutil
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import minari
import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

from collect.collector import CollectRequest, collect
from collect.envs import make_env
from collect.minari_export import export_minari, import_minari, minari_dataset_id
from collect.replay import ReplayMismatch, replay_episode
from pomdp_cli import main as pomdp_main
from pomdp_datasets import schema
from pomdp_datasets.errors import PomdpError
from pomdp_datasets.manifest import IntegrityError, content_hash, hash_files
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_reader import read_episodes

REQUESTS = {
    "memory-s11": CollectRequest(env="memory-s11", start="left_room", episodes=5, seed=3),
    "doorkey-8x8": CollectRequest(env="doorkey-8x8", episodes=4, seed=3),
}
CLI_EXPORTED = "memory-s11"  # exported through the real command line; the other through the library


@pytest.fixture(scope="session")
def exported(tmp_path_factory) -> dict:
    """Both tasks collected into one store and exported into one Minari root (``MINARI_DATASETS_PATH``)."""
    base = tmp_path_factory.mktemp("minari-export")
    store, root = LocalStore(base / "store"), base / "minari"
    made = {task: collect(request, store, progress=False) for task, request in REQUESTS.items()}
    cli = subprocess.run(
        [sys.executable, "-m", "pomdp_cli", "datasets", "export", made[CLI_EXPORTED].ref]
        + ["--format", "minari", "--out", str(root), "--store", str(store.root), "--quiet"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert cli.returncode == 0, cli.stderr
    for task, manifest in made.items():
        if task != CLI_EXPORTED:
            export_minari(manifest, store.path(manifest.ref), root)
    return {"store": store, "root": root, "manifests": made, "cli": cli}


@pytest.fixture
def minari_root(exported, monkeypatch) -> Path:
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(exported["root"]))
    return exported["root"]


@pytest.mark.parametrize("task", list(REQUESTS))
def test_minari_loads_every_episode_with_its_final_observation(exported, minari_root, task):
    manifest = exported["manifests"][task]
    stored = read_episodes(exported["store"].path(manifest.ref), manifest.episode_seeds)
    dataset = minari.load_dataset(minari_dataset_id(manifest))
    assert dataset.total_episodes == manifest.episodes and dataset.total_steps == manifest.frames
    assert set(dataset.observation_space.spaces) == {"direction", "image", "mission"}
    seeds = [meta["seed"] for meta in dataset.storage.get_episode_metadata(range(manifest.episodes))]
    assert seeds == manifest.episode_seeds
    for episode, ours in zip(dataset.iterate_episodes(), stored, strict=True):
        obs, length = episode.observations, len(ours)
        assert obs["image"].shape == (length + 1, 7, 7, 3) and obs["image"].dtype == np.uint8
        assert np.array_equal(obs["image"][:length], ours.grid)
        assert np.array_equal(obs["direction"][:length], ours.direction)
        assert obs["mission"] == [ours.task] * (length + 1)
        assert np.array_equal(episode.actions, ours.action)
        assert np.array_equal(episode.rewards, ours.reward)
        assert np.array_equal(episode.terminations | episode.truncations, ours.done)


@pytest.mark.parametrize("task", list(REQUESTS))
def test_the_recovered_env_replays_each_episode_to_its_last_observation(exported, minari_root, task):
    manifest = exported["manifests"][task]
    dataset = minari.load_dataset(minari_dataset_id(manifest))
    env = dataset.recover_environment()
    assert env.spec.id == make_env(manifest.env, manifest.start).spec.id
    for episode, seed in zip(dataset.iterate_episodes(), manifest.episode_seeds, strict=True):
        obs, _ = env.reset(seed=seed)
        for action in episode.actions:
            obs, *_ = env.step(int(action))
        assert np.array_equal(obs["image"], episode.observations["image"][-1])
        assert int(obs["direction"]) == episode.observations["direction"][-1]


FRESH_PYTHON = """
import sys, minari
dataset = minari.load_dataset(sys.argv[1])
before = "collect" in sys.modules
env = dataset.recover_environment()
obs, _ = env.reset(seed=int(sys.argv[2]))
print(before, env.unwrapped.start, (obs["image"] == dataset[0].observations["image"][0]).all())
"""


def test_a_fresh_python_recovers_a_custom_start_from_the_metadata_alone(exported):
    manifest = exported["manifests"]["memory-s11"]
    result = subprocess.run(
        [sys.executable, "-c", FRESH_PYTHON, minari_dataset_id(manifest), str(manifest.episode_seeds[0])],
        capture_output=True,
        text=True,
        timeout=120,
        env={**os.environ, "MINARI_DATASETS_PATH": str(exported["root"])},
        cwd=exported["root"],  # outside the repository: the entry point comes from the installed package
    )
    assert result.returncode == 0, result.stderr
    assert result.stdout.split() == ["False", "left_room", "True"]


def test_versions_map_both_ways(exported, minari_root):
    manifest = exported["manifests"][CLI_EXPORTED]
    lines = exported["cli"].stdout.strip().splitlines()
    dataset_id = f"pomdp-il/{manifest.name}-v1"
    assert lines[-1] == dataset_id  # our side: the command names the Minari id it wrote
    assert manifest.ref in lines[0] and manifest.content_hash in lines[0]
    assert f"MINARI_DATASETS_PATH={minari_root}" in lines[1]
    dataset = minari.load_dataset(dataset_id)
    assert (dataset.spec.namespace, dataset.spec.version) == ("pomdp-il", 1)
    source = dataset.storage.metadata["pomdp_il"]  # Minari's side: the metadata names our version
    assert (source["ref"], source["content_hash"]) == (manifest.ref, manifest.content_hash)
    assert minari_dataset_id(replace(manifest, name="a.b-c_d", version="r12")) == "pomdp-il/a_b-c_d-v12"
    assert minari.list_local_datasets()[dataset_id]["total_episodes"] == manifest.episodes
    stored = dataset.storage.metadata
    assert (stored["data_format"], stored["jpeg_encoding"]) == ("parquet", False)  # lossless views


def test_an_existing_export_is_refused_and_kept(exported, minari_root):
    manifest = exported["manifests"]["doorkey-8x8"]
    target = minari_root / minari_dataset_id(manifest)
    before = {path: path.read_bytes() for path in target.rglob("*") if path.is_file()}
    with pytest.raises(
        PomdpError, match=rf"already in .*\(exported from {manifest.ref}\); .*never overwritten"
    ):
        export_minari(manifest, exported["store"].path(manifest.ref), minari_root)
    assert {path: path.read_bytes() for path in target.rglob("*") if path.is_file()} == before
    assert not list(target.parent.glob(".export-*"))


@pytest.fixture
def tampered(exported, tmp_path) -> tuple:
    """A copy of the Memory version whose first episode's view at step 2 has one cell changed."""
    manifest = exported["manifests"]["memory-s11"]
    folder = tmp_path / "tampered"
    shutil.copytree(exported["store"].path(manifest.ref), folder)
    for path in folder.rglob("*"):
        path.chmod(0o755 if path.is_dir() else 0o644)
    data = sorted((folder / "data").rglob("*.parquet"))[0]
    table = pq.read_table(data)
    grids = table.column(schema.GRID).to_pylist()
    grids[2][3][3][0] = (grids[2][3][3][0] + 1) % 11
    column = pa.array(grids, type=table.schema.field(schema.GRID).type)
    pq.write_table(table.set_column(table.schema.get_field_index(schema.GRID), schema.GRID, column), data)
    return manifest, folder


def test_a_tampered_view_fails_the_replay(tampered):
    manifest, folder = tampered
    episode = read_episodes(folder, manifest.episode_seeds)[0]
    env = make_env(manifest.env, manifest.start)
    with pytest.raises(ReplayMismatch, match="^episode 0: the replayed view at step 2 differs"):
        replay_episode(env, episode, "episode 0")
    turned = replace(episode, direction=(episode.direction + 1) % 4)
    with pytest.raises(ReplayMismatch, match="direction at step 0"):
        replay_episode(env, turned, "episode 0")


def test_a_tampered_version_is_not_exported(tampered, tmp_path):
    manifest, folder = tampered
    with pytest.raises(IntegrityError, match="does not match its manifest"):
        export_minari(manifest, folder, tmp_path / "out")
    # signed as if published so (as a manifest from before data hashes): the replay is what catches it
    files = hash_files(folder)
    resigned = replace(manifest, files=files, content_hash=content_hash(files), data_hash="")
    seed = manifest.episode_seeds[0]
    mismatch = rf"^{manifest.ref} episode 0 \(seed {seed}\): the replayed view at step 2 differs"
    with pytest.raises(ReplayMismatch, match=mismatch):
        export_minari(resigned, folder, tmp_path / "out")
    assert not any(path.is_file() for path in (tmp_path / "out").rglob("*"))


def test_a_missing_minari_names_the_extra(monkeypatch):
    monkeypatch.setitem(sys.modules, "minari", None)
    with pytest.raises(PomdpError, match=r"pip install 'pomdp-il\[minari\]'"):
        import_minari()


def test_an_unknown_format_names_the_valid_one(capsys):
    assert pomdp_main(["datasets", "export", "demo@r1", "--format", "hdf5"]) == 2
    assert "invalid choice: 'hdf5' (choose from 'minari')" in capsys.readouterr().err


def test_a_hub_ref_is_pulled_then_exported(exported, hub_env, tmp_path, monkeypatch, capsys):
    manifest, repo = exported["manifests"]["doorkey-8x8"], "pomdp/doorkey"
    pushed = ["datasets", "push", manifest.ref, "--repo", repo, "--store", str(exported["store"].root)]
    assert pomdp_main([*pushed, "--quiet"]) == 0
    fresh, out = tmp_path / "fresh", tmp_path / "minari"
    assert pomdp_main(["datasets", "export", f"hub:{repo}@r1", "--out", str(out), "--store", str(fresh)]) == 0
    dataset_id = capsys.readouterr().out.strip().splitlines()[-1]
    assert dataset_id == "pomdp-il/hub--pomdp--doorkey-v1"
    monkeypatch.setenv("MINARI_DATASETS_PATH", str(out))
    source = minari.load_dataset(dataset_id).storage.metadata["pomdp_il"]
    assert (source["ref"], source["content_hash"]) == ("hub--pomdp--doorkey@r1", manifest.content_hash)
