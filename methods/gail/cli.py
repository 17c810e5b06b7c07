"""``pomdp gail``: GAIL from a BC frame-stack policy on expert histories, over several seeds."""

import json
from dataclasses import replace
from pathlib import Path

from methods.ppo.multi_seed import summarize
from pomdp_datasets.cliutil import positive_int
from pomdp_datasets.errors import BadInputError

from .gail import Args, main

DEFAULT_OUT_ROOT = Path("outputs/gail")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("gail", help="GAIL on BC-encoder history embeddings (no env reward)")
    parser.add_argument("--init", required=True, help="BC frame-stack policy folder (actor and embedder)")
    parser.add_argument("--env", default="memory-s7", help="task (default memory-s7)")
    parser.add_argument("--start", default="midpoint", help="named start (default midpoint)")
    parser.add_argument("--expert", default=None, help="expert dataset NAME[@rN] (default ENV-dp-START)")
    parser.add_argument("--store", default=None, help="local store root of --expert (default $POMDP_STORE)")
    parser.add_argument("--steps", type=positive_int, default=100_000, help="env steps per seed (100000)")
    parser.add_argument("--seeds", type=positive_int, default=3, help="seeds 0..N-1 (default 3)")
    parser.add_argument("--num-envs", type=positive_int, default=16, help="vector envs (default 16)")
    parser.add_argument(
        "--disc-max-accuracy", type=float, default=None, help="skip disc updates above this accuracy"
    )
    parser.add_argument("--disc-updates", type=int, default=4, help="disc steps per iteration (default 4)")
    parser.add_argument("--disc-every", type=positive_int, default=1, help="disc update every N iterations")
    parser.add_argument("--reward", default="gail", help="gail (-log(1-D)) or logit (log D - log(1-D))")
    parser.add_argument("--eval-episodes", type=positive_int, default=100, help="greedy eval episodes (100)")
    parser.add_argument("--out", default=None, help="output folder (default outputs/gail/ENV-START-INIT)")
    parser.add_argument("--quiet", action="store_true", help="no per-update lines")
    parser.set_defaults(func=run_gail)


def run_gail(args) -> int:
    if not Path(args.init).is_dir():
        raise BadInputError(f"--init {args.init!r} is not a folder; give a frame-stack policy folder")
    out = Path(args.out) if args.out else DEFAULT_OUT_ROOT / f"{args.env}-{args.start}-{Path(args.init).name}"
    base = Args(
        env=args.env,
        start=args.start,
        init=args.init,
        expert=args.expert or f"{args.env}-dp-{args.start}",
        store=args.store,
        total_timesteps=args.steps,
        num_envs=args.num_envs,
        disc_max_accuracy=args.disc_max_accuracy,
        disc_updates_per_iter=args.disc_updates,
        disc_every=args.disc_every,
        reward_form=args.reward,
        eval_episodes=args.eval_episodes,
        quiet=args.quiet,
    )
    evals = {}
    for seed in range(args.seeds):
        result = main(replace(base, seed=seed, out=str(out / f"seed{seed}")))
        evals[f"seed{seed}"] = result["eval"] | {"disc_skipped": result["disc_skipped"]}
    summary = summarize(out) | {"gail_eval": evals}
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(json.dumps(evals, indent=2))
    print(f"wrote {out / 'summary.json'}")
    return 0
