"""Every seed stream of the project in one place, so no two of them can overlap by accident.

All are uint32 words of a numpy ``SeedSequence``, prefix-stable in the count asked for:

- collection: ``SeedSequence(seed)``, the reset seed of each collected episode;
- evaluation: ``SeedSequence([seed, 1])``, what ``pomdp eval --seed SEED`` and training's held-out
  evaluations use;
- A2D's reward-update rollouts: ``SeedSequence([seed, 2, round])``;
- A2D's own evaluation of each round's learner: ``SeedSequence([seed, 3, round])``;
- DAgger's rollouts of round ``round``: ``SeedSequence([seed, 4, round])``, and its own evaluation of the
  round's learner: ``SeedSequence([seed, 5, round])``, apart from ``pomdp eval``'s as A2D's are
  (:func:`dagger_round_seeds`, :func:`dagger_eval_seeds`);
- A2D's root seeds per round: :func:`a2d_round_seed` for the round's collection (whose episodes then
  take ``collection_seeds`` of it) and :func:`a2d_mixture_seed` for the learner's sampled actions in the
  reward-update rollouts.

The two A2D streams are kept disjoint from ``pomdp eval``'s by construction: they skip every seed among
the first :data:`EVAL_RESERVED` evaluation seeds of the run's root seed and of 0, ``pomdp eval``'s default
(a chance overlap of 500 in 2^32 with 100,000 is about 1%, too likely to leave to chance). A policy
evaluated with ``pomdp eval`` after an A2D run is therefore scored on episodes the loop never used.
"""

import numpy as np

EVAL_STREAM = 1
A2D_UPDATE_STREAM = 2
A2D_EVAL_STREAM = 3
DAGGER_STREAM = 4
DAGGER_EVAL_STREAM = 5
EVAL_RESERVED = 100_000
DEFAULT_EVAL_SEED = 0  # pomdp eval's --seed when none is given


def _words(entropy: int | list[int], count: int) -> list[int]:
    return [int(s) for s in np.random.SeedSequence(entropy).generate_state(count, dtype=np.uint32)]


def collection_seeds(seed: int, episodes: int) -> list[int]:
    """Reset seeds of a collection's episodes: distinct streams per root seed, prefix-stable in count."""
    return _words(seed, episodes)


def eval_seeds(seed: int, episodes: int) -> list[int]:
    """Reset seeds of an evaluation: ``SeedSequence([seed, 1])``'s first ``episodes`` uint32 words.

    Prefix-stable in ``episodes``, and a stream apart from ``collection_seeds(seed, n)``, so evaluating with
    the collection's root seed does not replay its episodes.
    """
    return _words([seed, EVAL_STREAM], episodes)


def reserved_eval_seeds(seed: int) -> set[int]:
    """The evaluation seeds no A2D stream may use: the first :data:`EVAL_RESERVED` of ``seed`` and of 0."""
    reserved = set(eval_seeds(seed, EVAL_RESERVED))
    if seed != DEFAULT_EVAL_SEED:
        reserved.update(eval_seeds(DEFAULT_EVAL_SEED, EVAL_RESERVED))
    return reserved


def _apart(seed: int, stream: int, round_: int, episodes: int, reserved: set[int] | None) -> list[int]:
    """The first ``episodes`` words of a loop's stream ``[seed, stream, round_]`` that are not in
    ``reserved`` (None: :func:`reserved_eval_seeds` of ``seed``)."""
    reserved = reserved_eval_seeds(seed) if reserved is None else reserved
    entropy = [seed, stream, round_]
    words: list[int] = []
    count = episodes
    while len(words) < episodes:
        words = [s for s in _words(entropy, count) if s not in reserved][:episodes]
        count += episodes - len(words) + 8
    return words


def a2d_update_seeds(seed: int, round_: int, episodes: int, reserved: set[int] | None = None) -> list[int]:
    """Reset seeds of round ``round_``'s reward-update rollouts, apart from ``pomdp eval``'s."""
    return _apart(seed, A2D_UPDATE_STREAM, round_, episodes, reserved)


def a2d_eval_seeds(seed: int, round_: int, episodes: int, reserved: set[int] | None = None) -> list[int]:
    """Reset seeds of round ``round_``'s evaluation of the learner, apart from ``pomdp eval``'s."""
    return _apart(seed, A2D_EVAL_STREAM, round_, episodes, reserved)


def dagger_round_seeds(seed: int, round_: int, episodes: int, reserved: set[int] | None = None) -> list[int]:
    """Reset seeds of round ``round_``'s rollouts in a DAgger run, apart from ``pomdp eval``'s."""
    return _apart(seed, DAGGER_STREAM, round_, episodes, reserved)


def dagger_eval_seeds(seed: int, round_: int, episodes: int, reserved: set[int] | None = None) -> list[int]:
    """Reset seeds of round ``round_``'s evaluation of a DAgger run's learner, apart from ``pomdp eval``'s."""
    return _apart(seed, DAGGER_EVAL_STREAM, round_, episodes, reserved)


def a2d_round_seed(seed: int, round_: int) -> int:
    """The root seed of round ``round_``'s collection in an A2D run of root seed ``seed``."""
    return seed + round_


def a2d_mixture_seed(seed: int, round_: int) -> int:
    """The seed of the learner's sampled actions in round ``round_``'s reward-update rollouts."""
    return seed * 1000 + round_


__all__ = [
    "EVAL_RESERVED",
    "a2d_mixture_seed",
    "a2d_round_seed",
    "a2d_eval_seeds",
    "a2d_update_seeds",
    "collection_seeds",
    "dagger_eval_seeds",
    "dagger_round_seeds",
    "eval_seeds",
    "reserved_eval_seeds",
]
