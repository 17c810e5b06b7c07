"""Pulls that meet a damaged cache or a full disk, and what a push publishes of the local machine."""

import pytest

from collect.cli import main as collect_main
from pomdp_cli import main as pomdp_main
from pomdp_datasets import hub, hub_pull
from pomdp_datasets.store import LocalStore
from tests.fixtures.hub import hub_offline
from tests.pomdp_datasets.test_hub import REPO, make_version


def poison_cache(hub_env) -> None:
    """Flip one byte of the cached data file's blob: what a download cut short or a bad disk leaves."""
    (link,) = hub_env.hub_cache.rglob("snapshots/*/data/chunk-000/file-000.parquet")
    blob = link.resolve()
    raw = bytearray(blob.read_bytes())
    raw[len(raw) // 2] ^= 0xFF
    blob.write_bytes(bytes(raw))


@pytest.fixture
def pushed(store, hub_env):
    manifest = make_version(store, 4, seed=0)
    assert hub.push(store, manifest.ref, REPO).status == "pushed"
    return manifest


def test_a_poisoned_cache_entry_is_evicted_and_downloaded_again(pushed, hub_env, tmp_path, capsys):
    hub_pull.pull(LocalStore(tmp_path / "first"), f"hub:{REPO}@r1")
    poison_cache(hub_env)
    second = tmp_path / "second"
    argv = ["datasets", "pull", f"hub:{REPO}@r1", "--store", str(second), "--quiet"]
    assert pomdp_main(argv) == 0, capsys.readouterr().err
    assert LocalStore(second).manifest("hub--pomdp--memory-demo@r1").content_hash == pushed.content_hash
    third = LocalStore(tmp_path / "third")
    with hub_offline():  # the cache holds good bytes again
        assert hub_pull.pull(third, f"hub:{REPO}@r1").content_hash == pushed.content_hash


def test_offline_a_poisoned_cache_entry_is_one_line_naming_the_folder(pushed, hub_env, tmp_path, capsys):
    hub_pull.pull(LocalStore(tmp_path / "first"), f"hub:{REPO}@r1")
    poison_cache(hub_env)
    (snapshot,) = hub_env.hub_cache.rglob("snapshots/*")
    capsys.readouterr()
    with hub_offline():
        code = pomdp_main(["datasets", "pull", f"hub:{REPO}@r1", "--store", str(tmp_path / "x"), "--quiet"])
    assert code == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert str(snapshot) in line and "delete that folder" in line and "modified" in line, line
    assert LocalStore(tmp_path / "x").names() == []


def test_a_full_disk_during_a_pull_says_so_and_names_the_cache(pushed, hub_env, tmp_path, small_disk, capsys):
    small_disk(0.02, at=hub_env.hub_cache)
    capsys.readouterr()
    code = pomdp_main(["datasets", "pull", f"hub:{REPO}@r1", "--store", str(tmp_path / "x"), "--quiet"])
    assert code == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert "disk full" in line and str(hub_env.hub_cache) in line and "reached" not in line, line
    assert LocalStore(tmp_path / "x").names() == []


def test_a_full_store_during_a_pull_says_so_and_keeps_nothing(pushed, hub_env, small_disk, capsys):
    store = small_disk(0.05) / "store"
    capsys.readouterr()
    assert pomdp_main(["datasets", "pull", f"hub:{REPO}@r1", "--store", str(store), "--quiet"]) == 1
    [line] = capsys.readouterr().err.strip().splitlines()
    assert "disk full writing the store" in line and str(store) in line, line
    assert LocalStore(store).names() == [] and list((store / ".staging").iterdir()) == []


def test_the_manifest_records_the_command_without_the_local_store_path(store, hub_env, capsys):
    argv = ["--env", "memory-s7", "--episodes", "2", "--quiet", "--store", str(store.root)]
    assert collect_main(argv) == 0
    ref = capsys.readouterr().out.strip().splitlines()[-1]
    command = store.manifest(ref).command
    assert str(store.root) not in " ".join(command) and "--store" not in command, command
    assert command[-3:] == ["--episodes", "2", "--quiet"], "the rest of the command is kept"
    hub.push(store, ref, REPO)
    published = hub.remote_versions(REPO)[0].manifest
    assert published is not None and str(store.root) not in published.to_json()
