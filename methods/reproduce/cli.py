"""``pomdp plot`` (learning curves of run folders) and ``pomdp reproduce encoders`` (the encoder study)."""

from policies.train.config import DEFAULT_BELIEF_WEIGHT, ENCODERS
from pomdp_datasets.cliutil import key_value, positive_int
from pomdp_datasets.store import LocalStore


def add_plot_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp plot``."""
    plot = subparsers.add_parser("plot", help=help_text)
    plot.add_argument("runs", nargs="+", metavar="RUN_DIR", help="`pomdp train` output folders")
    plot.add_argument("--out", default="outputs/plots", help="folder for the PNGs and curves.csv")
    plot.add_argument("--title", default="", help="figure title")
    plot.set_defaults(func=run_plot)


def add_reproduce_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp reproduce`` (``encoders``, ``belief``)."""
    reproduce = subparsers.add_parser("reproduce", help=help_text)
    experiments = reproduce.add_subparsers(dest="experiment", required=True, metavar="EXPERIMENT")
    encoders = experiments.add_parser("encoders", help="all four encoders on one DP dataset version")
    _add_study_arguments(encoders, "results/encoders-TASK")
    encoders.add_argument(
        "--belief-weight",
        type=float,
        default=0.0,
        help="belief loss weight of every run (default 0: the study's plain behaviour cloning)",
    )
    encoders.set_defaults(func=run_reproduce)
    belief = experiments.add_parser(
        "belief", help="the encoder study with and without the belief loss, and what the belief heads learned"
    )
    _add_study_arguments(belief, "results/belief-TASK")
    belief.add_argument(
        "--belief-weight",
        type=float,
        default=DEFAULT_BELIEF_WEIGHT,
        help=f"belief loss weight of the belief arm (default {DEFAULT_BELIEF_WEIGHT:g})",
    )
    belief.add_argument(
        "--plain-epochs", type=positive_int, default=None, help="epochs of the plain arm (default: --epochs)"
    )
    belief.add_argument(
        "--probe-episodes", type=positive_int, default=200, help="held-out DP episodes to probe the heads on"
    )
    belief.set_defaults(func=run_reproduce_belief)


def _add_study_arguments(parser, default_out: str) -> None:
    """The options of an encoder study (``reproduce encoders`` and each arm of ``reproduce belief``)."""
    parser.add_argument("--task", required=True, choices=("doorkey-8x8", "memory-s11"))
    parser.add_argument(
        "--encoders",
        nargs="+",
        choices=ENCODERS,
        default=list(ENCODERS),
        metavar="ENCODER",
        help=f"encoders to train (default: all of {', '.join(ENCODERS)})",
    )
    parser.add_argument("--seeds", type=positive_int, default=3, help="training seeds per encoder")
    parser.add_argument("--episodes", type=positive_int, default=None, help="DP episodes in the dataset")
    parser.add_argument("--epochs", type=positive_int, default=None, help="epochs per run (all encoders)")
    parser.add_argument("--eval-every", type=positive_int, default=None, help="evaluate every N epochs")
    parser.add_argument("--eval-episodes", type=positive_int, default=100, help="held-out episodes per eval")
    parser.add_argument("--collect-seed", type=int, default=0, help="root seed of the dataset (default 0)")
    parser.add_argument("--out", default=None, help=f"results folder (default {default_out})")
    parser.add_argument("--runs-root", default=None, help="run folders (default outputs/reproduce/OUT)")
    parser.add_argument(
        "--policy-arg",
        type=key_value,
        action="append",
        default=[],
        metavar="KEY=VALUE",
        help="policy config field for every encoder, e.g. feature_dim=16 (repeatable)",
    )
    parser.add_argument(
        "--lr", type=float, default=None, help="learning rate of every encoder (default 1e-3)"
    )
    parser.add_argument(
        "--episode-batch",
        type=positive_int,
        default=None,
        help="episodes per batch for lstm/transformer (32)",
    )
    parser.add_argument("--workers", type=positive_int, default=1, help="env processes for evaluations")
    parser.add_argument(
        "--jobs", type=positive_int, default=1, help="training runs at once, one process each (default 1)"
    )
    parser.add_argument("--store", default=None, help="store folder (default $POMDP_STORE)")
    parser.add_argument("--progress", action="store_true", help="show progress bars")


def _study_settings(args) -> dict:
    """The :class:`~methods.reproduce.study.EncoderStudy` fields the command line gave."""
    return dict(
        encoders=tuple(args.encoders),
        seeds=args.seeds,
        episodes=args.episodes,
        epochs=args.epochs,
        eval_every=args.eval_every,
        eval_episodes=args.eval_episodes,
        collect_seed=args.collect_seed,
        out=args.out,
        runs_root=args.runs_root,
        policy_args=dict(args.policy_arg),
        workers=args.workers,
        lr=args.lr,
        episode_batch=args.episode_batch,
        jobs=args.jobs,
    )


def run_plot(args) -> int:
    """Run ``pomdp plot``; prints each written file."""
    from eval.plots import plot_runs

    for path in plot_runs(args.runs, args.out, args.title):
        print(path)
    return 0


def run_reproduce(args) -> int:
    """Run ``pomdp reproduce encoders``; prints the table and where the results are."""
    import torch

    from eval.cue_window import task_analysis

    from .study import EncoderStudy, run_study

    torch.set_num_threads(1)
    study = EncoderStudy(task=args.task, belief_weight=args.belief_weight, **_study_settings(args))
    summary = run_study(
        study,
        LocalStore(args.store),
        progress=args.progress,
        command=["pomdp", *args.argv],
        extra_analysis=task_analysis(args.task),
    )
    print(f"{summary['dataset']['ref']}: {summary['runs_wall_time_s_total']:.0f} s of training runs")
    print(summary["study"]["out"])
    return 0


def run_reproduce_belief(args) -> int:
    """Run ``pomdp reproduce belief``; prints where the comparison is."""
    import torch

    from .belief import BeliefStudy, run_belief_study

    torch.set_num_threads(1)
    study = BeliefStudy(
        task=args.task,
        belief_weight=args.belief_weight,
        plain_epochs=args.plain_epochs,
        probe_episodes=args.probe_episodes,
        base=_study_settings(args),
    )
    summary = run_belief_study(
        study, LocalStore(args.store), progress=args.progress, command=["pomdp", *args.argv]
    )
    print(summary["study"]["out"])
    return 0
