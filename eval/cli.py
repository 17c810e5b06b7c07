"""The ``pomdp eval`` command: parse, call ``eval.rollout.evaluate``, print a short table."""

import argparse
import sys
from collections.abc import Sequence

from pomdp_datasets.cliutil import OneLineParser, positive_int, run
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.paths import check_output_file

GIF_EPISODES = 3


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--policy", required=True, help="a save_pretrained policy folder, or dp (the expert) or random"
    )
    parser.add_argument("--env", required=True, help="task, e.g. memory-s11 or doorkey-8x8")
    parser.add_argument("--start", default="default", help="named start: default, left_room, aisle, midpoint")
    parser.add_argument("--episodes", type=positive_int, default=100, help="episodes (default 100)")
    parser.add_argument(
        "--seed", type=positive_int, default=0, help="root seed of the eval seeds (default 0)"
    )
    parser.add_argument("--workers", type=positive_int, default=1, help="env processes (default 1)")
    parser.add_argument(
        "--batch-size", type=positive_int, default=None, help="envs stepped together (default 16 per worker)"
    )
    parser.add_argument("--device", default=None, help="torch device of the policy (default: its config's)")
    parser.add_argument("--json", default=None, metavar="FILE", help="write the full result as JSON")
    parser.add_argument("--gif", default=None, metavar="FILE", help="render the first episodes as a GIF")
    parser.add_argument(
        "--gif-episodes",
        type=positive_int,
        default=GIF_EPISODES,
        help=f"episodes in the GIF (default {GIF_EPISODES})",
    )


def add_parser(subparsers, help_text: str) -> None:
    """Add ``eval`` to the umbrella command's subparsers."""
    parser = subparsers.add_parser("eval", help=help_text)
    add_arguments(parser)
    parser.set_defaults(func=run_eval)


def run_eval(args) -> int:
    from collect.envs import check_start
    from eval.agents import make_agent
    from eval.render import render_gif
    from eval.rollout import eval_seeds, evaluate, resolve_seeds

    # Bad input fails here, before a policy is loaded.
    check_start(args.env, args.start)
    resolve_seeds(args.episodes, args.seed, None)
    if args.gif_episodes < 1:
        raise BadInputError(f"bad --gif-episodes {args.gif_episodes!r}; it must be a whole number >= 1")
    check_output_file("--json", args.json)
    check_output_file("--gif", args.gif)
    agent = make_agent(args.policy, seed=args.seed, device=args.device)
    result = evaluate(
        agent,
        args.env,
        args.start,
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        batch_size=args.batch_size,
    )
    width = max(len(label) for label, _ in result.summary_rows())
    for label, value in result.summary_rows():
        print(f"{label:<{width}}  {value}")
    if args.json:
        result.write_json(args.json)
        print(f"wrote {args.json}")
    if args.gif:
        render_gif(agent, args.env, args.start, eval_seeds(args.seed, args.gif_episodes), args.gif)
        print(f"wrote {args.gif}")
    return 0


def _main(argv: Sequence[str] | None) -> int:
    parser = OneLineParser(prog="pomdp eval", description="Evaluate an agent in a MiniGrid task.")
    add_arguments(parser)
    return run_eval(parser.parse_args(argv))


def main(argv: Sequence[str] | None = None) -> int:
    return run(_main, argv, "pomdp eval")


if __name__ == "__main__":
    sys.exit(main())
