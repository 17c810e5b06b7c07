"""The generic DP expert per MiniGrid task: success, optimality against the BFS oracle, planning time.

Per served task (``pomdp tasks``; the refused ones are listed with their reason), over ``--seeds``
episodes: the expert ``collect --expert dp`` runs (``DPExpert``) plans at reset and acts through the
episode (the collection loop), and its actions are replayed in a fresh ``gymnasium.make`` env (the
baseline). Reported: successes in the replay, the median / p90 planning time at reset, the mean plan
length, and the rate of the collection loop over the replay's (same actions, same process, so the ratio
holds on a noisy machine; target >= 0.8 for the small tasks). On the first ``--oracle-seeds`` seeds the
plan length is compared with the independent BFS over env copies (``tests/collect/bfs_oracle.py``),
until the task's oracle has used ``--oracle-budget`` seconds (the seed it is on then is abandoned; the
count done is reported). ``--plan-budget`` caps a task's total planning time the same way (the seeds
done are reported). The slow families run last.

    python benchmarks/dp_check.py [--tasks MiniGrid-DoorKey-8x8-v0,...] [--seeds 1000] [--oracle-seeds 100]

Results: ``benchmarks/results/dp_check.json`` and ``.md`` (``--out`` for others).
"""

import argparse
import json
import sys
import time
from collections import Counter
from pathlib import Path

import gymnasium
import numpy as np
from expert_episodes import BudgetSpent, deadline, episode, replay  # beside this script

from collect.envs import REFUSED, TASKS, make_env
from collect.experts.dp import DPExpert

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))  # the oracle lives in the test tree
from tests.collect.bfs_oracle import shortest_solution  # noqa: E402


def oracle_agrees(env, length: int, seconds: float) -> bool | None:
    """Does the oracle's optimum equal ``length``? ``None`` if it ran past ``seconds``."""
    try:
        with deadline(seconds):
            return shortest_solution(env, max_depth=length) == length
    except BudgetSpent:
        return None


def check_task(env_id: str, args) -> dict:
    """One task's row (or the reason it is not served)."""
    if env_id in REFUSED:
        return {"task": env_id, "served": False, "reason": REFUSED[env_id]}
    env, fresh = make_env(env_id), gymnasium.make(env_id)
    planner = DPExpert(env_id)
    plans, successes, loop, base, stopped = [], 0, 0.0, 0.0, None
    lengths: dict[int, int] = {}  # seed -> plan length, for the seeds planned
    errors: dict[int, str] = {}  # seed -> why the expert found no success in the steps left
    for seed in range(args.seeds):
        budget = args.plan_budget - sum(plans)
        if budget <= 0:
            break
        try:
            with deadline(budget):
                planning, actions, seconds = episode(env, planner, seed)
        except BudgetSpent:
            stopped = f"the planning budget (--plan-budget) ran out during seed {seed}"
            break
        except RuntimeError as error:
            errors[seed] = str(error)
            continue
        ok, replayed = replay(fresh, seed, actions)
        plans.append(planning)
        lengths[seed] = len(actions)
        successes += ok
        loop, base = loop + seconds, base + replayed
    agree, tried, spent = 0, 0, 0.0
    for seed, length in list(lengths.items())[: args.oracle_seeds]:
        if spent >= args.oracle_budget:
            break
        env.reset(seed=seed)
        t = time.perf_counter()
        same = oracle_agrees(env, length, args.oracle_budget - spent)
        spent += time.perf_counter() - t
        if same is None:
            break
        agree, tried = agree + same, tried + 1
    ms = np.array(plans) * 1e3
    return {
        "task": env_id,
        "served": True,
        "seeds": len(lengths) + len(errors),
        "successes": successes,
        "errors": {str(k): v for k, v in errors.items()},
        "stopped": stopped,
        "oracle_agree": agree,
        "oracle_seeds": tried,
        "plan_ms_median": float(np.median(ms)),
        "plan_ms_p90": float(np.percentile(ms, 90)),
        "mean_length": float(np.mean(list(lengths.values()))),
        "rate_vs_replay": base / loop,
    }


def _slow_last(env_id: str) -> tuple[bool, str]:
    return any(w in env_id for w in ("ObstructedMaze", "BlockedUnlock", "S6R3", "S5R3")), env_id


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    out = [
        "| task | success | oracle = plan | plan ms median | plan ms p90 | mean length | rate vs replay |",
        "|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        if not r["served"]:
            out.append(f"| {r['task']} | not served: {r['reason']} | | | | | |")
            continue
        out.append(
            f"| {r['task']} | {r['successes']}/{r['seeds']} | {r['oracle_agree']}/{r['oracle_seeds']} "
            f"| {r['plan_ms_median']:.2f} | {r['plan_ms_p90']:.2f} | {r['mean_length']:.1f} "
            f"| {r['rate_vs_replay']:.2f} |"
        )
    return "\n".join(out)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tasks", default=None, help="comma-separated MiniGrid ids (default: all of them)")
    parser.add_argument("--seeds", type=int, default=1000, help="episodes per task (success, timing)")
    parser.add_argument(
        "--oracle-seeds", type=int, default=100, help="episodes per task checked by the oracle"
    )
    parser.add_argument("--oracle-budget", type=float, default=30.0, help="oracle seconds per task at most")
    parser.add_argument("--plan-budget", type=float, default=60.0, help="planning seconds per task at most")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/dp_check.json")
    args = parser.parse_args()
    every = [spec.env_id for spec in TASKS.values()] + list(REFUSED)
    tasks = args.tasks.split(",") if args.tasks else sorted(every, key=_slow_last)
    earlier = json.loads(args.out.read_text()) if args.out.exists() else {"rows": []}
    for row in earlier["rows"]:  # rows written before each row kept its command: the file's command
        row.setdefault("command", command_of(earlier["args"]))
    rows = {row["task"]: row for row in earlier["rows"]}  # a rerun of some tasks replaces only their rows
    for env_id in tasks:
        rows[env_id] = {**check_task(env_id, args), "command": command_of(vars(args))}
        print(table([rows[env_id]]).splitlines()[-1], flush=True)
        write(args, [rows[k] for k in every if k in rows])
    print(table([rows[k] for k in every if k in rows]))
    print(f"written to {args.out} and {args.out.with_suffix('.md')}")


def write(args, rows: list[dict]) -> None:
    """The rows so far, as JSON and as the Markdown table (with each task's errors and stops below it)."""
    args.out.write_text(
        json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}, indent=2)
    )
    notes = [
        f"- {r['task']}: "
        + "; ".join([f"seed {k}: {v}" for k, v in r["errors"].items()] + [r["stopped"] or ""])
        for r in rows
        if r.get("errors") or r.get("stopped")
    ]
    commands = Counter(r["command"] for r in rows)
    made = "\n".join(f"- `{command}`: {n} tasks" for command, n in commands.items())
    args.out.with_suffix(".md").write_text(
        f"Made by\n\n{made}\n\n{table(rows)}\n\n" + "\n".join(notes) + "\n"
    )


def command_of(args: dict) -> str:
    """The command line of a run with these arguments (``vars(args)``, or the strings the JSON keeps)."""
    budgets = f"--oracle-budget {float(args['oracle_budget']):g} --plan-budget {float(args['plan_budget']):g}"
    tasks = "" if args.get("tasks") in (None, "None") else f" --tasks {args['tasks']}"
    seeds = f"--seeds {args['seeds']} --oracle-seeds {args['oracle_seeds']}"
    return f"python benchmarks/dp_check.py{tasks} {seeds} {budgets}"


if __name__ == "__main__":
    main()
