"""Share dataset versions through a Hugging Face Hub: push and list with ``huggingface_hub`` (pull: hub_pull).

One dataset is one Hub dataset repo; each version is one commit on ``main`` tagged ``rN`` (tags that do
not parse as PEP 440, so LeRobot never mistakes them for codebase versions). LeRobot's ``v3.0`` tag is
kept on the newest version: ``LeRobotDataset(repo_id)`` gets the latest, ``revision="rN"`` exactly rN.

A pulled version is checked file by file against its manifest's sha256 before it is registered in the
local store (as ``hub--ORG--REPO@rN``), so a name@version means the same bytes everywhere. Offline, only
versions already in the store or the Hub cache load; anything else is an error, never another version.
"""

import contextlib
import importlib
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path

import httpx
import numpy as np
import pyarrow.parquet as pq
from huggingface_hub import CommitOperationAdd, CommitOperationDelete, HfApi, constants, hf_hub_download
from huggingface_hub.errors import (
    EntryNotFoundError,
    HfHubHTTPError,
    LocalEntryNotFoundError,
    OfflineModeIsEnabled,
    RepositoryNotFoundError,
    RevisionNotFoundError,
)
from huggingface_hub.utils import disable_progress_bars
from huggingface_hub.utils import tqdm as hf_tqdm

from pomdp_datasets.card import CARD_PICTURE, render_dataset_card
from pomdp_datasets.errors import BadInputError, PomdpError, WriteFailed, is_disk_full, write_failure
from pomdp_datasets.hub_tags import REPO_TYPE, is_version, repair_codebase_tag, repo_tags, tag_problems
from pomdp_datasets.manifest import MANIFEST_FILE, IntegrityError, Manifest, read_manifest
from pomdp_datasets.refs import REPO_PATTERN, DatasetRef, hub_local_name, version_number
from pomdp_datasets.store import LocalStore

CARD_FILE = "README.md"


@dataclass(frozen=True)
class PushResult:
    """What a push did: ``pushed`` a new commit and tag, or found the version ``already there``;
    ``repaired`` says what a cut earlier push had left wrong in the repo's tags, now put right."""

    repo_id: str
    version: str
    commit: str
    status: str
    repaired: str | None = None


@dataclass(frozen=True)
class RemoteVersion:
    version: str
    commit: str
    manifest: Manifest | None


def local_name(repo_id: str) -> str:
    """The local store name of a Hub repo's pulled versions."""
    return hub_local_name(repo_id)


def check_repo_id(repo_id: str) -> str:
    if not REPO_PATTERN.match(repo_id):
        raise BadInputError(f"bad Hub repo {repo_id!r}; use ORG/NAME")
    return repo_id


def is_offline() -> bool:
    return bool(constants.HF_HUB_OFFLINE)


@contextlib.contextmanager
def hub_errors(what: str, endpoint: str | None, token: str | None = None) -> Iterator[None]:
    """Turn client and network failures into one clear ``PomdpError`` line (the token never shown)."""
    where = endpoint or constants.ENDPOINT
    try:
        yield
    except (PomdpError, BadInputError):
        raise
    except RepositoryNotFoundError as err:
        raise BadInputError(f"{what}: no such Hub dataset repo at {where}") from err
    except RevisionNotFoundError as err:
        raise BadInputError(f"{what}: no such version on the Hub at {where}") from err
    except (OfflineModeIsEnabled, LocalEntryNotFoundError) as err:
        if is_offline():
            raise PomdpError(
                f"{what}: not in the local cache and the Hub is offline (HF_HUB_OFFLINE=1); "
                "pull it once while online"
            ) from err
        raise PomdpError(f"{what}: the Hub at {where} could not be reached ({_scrub(err, token)})") from err
    except HfHubHTTPError as err:
        status = err.response.status_code if err.response is not None else "?"
        raise PomdpError(f"{what}: the Hub at {where} answered HTTP {status} ({_scrub(err, token)})") from err
    except OSError as err:
        if is_disk_full(err):  # the download, not the network: say where
            raise WriteFailed(
                f"{what}: {write_failure(err, constants.HF_HUB_CACHE, 'the Hub cache')}"
            ) from err
        raise PomdpError(f"{what}: the Hub at {where} could not be reached ({_scrub(err, token)})") from err
    except httpx.HTTPError as err:
        raise PomdpError(f"{what}: the Hub at {where} could not be reached ({_scrub(err, token)})") from err


