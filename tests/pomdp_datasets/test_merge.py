"""Collection shards (`collect --shard I/N`) merge into the version a single process would have made."""

import pytest

from collect.cli import main as collect_main
from pomdp_cli import main as pomdp_main
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.merge import merge_shards

BASE = ["--env", "doorkey-8x8", "--episodes", "11", "--seed", "4", "--quiet"]


def collected(capsys, *extra: str) -> str:
    assert collect_main([*BASE, *extra]) == 0
    return capsys.readouterr().out.strip().splitlines()[-1]


def test_merged_shards_equal_a_single_process_run(capsys, store):
    whole = store.manifest(collected(capsys))
    shards = [collected(capsys, "--shard", f"{i}/3") for i in (2, 0, 1)]
    assert shards[1] == "doorkey-8x8-dp-default.shard-0-of-3@r1"
    assert sum(store.manifest(ref).episodes for ref in shards) == 11
    assert pomdp_main(["datasets", "merge", *shards, "--name", "merged"]) == 0
    ref = capsys.readouterr().out.strip().splitlines()[-1]
    merged = store.manifest(ref)
    assert ref == "merged@r1"
    assert merged.content_hash == whole.content_hash
    assert merged.episode_seeds == whole.episode_seeds
    assert merged.extra["merged_from"][0].startswith("doorkey-8x8-dp-default.shard-0-of-3")
    assert store.verify(ref) == []


def test_merge_refuses_missing_duplicate_or_foreign_shards(capsys, store):
    shards = [collected(capsys, "--shard", f"{i}/2") for i in range(2)]
    other = collected(capsys, "--shard", "1/2", "--seed", "5", "--name", "other")
    whole = collected(capsys)
    with pytest.raises(BadInputError, match="shards 0..1"):
        merge_shards(store, [shards[0], shards[0]])
    with pytest.raises(BadInputError, match="disagree on seed"):
        merge_shards(store, [shards[0], other])
    with pytest.raises(BadInputError, match="not a shard"):
        merge_shards(store, [whole])
    assert store.names() == sorted(
        [
            "doorkey-8x8-dp-default",
            "doorkey-8x8-dp-default.shard-0-of-2",
            "doorkey-8x8-dp-default.shard-1-of-2",
            "other.shard-1-of-2",
        ]
    )


@pytest.mark.parametrize("shard", ["2/2", "-1/2", "0/0", "0/99", "x/2"], ids=str)
def test_bad_shard_is_one_line_exit_2(capsys, store, shard):
    assert collect_main([*BASE, f"--shard={shard}"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and shard in err
    assert store.names() == []
