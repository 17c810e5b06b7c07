"""Layouts by enumeration: exact counts, and every layout a seeded reset makes is among them."""

import numpy as np
import pytest

from collect.envs import make_env
from collect.envs.layouts import enumerate_layouts, initial_state, layout_seeds
from collect.recorder import EpisodeRecorder
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.layouts import check_split, in_split, layout_id, layout_split


def sampled_layouts(task: str, start: str, episodes: int) -> set[str]:
    env = EpisodeRecorder(make_env(task, start))
    for seed in range(episodes):
        env.reset(seed=seed)
        env.step(2)  # one step each: frame 0 is what counts
    batch = env.pop_batch()
    firsts = np.concatenate([[0], np.cumsum(batch.lengths)[:-1]])
    return {layout_id(batch.env_state[i]) for i in firsts}


@pytest.mark.parametrize(
    ("task", "start", "count"),
    # S11 from default: 8 start columns x cue x order; midpoint: 1 pose x cue x order; S7: 4 columns
    [("memory-s11", "default", 32), ("memory-s11", "midpoint", 4), ("memory-s7", "default", 16)],
)
def test_the_enumerated_count_is_the_tasks_own_and_seeded_resets_make_exactly_those(task, start, count):
    layouts = enumerate_layouts(task, start)
    assert len(layouts) == count
    assert sampled_layouts(task, start, 600) == set(layouts)


def test_random_length_memory_has_hundreds_of_layouts_and_samples_stay_inside_them():
    layouts = enumerate_layouts("memory-s17-random")
    assert 300 < len(layouts) < 500
    sampled = sampled_layouts("memory-s17-random", "default", 300)
    assert sampled <= set(layouts) and len(sampled) > 150


def test_the_split_is_a_function_of_the_digest_with_about_the_asked_test_share():
    digests = [layout_id(np.frombuffer(i.to_bytes(4, "little"), dtype=np.uint8)) for i in range(4000)]
    tests = [d for d in digests if layout_split(d) == "test"]
    assert 0.17 < len(tests) / len(digests) < 0.23
    assert all(in_split(d, "test") and not in_split(d, "train") and in_split(d, "all") for d in tests)
    assert [layout_split(d, 0.5) for d in digests] == [layout_split(d, 0.5) for d in digests]
    wider = {d for d in digests if layout_split(d, 0.4) == "test"}
    assert set(tests) <= wider  # a larger share only moves layouts from train to test


@pytest.mark.parametrize(("split", "share"), [("held-out", 0.2), ("test", 0.0), ("test", 1.0), ("all", "x")])
def test_a_bad_split_or_share_is_refused_by_name(split, share):
    with pytest.raises(BadInputError, match="--layouts|--test-share"):
        check_split(split, share)


def test_a_collected_version_records_each_episodes_layout_and_lerobot_still_loads_it(store, capsys):
    from lerobot.datasets.lerobot_dataset import LeRobotDataset

    from collect.collector import CollectRequest, collect
    from pomdp_cli import main as pomdp_main
    from pomdp_datasets.layouts import version_layouts

    manifest = collect(CollectRequest(env="memory-s11", episodes=60, name="lay"), store, progress=False)
    root = store.path(manifest.ref)
    layouts = version_layouts(root)
    dataset = LeRobotDataset("lay", root=root)
    frames = dataset.hf_dataset.with_format("numpy")
    states = np.asarray(frames["observation.environment_state"], dtype=np.uint8)
    firsts = np.flatnonzero(np.asarray(frames["frame_index"]) == 0)
    assert layouts == [layout_id(states[i]) for i in firsts]
    assert list(dataset.meta.episodes["layout"]) == layouts
    assert manifest.layouts == len(set(layouts)) == len(set(layouts) & set(enumerate_layouts("memory-s11")))

    other = collect(
        CollectRequest(env="memory-s11", start="midpoint", episodes=20, name="lay"), store, progress=False
    )
    assert pomdp_main(["datasets", "show", manifest.ref]) == 0
    assert f"layouts       {manifest.layouts} distinct" in capsys.readouterr().out
    assert pomdp_main(["datasets", "diff", manifest.ref, other.ref]) == 0
    shared = len(set(layouts) & set(version_layouts(store.path(other.ref))))
    assert f"layout sets: {manifest.layouts} -> 4 ({shared} in common" in capsys.readouterr().out


