"""Where a benchmark writes its report: ``outputs/benchmarks/``, unless ``--write-results`` asks for the
committed ``benchmarks/results/`` (the numbers the README quotes), so a quick or local run never
overwrites them by accident."""

import argparse
from pathlib import Path

COMMITTED = Path(__file__).parent / "results"
SCRATCH = Path("outputs/benchmarks")


def add_argument(parser: argparse.ArgumentParser) -> None:
    """The ``--write-results`` flag every benchmark takes."""
    parser.add_argument(
        "--write-results",
        action="store_true",
        help=f"overwrite the committed {COMMITTED.parent.name}/{COMMITTED.name}/ (default: {SCRATCH}/)",
    )


def folder(args: argparse.Namespace) -> Path:
    """The folder the report goes to, created."""
    path = COMMITTED if args.write_results else SCRATCH
    path.mkdir(parents=True, exist_ok=True)
    return path
