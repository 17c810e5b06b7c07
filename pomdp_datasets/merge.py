"""Join the shards of one collection (``collect --shard I/N``) into one version.

The shards' episodes are re-written in order through the same writer, so the merged version's files,
and so its content hash, equal those of the same collection run in one process.

Merging trusts nothing it can check: the shards must be the complete set 0..N-1 of one collection (the
same task, start, expert and parameters, root seed, episode total, shard count, base name and code), and
each shard must hold exactly its block of the collection's episodes and reset seeds. Anything else is
refused before a byte is written.
"""

import json
import sys
from dataclasses import dataclass, replace
from datetime import UTC, datetime

import numpy as np

from pomdp_datasets.command_line import recorded_command
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.layouts import version_layouts
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.progress import bar as progress_bar
from pomdp_datasets.refs import check_name, check_reserved_name, shard_bounds, shard_name
from pomdp_datasets.seeds import collection_seeds
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_reader import read_episodes
from pomdp_datasets.v3_writer import INFO_PATH, WRITER_FORMAT, V3Writer

# Manifest fields every shard of one collection shares.
MUST_AGREE = (
    "env",
    "env_id",
    "start",
    "expert",
    "expert_params",
    "seed",
    "package_version",
    "lerobot_codebase_version",
)
# Fields of a shard's ``extra["shard"]`` (written by collect) every shard of one collection shares.
SHARD_MUST_AGREE = ("base_name", "episodes_total", "count")
SHOWN_CHARS = 60  # a value longer than this is cut in a message, which stays one line


@dataclass(frozen=True)
class Shard:
    """One shard version about to be merged.

    Attributes:
        ref: The ref it was given as.
        manifest: Its manifest; ``extra["shard"]`` says which shard it is.
    """

    ref: str
    manifest: Manifest

    @property
    def info(self) -> dict:
        """What collect recorded of the shard: index, count, base_name, episodes_total, first_episode."""
        return self.manifest.extra["shard"]

    @property
    def index(self) -> int:
        """I of ``collect --shard I/N``."""
        return self.info["index"]


def merge_shards(
    store: LocalStore,
    refs: list[str],
    name: str | None = None,
    command: list[str] | None = None,
    progress: bool = False,
) -> Manifest:
    """Publish the shards ``refs`` (all N of one collection, any order) as the next version of one dataset.

    Args:
        store: The store holding the shards; the merged version goes there too.
        refs: The shard versions.
        name: The merged dataset's name; the shards' base name when None. It may not take the shard
            form ``.shard-I-of-N``.
        command: Recorded in the manifest.
        progress: Show a tqdm bar over the merged episodes.

    Returns:
        The merged manifest.

    Raises:
        BadInputError: If the name is bad or reserved for shards, a ref is not a shard, the shards come
            from different collections, or some shard is missing, given twice or not the block of
            episodes its index says; nothing is written then.
    """
    if name is not None:
        check_reserved_name(check_name(name))  # the arguments before any shard is read
    shards = check_shards(store, refs)
    merged_name = name or check_reserved_name(check_name(shards[0].info["base_name"]))
    store.check_writable()
    return _write_merged(store, shards, merged_name, command, progress)


def check_shards(store: LocalStore, refs: list[str]) -> list[Shard]:
    """The shards ``refs`` in index order, once checked to be the complete set of one collection.

    Raises:
        BadInputError: Naming the ref that is not a shard, the field and the two values two shards
            disagree on, the index given twice, the indexes missing, or the shard whose episodes are not
            its block of the collection.
    """
    shards = [Shard(ref, store.manifest(ref)) for ref in refs]
    for shard in shards:
        if "shard" not in shard.manifest.extra:
            raise BadInputError(f"{shard.ref} is not a shard (collect it with --shard I/N)")
    _check_one_collection(shards)
    ordered = _check_complete(shards)
    _check_seed_blocks(ordered)
    return ordered


def _check_one_collection(shards: list[Shard]) -> None:
    first = shards[0]
    for other in shards[1:]:
        pairs = [(f, getattr(first.manifest, f), getattr(other.manifest, f)) for f in MUST_AGREE]
        pairs += [(f, first.info.get(f), other.info.get(f)) for f in SHARD_MUST_AGREE]
        pairs.append(("layout_split", _layout_split(first), _layout_split(other)))
        if first.manifest.git_commit and other.manifest.git_commit:
            pairs.append(("git_commit", first.manifest.git_commit, other.manifest.git_commit))
        for field, mine, theirs in pairs:
            if mine != theirs:
                raise BadInputError(
                    f"{first.ref} and {other.ref} are not shards of one collection: "
                    f"{_difference(field, mine, theirs)}"
                )


def _layout_split(shard: Shard) -> dict | None:
    """Which layouts collect drew the shard's episodes from (``collect --layouts``), if it was told."""
    return shard.manifest.extra.get("layout_split")


