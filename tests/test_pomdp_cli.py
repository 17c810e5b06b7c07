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
