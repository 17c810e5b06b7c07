"""The umbrella ``pomdp`` command: ``pomdp collect|datasets|train|eval|ppo ...``.

Each command's module is imported only when that command runs, so ``pomdp datasets list`` does not pay
for torch; ``pomdp --help`` lists every command from the table below.
"""

import importlib
import sys
from collections.abc import Sequence

from pomdp_datasets.cliutil import OneLineParser, run

# command -> ("module" with ``add_parser(subparsers, help_text)``, or "module:function" naming another, and
# its one-line help: the only copy, shown by ``pomdp --help`` whether or not the command's module is loaded)
COMMANDS = {
    "collect": ("collect.cli", "collect expert demonstrations (same as `collect`)"),
    "datasets": (
        "pomdp_datasets.cli",
        "list, show, view, verify, diff, merge, push, pull, export, delete versions; clear caches",
    ),
    "train": ("methods.train_cli", "behaviour-clone a policy on a dataset version"),
    "eval": ("eval.cli", "evaluate a policy (or the dp/random agents) on seeded episodes"),
    "ppo": ("methods.ppo.cli", "PPO fine-tuning of the frame-stack policy (or from scratch)"),
    "gail": ("methods.gail.cli", "GAIL on BC-encoder history embeddings (no env reward)"),
    "plot": (
        "methods.reproduce.cli:add_plot_parser",
        "learning curves (PNG + CSV) of `pomdp train` run folders",
    ),
    "reproduce": (
        "methods.reproduce.cli:add_reproduce_parser",
        "reproduce the studies behind results/ (`reproduce encoders`, `reproduce belief`)",
    ),
    "a2d": ("methods.a2d.cli", "A2D rounds: collect, train, evaluate, learn the expert's reward"),
    "dagger": (
        "methods.dagger.cli",
        "DAgger rounds: the learner acts, the full-state dp expert labels, aggregate, train",
    ),
    "layouts": ("collect.layouts_cli", "count each task's layouts (distinct initial states) by enumeration"),
    "tasks": ("collect.tasks_cli", "list the tasks (--env), their MiniGrid ids, starts and step limits"),
    "policy": ("policies.cli", "what a trained policy folder is: type, dataset, training, metrics"),
}

# command -> "module:function"s adding more of its subcommands, from layers above the command's own module
# (``datasets export`` replays episodes in their env, which ``pomdp_datasets`` cannot import) or from
# modules of their own (``datasets delete``).
SUBCOMMANDS: dict[str, tuple[str, ...]] = {
    "datasets": (
        "collect.export_cli:add_export_parser",
        "pomdp_datasets.delete_cli:add_delete_parser",
        "pomdp_datasets.cache_cli:add_cache_parser",
    )
}


def build_parser(command: str | None = None) -> OneLineParser:
    """The parser; only ``command``'s module is imported (all of them when None, none when it names no
    command)."""
    parser = OneLineParser(
        prog="pomdp", description="Imitation learning under partial observability (MiniGrid)."
    )
    commands = parser.add_subparsers(
        dest="command", required=True, metavar="COMMAND", parser_class=OneLineParser
    )
    for name, (target, help_text) in COMMANDS.items():
        if command is None or name == command:
            module, _, function = target.partition(":")
            added = getattr(importlib.import_module(module), function or "add_parser")(commands, help_text)
            for extension in SUBCOMMANDS.get(name, ()):
                extension_module, _, extension_function = extension.partition(":")
                getattr(importlib.import_module(extension_module), extension_function)(added)
        else:
            commands.add_parser(name, help=help_text)
    return parser


def _main(argv: Sequence[str] | None) -> int:
    argv = list(sys.argv[1:] if argv is None else argv)
    command = next((arg for arg in argv if not arg.startswith("-")), None)
    # No known command (``pomdp --help``, a typo): the table's help texts are all the parser needs.
    args = build_parser(command if command in COMMANDS else "").parse_args(argv)
    args.argv = argv
    return args.func(args)


def main(argv: Sequence[str] | None = None) -> int:
    return run(_main, argv, "pomdp")


if __name__ == "__main__":
    sys.exit(main())
