"""The umbrella ``pomdp`` command: ``pomdp collect|datasets|train|eval|ppo ...``."""

import sys
from collections.abc import Sequence

from collect import cli as collect_cli
from eval import cli as eval_cli
from pomdp_datasets import cli as datasets_cli
from pomdp_datasets.cliutil import OneLineParser, run


def build_parser() -> OneLineParser:
    parser = OneLineParser(
        prog="pomdp", description="Imitation learning under partial observability (MiniGrid)."
    )
    commands = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    collect = commands.add_parser("collect", help="collect expert demonstrations (same as `collect`)")
    collect_cli.add_arguments(collect)
    collect.set_defaults(func=lambda args: collect_cli.run_collect(args, ["pomdp", *args.argv]))
    datasets_cli.add_parser(commands)
    eval_cli.add_parser(commands)
    return parser


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    args = build_parser().parse_args(argv)
    args.argv = argv
    return args.func(args)


def main(argv: Sequence[str] | None = None) -> int:
    return run(_main, argv, "pomdp")


if __name__ == "__main__":
    sys.exit(main())