def _scrub(err: Exception, token: str | None) -> str:
    text = str(err).splitlines()[0] if str(err) else type(err).__name__
    return text.replace(token, "***") if token else text


@contextlib.contextmanager
def hub_bars(enabled: bool) -> Iterator[None]:
    """huggingface_hub's own bars (uploads, small downloads) shown as it decides, or hidden, for the block;
    never with tqdm's monitor thread. Its settings are put back after: nothing outlives the call."""
    states = importlib.import_module("huggingface_hub.utils.tqdm").progress_bar_states
    saved_states, saved_interval = dict(states), vars(hf_tqdm).get("monitor_interval")
    hf_tqdm.monitor_interval = 0
    try:
        if not enabled:
            disable_progress_bars()
        yield
    finally:
        states.clear()
        states.update(saved_states)
        if saved_interval is None:
            del hf_tqdm.monitor_interval
        else:
            hf_tqdm.monitor_interval = saved_interval


def remote_versions(
    repo_id: str, endpoint: str | None = None, token: str | None = None
) -> list[RemoteVersion]:
    """The ``rN`` tags of a Hub dataset repo, oldest first, each with its manifest."""
    check_repo_id(repo_id)
    api = HfApi(endpoint=endpoint, token=token)
    with hub_errors(f"hub:{repo_id}", endpoint, token):
        refs = api.list_repo_refs(repo_id, repo_type=REPO_TYPE)
        tags = sorted(
            ((version_number(t.name), t.name, t.target_commit) for t in refs.tags if is_version(t.name)),
        )
        return [
            RemoteVersion(name, commit, _remote_manifest(repo_id, commit, endpoint, token))
            for _, name, commit in tags
        ]


def repo_problems(repo_id: str, endpoint: str | None = None, token: str | None = None) -> list[str]:
    """How a Hub dataset repo differs from what completed pushes leave: its ``v3.0`` tag not on the
    newest version (:func:`~pomdp_datasets.hub_tags.tag_problems`), or ``main``'s newest commit holding a
    version that has no tag. Each clause ends saying how to repair it.

    Raises:
        BadInputError: For a malformed or unknown repo.
        PomdpError: If the Hub cannot be reached.
    """
    check_repo_id(repo_id)
    api = HfApi(endpoint=endpoint, token=token)
    with hub_errors(f"hub:{repo_id}", endpoint, token):
        tags = repo_tags(api, repo_id)
        repush = "re-push its newest version (pomdp datasets push NAME@rN --repo ...) to repair it"
        problems = [f"{problem}; {repush}" for problem in tag_problems(tags)]
        head = api.repo_info(repo_id, repo_type=REPO_TYPE).sha
        if head not in tags.values():
            manifest = _remote_manifest(repo_id, head, endpoint, token)
            if manifest is not None and manifest.version not in tags:
                problems.append(
                    f"main's newest commit {head[:12]} holds {manifest.ref} but no {manifest.version} tag "
                    f"(a push was cut before tagging it); push {manifest.ref} again to tag it"
                )
    return problems


def _remote_manifest(repo_id: str, revision: str, endpoint: str | None, token: str | None) -> Manifest | None:
    try:
        path = hf_hub_download(
            repo_id, MANIFEST_FILE, repo_type=REPO_TYPE, revision=revision, endpoint=endpoint, token=token
        )
    except EntryNotFoundError:
        return None
    return read_manifest(Path(path).parent)


def push(
    store: LocalStore,
    ref: DatasetRef | str,
    repo_id: str,
    endpoint: str | None = None,
    token: str | None = None,
    progress: bool = False,
) -> PushResult:
    """Upload one local version as a commit tagged with its version; move ``v3.0`` if it is the newest.

    Args:
        progress: Show bars on stderr: the local version's hashing, and huggingface_hub's own upload bars
            (files it sends inline in the commit have none).

    Raises:
        IntegrityError: If the local version does not verify (nothing is uploaded).
        PomdpError: If the Hub already holds different content under this version, or cannot be reached.
    """
    check_repo_id(repo_id)
    ref = store.resolve(ref)
    problems = store.verify(ref, progress=progress)
    if problems:
        raise IntegrityError(f"{ref} does not match its manifest, refusing to push: {'; '.join(problems)}")
    with hub_bars(progress):
        return _push_verified(store.path(ref), store.manifest(ref), repo_id, endpoint, token)


