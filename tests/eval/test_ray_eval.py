"""``pomdp eval --ray``: the episodes as Ray tasks give the local path's records (each episode's seed,
length, success, cue), for a policy, the random agent and the dp expert (which reads the envs' full state
in its task), and through the command. Ray starts slowly here (~5-10 s): one local Ray for the module.
"""

import json

import pytest
import ray

import pomdp_cli
from eval.agents import ExpertAgent, PolicyAgent, RandomAgent
from eval.metrics import EvalResult
from eval.ray_rollouts import chunk_seeds
from eval.rollout import evaluate
from pomdp_datasets.ray_session import LOCAL


@pytest.fixture(scope="module", autouse=True)
def local_ray():
    """A Ray of two CPUs for the module; ``--ray`` uses a session the process already has."""
    ray.init(
        address="local", num_cpus=2, include_dashboard=False, configure_logging=False, log_to_driver=False
    )
    yield
    ray.shutdown()


CASES = [
    ("random", "memory-s11", "default"),
    ("transformer", "memory-s7", "default"),
    ("dp", "memory-s11", "aisle"),
]


@pytest.mark.parametrize(("kind", "task", "start"), CASES, ids=[case[0] for case in CASES])
def test_ray_gives_the_records_of_the_local_path(make_policy, kind, task, start):
    def agent():
        if kind == "random":
            return RandomAgent(seed=1)
        if kind == "dp":
            return ExpertAgent("dp")
        return PolicyAgent(make_policy("pomdp_transformer", seed=0))

    episodes = 40  # three chunks on two CPUs (chunk_seeds): the records come back in seed order
    assert len(chunk_seeds(range(episodes), 2)) == 3
    local = evaluate(agent(), task, start, episodes=episodes, seed=3)
    on_ray = evaluate(agent(), task, start, episodes=episodes, seed=3, ray=LOCAL, workers=2)
    assert on_ray.records == local.records
    assert on_ray.to_dict() == local.to_dict()
    if kind == "dp":
        assert on_ray.success_rate == 1.0


def test_the_command_with_ray_writes_the_local_result(tmp_path, capsys):
    paths = {label: tmp_path / f"{label}.json" for label in ("local", "ray")}
    common = ["eval", "--policy", "random", "--env", "memory-s11", "--episodes", "20", "--seed", "4"]
    assert pomdp_cli.main([*common, "--quiet", "--json", str(paths["local"])]) == 0
    assert pomdp_cli.main([*common, "--quiet", "--ray", "--workers", "2", "--json", str(paths["ray"])]) == 0
    local, on_ray = (EvalResult.from_dict(json.loads(path.read_text())) for path in paths.values())
    assert on_ray.records == local.records and len(on_ray.records) == 20


@pytest.mark.parametrize("address", ["", "two words"])
def test_a_bad_address_is_one_line_and_exit_2(address, capsys):
    code = pomdp_cli.main(["eval", "--policy", "random", "--env", "memory-s11", "--ray", address])
    err = capsys.readouterr().err.strip()
    assert code == 2 and len(err.splitlines()) == 1 and "bad --ray" in err, err


def test_chunks_are_contiguous_and_cover_the_seeds():
    for count, cpus in ((1, 4), (15, 2), (16, 2), (100, 2), (1000, 3)):
        chunks = chunk_seeds(list(range(count)), cpus)
        assert [s for chunk in chunks for s in chunk] == list(range(count))
        assert len(chunks) <= 2 * cpus
        assert all(len(chunk) >= min(count, 16) or chunk is chunks[-1] for chunk in chunks)
