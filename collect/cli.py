"""The ``collect`` command: parse, call ``collect.collector``, print the new dataset ref last."""

import argparse
import json
import sys
from collections.abc import Sequence

from collect.collector import CollectRequest, collect
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import OneLineParser, add_store_argument, run
from pomdp_datasets.ray_session import LOCAL
from pomdp_datasets.store import LocalStore


def add_arguments(parser: OneLineParser) -> None:
    """The options: :class:`~collect.collector.CollectRequest`'s fields (generated), the store, --quiet."""
    add_config_arguments(
        parser,
        CollectRequest,
        skip=("parent", "extra", "reset_seeds"),
        parsers={
            "shard": (shard_arg, "I/N"),
            "expert_params": (json_object, "JSON"),
            "ray": (str, "ADDRESS", "?", LOCAL),
        },
    )
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def shard_arg(text: str) -> tuple[int, int]:
    index, sep, count = text.partition("/")
    try:
        return int(index), int(count)
    except ValueError:
        raise argparse.ArgumentTypeError(f"invalid shard {text!r}; use I/N, e.g. 0/4") from None


def json_object(text: str) -> dict:
    try:
        value = json.loads(text)
    except json.JSONDecodeError as err:
        raise argparse.ArgumentTypeError(f"invalid JSON {text!r}: {err}") from None
    if not isinstance(value, dict):
        raise argparse.ArgumentTypeError(f"expected a JSON object, got {text!r}")
    return value


def add_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp collect``, the same command as ``collect``."""
    parser = subparsers.add_parser("collect", help=help_text)
    add_arguments(parser)
    parser.set_defaults(func=lambda args: run_collect(args, ["pomdp", *args.argv]))


def run_collect(args, argv: Sequence[str]) -> int:
    request = config_from_args(CollectRequest, args, skip=("parent", "extra", "reset_seeds"))
    manifest = collect(request, LocalStore(args.store), progress=not args.quiet, command=list(argv))
    print(
        f"{manifest.episodes} episodes, {manifest.frames} frames, success {manifest.success_rate:.1%}, "
        f"mean length {manifest.mean_length:.2f}, content {manifest.content_hash[:19]}"
    )
    print(manifest.ref)
    return 0


def _main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(
        prog="collect", description="Collect expert demonstrations into a new dataset version."
    )
    add_arguments(parser)
    args = parser.parse_args(argv)
    return run_collect(args, ["collect", *(sys.argv[1:] if argv is None else argv)])


def main(argv: Sequence[str] | None = None) -> int:
    return run(_main, argv, "collect")


if __name__ == "__main__":
    sys.exit(main())
