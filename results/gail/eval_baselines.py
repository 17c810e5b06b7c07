"""The table's reference rows: the BC init (the untrained generator) and the DP expert (the demonstrator).

Both get GAIL's own greedy eval (``evaluate`` + ``explore_left_share``, the eval seeds of a seed-0 run), so
their rows compare with the runs' ``result.json``. The DP expert reads the full state, so it shows what the
demonstrations do from this start, not what a partially observing agent can do.

    .venv/bin/python results/gail/eval_baselines.py outputs/ppo-finetune/bc/memory-s7 results/gail/runs
"""

import argparse
import json
from pathlib import Path

import torch

from eval.agents import ExpertAgent, PolicyAgent
from eval.rollout import eval_seeds, evaluate
from methods.gail.gail import LEFT_MARGIN, explore_left_share
from methods.ppo.actor import load_actor


def measure(agent, env: str, start: str, episodes: int, seed: int) -> dict:
    """``evaluate_gail``'s measures for any agent (it takes a policy only)."""
    ev = evaluate(agent, env, start, episodes=episodes, seed=seed)
    keys = ("episodes", "success_rate", "mean_reward", "mean_length", "saw_cue_rate")
    result = {k: getattr(ev, k) for k in keys} | {"success_ci95": list(ev.success_ci95)}
    seeds = eval_seeds(seed, episodes)
    result["explore_left_share"] = explore_left_share(agent, env, start, seeds, LEFT_MARGIN)
    return result


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("init", help="BC frame-stack policy folder")
    parser.add_argument("runs", help="folder to write bc-init/eval.json and dp-expert/eval.json into")
    parser.add_argument("--env", default="memory-s7")
    parser.add_argument("--start", default="midpoint")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--episodes", type=int, default=100)
    args = parser.parse_args()
    torch.set_num_threads(1)
    common = {"env": args.env, "start": args.start, "episodes": args.episodes, "seed": args.seed}
    agents = {"bc-init": PolicyAgent(load_actor(args.init)), "dp-expert": ExpertAgent("dp")}
    for name, agent in agents.items():
        report = {"agent": args.init if name == "bc-init" else "dp", **common}
        report["eval"] = measure(agent, args.env, args.start, args.episodes, args.seed)
        out = Path(args.runs) / name / "eval.json"
        out.parent.mkdir(parents=True, exist_ok=True)
        out.write_text(json.dumps(report, indent=2) + "\n")
        print(name, json.dumps(report["eval"]))


if __name__ == "__main__":
    main()
