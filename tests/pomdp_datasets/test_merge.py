"""Collection shards (`collect --shard I/N`) merge into the version a single process would have made, and
only the complete set of one collection merges."""

import json
import shutil
import threading

import pytest

from collect import provenance
from collect.cli import main as collect_main
from collect.collector import CollectRequest, collect
from pomdp_cli import main as pomdp_main
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import MANIFEST_FILE, fields_hash
from pomdp_datasets.merge import merge_shards
from pomdp_datasets.refs import check_shard_name
from pomdp_datasets.store import LocalStore

BASE = ["--env", "doorkey-8x8", "--episodes", "11", "--seed", "4", "--quiet"]
# The collection the refusal tests start from: two shards of 4 Memory-S7 episodes.
MIX = {"env": "memory-s7", "episodes": 4, "seed": 1, "name": "mix"}
# Every collection here records this commit: others commit to the working tree while the tests run.
COMMIT = "0" * 40


@pytest.fixture(autouse=True)
def fixed_commit(monkeypatch):
    monkeypatch.setattr(provenance, "git_commit_of_code", lambda: COMMIT)


def collected(capsys, *extra: str) -> str:
    assert collect_main([*BASE, *extra]) == 0
    return capsys.readouterr().out.strip().splitlines()[-1]


def test_merged_shards_equal_a_single_process_run(capsys, store):
    whole = store.manifest(collected(capsys))
    shards = [collected(capsys, "--shard", f"{i}/3") for i in (2, 0, 1)]
    assert shards[1] == "doorkey-8x8-dp-default.shard-0-of-3@r1"
    assert sum(store.manifest(ref).episodes for ref in shards) == 11
    assert pomdp_main(["datasets", "merge", *shards, "--name", "merged", "--quiet"]) == 0
    ref = capsys.readouterr().out.strip().splitlines()[-1]
    merged = store.manifest(ref)
    assert ref == "merged@r1"
    assert merged.content_hash == whole.content_hash
    assert merged.episode_seeds == whole.episode_seeds
    assert merged.extra["merged_from"][0].startswith("doorkey-8x8-dp-default.shard-0-of-3")
    assert store.verify(ref) == []


def copy_version(store: LocalStore, ref: str, version: str, **shard_changes) -> str:
    """Publish a copy of ``ref`` as ``version`` of its dataset, with ``extra["shard"]`` changed."""
    source = store.path(ref)
    target = source.parent / version
    shutil.copytree(source, target)
    manifest = json.loads((target / MANIFEST_FILE).read_text())
    manifest["version"] = version
    manifest["extra"]["shard"].update(shard_changes)
    manifest["manifest_hash"] = fields_hash(manifest)  # as a publish of those fields would pin them
    (target / MANIFEST_FILE).chmod(0o644)
    (target / MANIFEST_FILE).write_text(json.dumps(manifest))
    return f"{manifest['name']}@{version}"


@pytest.fixture(scope="module")
def mixed(tmp_path_factory) -> tuple[LocalStore, dict[str, str]]:
    """One store: both shards of collection ``mix`` and stray shards that each differ from it in one fact.

    Every stray of shard 1/2 with the name ``mix`` is a later version of ``mix.shard-1-of-2``, so only its
    ref tells it from the real one, as after re-running a collection with other options.
    """
    store = LocalStore(tmp_path_factory.mktemp("mixed"))

    def shard(index: int, count: int = 2, commit: str = COMMIT, version: str | None = None, **changes) -> str:
        request = CollectRequest(**{**MIX, **changes}, shard=(index, count))
        with pytest.MonkeyPatch.context() as patch:
            patch.setattr(provenance, "git_commit_of_code", lambda: commit)
            if version is not None:
                patch.setattr(provenance, "package_version", lambda: version)
            return collect(request, store, progress=False).ref

    refs = {"0": shard(0), "1": shard(1)}
    refs |= {
        "episodes_total": shard(1, episodes=6),
        "seed": shard(1, seed=2),
        "env": shard(1, env="memory-s11"),
        "start": shard(1, start="left_room"),
        "expert": shard(1, expert="a2d"),
        "expert_params": shard(0, expert="a2d", expert_params={"look_steps": 2}),
        "count": shard(1, count=3),
        "base_name": shard(1, name="other"),
        "reset_seeds": shard(1, reset_seeds=(11, 12, 13, 14)),
        "git_commit": shard(1, commit="1" * 40),
        "package_version": shard(1, version="0.0.1"),
        "whole": collect(CollectRequest(**MIX), store, progress=False).ref,
        "copy_of_0": copy_version(store, refs["0"], "r90"),
        "misplaced": copy_version(store, refs["1"], "r91", first_episode=0),
    }
    return store, refs


