"""``pomdp datasets export REF --format minari``: a version in another tool's format.

It replays episodes in their env, so it lives here, above ``pomdp_datasets``, and ``pomdp_cli`` adds it
to the ``datasets`` commands (``SUBCOMMANDS``). The exporter (envs, minari) is imported only when it
runs, so the other ``datasets`` commands do not pay for it.
"""

import argparse
import shlex

from pomdp_datasets.cliutil import add_store_argument
from pomdp_datasets.resolve import resolve_dataset
from pomdp_datasets.store import LocalStore

FORMATS = ("minari",)


def add_export_parser(commands) -> argparse.ArgumentParser:
    """Add ``export`` to the ``datasets`` commands (what ``pomdp_datasets.cli.add_parser`` returns)."""
    export = commands.add_parser("export", help="write a version as a Minari dataset (minari.load_dataset)")
    export.add_argument("ref", help="NAME@rN, NAME (latest) or hub:ORG/REPO@rN (pulled first)")
    export.add_argument("--format", choices=FORMATS, default="minari", help="the format (default: minari)")
    export.add_argument(
        "--out",
        default=None,
        help="Minari's datasets folder to write in (default $MINARI_DATASETS_PATH, else ~/.minari/datasets)",
    )
    export.add_argument("--endpoint", default=None, help="Hub URL for a hub: ref (default $HF_ENDPOINT)")
    export.add_argument("--token", default=None, help="Hub token for a hub: ref (default $HF_TOKEN)")
    export.add_argument("--quiet", action="store_true", help="no progress bar")
    add_store_argument(export)
    export.set_defaults(func=export_dataset)
    return export


def export_dataset(args) -> int:
    from collect.minari_export import export_minari

    manifest, folder = resolve_dataset(args.ref, LocalStore(args.store), args.endpoint, args.token)
    result = export_minari(manifest, folder, args.out, progress=not args.quiet)
    print(
        f"{manifest.ref} ({manifest.content_hash}) -> Minari dataset {result.dataset_id}: "
        f"{result.episodes} episodes, {result.steps} steps, in {result.path}"
    )
    load = f"python -c \"import minari; print(minari.load_dataset('{result.dataset_id}'))\""
    if args.out is not None:  # not where Minari looks unless told
        load = f"MINARI_DATASETS_PATH={shlex.quote(str(result.root))} {load}"
    print(f"load it: {load}")
    print(result.dataset_id)
    return 0
