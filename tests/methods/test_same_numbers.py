"""PPO and GAIL give the same numbers for the same seed: tiny runs' logs (every field but ``sps``) and greedy
evals, compared exactly with the values recorded from the code before ``methods/ppo/ppo.py`` was split into
its runtime modules (issue #28 item 5), so a refactor of the shared runtime cannot change a run unnoticed.

The values are torch's on CPU with one thread; if a new torch or CPU changes their last bits, re-record them
from a commit whose numbers are known to be right (``pytest -s`` prints what a run logged), not from the
change under test.
"""

import json

import pytest

from collect.collector import CollectRequest, collect
from methods import gail, ppo
from methods.ppo.ppo import fresh_actor
from tests.fixtures.policies import TINY

SIZES = {"total_timesteps": 128, "num_envs": 2, "num_steps": 32, "num_minibatches": 2, "update_epochs": 2}

# Recorded at 3239c5a (before the split) by this file's runs.
PPO_RECORDED: dict = {
    "separate": {
        "rows": [
            {
                "update": 1,
                "env_steps": 64,
                "episodes": 3,
                "success_rate": 0.6666666666666666,
                "mean_return": 0.6262585034013606,
                "mean_length": 14.333333333333334,
                "policy_loss": -0.0010600388050079346,
                "value_loss": 0.18517142534255981,
                "entropy": 1.94590425491333,
                "approx_kl": 3.91155481338501e-06,
                "old_approx_kl": 0.00017787516117095947,
                "clipfrac": 0.0,
                "explained_variance": -0.8947674575605653,
                "lr": 0.00025,
            },
            {
                "update": 2,
                "env_steps": 128,
                "episodes": 2,
                "success_rate": 0.5,
                "mean_return": 0.45040816326530614,
                "mean_length": 22.5,
                "policy_loss": 9.98079776763916e-05,
                "value_loss": 0.07276083528995514,
                "entropy": 1.9458979368209839,
                "approx_kl": 2.3469328880310059e-07,
                "old_approx_kl": -0.00014738738536834717,
                "clipfrac": 0.0,
                "explained_variance": -1.3704039620914945,
                "lr": 0.000125,
            },
        ],
        "eval": {
            "episodes": 2,
            "success_rate": 0.0,
            "mean_reward": 0.0,
            "mean_length": 245.0,
            "saw_cue_rate": 0.0,
            "success_ci95": [0.0, 0.6576197724933469],
        },
    },
    "shared": {
        "rows": [
            {
                "update": 1,
                "env_steps": 64,
                "episodes": 2,
                "success_rate": 1.0,
                "mean_return": 0.9026530612244898,
                "mean_length": 26.5,
                "policy_loss": -0.00036516785621643066,
                "value_loss": 0.2565927803516388,
                "entropy": 1.9459071159362793,
                "approx_kl": 1.2256205081939697e-06,
                "old_approx_kl": 0.00021144747734069824,
                "clipfrac": 0.0,
                "explained_variance": -4.902165457792002,
                "lr": 0.00025,
            },
            {
                "update": 2,
                "env_steps": 128,
                "episodes": 0,
                "success_rate": None,
                "mean_return": None,
                "mean_length": None,
                "policy_loss": -0.0003802478313446045,
                "value_loss": 0.0997573733329773,
                "entropy": 1.9459049701690674,
                "approx_kl": 4.637986421585083e-07,
                "old_approx_kl": -1.0881572961807251e-05,
                "clipfrac": 0.0,
                "explained_variance": -16.2481965716057,
                "lr": 0.000125,
            },
        ],
        "eval": {
            "episodes": 2,
            "success_rate": 0.0,
            "mean_reward": 0.0,
            "mean_length": 245.0,
            "saw_cue_rate": 1.0,
            "success_ci95": [0.0, 0.6576197724933469],
        },
    },
}
GAIL_RECORDED: dict = {
    "rows": [
        {
            "update": 1,
            "env_steps": 64,
            "episodes": 0,
            "success_rate": None,
            "mean_return": None,
            "mean_length": None,
            "gail_reward": 0.6288518905639648,
            "disc_loss": 1.348609447479248,
            "disc_accuracy": 0.46875,
            "disc_expert_prob": 0.49190589785575867,
            "disc_agent_prob": 0.47195500135421753,
            "disc_updated": 2,
            "disc_skipped": 0,
            "policy_loss": -0.0010750368237495422,
            "value_loss": 22.430265426635742,
            "entropy": 1.9459033012390137,
            "approx_kl": 3.086403012275696e-06,
            "old_approx_kl": 0.00019141659140586853,
            "clipfrac": 0.0,
        },
        {
            "update": 2,
            "env_steps": 128,
            "episodes": 0,
            "success_rate": None,
            "mean_return": None,
            "mean_length": None,
            "gail_reward": 0.6176241636276245,
            "disc_loss": 1.3431243896484375,
            "disc_accuracy": 0.484375,
            "disc_expert_prob": 0.49068084359169006,
            "disc_agent_prob": 0.4675752818584442,
            "disc_updated": 2,
            "disc_skipped": 0,
            "policy_loss": -0.00039872992783784866,
            "value_loss": 21.923789978027344,
            "entropy": 1.945898175239563,
            "approx_kl": 4.079192876815796e-07,
            "old_approx_kl": 0.00013826414942741394,
            "clipfrac": 0.0,
        },
    ],
    "eval": {
        "episodes": 2,
        "success_rate": 0.0,
        "mean_reward": 0.0,
        "mean_length": 245.0,
        "saw_cue_rate": 0.0,
        "success_ci95": [0.0, 0.6576197724933469],
        "explore_left_share": 0.0,
    },
}


