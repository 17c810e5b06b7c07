"""``pomdp a2d``: parse, call :func:`methods.a2d.loop.run_a2d`, print one line per round and the final ref."""

import argparse

from methods.a2d.config import A2DConfig
from policies.keys import policy_keys_help
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import add_store_argument
from pomdp_datasets.ray_session import LOCAL
from pomdp_datasets.store import LocalStore


def add_parser(subparsers, help_text: str) -> None:
    """Add ``a2d`` to the umbrella command's subparsers."""
    parser = subparsers.add_parser(
        "a2d", help=help_text, epilog=policy_keys_help(), formatter_class=argparse.RawDescriptionHelpFormatter
    )
    add_config_arguments(
        parser,
        A2DConfig,
        flags={"policy_overrides": "--policy-arg"},
        parsers={"ray": (str, "ADDRESS", "?", LOCAL)},
    )
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out after its last finished round (the same settings)",
    )
    parser.set_defaults(func=run)


def run(args) -> int:
    from methods.a2d.loop import run_a2d

    config = config_from_args(A2DConfig, args)
    records = run_a2d(
        config,
        LocalStore(args.store),
        progress=not args.quiet,
        echo=print,
        command=["pomdp", *(arg for arg in args.argv if arg != "--resume")],  # what the data depends on
        resume=args.resume,
    )
    print(records[-1]["dataset"])
    return 0
