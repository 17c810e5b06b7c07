"""``pomdp a2d``'s final pass: the policy to deploy, trained by behaviour cloning on the last round's data."""

import json

import pomdp_cli
from policies.loading import load_policy
from pomdp_datasets.store import LocalStore

DATASET = "memory-s11-a2d-aisle@r1"


def a2d(capsys, tmp_path, *extra: str) -> tuple[int, list[str], str]:
    """A tiny ``pomdp a2d`` run (1 round, 6 episodes, 1 epoch, 2 evaluation and 2 update episodes)."""
    argv = ["a2d", "--env", "memory-s11", "--start", "aisle", "--rounds", "1", "--episodes", "6"]
    argv += ["--epochs", "1", "--eval-starts", "aisle", "--eval-episodes", "2", "--update-episodes", "2"]
    for arg in ("lstm_hidden_dim=16", "feature_dim=16", "head_hidden_dim=16"):
        argv += ["--policy-arg", arg]
    argv += ["--out", str(tmp_path / "out"), "--store", str(tmp_path / "store"), "--quiet", *extra]
    code = pomdp_cli.main(argv)
    out, err = capsys.readouterr()
    return code, out.splitlines(), err


def test_the_final_pass_trains_the_policy_to_deploy_on_the_last_rounds_data(capsys, tmp_path):
    code, lines, err = a2d(capsys, tmp_path)
    assert code == 0, err
    out = tmp_path / "out"
    final = json.loads((out / "final.json").read_text())
    assert final["dataset"] == DATASET == lines[-1]  # the last round's version, printed last
    assert final["policy"] == str(out / "final") and final["training_run"] == str(out / "final-bc")
    assert final["epochs"] == 1 and list(final["eval"]) == ["aisle"]
    assert final["eval"]["aisle"]["episodes"] == 2 and 0 <= final["eval"]["aisle"]["success_rate"] <= 1
    assert [line for line in lines if line.startswith("final: ")] == [
        f"final: {out / 'final'} (behaviour cloning on {DATASET}): "
        f"aisle {final['eval']['aisle']['success_rate']:.1%}"
    ]
    # OUT/final/ is the training run's final folder, whole, and loads as a policy.
    trained = out / "final-bc" / "final"
    assert {p.name for p in (out / "final").iterdir()} == {p.name for p in trained.iterdir()}
    for name in ("model.safetensors", "config.json", "README.md"):
        assert (out / "final" / name).read_bytes() == (trained / name).read_bytes(), name
    assert not [p.name for p in out.iterdir() if p.name.startswith(".")]  # nothing staged left behind
    policy = load_policy(out / "final")
    assert policy.name == "pomdp_lstm" and policy.belief is not None
    # The final learner keeps the policy's belief defaults; the round's learner asked for the relations.
    assert policy.config.belief.objects == "types" and policy.config.belief.head_reads_belief
    assert not any(t.name.startswith("same_type") for t in policy.config.belief.targets)
    learner = load_policy(out / "round-0" / "policy" / "final")
    assert learner.config.belief.objects == "relations"
    assert any(t.name.startswith("same_type") for t in learner.config.belief.targets)
    run = json.loads((trained / "train_config.json").read_text())
    assert run["dataset"]["ref"] == DATASET
    assert run["dataset"]["content_hash"] == LocalStore(tmp_path / "store").manifest(DATASET).content_hash


def test_no_final_pass_writes_no_final_policy(capsys, tmp_path):
    code, lines, err = a2d(capsys, tmp_path, "--no-final-pass")
    assert code == 0, err
    out = tmp_path / "out"
    assert lines[-1] == DATASET and not any(line.startswith("final: ") for line in lines)
    assert (out / "round-0" / "policy" / "final" / "config.json").is_file()
    assert not (out / "final").exists() and not (out / "final.json").exists()
    assert not (out / "final-bc").exists()
