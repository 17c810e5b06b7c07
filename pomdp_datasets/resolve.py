"""One entry point from a user's dataset reference to a verified local folder."""

from pathlib import Path

from pomdp_datasets import hub_pull
from pomdp_datasets.manifest import IntegrityError, Manifest
from pomdp_datasets.refs import DatasetRef, parse_ref
from pomdp_datasets.store import LocalStore


def resolve_dataset(
    ref: DatasetRef | str,
    store: LocalStore | None = None,
    endpoint: str | None = None,
    token: str | None = None,
) -> tuple[Manifest, Path]:
    """The manifest and LeRobot ``root`` folder of ``NAME@rN``, ``NAME`` or ``hub:ORG/REPO@rN``.

    A Hub ref is pulled (verified, registered in the store) unless the store already has it, from that
    repo. The manifest is one whose fields agree with their hash, folder and counts, in a folder with no
    link out of the store (``LocalStore.manifest``); the files are checked by the consumer as it reads
    them (:func:`verified_dataset`, or the training loader on the bytes it holds).
    """
    store = store or LocalStore()
    ref = parse_ref(ref) if isinstance(ref, str) else ref
    if ref.hub:
        manifest = hub_pull.pull(store, ref, endpoint, token, verify_stored=False)  # the consumer checks it
        return manifest, store.path(manifest.ref)
    exact = store.resolve(ref)
    return store.manifest(exact), store.path(exact)


def verified_dataset(
    ref: DatasetRef | str,
    store: LocalStore | None = None,
    endpoint: str | None = None,
    token: str | None = None,
    progress: bool = False,
) -> tuple[Manifest, Path]:
    """:func:`resolve_dataset`, then every check ``pomdp datasets verify`` makes (files, data hash).

    Raises:
        IntegrityError: If the version does not verify (every problem is named).
    """
    store = store or LocalStore()
    manifest, folder = resolve_dataset(ref, store, endpoint, token)
    problems = store.verify(manifest.ref, progress=progress)
    if problems:
        raise IntegrityError(f"{manifest.ref} does not match its manifest: {'; '.join(problems)}")
    return manifest, folder
