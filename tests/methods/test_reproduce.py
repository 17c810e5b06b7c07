"""``pomdp reproduce encoders`` end to end at a tiny size, and its dataset reuse."""

import json

from collect.collector import CollectRequest, collect
from methods.reproduce.study import EncoderStudy, dataset_request, find_dataset
from policies.common.configuration_belief import DEFAULT_BELIEF_WEIGHT
from pomdp_cli import main

TINY_ARGS = [
    "--policy-arg", "feature_dim=16",
    "--policy-arg", "cnn_channels=4",
    "--policy-arg", "head_hidden_dim=16",
]  # fmt: skip


def test_reproduce_encoders_end_to_end(store, tmp_path, capsys):
    out, runs = tmp_path / "results", tmp_path / "runs"
    argv = ["reproduce", "encoders", "--task", "doorkey-8x8", "--seeds", "1", "--episodes", "10"]
    argv += ["--epochs", "1", "--eval-episodes", "3", "--out", str(out), "--runs-root", str(runs), *TINY_ARGS]
    assert main(argv) == 0
    for name in ("table.md", "summary.json", "curves.csv", "curves.png", "success_vs_epoch.png"):
        assert (out / name).is_file(), name
    summary = json.loads((out / "summary.json").read_text())
    assert list(summary["encoders"]) == ["single", "framestack", "lstm", "transformer"]
    assert summary["dataset"]["episodes"] == 10 and not summary["dataset"]["reused"]
    table = (out / "table.md").read_text()
    assert summary["dataset"]["content_hash"] in table and "pomdp train --policy lstm" in table
    assert summary["dataset"]["data_hash"] in table
    assert (out / "runs" / "transformer-s0" / "log.jsonl").is_file()
    # A second run reuses the dataset version and the finished runs.
    capsys.readouterr()
    trained = (runs / "lstm-s0" / "log.jsonl").stat().st_mtime_ns
    assert main(argv) == 0
    assert (runs / "lstm-s0" / "log.jsonl").stat().st_mtime_ns == trained
    again = json.loads((out / "summary.json").read_text())
    assert again["dataset"]["reused"] and again["dataset"]["ref"] == summary["dataset"]["ref"]
    assert store.versions("doorkey-8x8-dp-default") == ["r1"]


def test_find_dataset_matches_exact_parameters(store):
    study = EncoderStudy(task="memory-s11", episodes=4).resolved()
    assert find_dataset(dataset_request(study), store) is None
    made = collect(CollectRequest(env="memory-s11", start="left_room", episodes=4), store, progress=False)
    assert find_dataset(dataset_request(study), store).ref == made.ref
    other = EncoderStudy(task="memory-s11", episodes=5).resolved()
    assert find_dataset(dataset_request(other), store) is None


def test_parallel_jobs_train_the_same_runs(store, tmp_path):
    argv = ["reproduce", "encoders", "--task", "doorkey-8x8", "--seeds", "1", "--episodes", "6"]
    argv += ["--epochs", "2", "--eval-every", "1", "--eval-episodes", "2", *TINY_ARGS]
    logs = {}
    for jobs in (1, 2):
        runs = tmp_path / f"runs-{jobs}"
        extra = ["--jobs", str(jobs), "--out", str(tmp_path / f"out-{jobs}"), "--runs-root", str(runs)]
        assert main([*argv, *extra]) == 0
        logs[jobs] = {
            encoder: [
                {k: v for k, v in json.loads(line).items() if "time" not in k and "per_s" not in k}
                for line in (runs / f"{encoder}-s0" / "log.jsonl").read_text().splitlines()
            ]
            for encoder in ("single", "framestack", "lstm", "transformer")
        }
    assert logs[2] == logs[1]
    assert all(len(records) == 2 for records in logs[1].values())


def test_cue_window_shows_why_a_5_frame_stack_fails_on_s11_but_not_s7(store):
    from eval.cue_window import cue_window

    shares = {}
    for env in ("memory-s11", "memory-s7"):
        made = collect(CollectRequest(env=env, start="left_room", episodes=40), store, progress=False)
        window = cue_window(made, store)["cue_window"]
        assert window["frames_needed"]["n"] == 40  # the cue is seen, and a decision made, in every episode
        shares[env] = window["share_stack_sees_cue"]
        by_k = window["share_by_stack_size"]
        assert (
            by_k[5] == shares[env] and list(by_k.values()) == sorted(by_k.values()) and by_k[max(by_k)] == 1
        )
        assert "| 5 |" in window["text"]
    assert shares["memory-s11"] == 0.0 and shares["memory-s7"] > 0.5


def test_reproduce_belief_compares_the_arms_and_probes_the_heads(store, tmp_path):
    out = tmp_path / "belief"
    argv = ["reproduce", "belief", "--task", "memory-s11", "--encoders", "single", "lstm", "--seeds", "1"]
    argv += ["--episodes", "8", "--epochs", "2", "--plain-epochs", "1", "--eval-every", "1"]
    argv += ["--eval-episodes", "2", "--probe-episodes", "3", "--out", str(out)]
    argv += ["--runs-root", str(tmp_path / "runs"), *TINY_ARGS]
    assert main(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    plain, belief = (summary["arms"][arm]["summary"] for arm in ("plain", "belief"))
    assert plain["study"]["belief_weight"] == 0 and plain["study"]["epochs"] == 1
    assert belief["study"]["belief_weight"] == DEFAULT_BELIEF_WEIGHT and belief["study"]["epochs"] == 2
    assert plain["dataset"]["content_hash"] == belief["dataset"]["content_hash"]  # one version, both arms
    for arm in ("plain", "belief"):
        assert (out / arm / "table.md").is_file() and (out / arm / "runs" / "lstm-s0" / "log.jsonl").is_file()
    plain_run = json.loads((tmp_path / "runs" / "plain" / "lstm-s0" / "final" / "config.json").read_text())
    assert plain_run["belief"]["weight"] == 0 and plain_run["belief"]["targets"] is None
    belief_run = json.loads((tmp_path / "runs" / "belief" / "lstm-s0" / "final" / "config.json").read_text())
    assert belief_run["belief"]["weight"] == DEFAULT_BELIEF_WEIGHT and belief_run["belief"]["targets"]
    probe = summary["probe"]["runs"]["lstm"][0]
    assert probe["episodes"] == 3 and summary["probe"]["dataset"] == "memory-s11-dp-left_room-probe@r1"
    cue = probe["targets"]["cell(1,4).object"]
    assert cue["before_seen"]["steps"] == 0  # from the start room the cue is in the first view
    assert cue["after_seen"]["steps"] == cue["all"]["steps"] == probe["steps"]
    choice = probe["targets"]["cell(9,3).object"]
    assert choice["before_seen"]["steps"] > 0 and choice["at_decision"]["steps"] == 3
    table = (out / "table.md").read_text()
    assert (
        "| lstm | plain BC | 1 |" in table and f"| lstm | belief (w={DEFAULT_BELIEF_WEIGHT:g}) | 2 |" in table
    )
    assert "`cell(1,4).object`" in table and (out / "curves.png").is_file()
