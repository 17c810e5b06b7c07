"""``pomdp datasets pull``: exactly ``hub:ORG/REPO@rN`` into the local store, every file checked.

A damaged copy in the Hub cache is evicted and downloaded once more; a version already in the store is
taken from there once its recorded origin is that repo's (:mod:`pomdp_datasets.hub_origin`).
"""

import shutil
import warnings
from dataclasses import replace
from pathlib import Path

from huggingface_hub import snapshot_download as hf_snapshot_download

from pomdp_datasets.errors import BadInputError, PomdpError, WriteFailed, write_failure
from pomdp_datasets.hub import (
    check_repo_id,
    hub_bars,
    hub_errors,
    is_offline,
    local_name,
    remote_versions,
)
from pomdp_datasets.hub_origin import check_origin
from pomdp_datasets.hub_tags import REPO_TYPE
from pomdp_datasets.manifest import IntegrityError, Manifest, read_manifest
from pomdp_datasets.progress import library_bars
from pomdp_datasets.refs import DatasetRef
from pomdp_datasets.store import LocalStore
from pomdp_datasets.verify import verify_folder


def pull(
    store: LocalStore,
    ref: DatasetRef | str,
    endpoint: str | None = None,
    token: str | None = None,
    progress: bool = False,
    verify_stored: bool = True,
) -> Manifest:
    """Fetch exactly ``hub:ORG/REPO@rN``, verify every file, register it in the local store.

    A version already in the store is returned without network access, once it is shown to be that
    repo's: the store's ``hub--ORG--REPO@rN`` must record it was pulled from this repo (its origin repo
    and commit, pinned by its manifest hash), from the commit the Hub cache has for the tag (where the
    cache has one), and (``verify_stored``) its files must verify. ``hub:ORG/REPO`` alone means the
    newest version on the Hub (online only). ``progress`` shows the download's bars and the hashing's
    on stderr.

    Raises:
        BadInputError: For a malformed ref, an unknown repo or version.
        IntegrityError: If a downloaded file does not match the manifest (nothing is registered).
        PomdpError: If the Hub cannot be reached, or it is offline and the version is not cached.
    """
    from pomdp_datasets.refs import parse_ref

    ref = parse_ref(ref) if isinstance(ref, str) else ref
    if not ref.hub:
        raise BadInputError(f"{ref} is not a Hub ref; use hub:ORG/REPO@rN")
    repo_id = check_repo_id(ref.name)
    with hub_bars(progress):
        version = ref.version or _latest_remote(repo_id, endpoint, token)
        name = local_name(repo_id)
        if version in store.versions(name):
            return _stored_pull(store, f"{name}@{version}", repo_id, verify_stored, progress)
        snapshot = _download(repo_id, version, endpoint, token, progress)
        try:
            manifest = _checked_manifest(snapshot, repo_id, version, progress)
        except IntegrityError as err:
            snapshot, manifest = _download_again(err, snapshot, repo_id, version, endpoint, token, progress)
    return _register(store, snapshot, manifest, repo_id, version, name)


def _download(repo_id: str, version: str, endpoint: str | None, token: str | None, progress: bool) -> Path:
    """The snapshot folder of ``repo_id@version`` in the Hub cache (downloaded where missing)."""
    with (
        hub_errors(f"pull hub:{repo_id}@{version}", endpoint, token),
        library_bars(progress) as bars,
        warnings.catch_warnings(),
    ):
        # Its warning of a nearly full disk comes before the failure, which says so in one line.
        warnings.filterwarnings("ignore", "Not enough free disk space", UserWarning)
        return Path(
            hf_snapshot_download(
                repo_id,
                repo_type=REPO_TYPE,
                revision=version,
                endpoint=endpoint,
                token=token,
                local_files_only=is_offline(),
                tqdm_class=bars,
            )
        )


