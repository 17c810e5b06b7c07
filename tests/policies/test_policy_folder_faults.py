"""A damaged policy folder is one line naming what is wrong (exit 2), for every command that loads one:
the checks live in ``policies.loading``, which ``pomdp eval``, a2d, PPO and the studies all use."""

import json
import shutil
from pathlib import Path

import pytest

import pomdp_cli
from collect.collector import CollectRequest, collect
from policies.loading import load_policy
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.store import LocalStore
from tests.policies.test_train_cli import TINY_ARGS


@pytest.fixture(scope="module")
def trained(tmp_path_factory) -> Path:
    """A real ``pomdp train`` final/ folder (LSTM, belief head on)."""
    root = tmp_path_factory.mktemp("trained")
    store = LocalStore(root / "store")
    ref = collect(
        CollectRequest(env="memory-s11", start="left_room", episodes=4, seed=0), store, progress=False
    )
    argv = ["train", "--policy", "lstm", "--dataset", ref.ref, "--epochs", "1", "--eval-every", "0"]
    argv += ["--out", str(root / "run"), "--store", str(store.root), "--quiet", *TINY_ARGS]
    assert pomdp_cli.main(argv) == 0
    return root / "run" / "final"


def edit_config(change):
    def edit(folder: Path) -> None:
        config = json.loads((folder / "config.json").read_text())
        change(config)
        (folder / "config.json").write_text(json.dumps(config))

    return edit


def write(name: str, content: bytes):
    return lambda folder: (folder / name).write_bytes(content)


def truncate(name: str, size: int):
    def edit(folder: Path) -> None:
        data = (folder / name).read_bytes()
        (folder / name).write_bytes(data[:size])

    return edit


# (edit of a good folder, texts the one line must contain)
DAMAGE = {
    "unknown-type": (edit_config(lambda c: c.update(type="pomdp_cnn")), ["'pomdp_cnn'", "pomdp_lstm"]),
    "other-encoders-type": (edit_config(lambda c: c.update(type="pomdp_single")), ["lstm_hidden_dim"]),
    "no-type": (edit_config(lambda c: c.pop("type")), ["policy type None", "pomdp_lstm"]),
    "config-not-json": (write("config.json", b'{"type": '), ["config.json", "cannot read"]),
    "belief-classes-unsorted": (
        edit_config(lambda c: c["belief"]["targets"][0].update(classes=[6, 5])),
        ["belief target", "[6, 5]"],
    ),
    # train_config.json's record of the targets is checked before the weights (which no longer fit).
    "belief-target-dropped": (
        edit_config(lambda c: c["belief"]["targets"].pop()),
        ["not the ones the policy was trained with"],
    ),
    "belief-target-moved-still-fits": (  # the shapes still fit: only the training record tells
        edit_config(lambda c: c["belief"]["targets"][0].update(index=c["belief"]["targets"][0]["index"] + 3)),
        ["not the ones the policy was trained with", "train_config.json"],
    ),
    "belief-target-unknown-field": (
        edit_config(lambda c: c["belief"]["targets"][0].update(weight=1)),
        ["belief target", "'weight'"],
    ),
    "belief-targets-not-a-list": (
        edit_config(lambda c: c["belief"].update(targets="cue")),
        ["belief.targets"],
    ),
    "weights-truncated": (truncate("model.safetensors", 500), ["model.safetensors", "damaged"]),
    "weights-random": (write("model.safetensors", bytes(range(256)) * 64), ["model.safetensors", "damaged"]),
    "weights-missing": (lambda folder: (folder / "model.safetensors").unlink(), ["model.safetensors"]),
    "weights-of-another-size": (edit_config(lambda c: c.update(feature_dim=32)), ["do not fit", "encoder"]),
    "run-description-not-json": (write("train_config.json", b'{"train": '), ["train_config.json"]),
    "run-description-a-list": (write("train_config.json", b"[1, 2]"), ["train_config.json", "JSON object"]),
    "run-description-bad-dataset": (
        write("train_config.json", b'{"dataset": "memory@r1"}'),
        ["train_config.json", "'dataset'"],
    ),
}


@pytest.mark.parametrize("case", DAMAGE, ids=list(DAMAGE))
def test_pomdp_eval_of_a_damaged_policy_folder_is_one_line(case, trained, tmp_path, capsys):
    damage, texts = DAMAGE[case]
    folder = tmp_path / "policy"
    shutil.copytree(trained, folder)
    damage(folder)
    before = {p.name: p.read_bytes() for p in folder.iterdir()}
    capsys.readouterr()
    argv = ["eval", "--policy", str(folder), "--env", "memory-s11", "--start", "left_room", "--episodes", "1"]
    assert pomdp_cli.main(argv) == 2
    out, err = capsys.readouterr()
    [line] = err.strip().splitlines()
    assert str(folder) in line and all(text in line for text in texts), line
    assert "Traceback" not in err and out == ""
    assert {p.name: p.read_bytes() for p in folder.iterdir()} == before, "nothing was written"


def test_the_undamaged_folder_loads(trained):
    assert type(load_policy(trained)).__name__ == "LstmPolicy"
    with pytest.raises(BadInputError, match="no policy folder"):
        load_policy(trained.parent / "nothing")
