"""One entry point from a user's dataset reference to a verified local folder."""

from pathlib import Path

from pomdp_datasets import hub
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.refs import DatasetRef, parse_ref
from pomdp_datasets.store import LocalStore


def resolve_dataset(
    ref: DatasetRef | str,
    store: LocalStore | None = None,
    endpoint: str | None = None,
    token: str | None = None,
) -> tuple[Manifest, Path]:
    """The manifest and LeRobot ``root`` folder of ``NAME@rN``, ``NAME`` or ``hub:ORG/REPO@rN``.

    A Hub ref is pulled (verified, registered in the store) unless the store already has it.
    """
    store = store or LocalStore()
    ref = parse_ref(ref) if isinstance(ref, str) else ref
    if ref.hub:
        manifest = hub.pull(store, ref, endpoint, token)
        return manifest, store.path(manifest.ref)
    exact = store.resolve(ref)
    return store.manifest(exact), store.path(exact)
