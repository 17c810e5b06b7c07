"""The column cache: the same frames as the in-memory loader, keyed by data hash, rebuilt when damaged,
never half-written, refused on a full disk, and safe to clear."""

import dataclasses
import json
import os
import socket
from pathlib import Path

import numpy as np
import pytest
import torch

from pomdp_cli import main as pomdp_main
from pomdp_datasets import mapped, schema, v3_writer
from pomdp_datasets.errors import WriteFailed
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import IntegrityError
from pomdp_datasets.mapped import BUILDING, CACHE_ENV, cache_folder, cache_root, clear_cache, load_mapped
from pomdp_datasets.v3_writer import INFO_PATH
from tests.fixtures.publish import publish_episodes

LENGTHS = [5, 1, 9, 3, 7, 2, 12, 4]


@pytest.fixture
def episodes(make_episode):
    return [make_episode(length, seed=i, task="go" if i % 3 else "stay") for i, length in enumerate(LENGTHS)]


@pytest.fixture
def version(store, episodes, monkeypatch):
    """A published version split over several data files, and its folder."""
    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 1, raising=False)  # a file per batch
    manifest = publish_episodes(store, episodes, "mapped", data_files_size_in_mb=1e-6)
    return manifest, store.path(manifest.ref)


def assert_same_frames(a: EpisodeTensors, b: EpisodeTensors) -> None:
    for field in dataclasses.fields(EpisodeTensors):
        left, right = getattr(a, field.name), getattr(b, field.name)
        if isinstance(left, torch.Tensor):
            assert left.dtype == right.dtype and torch.equal(left, right), field.name
        else:
            assert left == right, field.name


def test_mapped_frames_equal_the_in_memory_ones_and_are_file_backed(store, version):
    manifest, folder = version
    frames = load_mapped(folder, manifest, cache_root(store.root))
    assert_same_frames(frames, EpisodeTensors.from_folder(folder))
    assert len(list((folder / "data").rglob("*.parquet"))) > 1  # the cache joined several files
    # The columns are maps of the cache's files, not copies in memory.
    cache = cache_folder(cache_root(store.root), manifest.data_hash)
    maps = Path("/proc/self/maps").read_text()
    assert all(str(cache / f"{key}.npy") in maps for key in (schema.GRID, schema.ENV_STATE, schema.ACTION))
    features = json.loads((folder / INFO_PATH).read_text())["features"]
    assert sorted(p.name for p in cache.iterdir()) == sorted(
        ["cache.json", *(f"{key}.npy" for key in features)]
    )


def test_cache_is_keyed_by_data_hash_shared_by_same_data_and_not_by_other_data(store, episodes):
    first = publish_episodes(store, episodes, "a")
    recoded = publish_episodes(store, episodes, "b", data_files_size_in_mb=1e-6)  # other bytes, same data
    other = publish_episodes(store, episodes[:-1], "c")
    assert first.content_hash != recoded.content_hash and first.data_hash == recoded.data_hash
    root = cache_root(store.root)
    for manifest in (first, recoded, other):
        load_mapped(store.path(manifest.ref), manifest, root)
    assert sorted(p.name for p in root.iterdir()) == sorted(
        {cache_folder(root, first.data_hash).name, cache_folder(root, other.data_hash).name}
    )
    assert_same_frames(
        load_mapped(store.path(other.ref), other, root), EpisodeTensors.from_folder(store.path(other.ref))
    )