def _download_again(
    err: IntegrityError, snapshot: Path, repo_id: str, version: str, endpoint, token, progress: bool
) -> tuple[Path, Manifest]:
    """A snapshot that does not verify (a download cut short or damaged in the cache) is evicted and
    downloaded once more; offline, or if the new copy is bad too, the error names the cache folder.

    Raises:
        IntegrityError: The cached copy is damaged and cannot be fetched again, or the Hub serves bad bytes.
    """
    if is_offline():
        raise IntegrityError(
            f"{err}; the cached copy in {snapshot} is damaged: delete that folder, then pull again online"
        ) from err
    _evict(snapshot)
    snapshot = _download(repo_id, version, endpoint, token, progress)
    try:
        return snapshot, _checked_manifest(snapshot, repo_id, version, progress)
    except IntegrityError as again:
        raise IntegrityError(
            f"{again} (downloaded twice: the Hub serves these bytes; the copy is in {snapshot})"
        ) from again


def _evict(snapshot: Path) -> None:
    """Remove a snapshot from the Hub cache: its files, and the blobs they link to."""
    for path in sorted(snapshot.rglob("*"), reverse=True):
        if path.is_symlink():
            path.resolve().unlink(missing_ok=True)
            path.unlink()
        elif path.is_file():
            path.unlink()
    shutil.rmtree(snapshot, ignore_errors=True)


def _stored_pull(store: LocalStore, ref: str, repo_id: str, verify: bool, progress: bool) -> Manifest:
    """A version pulled earlier, once its recorded origin is ``repo_id`` (:func:`check_origin`) and
    (``verify``) its files verify."""
    manifest = store.manifest(ref)
    check_origin(manifest, repo_id, store.path(ref))
    problems = store.verify(ref, progress=progress) if verify else []
    if problems:
        raise IntegrityError(f"{ref} does not match its manifest: {'; '.join(problems)}")
    return manifest


def _latest_remote(repo_id: str, endpoint: str | None, token: str | None) -> str:
    if is_offline():
        raise PomdpError(f"hub:{repo_id}: name a version (hub:{repo_id}@rN) to load it offline")
    versions = remote_versions(repo_id, endpoint, token)
    if not versions:
        raise BadInputError(f"hub:{repo_id} has no versions (no rN tags)")
    return versions[-1].version


def _checked_manifest(snapshot: Path, repo_id: str, version: str, progress: bool) -> Manifest:
    """The snapshot's manifest, once every file it lists matches it.

    Raises:
        IntegrityError: An unreadable manifest, another version's, or files that do not match it.
    """
    manifest = read_manifest(snapshot)
    where = f"hub:{repo_id}@{version}"
    if manifest.version != version:
        raise IntegrityError(f"{where}: its manifest says version {manifest.version!r}")
    # data/ and meta/ only: the snapshot also holds the card, its picture and .gitattributes, not copied.
    problems = verify_folder(snapshot, manifest, progress=progress)
    if problems:
        raise IntegrityError(f"{where}: downloaded files do not match the manifest: {'; '.join(problems)}")
    return manifest


def _register(
    store: LocalStore, snapshot: Path, manifest: Manifest, repo_id: str, version: str, name: str
) -> Manifest:
    where = f"hub:{repo_id}@{version}"
    store.check_writable()
    with store.staging() as staged:
        try:
            for rel in manifest.files:
                target = staged / rel
                target.parent.mkdir(parents=True, exist_ok=True)
                shutil.copyfile(snapshot / rel, target)  # the cache holds symlinks to blobs: copy the bytes
        except OSError as err:
            raise WriteFailed(f"pull {where}: {write_failure(err, store.root, 'the store')}") from err
        hub = {"repo_id": repo_id, "commit": snapshot.name, "name": manifest.name}
        pulled = replace(manifest, name=name, extra={**manifest.extra, "hub": hub})
        try:
            published = store.publish(staged, lambda v: replace(pulled, version=v), version=version)
        except PomdpError:
            if version not in store.versions(name):
                raise
            published = store.manifest(f"{name}@{version}")  # a concurrent pull registered it first
    if published.content_hash != manifest.content_hash:
        raise IntegrityError(f"{where}: local {published.content_hash} differs from {manifest.content_hash}")
    return published
