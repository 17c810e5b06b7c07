"""``pomdp datasets cache clear``: parse, call ``pomdp_datasets.mapped.clear_cache``, print."""

from pomdp_datasets.cliutil import add_store_argument


def add_cache_parser(commands) -> None:
    """Add ``cache`` (``cache clear``) to ``pomdp datasets``'s subcommands."""
    cache = commands.add_parser(
        "cache", help="the training column caches (decoded versions that train memory-mapped)"
    )
    actions = cache.add_subparsers(dest="cache_command", required=True, metavar="ACTION")
    clear = actions.add_parser(
        "clear",
        help="delete every column cache (safe at any time: the next pomdp train builds its own again)",
    )
    add_store_argument(clear)
    clear.set_defaults(func=run_clear)


def run_clear(args) -> int:
    from pomdp_datasets.mapped import cache_root, clear_cache
    from pomdp_datasets.store import LocalStore

    root = cache_root(LocalStore(args.store).root)
    removed, freed = clear_cache(root)
    print(f"removed {removed} cache folder{'s' if removed != 1 else ''} ({freed / 1e6:,.1f} MB) from {root}")
    return 0
