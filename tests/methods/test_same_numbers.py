"""PPO and GAIL give the same numbers for the same seed: tiny runs' logs (every field but ``sps``) and greedy
evals, compared exactly with the values in ``same_numbers.json``, recorded from the code before
``methods/ppo/ppo.py`` was split into its runtime modules (issue #28 item 5), so a refactor of the shared
runtime cannot change a run unnoticed.

The values are torch's on CPU with one thread; if a new torch or CPU changes their last bits, re-record them
from a commit whose numbers are known to be right (``pytest -s`` prints what a run logged), not from the
change under test.
"""

import json
from pathlib import Path

import pytest

from collect.collector import CollectRequest, collect
from methods import gail, ppo
from methods.ppo.actor import fresh_actor
from tests.fixtures.policies import TINY

SIZES = {"total_timesteps": 128, "num_envs": 2, "num_steps": 32, "num_minibatches": 2, "update_epochs": 2}

RECORDED = json.loads((Path(__file__).parent / "same_numbers.json").read_text())


def logged(run) -> tuple[dict[str, list], dict]:
    """Each field of the run's ``log.jsonl`` but the wall-clock ``sps`` (its values, update by update), and
    its ``result.json`` eval."""
    rows = [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines()]
    result = json.loads((run / "result.json").read_text())
    log = {key: [row[key] for row in rows] for key in rows[0] if key != "sps"}
    print(log, result["eval"])
    return log, result["eval"]


def ppo_run(tmp_path, critic: str) -> tuple[dict[str, list], dict]:
    """A fresh tiny actor's two PPO updates on memory-s7 (seed 3)."""
    run = tmp_path / "ppo"
    args = ppo.Args(
        env="memory-s7", start="midpoint", seed=3, critic=critic, policy_overrides=dict(TINY),
        eval_episodes=2, quiet=True, out=str(run), **SIZES,
    )  # fmt: skip
    ppo.main(args)
    return logged(run)


def gail_run(tmp_path, store) -> tuple[dict[str, list], dict]:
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
    log, evaluated = ppo_run(tmp_path, critic)
    assert log == RECORDED["ppo"][critic]["log"]
    assert evaluated == RECORDED["ppo"][critic]["eval"]


def test_a_gail_run_logs_the_recorded_numbers(tmp_path, store, one_torch_thread):
    log, evaluated = gail_run(tmp_path, store)
    assert log == RECORDED["gail"]["log"]
    assert evaluated == RECORDED["gail"]["eval"]
