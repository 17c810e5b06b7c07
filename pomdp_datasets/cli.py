"""``pomdp datasets ...``: list, show and verify versions in the local store."""

import argparse
import json
from dataclasses import asdict

from pomdp_datasets.manifest import IntegrityError
from pomdp_datasets.store import LocalStore


def add_parser(subparsers) -> None:
    parser = subparsers.add_parser("datasets", help="list, show and verify dataset versions")
    commands = parser.add_subparsers(dest="datasets_command", required=True, metavar="COMMAND")

    listing = commands.add_parser("list", help="datasets and versions in the store")
    _store_argument(listing)
    listing.set_defaults(func=list_datasets)

    show = commands.add_parser("show", help="one version: manifest, counts, LeRobot root")
    show.add_argument("ref", help="NAME@rN or NAME (latest)")
    show.add_argument("--json", action="store_true", help="print the manifest as JSON")
    _store_argument(show)
    show.set_defaults(func=show_dataset)

    verify = commands.add_parser("verify", help="re-hash a version against its manifest")
    verify.add_argument("ref", help="NAME@rN or NAME (latest)")
    _store_argument(verify)
    verify.set_defaults(func=verify_dataset)


def _store_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--store", default=None, help="store folder (default $POMDP_STORE or ~/.local/share)")


def list_datasets(args) -> int:
    store = LocalStore(args.store)
    names = store.names()
    if not names:
        print(f"no datasets in {store.root}")
        return 0
    rows = [("DATASET", "VERSIONS", "LATEST", "ENV", "START", "EXPERT", "EPISODES", "FRAMES", "SUCCESS")]
    for name in names:
        versions = store.versions(name)
        m = store.manifest(f"{name}@{versions[-1]}")
        rows.append(
            (
                name,
                ",".join(versions),
                m.version,
                m.env,
                m.start,
                m.expert,
                str(m.episodes),
                str(m.frames),
                f"{m.success_rate:.1%}",
            )
        )
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for row in rows:
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip())
    return 0


def show_dataset(args) -> int:
    store = LocalStore(args.store)
    root = store.path(args.ref)
    manifest = store.manifest(args.ref)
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
        ("success rate", f"{manifest.success_rate:.1%}"),
        ("mean length", f"{manifest.mean_length:.2f} steps"),
        ("content hash", manifest.content_hash),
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
    ref = store.resolve(args.ref)
    problems = store.verify(ref)
    if problems:
        for problem in problems:
            print(f"{ref}: {problem}")
        raise IntegrityError(f"{ref} does not match its manifest ({len(problems)} problem(s))")
    print(f"{ref}: ok, {len(store.manifest(ref).files)} files match {store.manifest(ref).content_hash}")
    return 0
