"""``pomdp ppo``: PPO on the frame-stack policy from a BC checkpoint or from scratch, over several seeds."""

import json
from pathlib import Path

from pomdp_datasets.cliutil import positive_int
from pomdp_datasets.errors import BadInputError

from .multi_seed import run_seeds
from .ppo import CRITICS, Args

DEFAULT_OUT_ROOT = Path("outputs/ppo")


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("ppo", help="PPO fine-tuning of the frame-stack policy (or from scratch)")
    parser.add_argument("--init", required=True, help="frame-stack policy folder to start from, or 'none'")
    parser.add_argument("--env", default="memory-s7", help="task, e.g. memory-s7 or memory-s11")
    parser.add_argument("--start", default="midpoint", help="named start (default midpoint)")
    parser.add_argument(
        "--steps", type=positive_int, default=200_000, help="env steps per seed (default 200000)"
    )
    parser.add_argument("--seeds", type=positive_int, default=3, help="seeds 0..N-1 (default 3)")
    parser.add_argument("--first-seed", type=positive_int, default=0, help="first seed (default 0)")
    parser.add_argument("--num-envs", type=positive_int, default=16, help="vector envs (default 16)")
    parser.add_argument("--lr", type=float, default=2.5e-4, help="Adam learning rate (default 2.5e-4)")
    parser.add_argument("--ent-coef", type=float, default=0.01, help="entropy bonus (default 0.01)")
    parser.add_argument(
        "--critic", default="separate", help=f"critic: {', '.join(CRITICS)} (default separate)"
    )
    parser.add_argument("--eval-episodes", type=positive_int, default=100, help="greedy eval episodes (100)")
    parser.add_argument("--out", default=None, help="output folder (default outputs/ppo/ENV-START-INIT)")
    parser.add_argument("--quiet", action="store_true", help="no per-update lines")
    parser.set_defaults(func=run_ppo)


def run_ppo(args) -> int:
    init = None if args.init.lower() == "none" else args.init
    if init is not None and not Path(init).is_dir():
        raise BadInputError(f"--init {init!r} is not a folder; give a frame-stack policy folder or 'none'")
    name = "scratch" if init is None else Path(init).name
    out = Path(args.out) if args.out else DEFAULT_OUT_ROOT / f"{args.env}-{args.start}-{name}"
    ppo_args = Args(
        env=args.env,
        start=args.start,
        init=init,
        total_timesteps=args.steps,
        num_envs=args.num_envs,
        learning_rate=args.lr,
        ent_coef=args.ent_coef,
        critic=args.critic,
        eval_episodes=args.eval_episodes,
        quiet=args.quiet,
    )
    summary = run_seeds(ppo_args, args.seeds, out, first_seed=args.first_seed)
    print(json.dumps({key: value["mean"] for key, value in summary["aggregate"].items()}, indent=2))
    print(f"wrote {out / 'summary.json'}")
    return 0
