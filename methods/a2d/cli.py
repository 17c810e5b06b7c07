"""``pomdp a2d``: parse, call :func:`methods.a2d.loop.run_a2d`, print one line per round and the final ref."""

from pomdp_datasets.cliutil import add_store_argument, key_value, positive_int
from pomdp_datasets.store import LocalStore


def _floats(text: str) -> tuple[float, ...]:
    return tuple(float(v) for v in text.split(","))


def add_parser(subparsers) -> None:
    """Add ``a2d`` to the umbrella command's subparsers."""
    parser = subparsers.add_parser(
        "a2d", help="A2D rounds: collect with the adapted expert, train, evaluate, learn the reward"
    )
    parser.add_argument("--env", default="memory-s11", help="Memory task (default memory-s11)")
    parser.add_argument("--start", default="default", help="start the rounds collect from (default default)")
    parser.add_argument("--name", default=None, help="dataset name (default ENV-a2d-START)")
    parser.add_argument("--out", default="outputs/a2d", help="folder for rounds, rewards, policies")
    parser.add_argument("--rounds", type=positive_int, default=3, help="most rounds (default 3)")
    parser.add_argument(
        "--episodes", type=positive_int, default=1000, help="episodes per round (default 1000)"
    )
    parser.add_argument("--seed", type=positive_int, default=0, help="root seed (default 0)")
    parser.add_argument("--workers", type=positive_int, default=1, help="collection processes")
    parser.add_argument("--look-steps", type=positive_int, default=12, help="look horizon (default 12)")
    parser.add_argument("--chooser", default="stop", choices=("stop", "fixed"), help="look chooser")
    parser.add_argument(
        "--temperatures", type=_floats, default=(1.0, 0.0), help="look temperature per round, comma list"
    )
    parser.add_argument("--memory-cap", type=positive_int, default=8, help="cap of the cue's age")
    parser.add_argument("--gamma", type=float, default=0.95, help="discount of the reward credit")
    parser.add_argument("--wrong-reward", type=float, default=-1.0, help="reward of the wrong terminal")
    parser.add_argument("--initial-reward", default=None, help="reward table JSON to start from")
    parser.add_argument("--policy", default="lstm", help="learner encoder (default lstm)")
    parser.add_argument("--epochs", type=positive_int, default=10, help="BC epochs per round (default 10)")
    parser.add_argument("--batch-size", type=positive_int, default=None, help="BC batch size")
    parser.add_argument("--lr", type=float, default=None, help="BC learning rate")
    parser.add_argument(
        "--belief-weight",
        type=float,
        default=None,
        help="belief loss weight of each round's BC (default: pomdp train's; 0 = plain BC)",
    )
    parser.add_argument(
        "--policy-arg",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="policy config field (repeatable)",
    )
    parser.add_argument("--eval-starts", default="default,aisle", help="comma list of eval starts")
    parser.add_argument("--eval-episodes", type=positive_int, default=200, help="episodes per eval start")
    parser.add_argument("--update-episodes", type=int, default=500, help="handover episodes per update")
    parser.add_argument("--update-temperature", type=float, default=None, help="look temperature there")
    parser.add_argument(
        "--key-top-share",
        type=float,
        default=None,
        help="ablation: share of episodes with the key on top, e.g. 0.75 (default: as the env draws them)",
    )
    parser.add_argument("--target", type=float, default=0.95, help="stop at this success on every start")
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bars")
    parser.set_defaults(func=run)


def run(args) -> int:
    from methods.a2d.loop import A2DConfig, run_a2d

    config = A2DConfig(
        env=args.env,
        start=args.start,
        name=args.name,
        out=args.out,
        rounds=args.rounds,
        episodes=args.episodes,
        seed=args.seed,
        workers=args.workers,
        look_steps=args.look_steps,
        chooser=args.chooser,
        temperatures=args.temperatures,
        memory_cap=args.memory_cap,
        gamma=args.gamma,
        wrong_reward=args.wrong_reward,
        initial_reward=args.initial_reward,
        policy=args.policy,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        belief_weight=args.belief_weight,
        policy_overrides=dict(args.policy_arg),
        eval_starts=tuple(s for s in args.eval_starts.split(",") if s),
        eval_episodes=args.eval_episodes,
        update_episodes=args.update_episodes,
        update_temperature=args.update_temperature,
        target=args.target,
        key_top_share=args.key_top_share,
    )
    records = run_a2d(
        config, LocalStore(args.store), progress=not args.quiet, echo=print, command=["pomdp", *args.argv]
    )
    print(records[-1]["dataset"])
    return 0
