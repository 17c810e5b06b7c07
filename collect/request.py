"""What a collection is asked to do (:class:`CollectRequest`), its checks, and its episodes' reset seeds."""

import functools
from dataclasses import dataclass, field

from collect.envs import canonical_task, check_start, get_task, is_task
from collect.envs.layouts import SeedDraw, check_eligible, draw_seeds, reset_layouts
from collect.experts import make_expert
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.layouts import DEFAULT_TEST_SHARE, SPLITS, check_split, in_split
from pomdp_datasets.limits import check_episodes, check_seed, check_workers
from pomdp_datasets.ray_session import check_ray
from pomdp_datasets.refs import check_name, check_reserved_name, shard_bounds, shard_name
from pomdp_datasets.seeds import collection_seeds


@dataclass(frozen=True)
class CollectRequest:
    """What to collect.

    Attributes:
        env: Task, by our name or MiniGrid's id, e.g. ``memory-s11`` or ``MiniGrid-MemoryS11-v0``
            (``pomdp tasks`` lists them); kept as our name.
        start: Named start, e.g. ``left_room``.
        expert: Expert name, e.g. ``dp``.
        episodes: Number of episodes (> 0).
        seed: Root seed, from which every episode's reset seed is drawn (the same seed, the same episodes).
        name: Dataset name (default: ENV-EXPERT-START, e.g. ``memory-s11-dp-left_room``).
        workers: Processes that run episodes in parallel.
        expert_params: Extra keyword arguments for the expert.
        shard: ``(index, count)``: collect only the ``index``-th of ``count`` contiguous blocks of the
            episodes, as its own dataset ``NAME.shard-I-of-N``; ``pomdp datasets merge`` joins them.
        parent: The manifest's ``parent``: the ref of the version this one was derived from, if any.
        extra: More JSON-able facts for the manifest's ``extra`` (e.g. the policy an expert adapted to).
        reset_seeds: Explicit reset seeds, one per episode (``episodes`` must be their count), instead of
            ``episode_seeds(seed, episodes)``: for a caller that chooses its episodes.
        resume: Continue an interrupted run of this same collection from its last durable batch (kept in
            the store's staging) instead of starting over; with nothing to continue, collect it all.
        layouts: Which layouts episodes may start from: ``train``, ``test`` or ``all`` (README,
            Layouts). With a split, the reset seeds are the first ``episodes`` of
            the root seed's stream whose layout is in it (given ``reset_seeds`` must all be in it).
        test_share: The share of the task's layouts the split puts in ``test``.
        ray: Run the episodes as Ray tasks: on the cluster at this address (HOST:PORT, as ``ray start
            --head`` prints it, or ``auto``), or, with the flag alone, on a Ray started on this machine
            with ``--workers`` CPUs and stopped with the command. The same bytes as without it (needs
            the ray extra: ``pip install -e '.[ray]'``).
    """

    env: str
    start: str = "default"
    expert: str = "dp"
    episodes: int = 100
    seed: int = 0
    name: str | None = None
    workers: int = 1
    expert_params: dict = field(default_factory=dict)
    shard: tuple[int, int] | None = None
    parent: str | None = None
    extra: dict = field(default_factory=dict)
    reset_seeds: tuple[int, ...] | None = None
    resume: bool = False
    layouts: str = "all"
    test_share: float = DEFAULT_TEST_SHARE
    ray: str | None = None

    CHOICES = {"layouts": SPLITS}

    def __post_init__(self) -> None:
        if is_task(self.env):  # MiniGrid's id names the same task, and the same data, as our name
            object.__setattr__(self, "env", canonical_task(self.env))

    @property
    def base_name(self) -> str:
        return self.name or f"{self.env}-{self.expert}-{self.start}"

    @property
    def dataset_name(self) -> str:
        if self.shard is None:
            return self.base_name
        return shard_name(self.base_name, *self.shard)

    def seeds(self) -> list[int]:
        """Reset seeds of the episodes this request runs (its shard's block, if sharded)."""
        if self.reset_seeds is not None:
            seeds = list(self.reset_seeds)
        elif self.layouts == "all":
            seeds = episode_seeds(self.seed, self.episodes)
        else:
            seeds = list(self.layout_draw().seeds)
        if self.shard is None:
            return seeds
        first, end = shard_bounds(self.episodes, *self.shard)
        return seeds[first:end]

    def layout_draw(self) -> SeedDraw:
        """The first ``episodes`` seeds of the root seed's stream whose layout is in ``layouts``."""
        return _split_draw(self.env, self.start, self.seed, self.episodes, self.layouts, self.test_share)


@functools.cache
def _split_draw(env: str, start: str, seed: int, episodes: int, split: str, test_share: float) -> SeedDraw:
    return draw_seeds(
        env,
        start,
        functools.partial(episode_seeds, seed),
        episodes,
        functools.partial(in_split, split=split, test_share=test_share),
        what=f"{split} layouts",
    )


def validate(request: CollectRequest) -> None:
    """Check every field before anything runs or is written.

    Raises:
        BadInputError: Naming the bad value and the valid choices.
    """
    get_task(request.env)
    check_start(request.env, request.start)
    make_expert(request.expert, request.env, **request.expert_params)
    if request.name is not None:
        check_name(request.name)
    check_episodes("--episodes", request.episodes)
    if request.reset_seeds is not None and len(request.reset_seeds) != request.episodes:
        raise BadInputError(
            f"{len(request.reset_seeds)} reset seeds for {request.episodes} episodes; give one per episode"
        )
    check_workers("--workers", request.workers)
    check_ray(request.ray)
    check_seed("--seed", request.seed)
    if request.shard is not None:
        index, count = request.shard
        if not (1 <= count <= request.episodes and 0 <= index < count):
            raise BadInputError(
                f"bad --shard {index}/{count}; use I/N with 0 <= I < N and N <= --episodes "
                f"({request.episodes})"
            )
    check_reserved_name(check_name(request.dataset_name), request.shard)
    _validate_layouts(request)


def _validate_layouts(request: CollectRequest) -> None:
    """The split exists, holds at least one of the task's layouts, and holds every given reset seed's."""
    check_split(request.layouts, request.test_share)
    if request.layouts == "all":
        return
    keep = functools.partial(in_split, split=request.layouts, test_share=request.test_share)
    check_eligible(request.env, request.start, keep, f"in the {request.layouts} split")
    if request.reset_seeds is None:
        return
    layouts = reset_layouts(request.env, request.start, request.reset_seeds)
    outside = [seed for seed, layout in zip(request.reset_seeds, layouts, strict=True) if not keep(layout)]
    if outside:
        raise BadInputError(
            f"{len(outside)} of {len(layouts)} reset seeds start outside the {request.layouts} layouts "
            f"(the first: {outside[0]})"
        )


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """Reset seeds of a collection's episodes (:func:`pomdp_datasets.seeds.collection_seeds`)."""
    return collection_seeds(seed, episodes)