def snapshot(root):
    return sorted((p.relative_to(root), p.stat().st_mtime_ns) for p in root.rglob("*"))


# (refs to merge, texts the one error line must contain)
REFUSALS = {
    "episodes_total": (["0", "episodes_total"], ["episodes_total 4 vs 6", "mix.shard-1-of-2@r2"]),
    "seed": (["0", "seed"], ["seed 1 vs 2"]),
    "env": (["0", "env"], ["env 'memory-s7' vs 'memory-s11'"]),
    "start": (["0", "start"], ["start 'default' vs 'left_room'"]),
    "expert": (["0", "expert"], ["expert 'dp' vs 'a2d'"]),
    "expert_params": (["expert_params", "expert"], ["expert_params['look_steps'] 2 vs"]),
    "count": (["0", "count"], ["count 2 vs 3", "mix.shard-1-of-3@r1"]),
    "base_name": (["0", "base_name"], ["base_name 'mix' vs 'other'", "other.shard-1-of-2@r1"]),
    "git_commit": (["0", "git_commit"], ["git_commit '000", "vs '111"]),
    "package_version": (["0", "package_version"], ["package_version", "vs '0.0.1'"]),
    "reset_seeds": (["0", "reset_seeds"], ["not its block of seed 1's stream", "mix.shard-0-of-2@r1's are"]),
    "missing": (["1"], ["missing shard 0 of 2", "mix.shard-0-of-2"]),
    "missing-of-many": (["count"], ["missing shard 0, 2 of 3"]),
    "duplicate": (
        ["0", "0", "1"],
        ["shard 0 of 2 is given twice", "mix.shard-0-of-2@r1 and mix.shard-0-of-2@r1"],
    ),
    "duplicate-versions": (
        ["1", "copy_of_0", "0"],
        ["given twice: mix.shard-0-of-2@r90 and mix.shard-0-of-2@r1"],
    ),
    "misplaced": (["0", "misplaced"], ["mix.shard-1-of-2@r91 is not shard 1 of 2", "first_episode 0"]),
    "not-a-shard": (["0", "whole"], ["mix@r1 is not a shard"]),
}


@pytest.mark.parametrize("case", list(REFUSALS), ids=list(REFUSALS))
def test_merge_refuses_anything_but_one_whole_collection(case, mixed, capsys):
    store, refs = mixed
    keys, texts = REFUSALS[case]
    before = snapshot(store.root)
    assert pomdp_main(["datasets", "merge", *[refs[k] for k in keys], "--store", str(store.root)]) == 2
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert len(lines) == 1 and out == "", err
    for text in texts:
        assert text in lines[0], (text, lines[0])
    assert snapshot(store.root) == before


def test_the_library_refuses_with_bad_input_error(mixed):
    store, refs = mixed
    with pytest.raises(BadInputError, match="episodes_total 4 vs 6"):
        merge_shards(store, [refs["0"], refs["episodes_total"]])


@pytest.mark.parametrize("name", ["mix.shard-0-of-2", "mix.shard-1-of-2", "merged.shard-3-of-9"], ids=str)
def test_merge_name_may_not_be_a_shard_name(mixed, capsys, name):
    store, refs = mixed
    before = snapshot(store.root)
    args = ["datasets", "merge", refs["0"], refs["1"], "--name", name, "--store", str(store.root)]
    assert pomdp_main(args) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"dataset name {name!r} is reserved" in err[0]
    assert snapshot(store.root) == before


