"""``pomdp plot`` (learning curves of run folders) and ``pomdp reproduce encoders|belief|held-out``."""

import argparse
from dataclasses import asdict

from policies.keys import policy_keys_help
from pomdp_datasets.cliconfig import add_config_arguments, config_from_args
from pomdp_datasets.cliutil import add_store_argument
from pomdp_datasets.ray_session import LOCAL
from pomdp_datasets.store import LocalStore


def add_plot_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp plot``."""
    plot = subparsers.add_parser("plot", help=help_text)
    plot.add_argument("runs", nargs="+", metavar="RUN_DIR", help="`pomdp train` output folders")
    plot.add_argument("--out", default="outputs/plots", help="folder for the PNGs and curves.csv")
    plot.add_argument("--title", default="", help="figure title")
    plot.set_defaults(func=run_plot)


FLAGS = {"policy_args": "--policy-arg"}
PARSERS = {"encoders": (str, "ENCODER", "+"), "ray": (str, "ADDRESS", "?", LOCAL)}


def add_reproduce_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp reproduce`` (``encoders``, ``belief``, ``held-out``): options generated from the
    study configs."""
    from .belief import BeliefStudy
    from .held_out import HeldOutStudy
    from .study import EncoderStudy

    reproduce = subparsers.add_parser("reproduce", help=help_text)
    experiments = reproduce.add_subparsers(dest="experiment", required=True, metavar="EXPERIMENT")
    keys = {"epilog": policy_keys_help(), "formatter_class": argparse.RawDescriptionHelpFormatter}
    encoders = experiments.add_parser("encoders", help="all four encoders on one DP dataset version", **keys)
    add_config_arguments(encoders, EncoderStudy, flags=FLAGS, parsers=PARSERS)
    _add_run_options(encoders)
    encoders.set_defaults(func=run_reproduce)
    belief = experiments.add_parser(
        "belief",
        help="the encoder study with and without the belief loss, and what the belief heads learned",
        **keys,
    )
    add_config_arguments(belief, EncoderStudy, flags=FLAGS, parsers=PARSERS, skip=BELIEF_OWN)
    add_config_arguments(belief, BeliefStudy, skip=("task", "base"))
    belief.add_argument("--out", default=None, help="results folder (default outputs/reproduce/belief-TASK)")
    _add_run_options(belief)
    belief.set_defaults(func=run_reproduce_belief)
    held_out = experiments.add_parser(
        "held-out", help="pomdp a2d --layouts train with its defaults, per seed, on layouts it never saw"
    )
    add_config_arguments(
        held_out, HeldOutStudy, flags={"a2d_args": "--a2d-arg"}, parsers={"ray": PARSERS["ray"]}
    )
    held_out.add_argument("--progress", action="store_true", help="show progress bars")
    held_out.set_defaults(func=run_reproduce_held_out)


BELIEF_OWN = ("belief_weight", "out")  # set by the belief study itself, per arm


def _add_run_options(parser) -> None:
    add_store_argument(parser)
    parser.add_argument("--progress", action="store_true", help="show progress bars")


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
    study = config_from_args(EncoderStudy, args)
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
    from .study import EncoderStudy

    torch.set_num_threads(1)
    shared = config_from_args(EncoderStudy, args, skip=BELIEF_OWN)
    base = {k: v for k, v in asdict(shared).items() if k not in ("task", *BELIEF_OWN)} | {"out": args.out}
    study = config_from_args(BeliefStudy, args, skip=("task", "base"), task=shared.task, base=base)
    summary = run_belief_study(
        study, LocalStore(args.store), progress=args.progress, command=["pomdp", *args.argv]
    )
    print(summary["study"]["out"])
    return 0


def run_reproduce_held_out(args) -> int:
    """Run ``pomdp reproduce held-out``; prints a line per run, the table and where it is."""
    import torch

    from .held_out import HeldOutStudy, held_out_table, run_held_out

    torch.set_num_threads(1)
    study = config_from_args(HeldOutStudy, args)
    summary = run_held_out(study, progress=args.progress, echo=print)
    print(held_out_table(summary))
    print(study.out_folder)
    return 0