def _difference(field: str, mine, theirs) -> str:
    """``field A vs B`` in one short line; for two dicts, only their first differing key."""
    if isinstance(mine, dict) and isinstance(theirs, dict):
        key = next(k for k in sorted(set(mine) | set(theirs), key=str) if mine.get(k) != theirs.get(k))
        field, mine, theirs = f"{field}[{key!r}]", mine.get(key), theirs.get(key)
    return f"{field} {_short(mine)} vs {_short(theirs)}"


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= SHOWN_CHARS else text[: SHOWN_CHARS - 3] + "..."


def _check_complete(shards: list[Shard]) -> list[Shard]:
    """The shards in index order, each of 0..N-1 exactly once."""
    count, base = shards[0].info["count"], shards[0].info["base_name"]
    by_index: dict[int, Shard] = {}
    for shard in shards:
        if shard.index in by_index:
            raise BadInputError(
                f"shard {shard.index} of {count} is given twice: {by_index[shard.index].ref} and {shard.ref}"
            )
        by_index[shard.index] = shard
    missing = [i for i in range(count) if i not in by_index]
    if missing:
        listed = ", ".join(map(str, missing))
        raise BadInputError(
            f"missing shard {listed} of {count} (first: {shard_name(base, missing[0], count)}); "
            f"merge needs each of 0..{count - 1} once"
        )
    return [by_index[i] for i in range(count)]


def _check_seed_blocks(ordered: list[Shard]) -> None:
    """Each shard holds its block of the collection's episodes; its reset seeds, their block of the root
    seed's stream, for all shards or (a collection given explicit reset seeds, which manifests do not
    record) for none."""
    first = ordered[0].manifest
    total, count = ordered[0].info["episodes_total"], ordered[0].info["count"]
    stream = collection_seeds(first.seed, total)
    from_stream: list[Shard] = []
    for shard in ordered:
        start, end = shard_bounds(total, shard.index, count)
        first_episode, episodes = shard.info.get("first_episode"), shard.manifest.episodes
        seeds = len(shard.manifest.episode_seeds)
        if (first_episode, episodes, seeds) != (start, end - start, end - start):
            raise BadInputError(
                f"{shard.ref} is not shard {shard.index} of {count} of {total} episodes, episodes "
                f"{start}..{end - 1}: its manifest says first_episode {first_episode}, {episodes} episodes, "
                f"{seeds} seeds"
            )
        if shard.manifest.episode_seeds == stream[start:end]:
            from_stream.append(shard)
    if from_stream and len(from_stream) < len(ordered):
        odd = next(s for s in ordered if s not in from_stream)
        raise BadInputError(
            f"{odd.ref}'s episode seeds are not its block of seed {first.seed}'s stream, while "
            f"{from_stream[0].ref}'s are: the shards were not collected with the same reset seeds"
        )


def _merged_extra(ordered: list[Shard]) -> dict:
    extra: dict = {"merged_from": [shard.manifest.ref for shard in ordered]}
    if _layout_split(ordered[0]) is not None:
        extra["layout_split"] = _layout_split(ordered[0])
    return extra


def _write_merged(
    store: LocalStore, ordered: list[Shard], name: str, command: list[str] | None, progress: bool
) -> Manifest:
    """Re-write the checked shards' episodes in order and publish them as the next version of ``name``."""
    seeds: list[int] = []
    lengths: list[int] = []
    successes = 0
    total = ordered[0].info["episodes_total"]
    with store.staging() as staged:
        info = json.loads((store.path(ordered[0].ref) / INFO_PATH).read_text())
        writer = V3Writer(staged, info["features"], fps=info["fps"], robot_type=info["robot_type"])
        with progress_bar(total, "ep", name, progress) as bar:
            for shard in ordered:
                episodes = read_episodes(store.path(shard.ref), shard.manifest.episode_seeds)
                writer.add(episodes)
                seeds.extend(shard.manifest.episode_seeds)
                lengths.extend(len(ep) for ep in episodes)
                successes += sum(ep.succeeded for ep in episodes)
                bar.update(len(episodes))
        info = writer.finalize()
        merged = replace(
            ordered[0].manifest,
            name=name,
            parent=None,
            episode_seeds=seeds,
            episodes=info["total_episodes"],
            frames=info["total_frames"],
            success_rate=successes / len(lengths),
            mean_length=float(np.mean(lengths)),
            created=datetime.now(UTC).isoformat(timespec="seconds"),
            command=recorded_command(command if command is not None else sys.argv),
            layouts=len(set(version_layouts(staged))),
            data_hash=writer.data_hash,
            writer_format=WRITER_FORMAT,
            extra=_merged_extra(ordered),
        )
        return store.publish(staged, lambda version: replace(merged, version=version))
