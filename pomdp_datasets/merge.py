"""Join the shards of one collection (``collect --shard I/N``) into one version.

The shards' episodes are re-written in order through the same writer, so the merged version's files,
and so its content hash, equal those of the same collection run in one process.
"""

import json
import sys
from dataclasses import replace
from datetime import UTC, datetime

import numpy as np

from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_reader import read_episodes
from pomdp_datasets.v3_writer import INFO_PATH, V3Writer

MUST_AGREE = ("env", "env_id", "start", "expert", "expert_params", "seed", "lerobot_codebase_version")


def merge_shards(
    store: LocalStore, refs: list[str], name: str | None = None, command: list[str] | None = None
) -> Manifest:
    """Publish the shards ``refs`` (all N of one collection, any order) as the next version of one dataset.

    Args:
        store: The store holding the shards; the merged version goes there too.
        refs: The shard versions.
        name: The merged dataset's name; the shards' base name when None.
        command: Recorded in the manifest.

    Returns:
        The merged manifest.

    Raises:
        BadInputError: If a ref is not a shard, the shards disagree on what was collected, or some
            shard is missing or given twice.
    """
    manifests = [store.manifest(ref) for ref in refs]
    for ref, manifest in zip(refs, manifests, strict=True):
        if "shard" not in manifest.extra:
            raise BadInputError(f"{ref} is not a shard (collect it with --shard I/N)")
    first = manifests[0]
    for field in MUST_AGREE:
        values = {repr(getattr(m, field)) for m in manifests}
        if len(values) > 1:
            raise BadInputError(f"the shards disagree on {field}: {', '.join(sorted(values))}")
    count = first.extra["shard"]["count"]
    indices = sorted(m.extra["shard"]["index"] for m in manifests)
    if indices != list(range(count)):
        raise BadInputError(f"need shards 0..{count - 1} of {count} once each; got {indices}")
    ordered = sorted(zip(manifests, refs, strict=True), key=lambda pair: pair[0].extra["shard"]["index"])
    merged_name = name or first.extra["shard"]["base_name"]
    seeds: list[int] = []
    lengths: list[int] = []
    successes = 0
    with store.staging() as staged:
        info = json.loads((store.path(ordered[0][1]) / INFO_PATH).read_text())
        writer = V3Writer(staged, info["features"], fps=info["fps"], robot_type=info["robot_type"])
        for manifest, ref in ordered:
            episodes = read_episodes(store.path(ref), manifest.episode_seeds)
            writer.add(episodes)
            seeds.extend(manifest.episode_seeds)
            lengths.extend(len(ep) for ep in episodes)
            successes += sum(ep.succeeded for ep in episodes)
        info = writer.finalize()
        merged = replace(
            first,
            name=merged_name,
            parent=None,
            episode_seeds=seeds,
            episodes=info["total_episodes"],
            frames=info["total_frames"],
            success_rate=successes / len(lengths),
            mean_length=float(np.mean(lengths)),
            created=datetime.now(UTC).isoformat(timespec="seconds"),
            command=list(command if command is not None else sys.argv),
            extra={"merged_from": [m.ref for m, _ in ordered]},
        )
        return store.publish(staged, lambda version: replace(merged, version=version))