@pytest.mark.parametrize(
    "damage",
    ["flip a value", "truncate a column", "drop cache.json", "other format"],
    ids=["flipped", "truncated", "no-meta", "other-format"],
)
def test_a_damaged_cache_is_rebuilt_from_the_version(store, version, damage):
    manifest, folder = version
    root = cache_root(store.root)
    load_mapped(folder, manifest, root)
    cache = cache_folder(root, manifest.data_hash)
    column = cache / f"{schema.ENV_STATE}.npy"
    if damage == "flip a value":
        raw = bytearray(column.read_bytes())
        raw[-1] ^= 0xFF
        column.write_bytes(bytes(raw))
    elif damage == "truncate a column":
        column.write_bytes(column.read_bytes()[:-7])
    elif damage == "drop cache.json":
        (cache / "cache.json").unlink()
    else:
        (cache / "cache.json").write_text('{"format": 0}\n')
    frames = load_mapped(folder, manifest, root)
    assert_same_frames(frames, EpisodeTensors.from_folder(folder))
    assert np.array_equal(np.load(column), EpisodeTensors.from_folder(folder).environment_state.numpy())
    assert [p.name for p in root.iterdir()] == [cache.name]  # nothing set aside is left


def test_what_a_killed_build_left_is_never_used_and_is_removed(store, version):
    manifest, folder = version
    root = cache_root(store.root)
    dead = root / f"{BUILDING}{socket.gethostname()}.{2**22 + 12345}.abc"  # no such process
    dead.mkdir(parents=True)
    (dead / f"{schema.GRID}.npy").write_bytes(b"\x93NUMPY half")
    frames = load_mapped(folder, manifest, root)
    assert_same_frames(frames, EpisodeTensors.from_folder(folder))
    assert [p.name for p in root.iterdir()] == [cache_folder(root, manifest.data_hash).name]


def test_a_live_build_is_left_alone_by_clear(store, version):
    manifest, folder = version
    root = cache_root(store.root)
    load_mapped(folder, manifest, root)
    live = root / f"{BUILDING}{socket.gethostname()}.{os.getpid()}.abc"
    live.mkdir()
    removed, freed = clear_cache(root)
    assert removed == 1 and freed > 0
    assert [p.name for p in root.iterdir()] == [live.name]
    assert clear_cache(root / "absent") == (0, 0)


def test_version_files_are_checked_on_every_load_even_with_a_cache(store, version):
    manifest, folder = version
    root = cache_root(store.root)
    load_mapped(folder, manifest, root)
    data_file = sorted((folder / "data").rglob("*.parquet"))[0]
    data_file.chmod(0o644)
    data_file.write_bytes(data_file.read_bytes() + b"x")
    with pytest.raises(IntegrityError, match="modified: data/"):
        load_mapped(folder, manifest, root)


def test_data_that_does_not_give_the_data_hash_is_never_cached(store, version):
    manifest, folder = version
    root = cache_root(store.root)
    features = json.loads((folder / INFO_PATH).read_text())["features"]
    wrong = "sha256:" + "0" * 64
    with pytest.raises(IntegrityError, match="data: data hash .* does not match the decoded data"):
        mapped._build(folder, features, manifest.frames, ["go", "stay"], wrong, cache_folder(root, wrong))
    assert list(root.iterdir()) == []


def test_a_full_disk_stops_the_build_with_one_line_and_keeps_nothing(
    store, make_episode, small_disk, monkeypatch
):
    manifest = publish_episodes(store, [make_episode(400, seed=i) for i in range(8)], "big")
    disk = small_disk(1.0)  # the cache needs ~1.8 MB
    monkeypatch.setenv(CACHE_ENV, str(disk / "cache"))
    root = cache_root(store.root)
    assert root == disk / "cache"
    with pytest.raises(WriteFailed, match=r"^disk full writing the training cache in .* free space, or set"):
        load_mapped(store.path(manifest.ref), manifest, root)
    assert list(root.iterdir()) == []


def test_cache_clear_command_deletes_the_caches_and_says_what_it_freed(store, version, capsys):
    manifest, folder = version
    root = cache_root(store.root)
    load_mapped(folder, manifest, root)
    assert pomdp_main(["datasets", "cache", "clear", "--store", str(store.root)]) == 0
    out = capsys.readouterr().out
    assert out.startswith("removed 1 cache folder (") and str(root) in out
    assert list(root.iterdir()) == []
    assert store.manifest(manifest.ref) == manifest  # the version itself is untouched
    assert_same_frames(load_mapped(folder, manifest, root), EpisodeTensors.from_folder(folder))
