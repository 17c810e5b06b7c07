"""Sweeps on Ray (``--ray`` on ``pomdp reproduce encoders`` and ``pomdp ppo``; :mod:`methods.sweep`): one
Ray task per run gives the runs of the same sweep without Ray; a run's own error comes back as itself (one
line), and a path a run needs that its node lacks is named. One local Ray of two CPUs for the module.
"""

import functools
import json
from pathlib import Path

import pytest
import ray

from methods.ppo.multi_seed import run_seeds
from methods.sweep import run_all
from pomdp_cli import main
from pomdp_datasets.errors import BadInputError, check_whole
from pomdp_datasets.ray_session import LOCAL
from tests.methods.test_ppo import tiny_args
from tests.methods.test_reproduce import TINY_ARGS


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    ray.init(
        address="local", num_cpus=2, include_dashboard=False, configure_logging=False, log_to_driver=False
    )
    yield
    ray.shutdown()


def logs(folder: Path, runs: list[str]) -> dict[str, list[dict]]:
    """Each run's log.jsonl rows without their clock readings."""
    return {
        run: [
            {k: v for k, v in json.loads(line).items() if not ("time" in k or "per_s" in k or k == "sps")}
            for line in (folder / run / "log.jsonl").read_text().splitlines()
        ]
        for run in runs
    }


def test_reproduce_encoders_on_ray_trains_the_runs_of_the_local_sweep(tmp_path):
    argv = ["reproduce", "encoders", "--task", "memory-s11", "--seeds", "2", "--episodes", "6"]
    argv += ["--epochs", "2", "--eval-every", "1", "--eval-episodes", "2", "--encoders", "single"]
    argv += TINY_ARGS
    got = {}
    for label, engine in (("local", []), ("ray", ["--ray", "--jobs", "2"])):
        out, runs = tmp_path / f"out-{label}", tmp_path / f"runs-{label}"
        assert main([*argv, *engine, "--out", str(out), "--runs-root", str(runs)]) == 0
        summary = json.loads((out / "summary.json").read_text())
        got[label] = logs(runs, ["single-s0", "single-s1"]), summary["encoders"]["single"]["final_success"]
    assert got["ray"] == got["local"]
    assert all(len(rows) == 2 for rows in got["ray"][0].values())


def test_ppo_seeds_on_ray_are_the_local_seeds(tmp_path):
    args = tiny_args(tmp_path, env="memory-s7", start="midpoint", total_timesteps=256, eval_episodes=2)
    summaries = {}
    for label, engine in (("local", None), ("ray", LOCAL)):
        summary = run_seeds(args, 2, tmp_path / label, first_seed=3, ray=engine)
        summaries[label] = summary["per_seed"], logs(tmp_path / label, ["seed3", "seed4"])
    assert summaries["ray"] == summaries["local"]
    assert list(summaries["ray"][0]) == ["seed3", "seed4"]


def test_results_come_back_in_order_and_a_runs_error_as_itself(tmp_path):
    assert run_all(int, ["3", "1", "2"], ray=LOCAL) == [3, 1, 2]
    seen = []
    run_all(abs, [-1, 2], ray=LOCAL, on_result=lambda item, result: seen.append((item, result)))
    assert seen == [(-1, 1), (2, 2)]
    with pytest.raises(BadInputError, match=r"^bad --x -1; "):
        run_all(functools.partial(check_whole, "--x", low=1), [3, -1], ray=LOCAL)
    missing = tmp_path / "not-here"
    with pytest.raises(BadInputError, match="not-here is not on node .*a filesystem they all share"):
        run_all(int, ["1"], ray=LOCAL, needs=[str(missing)])
