"""The data hash stays with the decoded data across encodings; verify and diff tell data from bytes apart."""

import hashlib
import json
from dataclasses import replace

import numpy as np
import pytest
from lerobot.datasets.lerobot_dataset import LeRobotDataset

from pomdp_cli import main as pomdp_main
from pomdp_datasets import v3_writer
from pomdp_datasets.data_hash import DataHasher
from pomdp_datasets.manifest import MANIFEST_FILE, IntegrityError
from pomdp_datasets.verify import folder_data_hash, verify_folder
from tests.fixtures.publish import publish_episodes, reencode


@pytest.fixture
def episodes(make_episode):
    return [make_episode(length, seed=i) for i, length in enumerate([4, 1, 7, 3, 5])]


def test_the_data_hash_is_the_documented_digest_of_what_lerobot_decodes(store, episodes):
    manifest = publish_episodes(store, episodes)
    dataset = LeRobotDataset("local/demo", root=store.path(manifest.ref))
    frames = dataset.hf_dataset.with_format("numpy")
    lines = []
    for key in sorted(dataset.meta.features):
        feature = dataset.meta.features[key]
        values = np.ascontiguousarray(frames[key], dtype=np.dtype(feature["dtype"]).newbyteorder("<"))
        digest = hashlib.sha256(values.view(np.uint8).reshape(-1)).hexdigest()
        lines.append(f"{key} {feature['dtype']} {json.dumps(list(feature['shape']))} {digest}\n")
    tasks = dataset.meta.tasks.sort_values("task_index")
    lines += [f"task {i} {json.dumps(task)}\n" for i, task in enumerate(tasks.index)]
    assert manifest.data_hash == "sha256:" + hashlib.sha256("".join(lines).encode()).hexdigest()


@pytest.mark.parametrize("files", [1, 5], ids=["one-file", "a-file-an-episode"])
def test_the_writers_hash_is_the_hash_of_its_decoded_files(store, episodes, files, monkeypatch):
    if files > 1:
        monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 1)
    manifest = publish_episodes(store, episodes, data_files_size_in_mb=1e-6 if files > 1 else 100)
    assert len(list(store.path(manifest.ref).glob("data/chunk-000/*.parquet"))) == files
    assert manifest.data_hash == folder_data_hash(store.path(manifest.ref))


def test_a_hasher_fed_in_any_batches_gives_one_hash(episodes):
    features = {"a": {"dtype": "int64", "shape": [1]}, "b": {"dtype": "bool", "shape": [2]}}
    a, b = np.arange(6), np.arange(12).reshape(6, 2) % 3 == 0
    whole, parts = DataHasher(features), DataHasher(features)
    whole.update({"a": a, "b": b})
    parts.update({"a": a[:1], "b": b[:1]})
    parts.update({"a": a[1:].astype(np.int32), "b": b[1:]})  # another dtype in: the declared one hashed
    assert whole.hexdigest(["go"]) == parts.hexdigest(["go"]) != whole.hexdigest(["stay"])
    with pytest.raises(ValueError, match=r"\['b'\]"):
        whole.update({"a": a})


def test_other_writer_settings_keep_the_data_hash_and_diff_says_so(store, episodes, monkeypatch, capsys):
    first = publish_episodes(store, episodes)
    monkeypatch.setattr(v3_writer, "WRITE_BATCH_EPISODES", 2)
    second = publish_episodes(store, episodes, data_files_size_in_mb=1e-6)
    assert len(list(store.path(second.ref).glob("data/chunk-000/*.parquet"))) > 1
    assert second.content_hash != first.content_hash
    assert second.data_hash == first.data_hash and first.data_hash.startswith("sha256:")
    assert pomdp_main(["datasets", "diff", first.ref, second.ref]) == 0
    out = capsys.readouterr().out
    assert "same data, different encoding" in out
    assert "content_hash:" in out and "data_hash:" not in out


def test_a_reencoded_copy_publishes_and_verifies_with_the_same_data_hash(store, episodes, capsys):
    original = publish_episodes(store, episodes)
    with store.staging() as staged:
        reencode(store.path(original.ref), staged)
        copy = store.publish(staged, lambda v: replace(original, name="demo-copy", version=v))
    assert copy.content_hash != original.content_hash and copy.data_hash == original.data_hash
    assert pomdp_main(["datasets", "verify", copy.ref, "--quiet"]) == 0
    assert f"data {original.data_hash}" in capsys.readouterr().out


def test_verify_names_files_that_decode_to_other_data_than_the_manifest_says(store, episodes):
    original = publish_episodes(store, episodes)
    with store.staging() as staged:
        reencode(store.path(original.ref), staged, change_action=True)
        changed = store.publish(staged, lambda v: replace(original, name="demo-copy", version=v))
    decoded = folder_data_hash(store.path(changed.ref))
    assert decoded != original.data_hash
    assert verify_folder(store.path(changed.ref)) == [
        f"data: data hash {original.data_hash} does not match the decoded data ({decoded})"
    ]


def test_verify_names_a_data_hash_its_files_do_not_decode_to(store, episodes, capsys):
    manifest = publish_episodes(store, episodes)
    folder = store.path(manifest.ref)
    edited = replace(manifest, data_hash="sha256:" + "0" * 64)
    edited.pin()  # a manifest written with a wrong data hash, not one edited after (its own hash finds that)
    (folder / MANIFEST_FILE).chmod(0o644)
    (folder / MANIFEST_FILE).write_text(edited.to_json())
    assert pomdp_main(["datasets", "verify", manifest.ref, "--quiet"]) == IntegrityError.exit_code
    assert f"data hash {edited.data_hash} does not match the decoded data ({manifest.data_hash})" in (
        capsys.readouterr().out
    )
    assert folder_data_hash(folder) == manifest.data_hash