def test_collect_with_a_split_keeps_only_its_layouts_and_records_the_split(store, capsys):
    from collect.cli import main as collect_main
    from collect.collector import episode_seeds
    from pomdp_datasets.layouts import version_layouts

    argv = ["--env", "memory-s13-random", "--episodes", "80", "--store", str(store.root), "--quiet"]
    assert collect_main([*argv, "--layouts", "train", "--name", "tr"]) == 0
    assert collect_main([*argv, "--layouts", "test", "--test-share", "0.5", "--name", "te"]) == 0
    capsys.readouterr()
    train, test = store.manifest("tr@r1"), store.manifest("te@r1")
    train_layouts, test_layouts = (
        version_layouts(store.path(train.ref)),
        version_layouts(store.path(test.ref)),
    )
    assert len(train_layouts) == len(test_layouts) == 80
    assert all(layout_split(layout) == "train" for layout in train_layouts)
    assert all(layout_split(layout, 0.5) == "test" for layout in test_layouts)
    # The seeds are the stream's own, in order, minus the skipped ones, and the manifest says how many.
    for manifest, split, share in ((train, "train", 0.2), (test, "test", 0.5)):
        skipped = manifest.extra["layout_split"]["skipped_seeds"]
        assert manifest.extra["layout_split"] == {
            "split": split,
            "test_share": share,
            "skipped_seeds": skipped,
        }
        stream = episode_seeds(0, 80 + skipped)
        assert set(manifest.episode_seeds) <= set(stream) and stream[-1] == manifest.episode_seeds[-1]
    assert 0 < train.extra["layout_split"]["skipped_seeds"] < test.extra["layout_split"]["skipped_seeds"]
    assert pomdp_main_out(["datasets", "show", train.ref], capsys).count("only train layouts") == 1


def pomdp_main_out(argv: list[str], capsys) -> str:
    from pomdp_cli import main as pomdp_main

    assert pomdp_main(argv) == 0
    return capsys.readouterr().out


def test_a_split_with_no_layout_of_the_task_is_refused_before_anything_runs(store, capsys):
    from collect.cli import main as collect_main

    argv = ["--env", "memory-s11", "--start", "midpoint", "--episodes", "5", "--store", str(store.root)]
    assert collect_main([*argv, "--layouts", "test"]) == 2
    err = capsys.readouterr().err
    assert "memory-s11 from midpoint has 4 layouts" in err and "none of them is in the test split" in err
    assert not store.root.exists() or store.versions("memory-s11-dp-midpoint") == []


def test_given_reset_seeds_outside_the_split_are_refused():
    from collect.collector import CollectRequest, validate
    from collect.envs.layouts import reset_layouts

    seeds = tuple(range(40))
    layouts = reset_layouts("memory-s13-random", "default", seeds)
    assert {layout_split(layout) for layout in layouts} == {"train", "test"}
    inside = tuple(s for s, layout in zip(seeds, layouts, strict=True) if layout_split(layout) == "train")
    validate(
        CollectRequest(env="memory-s13-random", episodes=len(inside), reset_seeds=inside, layouts="train")
    )
    with pytest.raises(BadInputError, match=r"reset seeds start outside the train layouts \(the first: "):
        validate(CollectRequest(env="memory-s13-random", episodes=40, reset_seeds=seeds, layouts="train"))


def test_a_task_with_many_layouts_is_estimated_from_a_sample_and_says_so():
    from collect.envs.layouts import SAMPLED_RESETS, chao1, count_layouts, reset_layouts

    counted = count_layouts("unlock")  # its draw tree is estimated at ~300k paths: past MAX_PATHS
    assert not counted.exact and counted.resets == SAMPLED_RESETS
    assert counted.layouts == frozenset(reset_layouts("unlock", "default", range(SAMPLED_RESETS)))
    assert counted.estimate > len(counted.layouts)  # many were seen once: there are more than were seen
    assert "estimated from 2,000 sampled resets" in counted.describe()
    exact = count_layouts("memory-s11")
    assert exact.exact and exact.estimate == 32 and "counted by enumeration" in exact.describe()
    assert chao1([1, 1, 1, 2]) == 4 + 2 and chao1([3, 4]) == 2 and chao1([1, 1, 1]) is None


def test_pomdp_layouts_prints_exact_and_estimated_counts_as_json(capsys):
    import json

    from pomdp_cli import main as pomdp_main

    assert (
        pomdp_main(["layouts", "--env", "memory-s7", "MiniGrid-Unlock-v0", "--start", "default", "--json"])
        == 0
    )
    rows = json.loads(capsys.readouterr().out)
    assert [(r["task"], r["exact"]) for r in rows] == [("memory-s7", True), ("unlock", False)]
    assert rows[0]["layouts"] == rows[0]["seen"] == 16 and rows[1]["sampled_resets"] == 2000


def test_the_path_estimate_that_picks_enumeration_is_near_the_walked_count():
    from collect.envs.layouts import MAX_PATHS, enumerate_layouts, estimate_paths

    assert estimate_paths("memory-s11") == sum(enumerate_layouts("memory-s11").values()) == 32  # uniform tree
    walked = sum(enumerate_layouts("memory-s17-random").values())
    assert 0.8 * walked <= estimate_paths("memory-s17-random") <= 1.25 * walked
    assert estimate_paths("fourrooms") > MAX_PATHS


def test_layout_seeds_keeps_the_streams_order_and_only_eligible_layouts():
    stream = lambda n: list(range(100, 100 + n))  # noqa: E731  (prefix-stable, as the seed streams are)
    assert layout_seeds("memory-s17-random", "default", stream, 5) == [100, 101, 102, 103, 104]
    kept = layout_seeds("memory-s17-random", "default", stream, 20, lambda lay: in_split(lay, "test", 0.2))
    assert len(kept) == 20 and kept == sorted(kept) and kept[-1] > 119  # seeds were passed over
    env = make_env("memory-s17-random")
    for seed in kept:
        env.reset(seed=seed)
        assert in_split(layout_id(initial_state(env.unwrapped)), "test", 0.2)
