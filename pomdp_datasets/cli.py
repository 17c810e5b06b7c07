"""``pomdp datasets ...``: list, show, verify and view versions in the local store."""

import argparse
import contextlib
import json
import sys
from dataclasses import asdict

from pomdp_datasets import hub, hub_pull
from pomdp_datasets.catalog import read_catalog, version_problem
from pomdp_datasets.cliutil import add_store_argument, positive_int
from pomdp_datasets.env_state import folder_summary
from pomdp_datasets.errors import PomdpError
from pomdp_datasets.integrity import UNPINNED_NOTE, is_pinned
from pomdp_datasets.layouts import layouts_summary, version_layouts
from pomdp_datasets.manifest import IntegrityError, Manifest
from pomdp_datasets.merge import merge_shards
from pomdp_datasets.resolve import verified_dataset
from pomdp_datasets.store import LocalStore


def add_parser(subparsers, help_text: str):
    """Add ``datasets`` and its commands; returns its subparsers, for the commands of higher layers."""
    parser = subparsers.add_parser("datasets", help=help_text)
    commands = parser.add_subparsers(dest="datasets_command", required=True, metavar="COMMAND")

    listing = commands.add_parser("list", help="datasets and versions in the store, or in a Hub repo")
    listing.add_argument("--repo", default=None, help="list this Hub dataset repo's versions (ORG/NAME)")
    listing.add_argument("--json", action="store_true", help="print every version's summary as JSON")
    _hub_arguments(listing)
    add_store_argument(listing)
    listing.set_defaults(func=list_datasets)

    show = commands.add_parser("show", help="one version: manifest, counts, LeRobot root")
    show.add_argument("ref", help="NAME@rN or NAME (latest)")
    show.add_argument("--json", action="store_true", help="print the manifest as JSON")
    add_store_argument(show)
    show.set_defaults(func=show_dataset)

    verify = commands.add_parser("verify", help="re-hash a version against its manifest")
    verify.add_argument("ref", help="NAME@rN or NAME (latest)")
    _quiet_argument(verify)
    add_store_argument(verify)
    verify.set_defaults(func=verify_dataset)

    diff = commands.add_parser("diff", help="what changed between two versions: parameters, counts, files")
    diff.add_argument("ref_a", help="NAME@rN")
    diff.add_argument("ref_b", help="NAME@rM")
    add_store_argument(diff)
    diff.set_defaults(func=diff_datasets)

    merge = commands.add_parser("merge", help="join the shards of one collection (collect --shard I/N)")
    merge.add_argument("refs", nargs="+", help="every shard version, e.g. NAME.shard-0-of-2@r1 ...")
    merge.add_argument("--name", default=None, help="merged dataset name (default: the shards' base name)")
    merge.add_argument("--quiet", action="store_true", help="no progress bar")
    add_store_argument(merge)
    merge.set_defaults(func=merge_datasets)

    push = commands.add_parser("push", help="upload a version to a Hub dataset repo, tagged with its version")
    push.add_argument("ref", help="NAME@rN or NAME (latest)")
    push.add_argument("--repo", required=True, help="Hub dataset repo, ORG/NAME")
    _hub_arguments(push)
    _quiet_argument(push)
    add_store_argument(push)
    push.set_defaults(func=push_dataset)

    pull = commands.add_parser(
        "pull", help="download exactly hub:ORG/NAME@rN, verify it, add it to the store"
    )
    pull.add_argument("ref", help="hub:ORG/NAME@rN (or hub:ORG/NAME for the newest)")
    _hub_arguments(pull)
    _quiet_argument(pull)
    add_store_argument(pull)
    pull.set_defaults(func=pull_dataset)

    _add_view_parser(commands)
    return commands


