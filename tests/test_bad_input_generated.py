"""Bad values for every generated option of every run config: one line naming the value, exit 2, no
traceback, nothing written (the hand-written table is tests/test_bad_input_matrix.py).

The cases come from the commands' own parsers, so an option added to a config is covered without
editing this file: every whole-number option gets -1, every number option NaN, every option with
choices a value outside them, every output path an existing file; the options bounded by
:mod:`pomdp_datasets.limits` also get a value past their bound. Each command runs from a cheap valid
base command line with one option replaced; the store and every output lie inside the test's store,
whose snapshot must not change.
"""

import argparse

import pytest

from pomdp_cli import build_parser
from pomdp_datasets.cliutil import positive_int
from pomdp_datasets.limits import MAX_EPISODES, MAX_SEED, MAX_WORKERS
from tests import test_bad_input_matrix as hand
from tests.fixtures.policies import TINY
from tests.test_bad_input_matrix import A_FILE, snapshot

demo_template, demo_store = hand.demo_template, hand.demo_store  # fixtures: a store holding demo@r1

# command path -> a valid, cheap command line (what each case changes one option of)
BASES = {
    ("collect",): "collect --env memory-s11 --episodes 3 --name probe --quiet --store {store}",
    ("train",): "train --policy lstm --dataset demo@r1 --epochs 1 --eval-every 0 --out {store}/run --quiet"
    " --store {store}",
    ("eval",): "eval --policy random --env memory-s11 --episodes 2 --quiet",
    ("ppo",): "ppo --env memory-s11 --init {policy} --steps 32 --num-envs 2 --num-steps 16"
    " --num-minibatches 2 --eval-episodes 2 --seeds 1 --out {store}/ppo --quiet",
    ("gail",): "gail --env memory-s11 --init {policy} --expert demo@r1 --steps 32 --num-envs 2 --num-steps 16"
    " --num-minibatches 2 --eval-episodes 2 --seeds 1 --out {store}/gail --quiet --store {store}",
    ("a2d",): "a2d --env memory-s11 --rounds 1 --episodes 4 --epochs 1 --eval-episodes 2 --update-episodes 2"
    " --out {store}/a2d --quiet --store {store}",
    ("dagger",): "dagger --env babyai-gotoredball --rounds 1 --episodes 2 --epochs 1 --out {store}/dagger"
    " --quiet --store {store}",
    ("reproduce", "encoders"): "reproduce encoders --task memory-s11 --seeds 1 --episodes 4 --epochs 1"
    " --eval-every 1 --eval-episodes 2 --encoders single --out {store}/rep --runs-root {store}/runs"
    " --store {store}",
}
LIMITS = {"seed": MAX_SEED, "first_seed": MAX_SEED, "episodes": MAX_EPISODES, "workers": MAX_WORKERS}
FOLDER_OUTPUTS = {"out", "runs_root"}  # given an existing file
FILE_OUTPUTS = {"json", "gif"}  # given an existing folder
A_FOLDER = "{store}/demo"


def _subparser(path: tuple[str, ...]) -> argparse.ArgumentParser:
    parser = build_parser(path[0])
    for name in path:
        parser = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction)).choices[name]
    return parser


def _is_number(action: argparse.Action) -> bool:
    return getattr(action.type, "__name__", "") == "parse" and action.type("1.5") == 1.5


def generated_cases() -> dict[str, tuple[tuple[str, ...], str, str]]:
    """case id -> (command path, option, bad value)."""
    cases = {}
    for path in BASES:
        for action in _subparser(path)._actions:
            if not action.option_strings or action.nargs == 0 or action.dest in ("help", "store"):
                continue
            option, prefix = action.option_strings[0], "-".join(path)
            bad = []
            if action.type is positive_int:
                bad.append(("negative", "-1"))
                if action.dest in LIMITS:
                    bad.append(("past-limit", str(LIMITS[action.dest] + 1)))
            elif _is_number(action):
                bad.append(("nan", "nan"))
            if action.choices:
                bad.append(("not-a-choice", "nope"))
            if action.dest in FOLDER_OUTPUTS:
                bad.append(("a-file", A_FILE))
            if action.dest in FILE_OUTPUTS:
                bad.append(("a-folder", A_FOLDER))
            for kind, value in bad:
                cases[f"{prefix}{option}-{kind}"] = (path, option, value)
    return cases


CASES = generated_cases()


def command_line(path: tuple[str, ...], option: str, value: str) -> list[str]:
    """The base command line of ``path`` with ``option`` set to ``value`` (replaced, or added)."""
    base = BASES[path].split()
    if option in base:
        del base[base.index(option) : base.index(option) + 2]
    return [*base, f"{option}={value}"]


def test_every_command_and_at_least_100_cases_are_generated():
    assert {path[0] for path, _, _ in CASES.values()} == {path[0] for path in BASES}
    assert len(CASES) >= 100, len(CASES)


@pytest.fixture(scope="module")
def bc_policy(tmp_path_factory):
    """A tiny frame-stack policy folder, what ppo and gail start from (outside every test's store)."""
    from methods.ppo.actor import fresh_actor

    folder = tmp_path_factory.mktemp("bc") / "framestack"
    fresh_actor(dict(TINY), seed=0).save_pretrained(folder)
    return folder


@pytest.mark.parametrize("case", list(CASES), ids=list(CASES))
def test_generated_bad_input(case, demo_store, bc_policy, capsys):
    from collect.cli import main as collect_main
    from pomdp_cli import main as pomdp_main

    path, option, value = CASES[case]
    places = {"{store}": str(demo_store.root), "{policy}": str(bc_policy)}
    value = value.replace("{store}", places["{store}"])
    args = command_line(path, option, value)
    for mark, place in places.items():
        args = [arg.replace(mark, place) for arg in args]
    before = snapshot(demo_store.root)
    code = collect_main(args[1:]) if path == ("collect",) else pomdp_main(args)
    out, err = capsys.readouterr()
    lines = err.strip().splitlines()
    assert code == 2, (args, err)
    assert len(lines) == 1, err
    assert "Traceback" not in err and "Traceback" not in out
    assert value in lines[0], (value, lines[0])
    assert snapshot(demo_store.root) == before
