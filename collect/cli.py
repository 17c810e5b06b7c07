"""The ``collect`` command: parse, call ``collect.collector``, print the new dataset ref last."""

import argparse
import json
import sys
from collections.abc import Sequence

from collect.collector import CollectRequest, collect
from pomdp_datasets.cliutil import OneLineParser, add_store_argument, positive_int, run
from pomdp_datasets.store import LocalStore


def add_arguments(parser: OneLineParser) -> None:
    parser.add_argument("--env", required=True, help="task, e.g. memory-s11 or doorkey-8x8")
    parser.add_argument("--expert", default="dp", help="expert: dp (default)")
    parser.add_argument("--start", default="default", help="named start: default, left_room, aisle, midpoint")
    parser.add_argument(
        "--episodes", type=positive_int, default=100, help="episodes to collect (default 100)"
    )
    parser.add_argument("--seed", type=positive_int, default=0, help="root seed (default 0)")
    parser.add_argument("--name", default=None, help="dataset name (default ENV-EXPERT-START)")
    parser.add_argument("--workers", type=positive_int, default=1, help="parallel processes (default 1)")
    add_store_argument(parser)
    parser.add_argument(
        "--shard",
        type=shard_arg,
        default=None,
        metavar="I/N",
        help="collect only block I of N of the episodes (merge with `pomdp datasets merge`)",
    )
    parser.add_argument(
        "--expert-params",
        type=json_object,
        default={},
        metavar="JSON",
        help="the expert's parameters as a JSON object, e.g. '{\"look_steps\": 6}' (default {})",
    )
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
    request = CollectRequest(
        env=args.env,
        start=args.start,
        expert=args.expert,
        episodes=args.episodes,
        seed=args.seed,
        name=args.name,
        workers=args.workers,
        shard=args.shard,
        expert_params=args.expert_params,
    )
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
