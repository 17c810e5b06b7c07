"""``pomdp dagger``: parse, call :func:`methods.dagger.loop.run_dagger`, print one line per round."""

import argparse

from methods.dagger.config import DaggerConfig
from policies.keys import policy_keys_help
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import add_store_argument
from pomdp_datasets.store import LocalStore


def add_parser(subparsers, help_text: str) -> None:
    """Add ``dagger`` to the umbrella command's subparsers."""
    parser = subparsers.add_parser(
        "dagger",
        help=help_text,
        epilog=policy_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(parser, DaggerConfig, flags={"policy_overrides": "--policy-arg"})
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.add_argument(
        "--resume",
        action="store_true",
        help="continue the run in --out after its last finished round (the same settings)",
    )
    parser.set_defaults(func=run)


def run(args) -> int:
    from methods.dagger.loop import run_dagger

    config = config_from_args(DaggerConfig, args)
    records = run_dagger(
        config,
        LocalStore(args.store),
        progress=not args.quiet,
        echo=print,
        command=["pomdp", *(arg for arg in args.argv if arg != "--resume")],  # what the data depends on
        resume=args.resume,
    )
    print(f"{records[-1]['dataset']}; policy to deploy: {config.out}/final")
    return 0
