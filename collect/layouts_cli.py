"""``pomdp layouts``: how many layouts each task and start has, counted by enumeration or estimated."""

from collect.envs import TASKS, check_start, get_task
from collect.envs.layouts import count_layouts


def add_parser(subparsers, help_text: str) -> None:
    parser = subparsers.add_parser("layouts", help=help_text)
    parser.add_argument("--env", nargs="+", default=None, metavar="ENV", help="tasks (default: every task)")
    parser.add_argument("--start", default=None, help="only this start (default: each of the task's)")
    parser.set_defaults(func=run_layouts)


def run_layouts(args) -> int:
    names = args.env or list(TASKS)
    for name in names:
        get_task(name)
        if args.start is not None:
            check_start(name, args.start)
    print("| task | start | layouts | counted |\n|---|---|---|---|")
    for name in names:
        for start in [args.start] if args.start else get_task(name).starts:
            counted = count_layouts(get_task(name).name, start)
            how = "enumerated" if counted.exact else f"estimated from {counted.resets:,} resets"
            count = f"{counted.estimate:,}" if counted.estimate is not None else f"> {len(counted.layouts):,}"
            print(f"| {get_task(name).name} | {start} | {count} | {how} |")
    return 0
