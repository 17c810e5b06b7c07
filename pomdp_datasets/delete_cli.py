"""``pomdp datasets delete NAME@rN --yes [--force]``: parse, call ``pomdp_datasets.delete``, print."""

from pomdp_datasets.cliutil import add_store_argument
from pomdp_datasets.errors import BadInputError


def add_delete_parser(commands) -> None:
    """Add ``delete`` to ``pomdp datasets``'s subcommands."""
    delete = commands.add_parser(
        "delete", help="remove one version from the local store (asks for --yes; its number is never reused)"
    )
    delete.add_argument("ref", metavar="NAME@rN", help="the version to delete, spelled out")
    delete.add_argument("--yes", action="store_true", help="really delete it (it cannot be undone)")
    delete.add_argument(
        "--force", action="store_true", help="delete it even if other versions name it as their parent"
    )
    add_store_argument(delete)
    delete.set_defaults(func=run_delete)


def run_delete(args) -> int:
    from pomdp_datasets.delete import delete_version
    from pomdp_datasets.store import LocalStore

    store = LocalStore(args.store)
    if not args.yes:
        ref = store.resolve(args.ref)  # a bad ref is named first
        raise BadInputError(f"deleting {ref} from {store.root} cannot be undone; add --yes to delete it")
    manifest = delete_version(store, args.ref, force=args.force)
    print(f"deleted {manifest.ref} ({manifest.episodes} episodes, {manifest.content_hash[:19]})")
    print(f"from {store.root}; its number is not given again")
    return 0
