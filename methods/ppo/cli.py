"""``pomdp ppo``: PPO on the frame-stack policy from a BC checkpoint or from scratch, over several seeds.

The options are :class:`~methods.ppo.ppo.Args`'s fields (generated: one default per field); ``--seeds``,
``--first-seed`` and ``--out`` (the root of the seeds' folders) are the command's own.
"""

import argparse
import json
from pathlib import Path

from methods.sweep import add_ray_argument
from policies.keys import policy_keys_help
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import positive_int
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.ray_session import check_ray

from .multi_seed import check_seed_range, run_seeds
from .ppo import Args

DEFAULT_OUT_ROOT = Path("outputs/ppo")
FLAGS = {"total_timesteps": "--steps", "learning_rate": "--lr", "policy_overrides": "--policy-arg"}
PER_SEED = ("seed", "out", "threads")  # set per seed by the command


def add_parser(subparsers, help_text: str) -> None:
    parser = subparsers.add_parser(
        "ppo",
        help=help_text,
        epilog=policy_keys_help(("framestack",)),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(parser, Args, flags=FLAGS, skip=PER_SEED, required=("init",))
    parser.add_argument("--seeds", type=positive_int, default=3, help="seeds FIRST..FIRST+N-1 (default 3)")
    parser.add_argument("--first-seed", type=positive_int, default=0, help="first seed (default 0)")
    parser.add_argument("--out", default=None, help="output folder (default outputs/ppo/ENV-START-INIT)")
    add_ray_argument(parser)
    parser.set_defaults(func=run_ppo)


def run_ppo(args) -> int:
    init = None if args.init.lower() == "none" else args.init
    if init is not None and not Path(init).is_dir():
        raise BadInputError(f"--init {init!r} is not a folder; give a frame-stack policy folder or 'none'")
    check_seed_range(args.first_seed, args.seeds)
    check_ray(args.ray)
    ppo_args = config_from_args(Args, args, skip=PER_SEED, init=init)
    name = "scratch" if init is None else Path(init).name
    out = Path(args.out) if args.out else DEFAULT_OUT_ROOT / f"{args.env}-{args.start}-{name}"
    check_output_folder("--out", out)
    summary = run_seeds(ppo_args, args.seeds, out, first_seed=args.first_seed, ray=args.ray)
    print(json.dumps({key: value["mean"] for key, value in summary["aggregate"].items()}, indent=2))
    print(f"wrote {out / 'summary.json'}")
    return 0
