"""``pomdp reproduce held-out``: A2D on train layouts with a2d's defaults, its OUT/final/ on test layouts."""

import json

import pytest

from pomdp_cli import main as pomdp_main

SMALL = '{"lstm_hidden_dim": 16, "feature_dim": 16, "head_hidden_dim": 16}'
TINY = [
    "--a2d-arg", "rounds=1", "--a2d-arg", "episodes=20", "--a2d-arg", "epochs=1",
    "--a2d-arg", "eval_episodes=4", "--a2d-arg", "update_episodes=4", "--a2d-arg", 'eval_starts=["default"]',
    "--a2d-arg", f"policy_overrides={SMALL}",
]  # fmt: skip


@pytest.mark.slow
def test_held_out_table_is_what_a2d_and_eval_give(tmp_path, capsys):
    out = tmp_path / "held-out"
    args = ["reproduce", "held-out", "--task", "memory-s13-random", "--seeds", "1", "--first-seed", "3"]
    assert pomdp_main([*args, "--test-episodes", "6", *TINY, "--out", str(out)]) == 0
    summary = json.loads((out / "summary.json").read_text())
    (row,) = summary["runs"]
    run = out / "work" / "memory-s13-random-lstm-s3"
    final = json.loads((run / "final.json").read_text())
    assert final["policy"] == str(run / "final") and (run / "final" / "model.safetensors").is_file()
    assert row["dataset"] == final["dataset"] and row["seed"] == 3
    # The table's number is exactly `pomdp eval --layouts test --seed S` of the run's OUT/final/.
    capsys.readouterr()
    eval_json = tmp_path / "eval.json"
    store = out / "work" / "store-memory-s13-random-lstm-s3"
    eval_args = ["eval", "--policy", str(run / "final"), "--env", "memory-s13-random", "--episodes", "6"]
    eval_args += [
        "--layouts",
        "test",
        "--seed",
        "3",
        "--store",
        str(store),
        "--json",
        str(eval_json),
        "--quiet",
    ]
    assert pomdp_main(eval_args) == 0
    evaluated = json.loads(eval_json.read_text())
    assert evaluated["success_rate"] == row["test_success"]
    assert (
        json.loads((out / "runs" / "memory-s13-random-lstm-s3" / "eval-test.json").read_text())["records"]
        == (evaluated["records"])
    )
    # Every evaluated episode started from a test layout, and the run's data holds none of them.
    assert evaluated["layouts"]["in_training_data"] == 0
    assert "| 3 | 1 |" in (out / "table.md").read_text()


def test_held_out_refuses_the_settings_it_fixes(capsys):
    code = pomdp_main(["reproduce", "held-out", "--task", "memory-s13-random", "--a2d-arg", "layouts=all"])
    assert code == 2
    assert "layouts" in capsys.readouterr().err
