"""``pomdp a2d --resume``: a stopped run continues after its last finished round, and no round's version
is published twice."""

import pytest

import methods.a2d.final as final
import methods.a2d.loop as loop
from methods.a2d.config import A2DConfig
from methods.a2d.loop import run_a2d
from pomdp_cli import main as pomdp_main
from pomdp_datasets.errors import BadInputError, InterruptedByUser
from pomdp_datasets.store import LocalStore
from tests.methods.test_a2d import tiny_a2d


def tiny(out) -> A2DConfig:
    """test_a2d's tiny run on Memory S7 (shorter failing episodes), with the final pass."""
    return tiny_a2d(out.parent, env="memory-s7", out=str(out), final_pass=True)


def stop_at_training(monkeypatch, call: int) -> None:
    """Make the ``call``-th training of the run (the rounds' and the final pass's) raise Ctrl-C's
    KeyboardInterrupt."""
    calls = []
    real = loop.train

    def train(*args, **kwargs):
        calls.append(1)
        if len(calls) == call:
            raise KeyboardInterrupt
        return real(*args, **kwargs)

    for module in (loop, final):
        monkeypatch.setattr(module, "train", train)


def test_resume_finishes_the_run_as_if_never_stopped(tmp_path, monkeypatch):
    whole = LocalStore(tmp_path / "whole")
    reference = run_a2d(tiny(tmp_path / "ref"), whole)
    store = LocalStore(tmp_path / "stopped")
    config = tiny(tmp_path / "run")
    stop_at_training(monkeypatch, 2)  # round 1 has published its version, not trained on it
    with pytest.raises(InterruptedByUser, match=r"round 1 .*rounds 0-0 are kept.*--resume"):
        run_a2d(config, store)
    assert store.versions(config.dataset_name) == ["r1", "r2"]
    with pytest.raises(BadInputError, match="--resume"):
        run_a2d(config, store)
    monkeypatch.undo()
    records = run_a2d(config, store, resume=True)
    assert store.versions(config.dataset_name) == ["r1", "r2"], "round 1 was published twice"
    assert [r["dataset"] for r in records] == [r["dataset"] for r in reference]
    for ref in (r["dataset"] for r in reference):
        assert store.manifest(ref).content_hash == whole.manifest(ref).content_hash
    assert (tmp_path / "run" / "final" / "model.safetensors").is_file()
    assert [r["eval"] for r in records] == [r["eval"] for r in reference]


def test_resume_after_the_rounds_runs_only_the_final_pass(tmp_path, monkeypatch):
    store = LocalStore(tmp_path / "store")
    config = tiny(tmp_path / "run")
    stop_at_training(monkeypatch, 3)  # both rounds done, the final pass stopped
    with pytest.raises(InterruptedByUser, match="final pass"):
        run_a2d(config, store)
    monkeypatch.undo()
    records = run_a2d(config, store, resume=True)
    assert len(records) == 2 and store.versions(config.dataset_name) == ["r1", "r2"]
    assert (tmp_path / "run" / "final.json").is_file()
    with pytest.raises(BadInputError, match="finished"):
        run_a2d(config, store)


def test_resume_refuses_other_settings_in_one_line(tmp_path, capsys):
    store = tmp_path / "store"
    args = [
        "a2d",
        "--env",
        "memory-s7",
        "--start",
        "aisle",
        "--rounds",
        "1",
        "--episodes",
        "4",
        "--epochs",
        "1",
    ]
    args += ["--eval-starts", "aisle", "--eval-episodes", "2", "--update-episodes", "2", "--no-final-pass"]
    args += [
        "--policy-arg",
        "lstm_hidden_dim=8",
        "--out",
        str(tmp_path / "run"),
        "--store",
        str(store),
        "--quiet",
    ]
    assert pomdp_main(args) == 0
    capsys.readouterr()
    assert pomdp_main([*args, "--resume", "--epochs", "2"]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "epochs 1 -> 2" in err[0]
