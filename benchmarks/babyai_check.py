"""BabyAI's bot and the full-state DP expert on every BabyAI level: success, lengths, rates, planning time.

Per BabyAI level (``pomdp tasks --suite babyai``), on seeds 0, 1, ... until ``--seeds`` or a budget:

- **bot** (``collect --expert bot``, MiniGrid's ``BabyAIBot``): each episode is run by the collection
  loop's expert interface (``BotExpert``), its actions replayed in a fresh env; reported are the successes
  in the replay, the mean length, and the rate of the loop over the replay's (same actions, same process,
  so the ratio holds on a noisy machine). ``--bot-budget`` caps a level's seconds (the seeds done are
  reported).
- **dp** (``collect --expert dp``), on the levels it serves: the same, plus the median / p90 planning time
  at reset, and on every seed both experts finished, whether dp's episode is ever longer than the bot's
  (a full-state optimum never is). ``--dp-budget`` caps a level's seconds the same way.

An episode either expert fails to end within the level's step limit counts as a failure; an exception
(e.g. the bot's own assertion) is a failure with its message kept. The slow levels run last.

    python benchmarks/babyai_check.py [--levels BabyAI-GoToLocal-v0,...] [--seeds 1000]

Results: ``benchmarks/results/babyai_check.json`` and ``.md`` (``--out`` for others); a rerun of some
levels replaces only their rows. The bot runs on the levels ``collect`` refuses it too
(``BotExpert.measuring``), and dp on those ``collect`` refuses it (``DPExpert.measuring``):
``collect.experts.bot.BOT_REFUSED``, ``collect.experts.dp.DP_REFUSED`` and the README's BabyAI table
(``benchmarks/task_table.py``) are read from them.
"""

import argparse
import json
import time
from pathlib import Path

import numpy as np
from expert_episodes import BudgetSpent, deadline, episode, replay  # beside this script

from collect.envs import TASKS, make_env
from collect.experts.bot import BotExpert
from collect.experts.dp import DPExpert
from pomdp_datasets.errors import BadInputError

ROOT = Path(__file__).resolve().parents[1]


def run_expert(env_id: str, expert, seeds: int, budget: float) -> dict:
    """One expert on one level: per-seed lengths of the successes, failures, timings."""
    env, fresh = make_env(env_id), make_env(env_id)
    lengths: dict[int, int] = {}
    failures: dict[int, str] = {}
    plans, loop, base, stopped, spent = [], 0.0, 0.0, None, 0.0
    for seed in range(seeds):
        if spent >= budget:
            break
        t = time.perf_counter()
        try:
            with deadline(budget - spent):
                planning, actions, seconds = episode(env, expert, seed)
        except BudgetSpent:
            stopped = f"the budget ran out during seed {seed}"
            break
        except Exception as error:  # the bot asserts where it is lost; dp raises where it finds no plan
            failures[seed] = f"{type(error).__name__}: {error}"[:200]
            spent += time.perf_counter() - t
            continue
        ok, replayed = replay(fresh, seed, actions)
        spent += time.perf_counter() - t
        plans.append(planning)
        loop, base = loop + seconds, base + replayed
        if ok:
            lengths[seed] = len(actions)
        else:
            failures[seed] = f"no success in {len(actions)} steps"
    ms = np.array(plans) * 1e3
    return {
        "seeds": len(lengths) + len(failures),
        "successes": len(lengths),
        "lengths": {str(k): v for k, v in lengths.items()},
        "failures": {str(k): v for k, v in list(failures.items())[:10]},
        "failed": len(failures),
        "stopped": stopped,
        "mean_length": float(np.mean(list(lengths.values()))) if lengths else None,
        "plan_ms_median": float(np.median(ms)) if plans else None,
        "plan_ms_p90": float(np.percentile(ms, 90)) if plans else None,
        "episodes_per_s": len(plans) / loop if loop else None,
        "rate_vs_replay": base / loop if loop else None,
    }


