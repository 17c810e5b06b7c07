"""``pomdp layouts``: how many layouts each task and start has, counted by enumeration."""

from collect.envs import TASKS, check_start, get_task
from collect.envs.layouts import enumerate_layouts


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
    print("| task | " + " | ".join(("start", "layouts")) + " |\n|---|---|---|")
    for name in names:
        for start in [args.start] if args.start else get_task(name).starts:
            print(f"| {name} | {start} | {len(enumerate_layouts(name, start)):,} |")
    return 0
