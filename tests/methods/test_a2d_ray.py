"""``pomdp a2d --ray``: the rounds' collections and evaluations as Ray tasks, on one local Ray for the run,
give the datasets (data hashes), evaluations and learned rewards of the same run without it."""

import ray

from methods.a2d.loop import run_a2d
from pomdp_datasets.ray_session import LOCAL
from pomdp_datasets.store import LocalStore
from tests.methods.test_a2d import tiny_a2d

# What a round's record says of the run, not of how long its parts took.
NUMBERS = ("dataset", "collected", "eval", "update", "reward_after", "env_steps", "train_loss")


def test_a_run_on_a_local_ray_gives_the_run_without_it(tmp_path):
    runs = {}
    for label, engine in (("local", {}), ("ray", {"ray": LOCAL, "workers": 2})):
        store = LocalStore(tmp_path / label / "store")
        # 20 evaluation episodes: two chunks, so records come back from two tasks.
        config = tiny_a2d(tmp_path / label, episodes=12, eval_episodes=20, update_episodes=4, **engine)
        records = run_a2d(config, store)
        hashes = [store.manifest(record["dataset"]).data_hash for record in records]
        runs[label] = (hashes, [{key: record[key] for key in NUMBERS} for record in records])
    assert not ray.is_initialized(), "the run's own Ray is shut down with it"
    assert runs["ray"] == runs["local"]
    assert runs["ray"][1][1]["eval"]["aisle"]["episodes"] == 20