def check_level(env_id: str, args) -> dict:
    """One level's row: the bot, dp where it serves the level, and dp against the bot on shared seeds."""
    row = {"task": env_id}
    for name, make, budget in (
        ("bot", BotExpert.measuring, args.bot_budget),
        ("dp", DPExpert.measuring, args.dp_budget),
    ):
        try:
            expert = make(env_id)
        except BadInputError as error:
            row[name] = {"served": False, "reason": str(error)}
            continue
        row[name] = {"served": True, **run_expert(env_id, expert, args.seeds, budget)}
    bot, dp = row["bot"], row["dp"]
    if bot.get("served") and dp.get("served"):
        shared = set(bot["lengths"]) & set(dp["lengths"])
        row["shared_seeds"] = len(shared)
        row["dp_longer"] = sorted(int(s) for s in shared if dp["lengths"][s] > bot["lengths"][s])
        row["dp_shorter"] = sum(dp["lengths"][s] < bot["lengths"][s] for s in shared)
    return row


def _slow_last(env_id: str) -> tuple[bool, str]:
    slow = ("Boss", "MiniBoss", "Synth", "BlockedUnlock", "KeyCorridor", "ObstructedMaze", "Maze", "Unlock")
    return any(w in env_id for w in slow), env_id


def _expert_cells(cell: dict) -> list[str]:
    if cell is None:
        return ["", "", "", ""]
    if not cell.get("served"):
        return ["not served", "", "", ""]
    rate = f"{cell['rate_vs_replay']:.2f}" if cell["rate_vs_replay"] else ""
    length = f"{cell['mean_length']:.1f}" if cell["mean_length"] else ""
    per_s = f"{cell['episodes_per_s']:.0f}" if cell["episodes_per_s"] else ""
    return [f"{cell['successes']}/{cell['seeds']}", length, per_s, rate]


def table(rows: list[dict]) -> str:
    """The rows as a Markdown table."""
    out = [
        "| level | bot success | bot mean length | bot episodes/s | bot rate vs replay "
        "| dp success | dp mean length | dp episodes/s | dp rate vs replay | dp plan ms median "
        "| dp shorter / shared seeds | dp longer |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        dp = r.get("dp") or {}
        plan = f"{dp['plan_ms_median']:.1f}" if dp.get("plan_ms_median") is not None else ""
        shared = f"{r['dp_shorter']}/{r['shared_seeds']}" if "shared_seeds" in r else ""
        longer = str(len(r["dp_longer"])) if "dp_longer" in r else ""
        cells = [r["task"], *_expert_cells(r.get("bot")), *_expert_cells(dp), plan, shared, longer]
        out.append(f"| {' | '.join(cells)} |")
    return "\n".join(out)


def write(args, rows: list[dict]) -> None:
    """The rows so far, as JSON and as the Markdown table (with failures and stops below it)."""
    args.out.write_text(
        json.dumps({"args": {k: str(v) for k, v in vars(args).items()}, "rows": rows}, indent=2)
    )
    notes = []
    for r in rows:
        for name in ("bot", "dp"):
            cell = r.get(name) or {}
            said = [f"seed {k}: {v}" for k, v in cell.get("failures", {}).items()]
            said += [cell["stopped"]] if cell.get("stopped") else []
            if said:
                notes.append(f"- {r['task']} {name}: " + "; ".join(said))
    body = table(rows) + ("\n\n" + "\n".join(notes) if notes else "")
    args.out.with_suffix(".md").write_text(body + "\n")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--levels", default=None, help="comma-separated BabyAI ids (default: all of them)")
    parser.add_argument("--seeds", type=int, default=1000, help="episodes per level and expert at most")
    parser.add_argument("--bot-budget", type=float, default=60.0, help="bot seconds per level at most")
    parser.add_argument("--dp-budget", type=float, default=60.0, help="dp seconds per level at most")
    parser.add_argument("--out", type=Path, default=ROOT / "benchmarks/results/babyai_check.json")
    args = parser.parse_args()
    every = [spec.env_id for spec in TASKS.values() if spec.suite == "babyai"]
    levels = args.levels.split(",") if args.levels else sorted(every, key=_slow_last)
    kept = json.loads(args.out.read_text())["rows"] if args.out.exists() else []
    rows = {row["task"]: row for row in kept}
    for env_id in levels:
        rows[env_id] = check_level(env_id, args)
        print(table([rows[env_id]]).splitlines()[-1], flush=True)
        write(args, [rows[k] for k in every if k in rows])
    print(f"written to {args.out} and {args.out.with_suffix('.md')}")


if __name__ == "__main__":
    main()
