"""The umbrella command: every subcommand's parser builds on its own, whatever the table's order."""

import subprocess
import sys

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
