"""Training curves and the final table of the GAIL runs, from the committed files under ``runs/``.

Reads ``runs/<config>/seed<N>/{log.jsonl,result.json}`` (and ``runs/{dp-expert,bc-init}/eval.json``), writes
``curves.png`` (one panel per logged measure against env steps, one colour per config, one line style per
seed) and ``table.md`` (the README's table: greedy eval of ``result.json``, discriminator columns from
``log.jsonl``).

    .venv/bin/python results/gail/plot.py
"""

import json
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

HERE = Path(__file__).resolve().parent
RUNS = HERE / "runs"
CONFIGS = {
    "plain": "GAIL `-log(1-D)`, plain (4 disc steps/iter)",
    "limited": "GAIL `-log(1-D)`, limited (acc ≤ 0.65, 1 step/iter)",
    "logit-plain": "GAIL logit `log D − log(1−D)`, plain",
    "logit-limited": "GAIL logit, limited (acc ≤ 0.65, 1 step/iter)",
}
PANELS = (
    ("success_rate", "training-episode success"),
    ("mean_return", "env return (not the reward it gets)"),
    ("mean_length", "episode length"),
    ("disc_accuracy", "discriminator accuracy"),
    ("gail_reward", "mean GAIL reward per step"),
    ("entropy", "policy entropy"),
)
STYLES = ("-", "--", ":", "-.")


def read_log(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "log.jsonl").read_text().splitlines() if line]


def seeds(config: str) -> list[Path]:
    return sorted((RUNS / config).glob("seed*/"), key=lambda p: int(p.name.removeprefix("seed")))


def plot_curves(out: Path) -> None:
    fig, axes = plt.subplots(2, 3, figsize=(15, 9), sharex=True)
    for colour, (config, label) in enumerate(CONFIGS.items()):
        for run, style in zip(seeds(config), STYLES, strict=False):
            rows = read_log(run)
            for ax, (key, _) in zip(axes.flat, PANELS, strict=True):
                points = [(r["env_steps"], r[key]) for r in rows if r[key] is not None]
                name = f"{label.replace('`', '')}, {run.name}"
                ax.plot(*zip(*points, strict=True), style, color=f"C{colour}", marker=".", label=name)
    for ax, (_, title) in zip(axes.flat, PANELS, strict=True):
        ax.set_title(title)
        ax.grid(alpha=0.3)
    for ax in axes[1]:
        ax.set_xlabel("env steps")
    handles, labels = axes[0, 0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="lower center", ncol=3, fontsize=8)
    fig.suptitle("GAIL on memory-s7 from the midpoint (BC frame-stack init, no env reward)")
    fig.tight_layout(rect=(0, 0.08, 1, 1))
    fig.savefig(out, dpi=110)


def per_seed(values: list, fmt: str) -> str:
    return " / ".join(fmt.format(v) for v in values)


def table_row(label: str, evals: list[dict], logs: list[list[dict]] | None) -> str:
    cells = [label, str(len(evals)) if logs is not None else "–"]
    for key, fmt in (
        ("success_rate", "{:.2f}"),
        ("mean_reward", "{:.2f}"),
        ("mean_length", "{:.1f}"),
        ("explore_left_share", "{:.2f}"),
        ("saw_cue_rate", "{:.2f}"),
    ):
        cells.append(per_seed([e[key] for e in evals], fmt))
    if logs is None:
        cells += ["–", "–", "–"]
    else:
        cells.append(per_seed([rows[-1]["disc_skipped"] for rows in logs], "{}") + f" of {len(logs[0])}")
        cells.append(per_seed([rows[-1]["disc_accuracy"] for rows in logs], "{:.2f}"))
        cells.append(per_seed([rows[-1]["success_rate"] for rows in logs], "{:.2f}"))
    return "| " + " | ".join(cells) + " |"


def write_table(out: Path) -> None:
    lines = [
        "| run | seeds | success | reward | length | explore left (x ≤ start−2) | saw_cue "
        "| disc updates skipped | last disc acc | last iter train success |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    references = {"dp-expert": "DP expert (the demonstrations; full state)", "bc-init": "BC init (no GAIL)"}
    for name, label in references.items():
        reference = json.loads((RUNS / name / "eval.json").read_text())["eval"]
        lines.append(table_row(label, [reference], None))
    for config, label in CONFIGS.items():
        runs = seeds(config)
        evals = [json.loads((run / "result.json").read_text())["eval"] for run in runs]
        lines.append(table_row(label, evals, [read_log(run) for run in runs]))
    out.write_text("\n".join(lines) + "\n")


def main() -> None:
    plot_curves(HERE / "curves.png")
    write_table(HERE / "table.md")
    print(f"wrote {HERE / 'curves.png'} and {HERE / 'table.md'}")


if __name__ == "__main__":
    main()
