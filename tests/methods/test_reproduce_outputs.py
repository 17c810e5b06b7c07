"""A study run without ``--out`` writes under ``outputs/``, never into the committed ``results/``, and its
dataset has a name of its own, so a workflow's ``NAME`` (= latest) is never the study's version."""

from collect.collector import CollectRequest, collect
from pomdp_cli import main
from tests.methods.test_reproduce import TINY_ARGS


def test_reproduce_without_out_writes_under_outputs_and_leaves_latest_alone(store, tmp_path, monkeypatch):
    mine = collect(CollectRequest(env="doorkey-8x8", episodes=3, seed=9), store, progress=False)
    work = tmp_path / "checkout"
    work.mkdir()
    monkeypatch.chdir(work)
    argv = ["reproduce", "encoders", "--task", "doorkey-8x8", "--seeds", "1", "--episodes", "6"]
    argv += ["--epochs", "1", "--eval-episodes", "2", "--encoders", "single", *TINY_ARGS]
    assert main(argv) == 0
    assert (work / "outputs" / "reproduce" / "encoders-doorkey-8x8" / "table.md").is_file()
    assert (work / "outputs" / "reproduce" / "runs" / "encoders-doorkey-8x8" / "single-s0").is_dir()
    assert sorted(p.name for p in work.iterdir()) == ["outputs"], "nothing outside outputs/"
    assert store.resolve("doorkey-8x8-dp-default").version == mine.version, "the user's latest is unchanged"
    assert store.versions("doorkey-8x8-dp-default-study") == ["r1"]
