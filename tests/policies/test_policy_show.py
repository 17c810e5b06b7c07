"""``pomdp policy show``: what a trained folder says it was trained on, read from its own files."""

import json
import shutil

import pytest

from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from tests.policies.test_train_cli import TINY_ARGS


@pytest.fixture
def trained(store, tmp_path):
    """A tiny LSTM run's final/ folder and the manifest of the version it was trained on."""
    manifest = collect(
        CollectRequest(env="memory-s7", start="left_room", episodes=4, seed=0), store, progress=False
    )
    out = tmp_path / "run"
    argv = ["train", "--policy", "lstm", "--dataset", manifest.ref, "--epochs", "1", "--eval-every", "0"]
    assert pomdp_main([*argv, "--out", str(out), "--quiet", *TINY_ARGS]) == 0
    return out / "final", manifest


def show(capsys, *argv: str) -> tuple[int, str, str]:
    code = pomdp_main(["policy", "show", *argv])
    out, err = capsys.readouterr()
    return code, out, err


def test_show_names_the_dataset_version_its_hashes_training_and_belief(capsys, trained):
    final, manifest = trained
    capsys.readouterr()
    code, out, _ = show(capsys, str(final), "--json")
    shown = json.loads(out)
    assert code == 0 and shown["type"] == "pomdp_lstm"
    dataset = shown["dataset"]
    assert (dataset["ref"], dataset["content_hash"], dataset["data_hash"]) == (
        manifest.ref,
        manifest.content_hash,
        manifest.data_hash,
    )
    assert shown["training"]["epochs"] == 1 and shown["training"]["policy"] == "lstm"
    config = json.loads((final / "config.json").read_text())
    assert shown["belief"]["weight"] == config["belief"]["weight"] > 0
    assert shown["belief"]["targets"] == [t["name"] for t in config["belief"]["targets"]] != []
    assert "targets" not in shown["policy_config"]["belief"]
    assert shown["metrics"]["epoch"] == 1 and shown["card"] == str(final / "README.md")
    assert shown["policy_config"]["lstm_hidden_dim"] == config["lstm_hidden_dim"]
    code, text, _ = show(capsys, str(final))
    assert code == 0 and manifest.ref in text and manifest.content_hash in text and "agent.x" in text


def test_a_folder_without_training_record_still_shows_its_config(capsys, trained, tmp_path):
    copy = tmp_path / "copy"
    shutil.copytree(trained[0], copy)
    (copy / "train_config.json").unlink()
    capsys.readouterr()
    code, out, _ = show(capsys, str(copy), "--json")
    shown = json.loads(out)
    assert code == 0 and shown["type"] == "pomdp_lstm" and shown["dataset"] is None
    code, text, _ = show(capsys, str(copy))
    assert code == 0 and "not written by pomdp train" in text


@pytest.mark.parametrize("what", ["missing", "no-config"], ids=["missing", "no-config"])
def test_not_a_policy_folder_is_one_line_exit_2(capsys, tmp_path, what):
    path = tmp_path / "nothing"
    if what == "no-config":
        path.mkdir()
    code, out, err = show(capsys, str(path))
    assert code == 2 and out == "" and len(err.strip().splitlines()) == 1 and str(path) in err
