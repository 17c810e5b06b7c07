"""Every command's ``--help``: fast (the heavy libraries load only when a command runs) and written for a
user (no ``None``, no reST, the ``--policy-arg`` keys with their defaults)."""

import argparse
import json
import re
import subprocess
import sys

import pytest

from policies.keys import policy_keys
from pomdp_cli import build_parser

HEAVY = ("torch", "lerobot", "minigrid", "gymnasium")
# What a help text must not show: code where words belong.
CODE = {
    "None": re.compile(r"\bNone\b"),
    "reST role": re.compile(r":(mod|class|func|meth|data|attr):"),
    "double backquotes": re.compile("``"),
    "a dict literal": re.compile(r"\{\""),
}


def heavy_imports(argv: list[str]) -> list[str]:
    """The heavy libraries a fresh interpreter has imported after ``pomdp ARGV`` (``--help``) printed."""
    code = (
        "import json, sys, pomdp_cli\n"
        f"code = pomdp_cli.main({argv!r})\n"
        f"print(json.dumps([code, [m for m in {HEAVY!r} if m in sys.modules]]))"
    )
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    exit_code, heavy = json.loads(result.stdout.strip().splitlines()[-1])
    assert exit_code == 0, result.stderr
    return heavy


def test_pomdp_train_help_does_not_import_torch():
    assert "torch" not in heavy_imports(["train", "--help"])


@pytest.mark.parametrize(
    "argv",
    [["--help"], ["train", "--help"], ["eval", "--help"], ["tasks", "--help"], ["policy", "show", "--help"]],
    ids=["pomdp", "train", "eval", "tasks", "policy-show"],
)
def test_help_imports_none_of_the_heavy_libraries(argv):
    assert heavy_imports(argv) == []


def all_parsers() -> dict[str, argparse.ArgumentParser]:
    """Every command and subcommand's parser, by its path (``pomdp datasets list``)."""
    found = {}

    def walk(parser: argparse.ArgumentParser, path: str) -> None:
        found[path] = parser
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    walk(child, f"{path} {name}")

    walk(build_parser(), "pomdp")
    return found


PARSERS = all_parsers()


@pytest.mark.parametrize("path", list(PARSERS), ids=list(PARSERS))
def test_help_reads_as_words_not_code(path):
    text = PARSERS[path].format_help()
    for what, pattern in CODE.items():
        assert not pattern.search(text), f"{path} --help shows {what}: {pattern.search(text).group()!r}"


@pytest.mark.parametrize("path", ["pomdp train", "pomdp a2d", "pomdp dagger", "pomdp reproduce encoders"])
def test_policy_arg_help_lists_every_key_with_its_default(path):
    text = PARSERS[path].format_help()
    for encoder, keys in policy_keys().items():
        for key, default in keys.items():
            assert f"{key}={default}" in text, (encoder, key)
    assert "lstm_forget_bias=4.0" in text and "feature_dim=128" in text


@pytest.mark.parametrize("path", ["pomdp ppo", "pomdp gail"])
def test_the_frame_stack_commands_list_the_frame_stack_keys(path):
    text = " ".join(PARSERS[path].format_help().split())
    assert "framestack: " in text and "n_obs_steps=5" in text and "lstm_forget_bias" not in text


def test_flags_are_named_after_the_flag_not_the_field():
    text = PARSERS["pomdp ppo"].format_help()
    assert "--steps STEPS" in text and "--lr LR" in text and "TOTAL_TIMESTEPS" not in text


def test_the_env_help_points_to_pomdp_tasks():
    assert "pomdp tasks" in " ".join(PARSERS["pomdp eval"].format_help().split())
