"""The ``pomdp eval`` command: parse, call ``eval.rollout.evaluate``, print a short table."""

import argparse
import sys
from collections.abc import Sequence

from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import OneLineParser, add_store_argument, run
from pomdp_datasets.ray_session import LOCAL

FILES = {
    "json": (str, "FILE"),
    "gif": (str, "FILE"),
    "held_out_from": (str, "REF", "+"),
    "ray": (str, "ADDRESS", "?", LOCAL),
}


def add_arguments(parser: argparse.ArgumentParser) -> None:
    """The options: :class:`~eval.config.EvalConfig`'s fields (generated), and --quiet."""
    from eval.config import EvalConfig

    add_config_arguments(parser, EvalConfig, parsers=FILES)
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def add_parser(subparsers, help_text: str) -> None:
    """Add ``eval`` to the umbrella command's subparsers."""
    parser = subparsers.add_parser("eval", help=help_text)
    add_arguments(parser)
    parser.set_defaults(func=run_eval)


def run_eval(args) -> int:
    from eval.agents import make_agent
    from eval.config import EvalConfig
    from eval.render import render_gif
    from eval.rollout import eval_seeds
    from eval.run import run_evaluation
    from pomdp_datasets.store import LocalStore

    config = config_from_args(EvalConfig, args)  # bad input fails here, before a policy is loaded
    result = run_evaluation(config, LocalStore(args.store), progress=not args.quiet)
    width = max(len(label) for label, _ in result.summary_rows())
    for label, value in result.summary_rows():
        print(f"{label:<{width}}  {value}")
    if config.json:
        result.write_json(config.json)
        print(f"wrote {config.json}")
    if config.gif:
        agent = make_agent(config.policy, seed=config.seed, device=config.device)
        render_gif(agent, config.env, config.start, eval_seeds(config.seed, config.gif_episodes), config.gif)
        print(f"wrote {config.gif}")
    return 0


def _main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="pomdp eval", description="Evaluate an agent in a MiniGrid task.")
    add_arguments(parser)
    return run_eval(parser.parse_args(argv))


def main(argv: Sequence[str] | None = None) -> int:
    return run(_main, argv, "pomdp eval")


if __name__ == "__main__":
    sys.exit(main())