def _add_view_parser(commands) -> None:
    view = commands.add_parser(
        "view",
        help="draw an episode from its stored full state: full grid beside the 7x7 view, as a GIF or PNG",
    )
    view.add_argument("ref", help="NAME@rN, NAME (latest) or hub:ORG/NAME@rN")
    view.add_argument("--episode", type=positive_int, default=0, help="episode index (default 0)")
    output = view.add_mutually_exclusive_group()
    output.add_argument(
        "--gif",
        metavar="PATH",
        default=None,
        help="write an animated GIF of every step (the default, to NAME-rN-episode-N.gif here)",
    )
    output.add_argument(
        "--png",
        metavar="PATH",
        default=None,
        help="write a PNG: every step on one sheet, or the step --frame names",
    )
    view.add_argument(
        "--frame", type=positive_int, default=None, help="draw only this step (its frame_index, from 0)"
    )
    view.add_argument(
        "--tile-size", type=positive_int, default=32, help="pixels per grid cell (default 32, MiniGrid's own)"
    )
    _hub_arguments(view)
    add_store_argument(view)
    view.set_defaults(func=view_dataset)


def _hub_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--endpoint", default=None, help="Hub URL (default $HF_ENDPOINT or huggingface.co)")
    parser.add_argument("--token", default=None, help="Hub token (default $HF_TOKEN or the saved login)")


def _quiet_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def list_datasets(args) -> int:
    """The store's datasets, one row each (its readable versions, the newest's manifest); a warning on
    stderr for each version that cannot be read. Exit 0, or 1 when there are versions but none readable.
    """
    if args.repo:
        return list_remote(args)
    store = LocalStore(args.store)
    catalog = read_catalog(store)
    for bad in catalog.unreadable:
        _warn_unreadable(bad.ref, bad.why)
    if not catalog.datasets and catalog.unreadable:
        raise IntegrityError(f"no readable dataset versions in {store.root}")
    if args.json:
        print(json.dumps(_catalog_json(store, catalog), indent=2))
        return 0
    if not catalog.datasets:
        missing = "" if store.root.exists() else " (the folder does not exist yet)"
        print(f"no datasets in {store.root}{missing}")
        return 0
    rows = [("DATASET", "VERSIONS", "LATEST", "ENV", "START", "EXPERT", "EPISODES", "FRAMES", "SUCCESS")]
    for name, manifests in catalog.datasets.items():
        m = manifests[-1]
        versions = ",".join(v.version for v in manifests)
        counts = (str(m.episodes), str(m.frames), f"{m.success_rate:.1%}")
        rows.append((name, versions, m.version, m.env, m.start, m.expert, *counts))
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())
    print(f"(store {store.root})")
    return 0


LISTED_FIELDS = (
    "version",
    "parent",
    "env",
    "start",
    "expert",
    "episodes",
    "frames",
    "success_rate",
    "layouts",
    "content_hash",
    "data_hash",
    "created",
)


def _catalog_json(store: LocalStore, catalog) -> dict:
    """``pomdp datasets list --json``: the store and each dataset's readable versions, oldest first."""
    datasets = [
        {
            "name": name,
            "latest": manifests[-1].ref,
            "versions": [
                {
                    "ref": m.ref,
                    **{key: getattr(m, key) for key in LISTED_FIELDS},
                    "root": str(store.path(m.ref)),
                }
                for m in manifests
            ],
        }
        for name, manifests in catalog.datasets.items()
    ]
    return {
        "store": str(store.root),
        "datasets": datasets,
        "unreadable": [bad.ref for bad in catalog.unreadable],
    }


def _warn_unreadable(ref: str, why: str) -> None:
    print(f"warning: {ref}: {why}; run pomdp datasets verify {ref}", file=sys.stderr)


