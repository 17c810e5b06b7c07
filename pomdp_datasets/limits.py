"""The largest values the commands accept, checked when a run config is built (README: "Limits").

Each bound is what the value feeds can hold, with room to spare: a root seed goes into numpy's
``SeedSequence`` and ``torch.manual_seed`` (below 2^63 for both); a collection's manifest lists every
episode's reset seed (10 million of them are ~110 MB of JSON); one worker process per core is what helps,
and a few hundred processes on any machine only thrash.
"""

from pomdp_datasets.errors import BadInputError, check_whole

MAX_SEED = 2**63 - 1
MAX_EPISODES = 10_000_000
MAX_WORKERS = 256


def check_seed(name: str, value: object) -> None:
    """A root seed: a whole number in ``0..MAX_SEED``."""
    if not isinstance(value, int) or isinstance(value, bool) or not 0 <= value <= MAX_SEED:
        raise BadInputError(
            f"bad {name} {value!r}; it must be a whole number in 0..2^63-1 (numpy's and torch's seeds)"
        )


def check_episodes(name: str, value: object) -> None:
    """An episode count: a whole number in ``1..MAX_EPISODES``."""
    check_whole(name, value, 1, MAX_EPISODES)


def check_workers(name: str, value: object) -> None:
    """A worker-process count: a whole number in ``1..MAX_WORKERS``."""
    check_whole(name, value, 1, MAX_WORKERS)
