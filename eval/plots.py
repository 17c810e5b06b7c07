"""Learning-curve plots (matplotlib, Agg): success vs epoch, wall time and training time; loss vs epoch.

One line per encoder (the mean over seeds), shaded between the seeds' min and max.
"""

from collections.abc import Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

from .curves import LOSS, SUCCESS, Curve, Run, curves_for, group_runs, load_run, write_curves_csv  # noqa: E402

# Fixed colours, so an encoder looks the same in every figure.
COLORS = {"single": "tab:gray", "framestack": "tab:orange", "lstm": "tab:blue", "transformer": "tab:green"}
# (file stem, metric, x axis, y label)
PANELS = (
    ("success_vs_epoch", SUCCESS, "epoch", "held-out success rate"),
    ("success_vs_wall_time", SUCCESS, "wall_time", "held-out success rate"),
    ("success_vs_train_time", SUCCESS, "train_time", "held-out success rate"),
    ("loss_vs_epoch", LOSS, "epoch", "training loss (cross-entropy)"),
)
CSV_NAME = "curves.csv"
XLABELS = {
    "epoch": "epoch",
    "wall_time": "wall time, evaluations included (s, mean over seeds)",
    "train_time": "training time, evaluations excluded (s, mean over seeds)",
}


def _draw(ax, curves: Sequence[Curve], metric: str, x_axis: str, ylabel: str) -> None:
    for curve in (c for c in curves if c.metric == metric):
        xs = {"epoch": curve.epochs, "wall_time": curve.wall_time, "train_time": curve.train_time}[x_axis]
        color = COLORS.get(curve.encoder)
        ax.plot(xs, curve.mean, marker=".", color=color, label=f"{curve.encoder} (n={curve.seeds})")
        ax.fill_between(xs, curve.low, curve.high, color=color, alpha=0.2, linewidth=0)
    ax.set_xlabel(XLABELS[x_axis])
    ax.set_ylabel(ylabel)
    if metric == SUCCESS:
        ax.set_ylim(-0.02, 1.02)
    else:
        ax.set_yscale("log")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8)


def plot_curves(curves: Sequence[Curve], out: Path | str, title: str = "") -> list[Path]:
    """Write one PNG per panel and ``curves.png`` with all of them side by side.

    Returns:
        The PNG paths, the combined figure last.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for stem, metric, x_axis, ylabel in PANELS:
        fig, ax = plt.subplots(figsize=(5.5, 4))
        _draw(ax, curves, metric, x_axis, ylabel)
        ax.set_title(f"{title} {stem.replace('_', ' ')}".strip(), fontsize=10)
        fig.tight_layout()
        fig.savefig(out / f"{stem}.png", dpi=110)
        plt.close(fig)
        written.append(out / f"{stem}.png")
    fig, axes = plt.subplots(1, len(PANELS), figsize=(5.2 * len(PANELS), 4.2))
    for ax, (_, metric, x_axis, ylabel) in zip(axes, PANELS, strict=True):
        _draw(ax, curves, metric, x_axis, ylabel)
    fig.suptitle(f"{title} (mean over seeds, shaded min–max)".strip(), fontsize=11)
    fig.tight_layout()
    fig.savefig(out / "curves.png", dpi=110)
    plt.close(fig)
    written.append(out / "curves.png")
    return written


def plot_runs(run_dirs: Sequence[Path | str], out: Path | str, title: str = "") -> list[Path]:
    """Load run folders, group them by encoder, write the PNGs and ``curves.csv`` into ``out``.

    Returns:
        The written files, ``curves.csv`` last.
    """
    curves = curves_for(group_runs(load_run(folder) for folder in run_dirs))
    pngs = plot_curves(curves, out, title)
    return [*pngs, write_curves_csv(curves, Path(out) / CSV_NAME)]


def plot_arms(arms: dict[str, Sequence[Run]], path: Path | str, title: str = "") -> Path:
    """Held-out success against epochs and against training seconds (log scales), one line style per arm
    (the first dashed, the second solid: e.g. plain BC and BC with the belief loss), a colour per encoder."""
    fig, axes = plt.subplots(1, 2, figsize=(11, 4.2))
    for (arm, runs), style in zip(arms.items(), ("--", "-", ":"), strict=False):
        for curve in curves_for(group_runs(runs), metrics=(SUCCESS,)):
            color = COLORS.get(curve.encoder)
            for ax, xs in zip(axes, (curve.epochs, curve.train_time), strict=True):
                ax.plot(xs, curve.mean, style, marker=".", color=color, label=f"{curve.encoder}, {arm}")
                ax.fill_between(xs, curve.low, curve.high, color=color, alpha=0.12, linewidth=0)
    for ax, x_axis in zip(axes, ("epoch", "train_time"), strict=True):
        ax.set_xscale("log")  # arms that differ tenfold in epochs and seconds, both legible
        ax.set_xlabel(f"{XLABELS[x_axis]}, log scale")
        ax.set_ylabel("held-out success rate")
        ax.set_ylim(-0.02, 1.02)
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
    names = " / ".join(
        f"{arm} ({style})" for arm, style in zip(arms, ("dashed", "solid", "dotted"), strict=False)
    )
    fig.suptitle(f"{title}: {names}; mean over seeds, shaded min–max".strip(": "), fontsize=11)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)
