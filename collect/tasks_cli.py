"""``pomdp tasks``: every task the commands take as ``--env``, its MiniGrid id, starts and step limit."""

import json


def task_rows() -> list[dict]:
    """One row per task of the registry, in its order: name, env id, starts, and ``max_steps`` as the env
    itself sets it (an episode is truncated there)."""
    from collect.envs import TASKS, make_env  # here: ``pomdp tasks --help`` needs no MiniGrid

    rows = []
    for name, spec in TASKS.items():
        env = make_env(name)
        try:
            max_steps = int(env.unwrapped.max_steps)
        finally:
            env.close()
        rows.append(
            {"task": name, "env_id": spec.env_id, "starts": list(spec.starts), "max_steps": max_steps}
        )
    return rows


def add_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp tasks``."""
    parser = subparsers.add_parser("tasks", help=help_text)
    parser.add_argument("--json", action="store_true", help="print the table as a JSON list")
    parser.set_defaults(func=run_tasks)


def run_tasks(args) -> int:
    rows = task_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    table = [("TASK", "ENV ID", "STARTS", "MAX STEPS")]
    table += [(r["task"], r["env_id"], ", ".join(r["starts"]), str(r["max_steps"])) for r in rows]
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    for row in table:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())
    return 0
