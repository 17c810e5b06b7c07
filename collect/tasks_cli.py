"""``pomdp tasks``: every task the commands take as ``--env``, its MiniGrid id, family, starts and step
limit; with ``--refused``, the MiniGrid ids the toolkit does not serve and why."""

import json
import warnings


def task_rows() -> list[dict]:
    """One row per task of the registry, in its order: name, env id, family, starts, and ``max_steps`` as
    the env itself sets it (an episode is truncated there)."""
    from collect.envs import TASKS, make_env  # here: ``pomdp tasks --help`` needs no MiniGrid

    rows = []
    for name, spec in TASKS.items():
        with warnings.catch_warnings():  # gymnasium's "out of date" note on a v0 id that has a v1
            warnings.simplefilter("ignore", DeprecationWarning)
            env = make_env(name)
        try:
            max_steps = int(env.unwrapped.max_steps)
        finally:
            env.close()
        rows.append(
            {
                "task": name,
                "env_id": spec.env_id,
                "family": spec.family,
                "starts": list(spec.starts),
                "max_steps": max_steps,
            }
        )
    return rows


def refused_rows() -> list[dict]:
    """One row per MiniGrid id the toolkit does not serve: the id and why."""
    from collect.envs import REFUSED

    return [{"env_id": env_id, "reason": reason} for env_id, reason in REFUSED.items()]


def add_parser(subparsers, help_text: str) -> None:
    """Register ``pomdp tasks``."""
    parser = subparsers.add_parser("tasks", help=help_text)
    parser.add_argument("--json", action="store_true", help="print the table as a JSON list")
    parser.add_argument("--refused", action="store_true", help="list the MiniGrid ids not served, and why")
    parser.set_defaults(func=run_tasks)


def _print_table(table: list[tuple[str, ...]]) -> None:
    widths = [max(len(row[i]) for row in table) for i in range(len(table[0]))]
    for row in table:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())


def run_tasks(args) -> int:
    rows = refused_rows() if args.refused else task_rows()
    if args.json:
        print(json.dumps(rows, indent=2))
    elif args.refused:
        _print_table([("ENV ID", "WHY NOT SERVED")] + [(r["env_id"], r["reason"]) for r in rows])
    else:
        table = [("TASK", "ENV ID", "FAMILY", "STARTS", "MAX STEPS")]
        table += [
            (r["task"], r["env_id"], r["family"], ", ".join(r["starts"]), str(r["max_steps"])) for r in rows
        ]
        _print_table(table)
    return 0
