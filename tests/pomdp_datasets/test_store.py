"""The local store: versions are allocated in order, published atomically, immutable, verifiable."""

import os
import stat
import threading

import pytest

from pomdp_cli import main as pomdp_main
from pomdp_datasets import schema
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.manifest import IntegrityError, Manifest
from pomdp_datasets.store import STAGING, LocalStore
from pomdp_datasets.v3_writer import V3Writer
from pomdp_datasets.verify import verify_folder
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


def writable(folder) -> None:
    """Undo a published version's read-only files, to damage them."""
    for path in folder.rglob("*"):
        if path.is_file():
            os.chmod(path, 0o644)


@pytest.mark.parametrize("extra", ["notes.txt", "data/chunk-000/more.parquet", "cache/x/y.bin"])
def test_verify_reports_an_extra_file_anywhere_in_the_version_with_the_integrity_code(
    store, make_episode, capsys, extra
):
    manifest = publish(store, make_episode(3))
    target = store.path(manifest.ref) / extra
    target.parent.mkdir(parents=True, exist_ok=True)
    target.write_text("not in the manifest")
    assert store.verify(manifest.ref) == [f"unexpected: {extra}"]
    assert pomdp_main(["datasets", "verify", manifest.ref, "--quiet"]) == IntegrityError.exit_code == 1
    out, err = capsys.readouterr()
    assert f"demo@r1: unexpected: {extra}" in out
    assert err.strip() == "pomdp: error: demo@r1 does not match its manifest (1 problem(s))"


def test_verify_shows_a_hashing_bar_on_stderr_unless_quiet(store, make_episode, capsys):
    publish(store, make_episode(3))
    monitors = [t for t in threading.enumerate() if type(t).__name__ == "TMonitor"]
    assert pomdp_main(["datasets", "verify", "demo@r1"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("demo@r1: ok, ") and "verify demo@r1" in err and "100%" in err
    assert pomdp_main(["datasets", "verify", "demo@r1", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert out.startswith("demo@r1: ok, ") and err == ""
    assert [t for t in threading.enumerate() if type(t).__name__ == "TMonitor"] == monitors


def break_manifest(folder) -> None:
    raw = (folder / "manifest.json").read_bytes()
    (folder / "manifest.json").write_bytes(raw[: len(raw) // 2])


def drop_info(folder) -> None:
    (folder / "meta/info.json").unlink()


def drop_manifest(folder) -> None:
    (folder / "manifest.json").unlink()


BROKEN = {
    "truncated-manifest": (break_manifest, "manifest.json is truncated or not a manifest"),
    "missing-info": (drop_info, "no meta/info.json"),
    "missing-manifest": (drop_manifest, "no manifest.json"),
}


def test_list_warns_about_each_unreadable_version_and_lists_the_rest(store, make_episode, capsys):
    for seed in range(4):
        publish(store, make_episode(3 + seed, seed=seed))
    publish(store, make_episode(3), name="other")
    for version, (damage, _) in zip(("r2", "r3", "r4"), BROKEN.values(), strict=True):
        writable(store.root / "demo" / version)
        damage(store.root / "demo" / version)
    assert pomdp_main(["datasets", "list"]) == 0
    out, err = capsys.readouterr()
    rows = {line.split()[0]: line.split() for line in out.splitlines()[1:]}
    assert rows["demo"][1:3] == ["r1", "r1"] and rows["demo"][7] == "3"  # r1: 3 frames
    assert rows["other"][1] == "r1"
    warnings = err.strip().splitlines()
    assert len(warnings) == 3 and "Traceback" not in err
    for line, version, (_, why) in zip(warnings, ("r2", "r3", "r4"), BROKEN.values(), strict=True):
        assert line.startswith(f"warning: demo@{version}: {why}")
        assert line.endswith(f"; run pomdp datasets verify demo@{version}")


@pytest.mark.parametrize("case", list(BROKEN), ids=list(BROKEN))
def test_an_unreadable_version_is_one_clean_line_in_verify_and_show(store, make_episode, capsys, case):
    publish(store, make_episode(3))
    folder = store.root / "demo" / "r1"
    writable(folder)
    damage, why = BROKEN[case]
    damage(folder)
    assert pomdp_main(["datasets", "verify", "demo@r1", "--quiet"]) == 1
    out, err = capsys.readouterr()
    expected = {"missing-info": "missing: meta/info.json", "missing-manifest": "missing manifest: "}
    assert expected.get(case, "unreadable manifest") in out + err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err
    code = pomdp_main(["datasets", "show", "demo@r1"])
    out, err = capsys.readouterr()
    assert "Traceback" not in err and len(err.strip().splitlines()) == 1
    if case == "missing-info":  # the manifest still reads: shown, with the warning
        assert code == 0 and "content hash" in out
        assert err.startswith(f"warning: demo@r1: {why}; run pomdp datasets verify demo@r1")
    else:
        assert code in (1, 2) and err.startswith("pomdp: error: ")
    assert pomdp_main(["datasets", "list"]) == 1  # versions there, none readable
    out, err = capsys.readouterr()
    assert err.splitlines()[0].startswith(f"warning: demo@r1: {why}")
    assert err.splitlines()[-1] == f"pomdp: error: no readable dataset versions in {store.root}"


def test_list_on_a_file_is_bad_input_and_a_missing_store_is_empty(tmp_path, capsys):
    blocker = tmp_path / "file"
    blocker.write_text("not a store")
    for path in (blocker, blocker / "store"):
        assert pomdp_main(["datasets", "list", "--store", str(path)]) == 2
        out, err = capsys.readouterr()
        assert out == "" and err.startswith("pomdp: error: store path ") and len(err.splitlines()) == 1
    assert pomdp_main(["datasets", "list", "--store", str(tmp_path / "new")]) == 0
    assert capsys.readouterr().out == f"no datasets in {tmp_path / 'new'} (the folder does not exist yet)\n"
