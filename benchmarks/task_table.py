"""Write the README's task tables from the registry, the layout counts and the experts' checks.

MiniGrid (``pomdp tasks --suite minigrid``), between ``<!-- tasks:begin -->`` and ``<!-- tasks:end -->``:
per served task the id, the short name, the family, the layouts from the default start (``pomdp layouts``:
exact where enumerated, ``~N`` where estimated from sampled resets), the DP expert's success and mean
episode length over ``dp_check``'s seeds; then the refused ids with their reason.

BabyAI (``pomdp tasks --suite babyai``), between ``<!-- babyai:begin -->`` and ``<!-- babyai:end -->``: per
level the id, the short name, the experts that serve it, and per expert the success, mean episode length
and episodes a second in one process over ``babyai_check``'s seeds.

``tests/test_readme_tasks.py`` checks both tables' ids and names against the registry.

    python benchmarks/dp_check.py                             # benchmarks/results/dp_check.json
    python benchmarks/babyai_check.py                         # benchmarks/results/babyai_check.json
    pomdp layouts --start default --json > layouts.json       # optional: else counted here
    python benchmarks/task_table.py [--layouts layouts.json] [--dp-check PATH] [--babyai-check PATH]
    python benchmarks/task_table.py --suite babyai            # only the BabyAI table (no layout counting)
"""

import argparse
import json
from pathlib import Path

from collect.envs import REFUSED, TASKS, task_names
from collect.experts.bot import BOT_REFUSED
from collect.experts.dp import DP_REFUSED
from collect.layouts_cli import layout_rows

ROOT = Path(__file__).resolve().parents[1]
MARKERS = {
    "minigrid": ("<!-- tasks:begin -->", "<!-- tasks:end -->"),
    "babyai": ("<!-- babyai:begin -->", "<!-- babyai:end -->"),
}


def layouts_cell(row: dict) -> str:
    """``20,400`` (enumerated), ``~18,687`` (estimated) or ``>2,000`` (no sampled layout came up twice)."""
    if row["exact"]:
        return f"{row['layouts']:,}"
    if row["layouts"] is None:
        return f">{row['seen']:,}"
    return f"~{row['layouts']:,}"


def dp_cells(row: dict | None) -> tuple[str, str]:
    if row is None or not row.get("served"):
        return "", ""
    return f"{row['successes']}/{row['seeds']}", f"{row['mean_length']:.1f}"


def table(dp_rows: dict[str, dict], layouts: dict[str, dict]) -> str:
    out = [
        "| MiniGrid id | `--env` short name | family | layouts | dp success | dp mean length |",
        "|---|---|---|---|---|---|",
    ]
    for spec in (TASKS[name] for name in task_names("minigrid")):
        counted = layouts.get(spec.name) or layout_rows([spec.name], "default")[0]
        success, length = dp_cells(dp_rows.get(spec.env_id))
        cells = [spec.env_id, f"`{spec.name}`", spec.family, layouts_cell(counted), success, length]
        out.append(f"| {' | '.join(cells)} |")
    out += ["", "Refused (one line saying why when named):", ""]
    out += [f"- {env_id}: {reason}" for env_id, reason in REFUSED.items()]
    return "\n".join(out)


def _expert_cells(cell: dict | None) -> list[str]:
    if not cell or not cell.get("served") or not cell.get("seeds"):
        return ["", "", ""]
    length = f"{cell['mean_length']:.1f}" if cell["mean_length"] is not None else ""
    rate = f"{cell['episodes_per_s']:.0f}" if cell["episodes_per_s"] is not None else ""
    return [f"{cell['successes']}/{cell['seeds']}", length, rate]


def served_by(env_id: str, row: dict | None) -> str:
    """``bot, dp``, ``bot``, ``dp`` or ``none``: the experts ``collect`` takes on the level."""
    dp = bool(row and row["dp"].get("served")) and env_id not in DP_REFUSED
    experts = (["bot"] if env_id not in BOT_REFUSED else []) + (["dp"] if dp else [])
    return ", ".join(experts) or "none"


def babyai_table(rows: dict[str, dict]) -> str:
    out = [
        "| BabyAI id | `--env` short name | served by | bot success | bot mean length | bot episodes/s "
        "| dp success | dp mean length | dp episodes/s |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for spec in (TASKS[name] for name in task_names("babyai")):
        row = rows.get(spec.env_id)
        cells = [spec.env_id, f"`{spec.name}`", served_by(spec.env_id, row)]
        cells += _expert_cells(row and row["bot"]) + _expert_cells(row and row["dp"])
        out.append(f"| {' | '.join(cells)} |")
    for expert, refused in (("The bot", BOT_REFUSED), ("dp", DP_REFUSED)):
        if refused:
            out += ["", f"{expert} is refused on (one line saying why when named):", ""]
            out += [f"- {env_id}: {reason}" for env_id, reason in refused.items()]
    return "\n".join(out)


def replace_between_markers(text: str, body: str, suite: str = "minigrid") -> str:
    begin, end = MARKERS[suite]
    head, found, rest = text.partition(begin)
    _, found_end, tail = rest.partition(end)
    if not (found and found_end):
        raise SystemExit(f"the README needs the lines {begin} and {end}")
    return f"{head}{begin}\n{body}\n{end}{tail}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp-check", type=Path, default=ROOT / "benchmarks/results/dp_check.json")
    parser.add_argument("--babyai-check", type=Path, default=ROOT / "benchmarks/results/babyai_check.json")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    parser.add_argument("--layouts", type=Path, help="pomdp layouts --start default --json's output")
    parser.add_argument("--suite", choices=("all", *MARKERS), default="all", help="which table to write")
    args = parser.parse_args()
    text = args.readme.read_text()
    if args.suite in ("all", "minigrid"):
        dp_rows = {row["task"]: row for row in json.loads(args.dp_check.read_text())["rows"]}
        counted = json.loads(args.layouts.read_text()) if args.layouts else []
        layouts = {row["task"]: row for row in counted if row["start"] == "default"}
        text = replace_between_markers(text, table(dp_rows, layouts))
        print(f"{args.readme}: {len(task_names('minigrid'))} MiniGrid tasks, {len(REFUSED)} refused")
    if args.suite in ("all", "babyai"):
        babyai_rows = {row["task"]: row for row in json.loads(args.babyai_check.read_text())["rows"]}
        text = replace_between_markers(text, babyai_table(babyai_rows), "babyai")
        refused = f"the bot refused on {len(BOT_REFUSED)}, dp on {len(DP_REFUSED)}"
        print(f"{args.readme}: {len(task_names('babyai'))} BabyAI levels, {refused}")
    args.readme.write_text(text)


if __name__ == "__main__":
    main()
