"""Delete one version from the local store, atomically: ``pomdp datasets delete NAME@rN --yes``.

Under the dataset's lock a tombstone retires the version's number (it is never given again), then the
version's folder is renamed into the store's ``.trash/`` (one rename: the version is whole or gone,
never half there), and only then are the trashed files removed; what a killed delete left in
``.trash/`` the next one removes.
"""

import os
import shutil
import uuid
from datetime import UTC, datetime

from pomdp_datasets.catalog import read_catalog
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import Manifest, fsync_dir
from pomdp_datasets.refs import parse_ref
from pomdp_datasets.store import LocalStore
from pomdp_datasets.tombstones import write_tombstone

TRASH = ".trash"


def children(store: LocalStore, ref: str) -> list[str]:
    """The versions in ``store`` whose manifest names ``ref`` as their parent."""
    catalog = read_catalog(store)
    return [m.ref for manifests in catalog.datasets.values() for m in manifests if m.parent == ref]


def delete_version(store: LocalStore, ref: str, force: bool = False) -> Manifest:
    """Remove the version ``ref`` (``NAME@rN``, the version spelled out) from ``store``.

    Args:
        store: The local store.
        ref: The version to delete; ``NAME`` alone is refused (it would mean whichever is latest).
        force: Delete it even when other versions name it as their parent (their lineage then points
            at a version this store no longer has).

    Returns:
        The deleted version's manifest.

    Raises:
        BadInputError: A ref without a version, a Hub ref, a version not in the store, or one that is
            another version's parent (without ``force``).
    """
    parsed = parse_ref(ref)
    if parsed.hub:
        raise BadInputError(f"{ref} is a Hub ref; delete removes local versions only (NAME@rN)")
    if parsed.version is None:
        versions = ", ".join(store.versions(parsed.name)) or "none"
        raise BadInputError(f"give the version to delete: {parsed.name}@rN (versions here: {versions})")
    resolved = store.resolve(parsed)
    manifest = store.manifest(resolved)
    with store.lock(resolved.name):
        kids = children(store, str(resolved))
        if kids and not force:
            raise BadInputError(
                f"{resolved} is the parent of {', '.join(kids)}; delete those first, or add --force to "
                "delete it anyway (their lineage will name a version this store no longer has)"
            )
        _empty_trash(store)
        folder = store.path(resolved)
        trashed = store.root / TRASH / f"{resolved.name}@{resolved.version}.{uuid.uuid4().hex}"
        trashed.parent.mkdir(parents=True, exist_ok=True)
        # The tombstone first: killed before the rename, the version is still whole (a second delete
        # finishes it) and its number already retired; killed after it, the version is gone.
        deleted = datetime.now(UTC).isoformat(timespec="seconds")
        write_tombstone(
            folder, {"ref": str(resolved), "content_hash": manifest.content_hash, "deleted": deleted}
        )
        os.rename(folder, trashed)
        fsync_dir(folder.parent)
    shutil.rmtree(trashed, ignore_errors=True)
    return manifest


def _empty_trash(store: LocalStore) -> None:
    """Remove what earlier deletes left in ``.trash/`` (a delete killed between its rename and its rmtree)."""
    trash = store.root / TRASH
    if trash.is_dir():
        for leftover in trash.iterdir():
            shutil.rmtree(leftover, ignore_errors=True)