def logged(run) -> tuple[list[dict], dict]:
    """The run's ``log.jsonl`` rows without the wall-clock ``sps``, and its ``result.json`` eval."""
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    result = json.loads((run / "result.json").read_text())
    print(rows, result["eval"])
    return [{k: v for k, v in row.items() if k != "sps"} for row in rows], result["eval"]


def ppo_run(tmp_path, critic: str) -> tuple[list[dict], dict]:
    """A fresh tiny actor's two PPO updates on memory-s7 (seed 3)."""
    run = tmp_path / "ppo"
    args = ppo.Args(
        env="memory-s7", start="midpoint", seed=3, critic=critic, policy_overrides=dict(TINY),
        eval_episodes=2, quiet=True, out=str(run), **SIZES,
    )  # fmt: skip
    ppo.main(args)
    return logged(run)


def gail_run(tmp_path, store) -> tuple[list[dict], dict]:
    """Two GAIL updates on memory-s7 (seed 3) from a fresh tiny actor, against 4 DP expert episodes."""
    collect(CollectRequest(env="memory-s7", start="midpoint", episodes=4, name="pinned-expert"), store, False)
    init, run = tmp_path / "bc", tmp_path / "gail"
    fresh_actor(dict(TINY), seed=0).save_pretrained(init)
    args = gail.Args(
        env="memory-s7", start="midpoint", seed=3, init=str(init), expert="pinned-expert", disc_batch_size=32,
        disc_updates_per_iter=2, eval_episodes=2, quiet=True, out=str(run), **SIZES,
    )  # fmt: skip
    gail.main(args)
    return logged(run)


@pytest.mark.parametrize("critic", ["separate", "shared"])
def test_a_ppo_run_logs_the_recorded_numbers(tmp_path, critic, one_torch_thread):
    rows, evaluated = ppo_run(tmp_path, critic)
    assert rows == PPO_RECORDED[critic]["rows"]
    assert evaluated == PPO_RECORDED[critic]["eval"]


def test_a_gail_run_logs_the_recorded_numbers(tmp_path, store, one_torch_thread):
    rows, evaluated = gail_run(tmp_path, store)
    assert rows == GAIL_RECORDED["rows"]
    assert evaluated == GAIL_RECORDED["eval"]
