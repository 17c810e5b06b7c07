"""Every consumer checks the data hash: a version whose files match its manifest but decode to other data
than its data hash pins is refused by verify, push, export, view and `pomdp train` alike, in one line."""

from dataclasses import replace

import pytest

from pomdp_cli import main as pomdp_main
from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.manifest import IntegrityError
from tests.fixtures.commands import TINY_TRAIN, collected
from tests.fixtures.publish import reencode


@pytest.fixture
def stale(capsys, store) -> str:
    """``stale@r1``: demo@r1's files with one action changed, published with demo@r1's data hash, so every
    file matches the manifest (and the manifest its own hash) but the decoded data does not."""
    original = store.manifest(collected(capsys, "demo"))
    with store.staging() as staged:
        reencode(store.path(original.ref), staged, change_action=True)
        manifest = store.publish(staged, lambda v: replace(original, name="stale", version=v))
    assert manifest.data_hash == original.data_hash
    return manifest.ref


def test_every_consumer_refuses_data_that_is_not_what_its_data_hash_pins(capsys, tmp_path, hub_env, stale):
    expected = "data: data hash"
    for argv in (
        ["datasets", "push", stale, "--repo", "pomdp/stale", "--quiet"],
        ["datasets", "export", stale, "--out", str(tmp_path / "minari"), "--quiet"],
        ["datasets", "view", stale, "--gif", str(tmp_path / "episode.gif")],
        ["train", "--policy", "lstm", "--dataset", stale, "--out", str(tmp_path / "run"), *TINY_TRAIN],
    ):
        assert pomdp_main(argv) == 1, argv
        _, err = capsys.readouterr()
        assert expected in err and "does not match the decoded data" in err, argv
        assert err.count("\n") == 1 and "Traceback" not in err, argv
    assert pomdp_main(["datasets", "verify", stale, "--quiet"]) == 1
    assert expected in capsys.readouterr().out
    assert not (tmp_path / "episode.gif").exists() and not list((tmp_path / "minari").rglob("*.json"))
    assert not (tmp_path / "run" / "final").exists()
    assert not hub_env.server.repos.get(("dataset", "pomdp/stale"))


def test_the_loader_checks_the_data_hash_on_the_columns_it_decoded(store, stale):
    with pytest.raises(IntegrityError, match="does not match the decoded data"):
        EpisodeTensors.from_store(stale, store)
    assert EpisodeTensors.from_store("demo@r1", store).num_episodes == 4
