"""``pomdp train``: parse, call :func:`policies.train.train`, print where the policy is."""

from policies.train.config import DEFAULT_BELIEF_WEIGHT, ENCODERS, TrainConfig
from pomdp_datasets.cliutil import add_store_argument, key_value, positive_int
from pomdp_datasets.store import LocalStore


def add_parser(subparsers) -> None:
    """Register ``train`` on the umbrella ``pomdp`` command's subparsers."""
    parser = subparsers.add_parser(
        "train", help="behaviour cloning of an encoder on a dataset version (fast in-memory loader)"
    )
    parser.add_argument("--policy", required=True, choices=ENCODERS, help="encoder to train")
    parser.add_argument("--dataset", required=True, help="NAME@rN, NAME (latest) or hub:ORG/REPO@rN")
    parser.add_argument("--epochs", type=positive_int, default=20, help="passes over the data (default 20)")
    parser.add_argument(
        "--batch-size", type=positive_int, default=None, help="windows (default 256) or episodes (default 32)"
    )
    parser.add_argument("--lr", type=float, default=None, help="AdamW learning rate (default: the preset)")
    parser.add_argument(
        "--belief-weight",
        type=float,
        default=None,
        help="weight of the belief loss, decoding the privileged full state (default "
        f"{DEFAULT_BELIEF_WEIGHT:g}; 0 = plain behaviour cloning)",
    )
    parser.add_argument("--seed", type=positive_int, default=0, help="seed of weights and order (default 0)")
    parser.add_argument(
        "--out", default=None, help="run folder (default outputs/train/DATASET-VERSION-POLICY-sSEED)"
    )
    parser.add_argument(
        "--eval-every", type=positive_int, default=5, help="evaluate every N epochs and at the end; 0 = never"
    )
    parser.add_argument("--eval-episodes", type=positive_int, default=50, help="episodes per evaluation")
    parser.add_argument(
        "--eval-train-seeds", action="store_true", help="also evaluate on the dataset's own episode seeds"
    )
    parser.add_argument(
        "--save-every", type=positive_int, default=5, help="checkpoint every N epochs (and at the end)"
    )
    parser.add_argument(
        "--resume", action="store_true", help="continue from the run folder's last checkpoint"
    )
    parser.add_argument("--workers", type=positive_int, default=1, help="env processes for evaluations")
    parser.add_argument("--device", default="cpu", help="torch device (default cpu)")
    parser.add_argument(
        "--policy-arg",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="set a policy config field, e.g. --policy-arg feature_dim=64 (repeatable)",
    )
    add_store_argument(parser)
    parser.add_argument("--quiet", action="store_true", help="no progress bar")
    parser.set_defaults(func=run_train)


def run_train(args) -> int:
    """Run ``pomdp train``; prints the final metrics, then the ``final/`` folder last."""
    from eval.training import RolloutEvaluator
    from policies.train.loop import train

    config = TrainConfig(
        policy=args.policy,
        dataset=args.dataset,
        epochs=args.epochs,
        batch_size=args.batch_size,
        lr=args.lr,
        belief_weight=args.belief_weight,
        seed=args.seed,
        out=args.out,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        eval_train_seeds=args.eval_train_seeds,
        save_every=args.save_every,
        workers=args.workers,
        device=args.device,
        policy_overrides=dict(args.policy_arg),
    )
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
    metrics = result.metrics
    line = f"epoch {metrics.get('epoch')}: loss {metrics.get('loss', float('nan')):.4f}"
    line += f", accuracy {metrics.get('accuracy', float('nan')):.1%}"
    if "eval_success_rate" in metrics:
        line += f", eval success {metrics['eval_success_rate']:.1%} ({metrics['eval_episodes']} episodes)"
    print(line)
    print(result.final)
    return 0