def show_dataset(args) -> int:
    store = LocalStore(args.store)
    root = store.path(args.ref)
    manifest = store.manifest(args.ref)
    problem = version_problem(root)
    if problem is not None:
        _warn_unreadable(manifest.ref, problem)
    if args.json:
        print(json.dumps({**asdict(manifest), "ref": manifest.ref, "root": str(root)}, indent=2))
        return 0
    seeds = manifest.episode_seeds
    lines = [
        ("ref", manifest.ref),
        ("root", f"{root}   (LeRobotDataset({manifest.name!r}, root=...))"),
        ("env", f"{manifest.env} ({manifest.env_id}), start {manifest.start}"),
        ("expert", f"{manifest.expert} {json.dumps(manifest.expert_params, sort_keys=True)}"),
        ("parent", manifest.parent or "-"),
        (
            "episodes",
            f"{manifest.episodes} (seed {manifest.seed}; reset seeds {seeds[0]}, ... {len(seeds)} in all)",
        ),
        ("frames", str(manifest.frames)),
        ("layouts", _layouts_line(manifest)),
        ("full state", folder_summary(root) if problem is None else "-"),
        ("success rate", f"{manifest.success_rate:.1%}"),
        ("mean length", f"{manifest.mean_length:.2f} steps"),
        ("content hash", manifest.content_hash),
        ("data hash", manifest.data_hash or "- (written before data hashes)"),
        ("writer", f"format {manifest.writer_format}" if manifest.writer_format else "- (not recorded)"),
        ("files", f"{len(manifest.files)} ({sum(f['bytes'] for f in manifest.files.values())} bytes)"),
        (
            "created",
            f"{manifest.created} by pomdp-il {manifest.package_version}, commit {manifest.git_commit}",
        ),
        ("command", " ".join(manifest.command)),
    ]
    width = max(len(key) for key, _ in lines)
    for key, value in lines:
        print(f"{key.ljust(width)}  {value}")
    return 0


def verify_dataset(args) -> int:
    store = LocalStore(args.store)
    problems = store.verify(args.ref, progress=not args.quiet)  # first: it names a missing manifest
    ref = store.resolve(args.ref)
    if problems:
        for problem in problems:
            print(f"{ref}: {problem}")
        raise IntegrityError(f"{ref} does not match its manifest ({len(problems)} problem(s))")
    manifest = store.manifest(ref)
    data = f", data {manifest.data_hash}" if manifest.data_hash else " (no data hash: written before them)"
    pinned = "" if is_pinned(store.path(ref)) else f" ({UNPINNED_NOTE})"
    print(f"{ref}: ok, {len(manifest.files)} files match {manifest.content_hash}{data}{pinned}")
    return 0


def view_dataset(args) -> int:
    """Draw one stored episode to a GIF (by default) or a PNG; prints what it drew, then the file's path."""
    from pomdp_datasets.view import read_episode, write_picture  # minigrid is loaded only to draw

    manifest, root = verified_dataset(args.ref, LocalStore(args.store), args.endpoint, args.token)
    fmt = "png" if args.png else "gif"
    path = args.png or args.gif or f"{manifest.name}-{manifest.version}-episode-{args.episode}.gif"
    episode = read_episode(root, args.episode, manifest.ref)
    written = write_picture(episode, path, fmt, frame=args.frame, tile_size=args.tile_size)
    steps = f"step {args.frame} of {len(episode)}" if args.frame is not None else f"{len(episode)} steps"
    print(f"{manifest.ref} episode {args.episode}: {steps}, {'success' if episode.success else 'no success'}")
    print(written)
    return 0


def list_remote(args) -> int:
    versions = hub.remote_versions(args.repo, args.endpoint, args.token)
    if not versions:
        print(f"no versions in hub:{args.repo}")
        return 0
    for remote in versions:
        m = remote.manifest
        summary = f"{m.episodes} episodes, {m.frames} frames, {m.content_hash}" if m else "(no manifest)"
        print(f"hub:{args.repo}@{remote.version}  {remote.commit[:12]}  {summary}")
    _warn_repo_problems(args.repo, args.endpoint, args.token)
    return 0


def _warn_repo_problems(repo_id: str, endpoint: str | None, token: str | None) -> None:
    """A warning on stderr for each way the repo's tags differ from what completed pushes leave."""
    for problem in hub.repo_problems(repo_id, endpoint, token):
        print(f"warning: hub:{repo_id}: {problem}", file=sys.stderr)


