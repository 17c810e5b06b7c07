"""Render a dataset's Hub card (README.md with YAML front matter) from its manifest."""

import json
import shlex
from importlib import resources
from string import Template

import numpy as np

from pomdp_datasets.layouts import layouts_summary
from pomdp_datasets.manifest import Manifest

HISTOGRAM_BINS = 10
BAR_WIDTH = 30
CARD_PICTURE = "episode-0.gif"  # pushed beside the card (pomdp_datasets.view.card_picture), not hashed


def length_histogram(lengths: np.ndarray) -> str:
    """Markdown table rows: episode-length bins, counts and a bar of block characters."""
    lengths = np.asarray(lengths)
    low, high = int(lengths.min()), int(lengths.max())
    edges = np.unique(np.linspace(low, high + 1, min(HISTOGRAM_BINS, high - low + 1) + 1).astype(int))
    counts, _ = np.histogram(lengths, bins=edges)
    rows = []
    for start, end, count in zip(edges[:-1], edges[1:], counts, strict=True):
        label = f"{start}" if end - start == 1 else f"{start}-{end - 1}"
        bar = "█" * int(round(BAR_WIDTH * count / max(counts.max(), 1)))
        rows.append(f"| {label} | {count} | {bar} |")
    return "\n".join(rows)


def picture_section(repo_id: str, version: str, picture: str | None) -> str:
    """The card's lines showing ``picture`` (a path in the repo) of episode 0; empty without one."""
    if picture is None:
        return ""
    return (
        f"![Episode 0: the whole grid, the cells the agent sees lit, beside its 7x7 view]({picture})\n\n"
        "Episode 0, drawn from its stored full state, with the action taken at each step. Any episode, "
        "as a GIF (or `--png FILE`: a sheet of its steps):\n\n"
        f"```bash\npomdp datasets view hub:{repo_id}@{version} --episode N\n```\n"
    )


def render_dataset_card(
    manifest: Manifest, repo_id: str, lengths: np.ndarray, picture: str | None = CARD_PICTURE
) -> str:
    """The card for ``manifest``'s version as pushed to ``repo_id``, showing ``picture`` (a path in the
    repo: a picture of its episode 0) where given."""
    template = Template(resources.files("cards").joinpath("dataset_card.md").read_text())
    return template.substitute(
        name=manifest.name,
        version=manifest.version,
        env=manifest.env,
        env_id=manifest.env_id,
        start=manifest.start,
        expert=manifest.expert,
        expert_params=json.dumps(manifest.expert_params, sort_keys=True),
        package_version=manifest.package_version,
        episodes=manifest.episodes,
        frames=manifest.frames,
        layouts=layouts_summary(manifest.layouts, manifest.extra.get("layout_split")),
        success_rate=f"{manifest.success_rate:.1%}",
        mean_length=f"{manifest.mean_length:.2f}",
        parent=manifest.parent or "none (a fresh collection)",
        seed=manifest.seed,
        content_hash=manifest.content_hash,
        codebase=manifest.lerobot_codebase_version,
        repo_id=repo_id,
        length_histogram=length_histogram(lengths),
        picture_section=picture_section(repo_id, manifest.version, picture),
        command=shlex.join(manifest.command),
        created=manifest.created,
        git_commit=manifest.git_commit or "unknown",
    )
