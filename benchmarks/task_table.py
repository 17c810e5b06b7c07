"""Write the README's task table from the registry, the layout counts and ``dp_check``'s results.

One row per served task (``pomdp tasks``): the MiniGrid id, the short name, the family, the layouts from
the default start (``pomdp layouts``: exact where enumerated, ``~N`` where estimated from sampled resets)
and the DP expert's success and mean episode length over ``dp_check``'s seeds; then the refused ids with
their reason. The table replaces what stands between the README's ``<!-- tasks:begin -->`` and
``<!-- tasks:end -->`` lines; ``tests/test_readme_tasks.py`` checks its ids and names against the registry.

    python benchmarks/dp_check.py                             # benchmarks/results/dp_check.json
    pomdp layouts --start default --json > layouts.json       # optional: else counted here
    python benchmarks/task_table.py [--layouts layouts.json] [--dp-check PATH] [--readme README.md]
"""

import argparse
import json
from pathlib import Path

from collect.envs import REFUSED, TASKS
from collect.layouts_cli import layout_rows

ROOT = Path(__file__).resolve().parents[1]
BEGIN, END = "<!-- tasks:begin -->", "<!-- tasks:end -->"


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
    for spec in TASKS.values():
        counted = layouts.get(spec.name) or layout_rows([spec.name], "default")[0]
        success, length = dp_cells(dp_rows.get(spec.env_id))
        cells = [spec.env_id, f"`{spec.name}`", spec.family, layouts_cell(counted), success, length]
        out.append(f"| {' | '.join(cells)} |")
    out += ["", "Refused (one line saying why when named):", ""]
    out += [f"- {env_id}: {reason}" for env_id, reason in REFUSED.items()]
    return "\n".join(out)


def replace_between_markers(text: str, body: str) -> str:
    head, found, rest = text.partition(BEGIN)
    _, found_end, tail = rest.partition(END)
    if not (found and found_end):
        raise SystemExit(f"the README needs the lines {BEGIN} and {END}")
    return f"{head}{BEGIN}\n{body}\n{END}{tail}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--dp-check", type=Path, default=ROOT / "benchmarks/results/dp_check.json")
    parser.add_argument("--readme", type=Path, default=ROOT / "README.md")
    parser.add_argument("--layouts", type=Path, help="pomdp layouts --start default --json's output")
    args = parser.parse_args()
    dp_rows = {row["task"]: row for row in json.loads(args.dp_check.read_text())["rows"]}
    counted = json.loads(args.layouts.read_text()) if args.layouts else []
    layouts = {row["task"]: row for row in counted if row["start"] == "default"}
    args.readme.write_text(replace_between_markers(args.readme.read_text(), table(dp_rows, layouts)))
    print(f"{args.readme}: {len(TASKS)} tasks, {len(REFUSED)} refused")


if __name__ == "__main__":
    main()
