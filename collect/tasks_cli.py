"""``pomdp tasks``: every task the commands take as ``--env``, its suite, gymnasium id, family, starts and
step limit; with ``--refused``, the ids the toolkit does not serve and why."""

import json


def task_rows(suite: str | None = None) -> list[dict]:
    """One row per task of the registry, in its order (only ``suite``'s where given): name, suite, env id,
    family, starts, ``max_steps`` (where an episode is truncated: for a BabyAI level the bound over its
    missions, as each reset sets its own) and whether the limit is ``per_mission``."""
    from collect.envs import TASKS, step_limit, task_names  # here: ``pomdp tasks --help`` needs no MiniGrid

    rows = []
    for name in task_names(suite):
        spec = TASKS[name]
        rows.append(
            {
                "task": name,
                "suite": spec.suite,
                "env_id": spec.env_id,
                "family": spec.family,
                "starts": list(spec.starts),
                "max_steps": step_limit(name),
                "per_mission": spec.suite == "babyai",
            }
        )
    return rows


def refused_rows() -> list[dict]:
    """One row per gymnasium id of MiniGrid's the toolkit does not serve: the id and why."""
    from collect.envs import REFUSED

    return [{"env_id": env_id, "reason": reason} for env_id, reason in REFUSED.items()]


def add_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp tasks``."""
    parser = subparsers.add_parser("tasks", help=help_text)
    parser.add_argument("--json", action="store_true", help="print the table as a JSON list")
    parser.add_argument("--refused", action="store_true", help="list the ids not served, and why")
    parser.add_argument("--suite", help="only one suite's tasks: minigrid or babyai (default: both)")
    parser.set_defaults(func=run_tasks)


def _print_table(table: list[tuple[str, ...]]) -> None:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    for row in table:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())


def _limit(row: dict) -> str:
    return f"<={row['max_steps']}" if row["per_mission"] else str(row["max_steps"])


def run_tasks(args) -> int:
    rows = refused_rows() if args.refused else task_rows(args.suite)
    if args.json:
        print(json.dumps(rows, indent=2))
    elif args.refused:
        _print_table([("ENV ID", "WHY NOT SERVED")] + [(r["env_id"], r["reason"]) for r in rows])
    else:
        table = [("TASK", "SUITE", "ENV ID", "FAMILY", "STARTS", "MAX STEPS")]
        table += [
            (r["task"], r["suite"], r["env_id"], r["family"], ", ".join(r["starts"]), _limit(r)) for r in rows
        ]
        _print_table(table)
        if any(r["per_mission"] for r in rows):
            print("(<=N: a BabyAI level sets its limit at each reset from its mission; N is the bound)")
    return 0
