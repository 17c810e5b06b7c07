"""The local store: versions are allocated in order, published atomically, immutable, verifiable."""

import os
import stat
import threading

import pytest

from pomdp_datasets import schema
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.manifest import Manifest, verify_folder
from pomdp_datasets.store import STAGING, LocalStore
from pomdp_datasets.v3_writer import V3Writer
from tests.fixtures.publish import publish_episodes


def publish(store: LocalStore, episode, name: str = "demo", version: str | None = None) -> Manifest:
    return publish_episodes(store, [episode], name, version=version)


def test_versions_are_allocated_in_order_and_resolve(store, make_episode):
    first = publish(store, make_episode(3, seed=1))
    second = publish(store, make_episode(4, seed=2))
    assert (first.version, second.version) == ("r1", "r2")
    assert store.versions("demo") == ["r1", "r2"]
    assert store.resolve("demo").version == "r2"
    assert store.path("demo@r1") == store.root / "demo" / "r1"
    assert store.names() == ["demo"]
    assert first.content_hash != second.content_hash


def test_published_files_are_read_only_and_verify(store, make_episode):
    manifest = publish(store, make_episode(3))
    folder = store.path(manifest.ref)
    data = folder / "data/chunk-000/file-000.parquet"
    assert not os.stat(data).st_mode & stat.S_IWUSR
    assert store.verify(manifest.ref) == []


def test_verify_names_modified_missing_and_unexpected_files(store, make_episode):
    manifest = publish(store, make_episode(3))
    folder = store.path(manifest.ref)
    data = folder / "data/chunk-000/file-000.parquet"
    os.chmod(data, 0o644)
    raw = bytearray(data.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    data.write_bytes(bytes(raw))
    (folder / "meta/tasks.parquet").unlink()
    (folder / "meta/extra.txt").write_text("x")
    problems = verify_folder(folder)
    assert "modified: data/chunk-000/file-000.parquet (sha256 differs from the manifest)" in problems
    assert "missing: meta/tasks.parquet" in problems
    assert "unexpected: meta/extra.txt" in problems


def test_publishing_an_existing_version_is_refused_and_keeps_it(store, make_episode):
    original = publish(store, make_episode(3, seed=1), version="r1")
    with pytest.raises(PomdpError, match="already published"):
        publish(store, make_episode(5, seed=2), version="r1")
    assert store.manifest("demo@r1").content_hash == original.content_hash
    assert store.verify("demo@r1") == []
    assert list((store.root / STAGING).iterdir()) == []


def test_failed_collection_leaves_nothing_visible(store, make_episode):
    with pytest.raises(RuntimeError), store.staging() as staged:
        V3Writer(staged, schema.episode_features(11, 11)).add([make_episode(3)])
        raise RuntimeError("killed mid-write")
    assert store.names() == []
    assert list((store.root / STAGING).iterdir()) == []


def test_concurrent_publishers_get_distinct_versions(store, make_episode):
    results, errors = [], []

    def worker(seed: int) -> None:
        try:
            results.append(publish(store, make_episode(3, seed=seed)).version)
        except Exception as err:  # noqa: BLE001 - surfaced by the assertion below
            errors.append(err)

    threads = [threading.Thread(target=worker, args=(seed,)) for seed in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert errors == []
    assert sorted(results) == ["r1", "r2", "r3", "r4"]
    assert all(store.verify(f"demo@{v}") == [] for v in results)


@pytest.mark.parametrize("ref", ["nothing", "demo@r9"], ids=["unknown-name", "unknown-version"])
def test_resolving_what_is_not_there_names_it_and_the_choices(store, make_episode, ref):
    publish(store, make_episode(3))
    with pytest.raises(BadInputError) as err:
        store.resolve(ref)
    message = str(err.value)
    assert ref.partition("@")[2] in message or "nothing" in message
    assert "demo" in message or "r1" in message


def test_unwritable_store_is_a_bad_input_naming_the_path(tmp_path):
    blocker = tmp_path / "file"
    blocker.write_text("not a folder")
    with pytest.raises(BadInputError, match="cannot be written") as err:
        LocalStore(blocker / "store").check_writable()
    assert str(blocker / "store") in str(err.value)
