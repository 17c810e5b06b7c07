"""The umbrella command: every subcommand's parser builds on its own, whatever the table's order."""

import subprocess
import sys
from pathlib import Path

import pytest

from pomdp_cli import COMMANDS, build_parser


@pytest.mark.parametrize("command", list(COMMANDS))
def test_each_command_builds_alone_and_has_help(command, capsys):
    parser = build_parser(command)
    with pytest.raises(SystemExit) as done:
        parser.parse_args([command, "--help"])
    assert done.value.code == 0
    assert f"usage: pomdp {command}" in capsys.readouterr().out


def test_datasets_commands_do_not_import_torch():
    code = "import sys, pomdp_cli; pomdp_cli.build_parser('datasets'); print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False"


def subcommands(parser) -> dict:
    """A parser's subcommands: name -> (parser, the help line ``--help`` shows for it)."""
    action = next(a for a in parser._actions if a.__class__.__name__ == "_SubParsersAction")
    helps = {choice.dest: choice.help for choice in action._choices_actions}
    return {name: (sub, helps.get(name)) for name, sub in action.choices.items()}


def test_the_summary_shows_each_commands_one_help_and_every_datasets_verb():
    built = subcommands(build_parser())  # every module loaded
    for command, (_, help_text) in built.items():
        assert help_text == COMMANDS[command][1]
    verbs = subcommands(built["datasets"][0])
    assert len(verbs) >= 7
    summary = COMMANDS["datasets"][1]
    assert all(verb in summary for verb in verbs), (sorted(verbs), summary)


def _all_option_dests() -> dict[str, dict[str, str]]:
    """option -> {command path: dest} over every command and subcommand."""
    import argparse

    found: dict[str, dict[str, str]] = {}

    def walk(parser: argparse.ArgumentParser, path: str) -> None:
        for action in parser._actions:
            if isinstance(action, argparse._SubParsersAction):
                for name, child in action.choices.items():
                    walk(child, f"{path} {name}".strip())
            elif path and action.option_strings and action.dest != "help":
                for option in action.option_strings:
                    found.setdefault(option, {})[path] = action.dest

    walk(build_parser(), "")
    return found


def test_the_readme_table_lists_every_shared_flag_and_each_means_one_thing():
    readme = (Path(__file__).resolve().parent.parent / "README.md").read_text()
    section = readme.split("### Options shared by the commands")[1].split("\n## ")[0]
    table = {
        flag.split()[0]
        for line in section.splitlines()
        if line.startswith("| `--")
        for flag in line.split("|")[1].replace("`", "").split(",")
    }
    options = _all_option_dests()
    # an option of at least three top-level commands is shared: the table must explain it
    shared = {o for o, where in options.items() if len({path.split()[0] for path in where}) >= 3}
    assert shared <= table, f"shared flags missing from the README table: {sorted(shared - table)}"
    for option in ("--env", "--episodes", "--seed", "--store", "--out", "--quiet", "--workers"):
        dests = set(options[option].values())
        assert len(dests) == 1, f"{option} sets different fields in different commands: {options[option]}"