@pytest.mark.parametrize(
    "args, chosen",
    [
        (["--name", "demo.shard-0-of-2"], "demo.shard-0-of-2"),
        (["--name", "demo.shard-1-of-2", "--shard", "0/2"], "demo.shard-1-of-2"),
        (["--name", "demo.shard-0-of-2", "--shard", "0/2"], "demo.shard-0-of-2"),
    ],
    ids=["not-a-shard", "another-shard", "shard-of-a-shard"],
)
def test_collect_name_may_not_be_a_shard_name(capsys, store, args, chosen):
    assert collect_main(["--env", "memory-s7", "--episodes", "2", "--quiet", *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and f"dataset name {chosen!r} is reserved" in err[0]
    assert store.names() == []


@pytest.mark.parametrize(
    "name, shard, allowed",
    [
        ("mix", None, True),
        ("mix.shard-0-of-2", (0, 2), True),
        ("mix.shard-0-of-2", None, False),
        ("mix.shard-0-of-2", (1, 2), False),
        ("mix.shard-0-of-2.shard-0-of-2", (0, 2), False),
        ("mix.shard-0-of-2-notes", None, True),
        ("shard-0-of-2", None, True),
    ],
    ids=str,
)
def test_shard_names_are_reserved_for_that_shard(name, shard, allowed):
    if allowed:
        assert check_shard_name(name, shard) == name
    else:
        with pytest.raises(BadInputError, match="is reserved"):
            check_shard_name(name, shard)


def test_shards_of_explicit_reset_seeds_merge_like_their_whole_collection(store):
    request = CollectRequest(**MIX, reset_seeds=(7, 5, 3, 9))
    whole = collect(request, store, progress=False)
    shards = [
        collect(CollectRequest(**MIX, reset_seeds=(7, 5, 3, 9), shard=(i, 2)), store, progress=False)
        for i in (0, 1)
    ]
    merged = merge_shards(store, [s.ref for s in shards], name="merged")
    assert merged.content_hash == whole.content_hash
    assert merged.episode_seeds == [7, 5, 3, 9]


def test_shards_of_a_split_merge_like_their_whole_collection_and_not_across_splits(store):
    split = {"env": "memory-s13-random", "episodes": 12, "layouts": "train"}
    whole = collect(CollectRequest(**split), store, progress=False)
    shards = [collect(CollectRequest(**split, shard=(i, 2)), store, progress=False) for i in (0, 1)]
    merged = merge_shards(store, [s.ref for s in shards], name="merged")
    assert merged.content_hash == whole.content_hash and merged.episode_seeds == whole.episode_seeds
    assert merged.extra["layout_split"] == whole.extra["layout_split"]
    other = collect(CollectRequest(**{**split, "test_share": 0.5}, shard=(1, 2)), store, progress=False)
    with pytest.raises(BadInputError, match=r"not shards of one collection: layout_split\["):
        merge_shards(store, [shards[0].ref, other.ref], name="mixed")


def tqdm_monitors() -> list[threading.Thread]:
    return [t for t in threading.enumerate() if type(t).__name__ == "TMonitor"]


def test_merge_shows_progress_unless_quiet(capsys, store, monkeypatch):
    refs = [collect(CollectRequest(**MIX, shard=(1, 2)), store, progress=False).ref]
    monkeypatch.setattr(provenance, "git_commit_of_code", lambda: None)  # one unknown commit is no mismatch
    refs.append(collect(CollectRequest(**MIX, shard=(0, 2)), store, progress=False).ref)
    monitors = tqdm_monitors()
    assert pomdp_main(["datasets", "merge", *refs, "--name", "loud"]) == 0
    out, err = capsys.readouterr()
    assert "loud" in err and "4/4" in err and out.strip().endswith("loud@r1")
    assert tqdm_monitors() == monitors  # the bar started no monitor thread
    assert pomdp_main(["datasets", "merge", *refs, "--name", "quiet", "--quiet"]) == 0
    out, err = capsys.readouterr()
    assert err == "" and out.strip().endswith("quiet@r1")
    assert store.manifest("loud").content_hash == store.manifest("quiet").content_hash
    merge_shards(store, refs, name="library")  # the library is quiet unless asked
    assert capsys.readouterr().err == ""


@pytest.mark.parametrize("shard", ["2/2", "-1/2", "0/0", "0/99", "x/2"], ids=str)
def test_bad_shard_is_one_line_exit_2(capsys, store, shard):
    assert collect_main([*BASE, f"--shard={shard}"]) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and shard in err
    assert store.names() == []
