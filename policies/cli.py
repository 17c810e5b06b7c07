"""``pomdp policy show PATH [--json]``: what a trained policy folder is (``policies.describe``)."""

import json

from pomdp_datasets.cliutil import OneLineParser


def add_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp policy`` and its ``show`` command."""
    parser = subparsers.add_parser("policy", help=help_text)
    commands = parser.add_subparsers(
        dest="policy_command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    show = commands.add_parser(
        "show", help="type, dataset version and hashes, training config, belief targets, final metrics"
    )
    show.add_argument("path", metavar="PATH", help="a policy folder (e.g. a pomdp train run's final/)")
    show.add_argument("--json", action="store_true", help="print everything as JSON")
    show.set_defaults(func=run_show)


def run_show(args) -> int:
    from policies.describe import describe_policy, summary_lines

    described = describe_policy(args.path)
    if args.json:
        print(json.dumps(described, indent=2))
        return 0
    rows = summary_lines(described)
    width = max(len(label) for label, _ in rows)
    for label, value in rows:
        print(f"{label.ljust(width)}  {value}")
    return 0
