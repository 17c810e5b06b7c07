"""Dataset references: ``NAME@VERSION``, ``NAME`` (latest) and ``hub:ORG/REPO@VERSION``."""

import re
from dataclasses import dataclass

from pomdp_datasets.errors import BadInputError

NAME_PATTERN = re.compile(r"^[a-z0-9][a-z0-9._-]{0,99}$")
# Content versions must not parse as PEP 440: LeRobot reads PEP 440 tags as codebase versions.
VERSION_PATTERN = re.compile(r"^r([1-9][0-9]*)$")
REPO_PATTERN = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._-]*/[A-Za-z0-9][A-Za-z0-9._-]*$")
HUB_PREFIX = "hub:"
REF_FORMS = "NAME@rN, NAME (latest) or hub:ORG/REPO@rN"
# What ``collect --shard I/N`` appends to a dataset name; no other dataset may end in it.
SHARD_SUFFIX = re.compile(r"\.shard-([0-9]+)-of-([0-9]+)$")
# What a pulled version's local name starts with (``hub--ORG--REPO``); no other dataset may start with it.
HUB_LOCAL_PREFIX = "hub--"


@dataclass(frozen=True)
class DatasetRef:
    """A parsed dataset reference.

    Attributes:
        name: Dataset name in the local store, or ``ORG/REPO`` for a Hub ref.
        version: ``rN``, or None for the latest version.
        hub: True for a Hub ref.
    """

    name: str
    version: str | None = None
    hub: bool = False

    def __str__(self) -> str:
        prefix = HUB_PREFIX if self.hub else ""
        suffix = f"@{self.version}" if self.version else ""
        return f"{prefix}{self.name}{suffix}"


def version_number(version: str) -> int:
    """The integer N of a version ``rN``.

    Raises:
        BadInputError: If the version is not of the form ``rN`` with N >= 1.
    """
    match = VERSION_PATTERN.match(version)
    if match is None:
        raise BadInputError(f"bad version {version!r}; versions look like r1, r2, ...")
    return int(match.group(1))


def format_version(number: int) -> str:
    """The version string ``rN`` for N >= 1."""
    if number < 1:
        raise BadInputError(f"bad version number {number!r}; versions start at r1")
    return f"r{number}"


def check_name(name: str) -> str:
    """Return ``name`` if it is a valid dataset name, else raise ``BadInputError``."""
    if not NAME_PATTERN.match(name):
        raise BadInputError(
            f"bad dataset name {name!r}; names use lowercase letters, digits, '.', '_' and '-', "
            "and start with a letter or digit"
        )
    return name


def shard_bounds(episodes: int, index: int, count: int) -> tuple[int, int]:
    """First and end episode of shard ``index`` of ``count``: the blocks ``collect --shard`` runs."""
    return index * episodes // count, (index + 1) * episodes // count


def shard_name(base: str, index: int, count: int) -> str:
    """The name of shard ``index`` of ``count`` of the collection ``base``: ``BASE.shard-I-of-N``."""
    return f"{base}.shard-{index}-of-{count}"


def split_shard_name(name: str) -> tuple[str, tuple[int, int] | None]:
    """``(base, (index, count))`` for a name of the shard form, else ``(name, None)``."""
    match = SHARD_SUFFIX.search(name)
    if match is None:
        return name, None
    return name[: match.start()], (int(match.group(1)), int(match.group(2)))


def check_shard_name(name: str, shard: tuple[int, int] | None = None) -> str:
    """Return ``name`` unless it takes the shard form ``.shard-I-of-N`` without being that shard's name.

    Shard names are reserved for shards, so that a dataset under such a name is always what
    ``collect --shard I/N`` made and ``pomdp datasets merge`` can join.

    Args:
        name: The dataset name about to be published.
        shard: ``(index, count)`` when the version is that shard of a collection; None otherwise.

    Raises:
        BadInputError: If ``name`` (or, for a shard, its base name) ends in ``.shard-I-of-N`` although the
            version is not that shard.
    """
    base, found = split_shard_name(name)
    own = shard is not None and found == tuple(shard)
    chosen = base if own else name  # the part a user chose: a shard's base name, else the whole name
    if split_shard_name(chosen)[1] is not None:
        raise BadInputError(
            f"dataset name {chosen!r} is reserved: names ending in .shard-I-of-N belong to the shards "
            "collect --shard I/N makes; choose another name"
        )
    return name


def hub_local_name(repo_id: str) -> str:
    """The local store name of a Hub repo's pulled versions: ``hub--ORG--REPO``, lowercase."""
    return check_name(HUB_LOCAL_PREFIX + repo_id.replace("/", "--").lower())


def check_reserved_name(name: str, shard: tuple[int, int] | None = None) -> str:
    """Return a name a user chose unless it takes a form reserved for other versions: a pull's
    (:func:`check_pulled_name`) or a shard's (:func:`check_shard_name`).

    Args:
        name: The dataset name about to be published.
        shard: ``(index, count)`` when the version is that shard of a collection; None otherwise.

    Raises:
        BadInputError: If ``name`` takes a reserved form that is not this version's own.
    """
    return check_shard_name(check_pulled_name(name), shard)


def check_pulled_name(name: str, pulled_from: str | None = None) -> str:
    """Return ``name`` unless it takes the pulled form ``hub--ORG--REPO`` without being that pull's name.

    Names of the pulled form belong to the versions ``pomdp datasets pull`` registers, so that one in the
    store is always what that repo holds.

    Args:
        name: The dataset name about to be published.
        pulled_from: ``ORG/REPO`` when the version is being pulled from that Hub repo; None otherwise.

    Raises:
        BadInputError: If ``name`` starts with ``hub--`` and is not ``pulled_from``'s local name.
    """
    own = pulled_from is not None and hub_local_name(pulled_from) == name
    if name.startswith(HUB_LOCAL_PREFIX) and not own:
        raise BadInputError(
            f"dataset name {name!r} is reserved: names starting with {HUB_LOCAL_PREFIX} belong to the "
            "versions pomdp datasets pull hub:ORG/REPO@rN registers; choose another name"
        )
    return name


def parse_ref(text: str) -> DatasetRef:
    """Parse a user-facing dataset reference.

    Args:
        text: ``NAME@rN``, ``NAME`` or ``hub:ORG/REPO[@rN]``.

    Returns:
        The parsed reference.

    Raises:
        BadInputError: If the text is not one of those forms; the message names it and the forms.
    """
    hub = text.startswith(HUB_PREFIX)
    body = text[len(HUB_PREFIX) :] if hub else text
    name, sep, version = body.partition("@")
    if not name or (sep and not version):
        raise BadInputError(f"bad dataset ref {text!r}; use {REF_FORMS}")
    if hub:
        if not REPO_PATTERN.match(name):
            raise BadInputError(f"bad Hub dataset ref {text!r}; a Hub ref names ORG/REPO: hub:ORG/REPO@rN")
    elif not NAME_PATTERN.match(name):
        raise BadInputError(
            f"bad dataset ref {text!r}; names use lowercase letters, digits, '.', '_' and '-' ({REF_FORMS})"
        )
    if sep:
        version_number(version)
    return DatasetRef(name=name, version=version or None, hub=hub)
