"""``pomdp layouts``: how many layouts each task and start has, counted by enumeration or estimated."""

import json

from collect.envs import TASKS, check_start, get_task
from collect.envs.layouts import count_layouts


def add_parser(subparsers, help_text: str) -> None:
    parser = subparsers.add_parser("layouts", help=help_text)
    parser.add_argument("--env", nargs="+", default=None, metavar="ENV", help="tasks (default: every task)")
    parser.add_argument("--start", default=None, help="only this start (default: each of the task's)")
    parser.add_argument("--json", action="store_true", help="print the rows as a JSON list")
    parser.set_defaults(func=run_layouts)


def layout_rows(names: list[str], start: str | None) -> list[dict]:
    """Per task and start: the count, whether it is exact, and the sampled resets behind an estimate
    (``layouts`` is None where no sampled layout came up twice: more than ``seen``)."""
    rows = []
    for name in names:
        spec = get_task(name)
        for each in [start] if start else spec.starts:
            counted = count_layouts(spec.name, each)
            rows.append(
                {
                    "task": spec.name,
                    "start": each,
                    "layouts": counted.estimate,
                    "seen": len(counted.layouts),
                    "exact": counted.exact,
                    "sampled_resets": counted.resets,
                }
            )
    return rows


def run_layouts(args) -> int:
    names = args.env or list(TASKS)
    for name in names:
        get_task(name)
        if args.start is not None:
            check_start(name, args.start)
    rows = layout_rows(names, args.start)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("| task | start | layouts | counted |\n|---|---|---|---|")
    for row in rows:
        count = f"{row['layouts']:,}" if row["layouts"] is not None else f"> {row['seen']:,}"
        how = "enumerated" if row["exact"] else f"estimated from {row['sampled_resets']:,} resets"
        print(f"| {row['task']} | {row['start']} | {count} | {how} |")
    return 0