def push_dataset(args) -> int:
    store = LocalStore(args.store)
    result = hub.push(store, args.ref, args.repo, args.endpoint, args.token, progress=not args.quiet)
    where = f"hub:{result.repo_id}@{result.version}"
    if result.status == "already there":
        print(
            f"{where} is already on the Hub with the same content "
            f"(commit {result.commit[:12]}); nothing to do"
        )
    else:
        print(f"pushed {where} (commit {result.commit[:12]})")
    if result.repaired:
        print(f"repaired hub:{result.repo_id}: {result.repaired}; its v3.0 tag is now on the newest version")
    print(where)
    return 0


def pull_dataset(args) -> int:
    store = LocalStore(args.store)
    manifest = hub_pull.pull(store, args.ref, args.endpoint, args.token, progress=not args.quiet)
    if not hub.is_offline():
        # Best effort: a version already in the store is pulled without the Hub, which may be down.
        with contextlib.suppress(PomdpError):
            _warn_repo_problems(manifest.extra["hub"]["repo_id"], args.endpoint, args.token)
    print(f"{args.ref}: {manifest.episodes} episodes, {manifest.content_hash}, verified")
    print(f"root {store.path(manifest.ref)}")
    print(manifest.ref)
    return 0


DIFF_FIELDS = (
    "name",
    "version",
    "parent",
    "env",
    "env_id",
    "start",
    "expert",
    "expert_params",
    "seed",
    "episodes",
    "frames",
    "success_rate",
    "mean_length",
    "layouts",
    "package_version",
    "git_commit",
    "content_hash",
    "data_hash",
    "writer_format",
)


def diff_datasets(args) -> int:
    store = LocalStore(args.store)
    a, b = store.manifest(args.ref_a), store.manifest(args.ref_b)
    print(f"--- {a.ref}\n+++ {b.ref}")
    for name in DIFF_FIELDS:
        left, right = getattr(a, name), getattr(b, name)
        if left != right:
            print(f"{name}: {json.dumps(left)} -> {json.dumps(right)}")
    if a.episode_seeds != b.episode_seeds:
        shared = len(set(a.episode_seeds) & set(b.episode_seeds))
        print(f"episode_seeds: {len(a.episode_seeds)} -> {len(b.episode_seeds)} ({shared} in common)")
    _diff_layouts(store, a, b)
    for rel in sorted(set(a.files) | set(b.files)):
        if rel not in b.files:
            print(f"file removed: {rel}")
        elif rel not in a.files:
            print(f"file added: {rel}")
        elif a.files[rel]["sha256"] != b.files[rel]["sha256"]:
            print(f"file changed: {rel} ({a.files[rel]['bytes']} -> {b.files[rel]['bytes']} bytes)")
    if a.content_hash == b.content_hash:
        print("same content")
    elif a.data_hash and a.data_hash == b.data_hash:
        print("same data, different encoding")
    return 0


def _layouts_line(manifest: Manifest) -> str:
    return layouts_summary(manifest.layouts, manifest.extra.get("layout_split"))


def _diff_layouts(store: LocalStore, a: Manifest, b: Manifest) -> None:
    """The layout sets of two versions: how many each holds, how many they share, how many are new."""
    left, right = set(version_layouts(store.path(a.ref))), set(version_layouts(store.path(b.ref)))
    if not left or not right:
        missing = " and ".join(m.ref for m, held in ((a, left), (b, right)) if not held)
        print(f"layout sets: not recorded in {missing}")
    elif left != right:
        print(
            f"layout sets: {len(left)} -> {len(right)} ({len(left & right)} in common, "
            f"{len(right - left)} only in {b.ref}, {len(left - right)} only in {a.ref})"
        )


def merge_datasets(args) -> int:
    manifest = merge_shards(
        LocalStore(args.store),
        args.refs,
        args.name,
        command=["pomdp", *args.argv],
        progress=not args.quiet,
    )
    print(
        f"{manifest.episodes} episodes, {manifest.frames} frames from {len(args.refs)} shards, "
        f"{manifest.content_hash}"
    )
    print(manifest.ref)
    return 0
