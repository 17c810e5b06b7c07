"""A version is pinned whole: an edited manifest field fails `verify` and is refused by list, show, push and
train; a manifest written before manifest hashes still loads, its counts and place still checked."""

import json

import pytest

from pomdp_datasets.manifest import MANIFEST_FILE
from tests.fixtures.commands import TINY_TRAIN, collected, run

EDITS = {
    "name": "other",
    "version": "r7",
    "env": "memory-s7",
    "start": "aisle",
    "episodes": 99,
    "success_rate": 0.25,
}


def edit_manifest(folder, drop_hash: bool = False, **fields) -> None:
    """Rewrite a published manifest by hand, its own hash left as it was (or removed: an older manifest)."""
    path = folder / MANIFEST_FILE
    data = json.loads(path.read_text())
    data.update(fields)
    if drop_hash:
        data.pop("manifest_hash")
    path.chmod(0o644)
    path.write_text(json.dumps(data, indent=2))


@pytest.mark.parametrize("field", list(EDITS), ids=list(EDITS))
def test_an_edited_field_fails_verify_and_every_consumer_refuses_it(capsys, store, hub_env, tmp_path, field):
    ref = collected(capsys, "demo")
    edit_manifest(store.root / "demo" / "r1", **{field: EDITS[field]})

    code, out, err = run(capsys, "datasets", "verify", ref, "--quiet")
    assert code == 1 and "manifest: its fields were edited" in out and "Traceback" not in err
    code, out, err = run(capsys, "datasets", "list")
    assert "demo" not in out and f"warning: {ref}: its manifest cannot be trusted" in err
    for argv in (
        ("datasets", "show", ref),
        ("datasets", "push", ref, "--repo", "pomdp/demo", "--quiet"),
        ("train", "--policy", "lstm", "--dataset", ref, "--out", str(tmp_path / "run"), *TINY_TRAIN),
    ):
        code, out, err = run(capsys, *argv)
        assert code == 1, argv
        assert "its fields were edited" in err and len(err.strip().splitlines()) == 1, argv
        assert "Traceback" not in err
    assert not (tmp_path / "run" / "final").exists()
    assert "pomdp/demo" not in {repo_id for _, repo_id in hub_env.server.repos}


def test_a_manifest_without_its_own_hash_still_loads_and_says_its_fields_are_not_pinned(capsys, store):
    ref = collected(capsys, "demo")
    edit_manifest(store.root / "demo" / "r1", drop_hash=True)
    code, out, _ = run(capsys, "datasets", "verify", ref, "--quiet")
    assert code == 0 and out.startswith(f"{ref}: ok") and "fields are not pinned" in out
    code, out, _ = run(capsys, "datasets", "list")
    assert code == 0 and "demo" in out
    assert store.manifest(ref).episodes == 4


@pytest.mark.parametrize(
    ("fields", "expected"),
    [
        ({"name": "other"}, "manifest: name 'other', but it is stored as demo@r1"),
        ({"version": "r2"}, "manifest: version 'r2', but it is stored as demo@r1"),
        ({"episodes": 5}, "manifest: 5 episodes, but meta/info.json has 4"),
        ({"frames": 3}, "manifest: 3 frames, but meta/info.json has"),
    ],
    ids=["name", "version", "episodes", "frames"],
)
def test_an_older_manifest_is_still_checked_against_its_folder_and_meta(capsys, store, fields, expected):
    ref = collected(capsys, "demo")
    edit_manifest(store.root / "demo" / "r1", drop_hash=True, **fields)
    code, out, err = run(capsys, "datasets", "verify", ref, "--quiet")
    assert code == 1 and expected in out and "Traceback" not in err
    code, _, err = run(capsys, "datasets", "show", ref)
    assert code == 1 and expected in err
