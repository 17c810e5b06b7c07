"""The command line a manifest records: what made the version, without what only this machine knows.

A manifest travels (a push publishes it), so it must not carry the local store's path, which says
nothing about the data and may name a user's home; nor a token. Older manifests that hold them still
load: this only decides what new ones record.
"""

from collections.abc import Sequence

# Options dropped with their values: where this machine keeps its store, and secrets.
DROPPED = ("--store", "--token")


def recorded_command(argv: Sequence[str]) -> list[str]:
    """``argv`` without the :data:`DROPPED` options (``--store PATH`` and ``--store=PATH`` alike)."""
    kept: list[str] = []
    skip_value = False
    for word in argv:
        if skip_value:
            skip_value = False
            continue
        option, equals, _ = word.partition("=")
        if option in DROPPED:
            skip_value = not equals
            continue
        kept.append(word)
    return kept
