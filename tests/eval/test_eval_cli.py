"""``pomdp eval``: the table, ``--json``, ``--gif``, policy folders, and one-line errors on bad input."""

import json
import threading
from dataclasses import replace

import pytest
from PIL import Image

import pomdp_cli
from collect.envs.layouts import reset_layouts
from eval import cli
from eval.agents import ExpertAgent, PolicyAgent
from eval.metrics import EvalResult
from eval.rollout import evaluate


def test_dp_table_json_and_gif(tmp_path, capsys):
    out_json, out_gif = tmp_path / "result.json", tmp_path / "episodes.gif"
    argv = [
        "--policy",
        "dp",
        "--env",
        "memory-s11",
        "--start",
        "left_room",
        "--episodes",
        "20",
        "--seed",
        "4",
    ]
    code = cli.main([*argv, "--json", str(out_json), "--gif", str(out_gif), "--gif-episodes", "2"])
    assert code == 0
    printed = capsys.readouterr().out
    assert "success      100.0%" in printed and "saw cue      100.0%" in printed

    result = EvalResult.from_dict(json.loads(out_json.read_text()))
    assert replace(result, layouts=None) == evaluate(
        ExpertAgent(), "memory-s11", "left_room", episodes=20, seed=4
    )
    layouts = reset_layouts("memory-s11", "left_room", [r.seed for r in result.records])
    assert result.layouts["evaluated"] == len(set(layouts)) and result.layouts["skipped_seeds"] == 0
    assert result.seed == 4 and result.success_rate == 1.0

    with Image.open(out_gif) as gif:
        assert gif.format == "GIF" and gif.is_animated
        # One frame per observation: the reset one and one per step, for the first two eval episodes.
        assert gif.n_frames == sum(r.length + 1 for r in result.records[:2])
        assert gif.size[0] > gif.size[1]  # full view and agent view side by side
        gif.seek(gif.n_frames - 1)
        gif.convert("RGB")


def test_policy_folder_through_the_umbrella_command(make_policy, tmp_path, capsys):
    policy = make_policy("pomdp_transformer", seed=0)
    policy.save_pretrained(tmp_path / "ckpt")
    out = tmp_path / "r.json"
    code = pomdp_cli.main(
        [
            "eval",
            "--policy",
            str(tmp_path / "ckpt"),
            "--env",
            "memory-s7",
            "--episodes",
            "4",
            "--json",
            str(out),
        ]
    )
    assert code == 0, capsys.readouterr().err
    result = EvalResult.from_dict(json.loads(out.read_text()))
    assert result.records == evaluate(PolicyAgent(policy), "memory-s7", episodes=4).records
    assert result.agent.startswith("pomdp_transformer")


@pytest.fixture
def other_view_policy(make_policy, tmp_path):
    """A saved policy whose config reads 5x5 views (MiniGrid with agent_view_size=5)."""
    folder = tmp_path / "five"
    make_policy("pomdp_single").save_pretrained(folder)
    config = json.loads((folder / "config.json").read_text())
    config["input_features"]["observation.grid"]["shape"] = [5, 5, 3]
    (folder / "config.json").write_text(json.dumps(config))
    return folder


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--policy", "dp", "--env", "memory-s99"], "unknown env 'memory-s99'"),
        (["--policy", "dp", "--env", "memory-s11", "--start", "corner"], "unknown start 'corner'"),
        (["--policy", "dp", "--env", "doorkey-8x8", "--start", "aisle"], "does not have start 'aisle'"),
        (["--policy", "dp", "--env", "memory-s11", "--episodes", "0"], "bad episodes 0"),
        (["--policy", "dp", "--env", "memory-s11", "--episodes", "many"], "invalid whole number"),
        (["--policy", "dp", "--env", "memory-s11", "--workers", "2"], "workers=1"),
        (["--policy", "/no/such/policy", "--env", "memory-s11"], "no policy folder"),
        (["--policy", "hub:org/name", "--env", "memory-s11"], "not supported yet"),
        (["--policy", "{tmp}", "--env", "memory-s11"], "no config.json"),
        (["--policy", "{five}", "--env", "memory-s11"], "cannot load the policy"),
        (["--policy", "dp", "--env", "memory-s11", "--json", "/no/such/dir/r.json"], "folder does not exist"),
        (["--policy", "dp", "--env", "memory-s11", "--gif-episodes", "0"], "bad --gif-episodes 0"),
    ],
    ids=[
        "env",
        "start",
        "start-of-task",
        "episodes-0",
        "episodes-text",
        "dp-workers",
        "missing-dir",
        "hub",
        "not-a-policy",
        "other-view",
        "json-dir",
        "gif-episodes",
    ],
)
def test_bad_input_is_one_line_and_exit_2(args, message, tmp_path, other_view_policy, capsys):
    args = [a.format(tmp=tmp_path, five=other_view_policy) for a in args]
    assert cli.main(args) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err


def test_a_bar_of_finished_episodes_on_stderr_unless_quiet(capsys):
    argv = ["eval", "--policy", "random", "--env", "memory-s7", "--episodes", "5", "--batch-size", "2"]
    monitors = [t for t in threading.enumerate() if type(t).__name__ == "TMonitor"]
    assert pomdp_cli.main(argv) == 0
    out, err = capsys.readouterr()
    assert "success" in out and "eval random memory-s7 default" in err and "5/5" in err
    assert pomdp_cli.main([*argv, "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert "success" in out and err == ""
    assert [t for t in threading.enumerate() if type(t).__name__ == "TMonitor"] == monitors