def _push_verified(folder: Path, manifest: Manifest, repo_id: str, endpoint, token) -> PushResult:
    """The push itself, of a version that verified: commit, tag, move ``v3.0`` (retried on a race)."""
    ref = manifest.ref
    api = HfApi(endpoint=endpoint, token=token)
    what = f"push {ref} to hub:{repo_id}"
    with hub_errors(what, endpoint, token):
        api.create_repo(repo_id, repo_type=REPO_TYPE, exist_ok=True)
        for _attempt in range(3):
            tags = repo_tags(api, repo_id)
            if manifest.version in tags:
                found = _already_there(repo_id, manifest, tags[manifest.version], endpoint, token)
                return replace(found, repaired=repair_codebase_tag(api, repo_id))
            head = api.repo_info(repo_id, repo_type=REPO_TYPE).sha
            operations = _operations(folder, manifest, repo_id, head, endpoint, token)
            try:
                commit = api.create_commit(
                    repo_id,
                    operations,
                    commit_message=f"{manifest.ref}: {manifest.episodes} episodes, {manifest.env} "
                    f"({manifest.start}) by {manifest.expert}",
                    repo_type=REPO_TYPE,
                    parent_commit=head,
                )
            except HfHubHTTPError as err:
                if err.response is not None and err.response.status_code in (409, 412):
                    continue  # another writer moved main first: look again
                raise
            try:
                api.create_tag(repo_id, tag=manifest.version, revision=commit.oid, repo_type=REPO_TYPE)
            except HfHubHTTPError as err:
                if err.response is not None and err.response.status_code == 409:
                    continue  # another push of this version tagged first: compare with it
                raise
            repair_codebase_tag(api, repo_id)  # v3.0 onto the newest version: this one, or a newer one
            return PushResult(repo_id, manifest.version, commit.oid, "pushed")
    raise PomdpError(f"{what}: the Hub repo kept changing during the push; try again")


def _already_there(repo_id: str, manifest: Manifest, commit: str, endpoint, token) -> PushResult:
    remote = _remote_manifest(repo_id, commit, endpoint, token)
    if remote is None or remote.content_hash != manifest.content_hash:
        theirs = remote.content_hash if remote else "no manifest"
        raise PomdpError(
            f"refused: hub:{repo_id}@{manifest.version} already holds different content ({theirs}) than "
            f"{manifest.ref} ({manifest.content_hash}); versions are immutable"
        )
    return PushResult(repo_id, manifest.version, commit, "already there")


def _operations(folder: Path, manifest: Manifest, repo_id: str, head: str, endpoint, token) -> list:
    """Adds for the files that differ from ``main``'s version, deletes for the ones it no longer has."""
    previous = _remote_manifest(repo_id, head, endpoint, token)
    before = previous.files if previous else {}
    operations: list = [
        CommitOperationAdd(path_in_repo=rel, path_or_fileobj=str(folder / rel))
        for rel, entry in sorted(manifest.files.items())
        if before.get(rel, {}).get("sha256") != entry["sha256"]
    ]
    operations += [
        CommitOperationDelete(path_in_repo=rel) for rel in sorted(set(before) - set(manifest.files))
    ]
    picture = _card_picture(folder)
    if picture is not None:
        operations.append(CommitOperationAdd(path_in_repo=CARD_PICTURE, path_or_fileobj=picture))
    shown = CARD_PICTURE if picture is not None else None
    card = render_dataset_card(manifest, repo_id, episode_lengths(folder), shown)
    operations.append(CommitOperationAdd(path_in_repo=CARD_FILE, path_or_fileobj=card.encode()))
    operations.append(
        CommitOperationAdd(path_in_repo=MANIFEST_FILE, path_or_fileobj=manifest.to_json().encode())
    )
    return operations


def _card_picture(folder: Path) -> bytes | None:
    """The card's GIF of episode 0, drawn at push time like the card (neither is a hashed file); None for
    a version whose episodes cannot be drawn (no full state), which is pushed without one."""
    from pomdp_datasets.view import card_picture  # minigrid is loaded only to draw

    try:
        return card_picture(folder)
    except PomdpError:
        return None


def episode_lengths(folder: Path) -> np.ndarray:
    files = sorted((Path(folder) / "meta" / "episodes").rglob("*.parquet"))
    return np.concatenate([pq.read_table(f, columns=["length"]).column("length").to_numpy() for f in files])
