"""When a collection may reuse the dataset's latest version instead of publishing an identical one."""

from pomdp_datasets.manifest import Manifest

# What a manifest records of the request and the code that made its bytes; the rest (its version, time,
# command line, the files it pins) belongs to the run.
REQUEST_FIELDS = (
    "name",
    "parent",
    "env",
    "start",
    "expert",
    "expert_params",
    "seed",
    "episode_seeds",
    "package_version",
    "git_commit",
    "writer_format",
)
# Facts in ``extra`` about how a run went, not what it was asked: they change no byte.
RUN_EXTRA = ("workers", "ray", "resumed_at_episode")


def same_request(latest: Manifest, new: Manifest) -> bool:
    """Whether ``latest`` was collected by the request (and code) that collected ``new``: every
    ``REQUEST_FIELDS`` entry and ``extra`` (shard, layout split, an adapted expert's policy) equal, the
    run's own facts aside. With the same bytes too, ``new`` would be a copy of ``latest``."""
    if any(getattr(latest, field) != getattr(new, field) for field in REQUEST_FIELDS):
        return False
    return _asked(latest.extra) == _asked(new.extra)


def _asked(extra: dict) -> dict:
    return {key: value for key, value in extra.items() if key not in RUN_EXTRA}
