"""Where a pulled version came from: the Hub repo and commit its manifest records, checked before reuse.

``pomdp datasets pull`` records ``extra["hub"] = {"repo_id", "commit", "name"}`` in the manifest of every
version it registers as ``hub--ORG--REPO@rN``, and the manifest hash pins it. A later pull of the same
version is answered from the store, without the network, only once that record names the repo asked for
and, where the Hub cache has a commit for the tag, that commit: a local version under the pulled name
(which the store no longer publishes, :func:`~pomdp_datasets.refs.check_pulled_name`) or one pulled from
another commit is refused, never reported as verified.
"""

import re
from pathlib import Path

from huggingface_hub import constants
from huggingface_hub.file_download import repo_folder_name

from pomdp_datasets.hub_tags import REPO_TYPE
from pomdp_datasets.manifest import IntegrityError, Manifest

COMMIT_ID = re.compile(r"[0-9a-f]{40}")


def check_origin(manifest: Manifest, repo_id: str, folder: Path) -> None:
    """Check that a stored version records being pulled from ``repo_id``, at the tag's cached commit.

    Args:
        manifest: The stored version's manifest.
        repo_id: ``ORG/REPO`` it is asked for as.
        folder: Its folder (named in the message: what to remove before pulling again).

    Raises:
        IntegrityError: If it records another origin or none, or another commit than the Hub cache's.
    """
    ref, where = manifest.ref, f"hub:{repo_id}@{manifest.version}"
    origin = manifest.extra.get("hub") if isinstance(manifest.extra, dict) else None
    origin = origin if isinstance(origin, dict) else {}
    commit = str(origin.get("commit", ""))
    if str(origin.get("repo_id", "")).lower() != repo_id.lower() or not COMMIT_ID.fullmatch(commit):
        recorded = f"it records {origin}" if origin else "it records no Hub origin"
        raise IntegrityError(
            f"refused: {ref} in the store was not pulled from {where} ({recorded}); remove {folder} and "
            "pull again"
        )
    cached = cached_commit(repo_id, manifest.version)
    if cached is not None and cached != commit:
        raise IntegrityError(
            f"refused: {ref} was pulled from commit {commit[:12]}, but the Hub cache has {where} at "
            f"{cached[:12]}; remove {folder} and pull again"
        )


def cached_commit(repo_id: str, revision: str) -> str | None:
    """The commit the Hub cache records for ``revision`` of a dataset repo, or None where it has none."""
    folder = Path(constants.HF_HUB_CACHE) / repo_folder_name(repo_id=repo_id, repo_type=REPO_TYPE)
    try:
        return (folder / "refs" / revision).read_text().strip()
    except OSError:
        return None


__all__ = ["cached_commit", "check_origin"]
