"""``pomdp datasets delete`` and ``datasets list --json``: real collections, the real CLI."""

import json
import os

import pytest

from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from pomdp_datasets import delete as delete_module
from pomdp_datasets.delete import TRASH
from pomdp_datasets.store import LocalStore

TINY = {"env": "memory-s7", "start": "left_room", "episodes": 4}


def collect_tiny(store: LocalStore, seed: int, parent: str | None = None) -> str:
    return collect(CollectRequest(**TINY, seed=seed, parent=parent), store, progress=False).ref


def run(capsys, *argv: str) -> tuple[int, str, str]:
    code = pomdp_main(["datasets", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_delete_asks_for_yes_and_then_removes_the_version_whole(capsys, store):
    first, second = collect_tiny(store, 0), collect_tiny(store, 1)
    code, _, err = run(capsys, "delete", second)
    assert code == 2 and "add --yes" in err and store.versions("memory-s7-dp-left_room") == ["r1", "r2"]
    code, out, _ = run(capsys, "delete", second, "--yes")
    assert code == 0 and f"deleted {second}" in out
    assert store.versions("memory-s7-dp-left_room") == ["r1"] and store.verify(first) == []
    assert not (store.root / "memory-s7-dp-left_room" / "r2").exists()
    assert list((store.root / TRASH).iterdir()) == []


def test_a_deleted_number_is_never_given_again(capsys, store):
    collect_tiny(store, 0)
    deleted = collect_tiny(store, 1)
    deleted_hash = store.manifest(deleted).content_hash
    assert run(capsys, "delete", deleted, "--yes")[0] == 0
    again = collect_tiny(store, 2)
    assert again == "memory-s7-dp-left_room@r3" and store.manifest(again).content_hash != deleted_hash


@pytest.mark.parametrize(
    "argv, why",
    [
        (
            ["delete", "memory-s7-dp-left_room", "--yes"],
            "give the version to delete: memory-s7-dp-left_room@rN",
        ),
        (["delete", "memory-s7-dp-left_room@r9", "--yes"], "no version 'r9'"),
        (["delete", "hub:org/repo@r1", "--yes"], "Hub ref"),
    ],
    ids=["no-version", "unknown-version", "hub-ref"],
)
def test_refused_refs_are_one_line_and_delete_nothing(capsys, store, argv, why):
    ref = collect_tiny(store, 0)
    code, out, err = run(capsys, *argv)
    assert code == 2 and why in err and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert store.verify(ref) == []


def test_a_parent_is_kept_unless_forced(capsys, store):
    parent = collect_tiny(store, 0)
    child = collect_tiny(store, 1, parent=parent)
    code, _, err = run(capsys, "delete", parent, "--yes")
    assert code == 2 and f"{parent} is the parent of {child}" in err and "--force" in err
    assert store.verify(parent) == []
    assert run(capsys, "delete", parent, "--yes", "--force")[0] == 0
    assert store.versions("memory-s7-dp-left_room") == ["r2"] and store.manifest(child).parent == parent


def test_a_delete_stopped_after_its_rename_leaves_no_half_version(capsys, store, monkeypatch):
    keep, gone = collect_tiny(store, 0), collect_tiny(store, 1)

    def stopped(path, ignore_errors=False):
        raise KeyboardInterrupt

    with monkeypatch.context() as patched, pytest.raises(KeyboardInterrupt):
        patched.setattr(delete_module.shutil, "rmtree", stopped)
        delete_module.delete_version(store, gone)
    # The version is gone as a whole: not listed, not resolvable, its bytes only in the trash.
    assert store.versions("memory-s7-dp-left_room") == ["r1"]
    assert len(os.listdir(store.root / TRASH)) == 1
    code, out, _ = run(capsys, "list", "--json")
    listed = json.loads(out)
    assert code == 0 and [v["ref"] for d in listed["datasets"] for v in d["versions"]] == [keep]
    # The next delete empties what the stopped one left.
    collect_tiny(store, 2)
    assert run(capsys, "delete", "memory-s7-dp-left_room@r3", "--yes")[0] == 0
    assert os.listdir(store.root / TRASH) == []


def test_list_json_holds_every_version_with_its_hashes_and_root(capsys, store):
    first, second = collect_tiny(store, 0), collect_tiny(store, 1)
    code, out, _ = run(capsys, "list", "--json")
    listed = json.loads(out)
    assert code == 0 and listed["store"] == str(store.root) and listed["unreadable"] == []
    (dataset,) = listed["datasets"]
    assert dataset["name"] == "memory-s7-dp-left_room" and dataset["latest"] == second
    for row, ref in zip(dataset["versions"], (first, second), strict=True):
        manifest = store.manifest(ref)
        assert row["ref"] == ref and row["root"] == str(store.path(ref))
        assert (row["content_hash"], row["data_hash"], row["episodes"]) == (
            manifest.content_hash,
            manifest.data_hash,
            manifest.episodes,
        )


def test_list_json_of_an_empty_store(capsys, tmp_path):
    code, out, _ = run(capsys, "list", "--json", "--store", str(tmp_path / "none"))
    assert code == 0 and json.loads(out) == {
        "store": str(tmp_path / "none"),
        "datasets": [],
        "unreadable": [],
    }
