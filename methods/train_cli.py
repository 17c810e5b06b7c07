"""``pomdp train``: parse, call :func:`policies.train.train`, print where the policy is."""

import argparse

from policies.describe import metrics_line
from policies.keys import policy_keys_help
from policies.train.config import TrainConfig
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import add_store_argument


def add_parser(subparsers, help_text: str) -> None:
    """Register ``train`` on the umbrella ``pomdp`` command's subparsers."""
    parser = subparsers.add_parser(
        "train",
        help=help_text,
        epilog=policy_keys_help(),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(parser, TrainConfig, flags={"policy_overrides": "--policy-arg"})
    parser.add_argument(
        "--resume", action="store_true", help="continue from the run folder's last checkpoint"
    )
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run_train)


def run_train(args) -> int:
    """Run ``pomdp train``; prints the final metrics, then the ``final/`` folder last."""
    from eval.training import RolloutEvaluator
    from policies.train.loop import train
    from pomdp_datasets.store import LocalStore

    config = config_from_args(TrainConfig, args)
    result = train(
        config,
        LocalStore(args.store),
        resume=args.resume,
        progress=not args.quiet,
        command=["pomdp", *args.argv],
        evaluator=RolloutEvaluator(),
    )
    if not result.main_process:  # the other ranks of a multi-process run: the main one reports
        return 0
    print(metrics_line(result.metrics))
    print(result.final)
    return 0
