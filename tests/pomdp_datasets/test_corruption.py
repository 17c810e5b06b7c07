"""Every kind of damage to a stored version is found by `verify` and by loading, naming the file."""

import json
import os

import pytest

from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import IntegrityError

DATA = "data/chunk-000/file-000.parquet"


def flip_byte(folder, rel):
    path = folder / rel
    raw = bytearray(path.read_bytes())
    raw[len(raw) // 3] ^= 0x01
    path.write_bytes(bytes(raw))


def truncate(folder, rel):
    path = folder / rel
    path.write_bytes(path.read_bytes()[:-100])


def remove(folder, rel):
    (folder / rel).unlink()


def edit_manifest(folder, rel):
    manifest = json.loads((folder / "manifest.json").read_text())
    manifest["files"][rel]["sha256"] = "0" * 64
    (folder / "manifest.json").write_text(json.dumps(manifest))


DAMAGE = {
    "flipped-byte": (flip_byte, DATA, f"modified: {DATA}"),
    "truncated-parquet": (truncate, DATA, f"modified: {DATA}"),
    "missing-file": (remove, "meta/info.json", "missing: meta/info.json"),
    "missing-data": (remove, DATA, f"missing: {DATA}"),
    "edited-manifest": (edit_manifest, DATA, "manifest: content hash"),
    "flipped-stats": (flip_byte, "meta/stats.json", "modified: meta/stats.json"),
}


@pytest.mark.parametrize("case", list(DAMAGE), ids=list(DAMAGE))
def test_damage_is_detected_by_verify_and_by_loading(store, capsys, case):
    manifest = collect(CollectRequest(env="memory-s11", episodes=6, name="demo"), store, progress=False)
    folder = store.path(manifest.ref)
    for path in [folder / "manifest.json", *folder.rglob("*")]:
        if path.is_file():
            os.chmod(path, 0o644)
    damage, rel, expected = DAMAGE[case]
    damage(folder, rel)
    assert pomdp_main(["datasets", "verify", "demo@r1"]) == 1
    out, err = capsys.readouterr()
    assert expected in out
    assert "does not match its manifest" in err and "Traceback" not in err
    with pytest.raises(IntegrityError, match=expected.split(" (")[0]):
        EpisodeTensors.from_store("demo@r1", store)
