"""``pomdp gail``: GAIL from a BC frame-stack policy on expert histories, over several seeds.

The options are :class:`~methods.gail.gail.Args`'s fields (generated: one default per field); ``--seeds``
and ``--out`` (the root of the seeds' folders) are the command's own.
"""

import argparse
import json
from dataclasses import replace
from pathlib import Path

from methods.ppo.multi_seed import check_seed_range, summarize
from methods.sweep import add_ray_argument, run_all
from policies.keys import policy_keys_help
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import positive_int
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.store import LocalStore

from .gail import Args, main

DEFAULT_OUT_ROOT = Path("outputs/gail")
FLAGS = {
    "total_timesteps": "--steps",
    "learning_rate": "--lr",
    "disc_updates_per_iter": "--disc-updates",
    "reward_form": "--reward",
    "policy_overrides": "--policy-arg",
}
PER_SEED = ("seed", "out", "threads")  # set per seed by the command


def add_parser(subparsers, help_text: str) -> None:
    parser = subparsers.add_parser(
        "gail",
        help=help_text,
        epilog=policy_keys_help(("framestack",)),
        formatter_class=argparse.RawDescriptionHelpFormatter,
    )
    add_config_arguments(parser, Args, flags=FLAGS, skip=PER_SEED, required=("init",))
    parser.add_argument("--seeds", type=positive_int, default=3, help="seeds 0..N-1 (default 3)")
    parser.add_argument("--out", default=None, help="output folder (default outputs/gail/ENV-START-INIT)")
    add_ray_argument(parser)
    parser.set_defaults(func=run_gail)


def run_gail(args) -> int:
    if not Path(args.init).is_dir():
        raise BadInputError(f"--init {args.init!r} is not a folder; give a frame-stack policy folder")
    check_seed_range(0, args.seeds)
    check_ray(args.ray)
    base = config_from_args(Args, args, skip=PER_SEED)
    out = Path(args.out) if args.out else DEFAULT_OUT_ROOT / f"{args.env}-{args.start}-{Path(args.init).name}"
    check_output_folder("--out", out)
    runs = [replace(base, seed=seed, out=str(out / f"seed{seed}")) for seed in range(args.seeds)]
    needs = [base.init, str(LocalStore(base.store).root)]  # the policy, and the store holding --expert
    results = run_all(main, runs, ray=args.ray, threads=base.threads, needs=needs)
    evals = {
        f"seed{run.seed}": result["eval"] | {"disc_skipped": result["disc_skipped"]}
        for run, result in zip(runs, results, strict=True)
    }
    summary = summarize(out) | {"gail_eval": evals}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(evals, indent=2))
    print(f"wrote {out / 'summary.json'}")
    return 0
