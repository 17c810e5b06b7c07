"""The tags a completed push leaves on a Hub dataset repo, and the repair of a repo a cut push left.

A push of ``rN`` commits its files on ``main``, tags the commit ``rN`` and, when ``rN`` is the newest
version, moves LeRobot's codebase tag ``v3.0`` onto it: deletes it, then creates it again (the Hub has no
tag update). A completed push therefore always leaves ``v3.0`` on the newest ``rN`` tag's commit. Cut
between those steps, a repo is left with:

- no ``v3.0`` tag (cut between the delete and the create): ``LeRobotDataset(repo_id)`` refuses the repo;
- ``v3.0`` on an older version (cut after tagging ``rN``): ``LeRobotDataset(repo_id)`` loads that one;
- a newest commit on ``main`` whose version has no tag (cut after the commit): nothing loads it by name.

:func:`tag_problems` names the first two from the tags alone, and :func:`repair_codebase_tag` moves
``v3.0`` where a completed push leaves it; a re-push of the untagged version makes and tags it again.
"""

from huggingface_hub import HfApi

from pomdp_datasets.errors import BadInputError
from pomdp_datasets.refs import version_number
from pomdp_datasets.schema import CODEBASE_VERSION

REPO_TYPE = "dataset"


def is_version(tag: str) -> bool:
    """Whether a tag names a content version (``rN``)."""
    try:
        version_number(tag)
    except BadInputError:
        return False
    return True


def newest_version(tags: dict[str, str]) -> tuple[str, str] | None:
    """``(rN, commit)`` of the newest ``rN`` tag, or None for a repo without versions."""
    versions = [(version_number(tag), tag, commit) for tag, commit in tags.items() if is_version(tag)]
    if not versions:
        return None
    _, tag, commit = max(versions)
    return tag, commit


def tag_problems(tags: dict[str, str]) -> list[str]:
    """How a repo's tags differ from what a completed push leaves (``v3.0`` on the newest version).

    Args:
        tags: Every tag of the repo, name to commit id.

    Returns:
        One clause per problem; empty for a repo as a completed push leaves it (or one without versions).
    """
    newest = newest_version(tags)
    if newest is None:
        return []
    version, commit = newest
    codebase = tags.get(CODEBASE_VERSION)
    if codebase is None:
        return [
            f"no {CODEBASE_VERSION} tag, so LeRobotDataset(repo_id) without a revision refuses the repo "
            f"(a push was cut while moving it onto {version})"
        ]
    if codebase != commit:
        older = sorted(tag for tag, target in tags.items() if target == codebase and is_version(tag))
        where = f"on {', '.join(older)}" if older else f"on commit {codebase[:12]}"
        return [
            f"its {CODEBASE_VERSION} tag is {where}, not on the newest version {version}, so "
            f"LeRobotDataset(repo_id) loads an older version (a push was cut before moving it)"
        ]
    return []


def repo_tags(api: HfApi, repo_id: str) -> dict[str, str]:
    """Every tag of a dataset repo, name to commit id."""
    return {t.name: t.target_commit for t in api.list_repo_refs(repo_id, repo_type=REPO_TYPE).tags}


def repair_codebase_tag(api: HfApi, repo_id: str) -> str | None:
    """Put ``v3.0`` on the newest version's commit if it is not there; returns what was wrong, or None.

    The tags are read here, just before: a newer version another push tagged meanwhile is the newest.

    Args:
        api: A client for the repo's Hub.
        repo_id: ``ORG/REPO``.
    """
    tags = repo_tags(api, repo_id)
    problems = tag_problems(tags)
    if not problems:
        return None
    _, commit = newest_version(tags)
    if CODEBASE_VERSION in tags:
        api.delete_tag(repo_id, tag=CODEBASE_VERSION, repo_type=REPO_TYPE)
    api.create_tag(repo_id, tag=CODEBASE_VERSION, revision=commit, repo_type=REPO_TYPE)
    return problems[0]


__all__ = ["REPO_TYPE", "is_version", "newest_version", "repair_codebase_tag", "repo_tags", "tag_problems"]
