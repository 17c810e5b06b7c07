"""``pomdp eval --layouts`` and ``--held-out-from``: only eligible layouts, drawn from eval's own stream,
and every evaluation says how many distinct layouts it ran and how many the policy's training data held."""

import json

import pytest

from collect.collector import CollectRequest, collect
from collect.envs.layouts import reset_layouts
from eval import cli
from eval.metrics import EvalResult
from policies.train import TrainConfig, train
from pomdp_datasets.layouts import layout_split, version_layouts
from pomdp_datasets.seeds import eval_seeds
from tests.fixtures.policies import TINY, TINY_EXTRA


def run_json(argv: list[str], tmp_path, capsys) -> tuple[EvalResult, str]:
    out = tmp_path / "result.json"
    code = cli.main([*argv, "--json", str(out), "--quiet"])
    printed = capsys.readouterr()
    assert code == 0, printed.err
    return EvalResult.from_dict(json.loads(out.read_text())), printed.out


def test_test_layouts_only_the_first_eligible_seeds_of_the_eval_stream(store, tmp_path, capsys):
    argv = ["--policy", "dp", "--env", "memory-s13-random", "--episodes", "60", "--seed", "3"]
    result, printed = run_json([*argv, "--layouts", "test", "--store", str(store.root)], tmp_path, capsys)
    seeds = [r.seed for r in result.records]
    layouts = reset_layouts("memory-s13-random", "default", seeds)
    assert len(seeds) == 60 and {layout_split(layout) for layout in layouts} == {"test"}
    report = result.layouts
    stream = eval_seeds(3, 60 + report["skipped_seeds"])
    assert seeds == [
        s for s in stream if layout_split(reset_layouts("memory-s13-random", "default", [s])[0]) == "test"
    ]
    assert report["evaluated"] == len(set(layouts)) and report["skipped_seeds"] > 0
    assert report["eligible_layouts"] >= report["evaluated"] and result.seed == 3
    assert (
        report["in_training_data"] is None and "not a behaviour-cloned policy" in report["training_data_note"]
    )
    assert f"{report['skipped_seeds']:,} seeds skipped" in printed and "layouts      " in printed


def test_held_out_from_s11_default_says_no_unseen_layout_exists(store, capsys):
    manifest = collect(CollectRequest(env="memory-s11", episodes=400), store, progress=False)
    assert manifest.layouts == 32  # every layout of S11 from default
    argv = ["--policy", "dp", "--env", "memory-s11", "--store", str(store.root), "--episodes", "500"]
    assert cli.main([*argv, "--held-out-from", manifest.ref]) == 2
    err = capsys.readouterr().err.strip()
    assert err.count("\n") == 0 and "has 32 layouts (counted by enumeration)" in err
    assert f"{manifest.ref} holds all 32 of them: no unseen layout exists" in err


def test_held_out_layouts_are_none_of_the_versions_and_the_training_count_is_reported(
    store, tmp_path, capsys
):
    data = collect(
        CollectRequest(env="memory-s13-random", episodes=40, layouts="train"), store, progress=False
    )
    overrides = {**TINY, **TINY_EXTRA["pomdp_lstm"]}
    config = TrainConfig(
        policy="lstm",
        dataset=data.ref,
        epochs=1,
        eval_every=0,
        save_every=0,
        out=str(tmp_path / "run"),
        policy_overrides=overrides,
    )
    final = train(config, store, progress=False).final
    held = set(version_layouts(store.path(data.ref)))
    argv = [
        "--policy",
        str(final),
        "--env",
        "memory-s13-random",
        "--episodes",
        "40",
        "--store",
        str(store.root),
    ]
    result, _ = run_json([*argv, "--held-out-from", data.ref], tmp_path, capsys)
    layouts = reset_layouts("memory-s13-random", "default", [r.seed for r in result.records])
    assert not set(layouts) & held and result.layouts["in_training_data"] == 0
    assert result.layouts["training_data"] == data.ref

    result, printed = run_json(argv, tmp_path, capsys)  # eval's plain stream: some layouts were trained on
    layouts = set(reset_layouts("memory-s13-random", "default", [r.seed for r in result.records]))
    assert result.layouts["in_training_data"] == len(layouts & held) > 0
    assert result.layouts["skipped_seeds"] == 0 and result.layouts["eligible_layouts"] is None
    assert f"{len(layouts)} distinct; {len(layouts & held)} of them in the policy's training data" in printed


@pytest.mark.parametrize(
    ("extra", "message"),
    [
        (["--layouts", "test", "--test-share", "1.5"], "bad --test-share 1.5"),
        (["--held-out-from", "nope@r1"], "nope"),
        (
            ["--start", "midpoint", "--layouts", "test"],
            "4 layouts (counted by enumeration), 0 of them in the test",
        ),
    ],
)
def test_bad_layout_requests_are_one_line_and_exit_2(extra, message, store, capsys):
    argv = ["--policy", "dp", "--env", "memory-s11", "--episodes", "5", "--store", str(store.root)]
    assert cli.main([*argv, *extra]) == 2
    err = capsys.readouterr().err.strip()
    assert message in err and err.count("\n") == 0
