"""Run an expert in an environment and publish the episodes as a new dataset version."""

import contextlib
import functools
import hashlib
import json
import os
import shutil
import subprocess
import sys
from collections.abc import Callable, Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass, field
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path

import numpy as np

from collect.envs import check_start, get_task, make_env
from collect.envs.layouts import SeedDraw, check_eligible, draw_seeds, reset_layouts
from collect.experts import Expert, make_expert
from collect.recorder import EpisodeRecorder
from collect.reuse import same_request
from pomdp_datasets import schema
from pomdp_datasets.cliutil import Terminated
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.errors import BadInputError, InterruptedByUser
from pomdp_datasets.layouts import DEFAULT_TEST_SHARE, SPLITS, check_split, in_split, version_layouts
from pomdp_datasets.limits import check_episodes, check_seed, check_workers
from pomdp_datasets.manifest import Manifest, package_version
from pomdp_datasets.processes import watch_parent, worker_context
from pomdp_datasets.progress import QuietBar
from pomdp_datasets.refs import check_name, check_shard_name, shard_bounds, shard_name
from pomdp_datasets.seeds import collection_seeds
from pomdp_datasets.store import LocalStore, StagingInUse
from pomdp_datasets.v3_writer import WRITER_FORMAT, V3Writer

# Episodes per task sent to a worker: large enough that sending them costs nothing next to running them.
# Tasks shrink towards the end (to MIN_CHUNK) so that the workers finish at about the same time.
MAX_CHUNK = 64
MIN_CHUNK = 4
# What a collection's bytes come from: the environments and starts, the experts, the recording, the
# episode loop, the writer with its statistics, and the libraries under them. Resuming needs all of it
# unchanged (``resume_key``); the rest of the code (the CLI, the Hub, the loader) may change in between.
BYTE_SOURCES = (
    "collect/envs",
    "collect/experts",
    "collect/recorder.py",
    "collect/collector.py",
    "pomdp_datasets/episode.py",
    "pomdp_datasets/layouts.py",
    "pomdp_datasets/schema.py",
    "pomdp_datasets/seeds.py",
    "pomdp_datasets/stats.py",
    "pomdp_datasets/v3_writer.py",
)
BYTE_LIBRARIES = ("numpy", "pyarrow", "datasets", "gymnasium", "minigrid")


@dataclass(frozen=True)
class CollectRequest:
    """What to collect.

    Attributes:
        env: Task name, e.g. ``memory-s11`` (``pomdp tasks`` lists them).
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

    CHOICES = {"layouts": SPLITS}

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
    check_seed("--seed", request.seed)
    if request.shard is not None:
        index, count = request.shard
        if not (1 <= count <= request.episodes and 0 <= index < count):
            raise BadInputError(
                f"bad --shard {index}/{count}; use I/N with 0 <= I < N and N <= --episodes "
                f"({request.episodes})"
            )
    check_shard_name(check_name(request.dataset_name), request.shard)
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


def chunk_bounds(episodes: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous ``(first, end)`` task bounds covering ``episodes``: guided scheduling, each task a
    quarter of an even share of what is left, between ``MIN_CHUNK`` and ``MAX_CHUNK`` episodes."""
    bounds, first = [], 0
    while first < episodes:
        size = min(MAX_CHUNK, max(MIN_CHUNK, -(-(episodes - first) // (4 * workers))))
        bounds.append((first, min(episodes, first + size)))
        first += size
    return bounds


def episode_seeds(seed: int, episodes: int) -> list[int]:
    """Reset seeds of a collection's episodes (:func:`pomdp_datasets.seeds.collection_seeds`)."""
    return collection_seeds(seed, episodes)


def run_episode(env: EpisodeRecorder, expert: Expert, seed: int) -> None:
    """Reset to ``seed`` and let the expert act until the episode ends; ``env`` keeps the recording."""
    env.reset(seed=seed)
    base = env.unwrapped  # the property walks the wrapper chain: once per episode, not per step
    expert.reset(base)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(expert.act(base))
        done = terminated or truncated


@functools.cache
def _worker_setup(env_name: str, start: str, expert: str, params: str) -> tuple[EpisodeRecorder, Expert]:
    return EpisodeRecorder(make_env(env_name, start)), make_expert(expert, env_name, **json.loads(params))


def _run_chunk(request: CollectRequest, seeds: Sequence[int]) -> EpisodeBatch:
    # JSON as the cache key: expert parameters may be tables (an a2d reward), which do not hash.
    env, expert = _worker_setup(
        request.env, request.start, request.expert, json.dumps(request.expert_params, sort_keys=True)
    )
    for seed in seeds:
        run_episode(env, expert, seed)
    return env.pop_batch()


@contextlib.contextmanager
def episode_chunks(request: CollectRequest, seeds: Sequence[int]) -> Iterator[Iterator[EpisodeBatch]]:
    """Episodes for ``seeds``, in seed order, as chunks, run across ``request.workers`` processes.

    Episodes always run in worker processes, even with one worker, and the caller only writes: writing
    then overlaps the episode loop on another core without sharing its GIL. The pool is started on
    entry, before the caller starts threads (a progress bar's monitor, so the bar is a
    :class:`QuietBar`), with :func:`~pomdp_datasets.processes.worker_context`: forked where this process
    is single-threaded, from a fork server where it is not (after torch has started its threads).
    """
    chunks = [seeds[first:end] for first, end in chunk_bounds(len(seeds), request.workers)]
    # Not multiprocessing.Pool: its worker-handler thread also waits on the result pipe, so while a large
    # result is being read it spins, costing the caller ~7 us of CPU per frame. The executor's one
    # manager thread waits on the pipe and reads it itself. It starts every worker up front.
    with ProcessPoolExecutor(
        request.workers, mp_context=worker_context(), initializer=watch_parent, initargs=(os.getpid(),)
    ) as pool:
        results = pool.map(functools.partial(_run_chunk, request), chunks)
        try:
            yield results
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise


@contextlib.contextmanager
def _interrupt_hint(request: CollectRequest, writer: V3Writer, episodes: int) -> Iterator[None]:
    """Ctrl-C or SIGTERM -> one line saying what was kept and how to go on."""
    try:
        yield
    except KeyboardInterrupt as err:
        how = "terminated" if isinstance(err, Terminated) else "interrupted"
        kept = writer.durable_episodes
        if kept == 0:
            if writer.journal_dir is not None:  # nothing worth resuming: leave no staging behind
                shutil.rmtree(writer.journal_dir.parent, ignore_errors=True)
            raise InterruptedByUser(
                f"{how}; nothing was stored for {request.dataset_name}. Run the same command again to "
                f"collect it: seed {request.seed} gives the same episodes and the same content hash"
            ) from None
        raise InterruptedByUser(
            f"{how} at episode {kept} of {episodes}; the episodes written so far are kept in staging. "
            f"Run the same command again with --resume to continue from episode {kept} (without "
            f"--resume it starts over): either way the content hash is that of an uninterrupted run"
        ) from None


def resume_key(request: CollectRequest) -> str:
    """What names a collection's resumable staging: everything its bytes depend on (the task, start,
    expert and parameters, seeds, shard, name, and this code), not what they do not (workers, parent,
    extra, resume)."""
    seeds = np.asarray(request.seeds(), dtype=np.int64)
    identity = {
        "env": request.env,
        "start": request.start,
        "expert": request.expert,
        "expert_params": request.expert_params,
        "seed": request.seed,
        "episodes": request.episodes,
        "shard": request.shard,
        "name": request.dataset_name,
        "seeds": hashlib.sha256(seeds.tobytes()).hexdigest(),
        "code": _code_digest(),
    }
    return hashlib.sha256(json.dumps(identity, sort_keys=True, default=str).encode()).hexdigest()[:32]


@functools.cache
def _code_digest() -> str:
    """sha256 over the package version, the sources in ``BYTE_SOURCES`` and the versions of
    ``BYTE_LIBRARIES``: a run is resumed only by the code that began it (a git commit would miss
    uncommitted edits, and change with every unrelated one)."""
    digest = hashlib.sha256(package_version().encode())
    for library in BYTE_LIBRARIES:
        digest.update(f"{library}=={metadata.version(library)}\0".encode())
    root = Path(__file__).resolve().parents[1]
    for source in BYTE_SOURCES:
        paths = sorted((root / source).rglob("*.py")) if (root / source).is_dir() else [root / source]
        for path in paths:
            digest.update(path.relative_to(root).as_posix().encode() + b"\0" + path.read_bytes())
    return digest.hexdigest()


@contextlib.contextmanager
def _staging(request: CollectRequest, store: LocalStore) -> Iterator[tuple[Path, Path | None]]:
    """``(dataset folder, journal folder)`` to collect into: the request's resumable staging, or a
    private, unresumable one (journal None) while another process collects the same request.

    Raises:
        BadInputError: With ``resume``, when another process is collecting the same request.
    """
    with contextlib.ExitStack() as stack:
        try:
            folder = stack.enter_context(store.resumable_staging(resume_key(request), request.resume))
        except StagingInUse:
            if request.resume:
                raise BadInputError(
                    f"{request.dataset_name} with these settings is being collected by another process "
                    "right now; wait for it, or run without --resume to collect a separate copy"
                ) from None
            yield stack.enter_context(store.staging()), None
            return
        yield folder / "dataset", folder / "journal"


def _report_resume(request: CollectRequest, writer: V3Writer, episodes: int) -> None:
    for note in writer.resume_notes:
        print(f"collect: {note}", file=sys.stderr)
    if writer.total_episodes:
        print(
            f"collect: resumed at episode {writer.total_episodes} of {episodes}; collecting the other "
            f"{episodes - writer.total_episodes}",
            file=sys.stderr,
        )
    elif request.resume:
        print(f"collect: nothing to resume for {request.dataset_name}; collecting it all", file=sys.stderr)


def _extra(request: CollectRequest) -> dict:
    extra: dict = {**request.extra, "workers": request.workers}
    if request.layouts != "all":
        skipped = request.layout_draw().skipped if request.reset_seeds is None else None
        extra["layout_split"] = {
            "split": request.layouts,
            "test_share": request.test_share,
            "skipped_seeds": skipped,
        }
    if request.shard is not None:
        first, end = shard_bounds(request.episodes, *request.shard)
        extra["shard"] = {
            "index": request.shard[0],
            "count": request.shard[1],
            "base_name": request.base_name,
            "episodes_total": request.episodes,
            "first_episode": first,
        }
    return extra


def _git_commit() -> str | None:
    try:
        out = subprocess.run(
            ["git", "-C", str(Path(__file__).resolve().parent), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=10,
            check=True,
        )
    except (OSError, subprocess.SubprocessError):
        return None
    return out.stdout.strip() or None


def collect(
    request: CollectRequest,
    store: LocalStore,
    progress: bool = True,
    command: Sequence[str] | None = None,
) -> Manifest:
    """Collect ``request.episodes`` episodes and publish them as the next version in ``store``.

    Every write batch is durable as soon as it is written: a run that is interrupted or killed leaves
    them in the store's staging, and the same request with ``resume`` runs only the episodes after them
    (it says so on stderr and in the manifest's ``extra["resumed_at_episode"]``), with the same bytes.

    Returns:
        The manifest of the new version, or of the dataset's latest version when that already holds
        exactly these bytes (the same request run again): versions stay immutable and none is a copy.

    Raises:
        BadInputError: For a bad request or a store that cannot be written; nothing is stored then.
            Also with ``resume`` while another process collects the same request.
    """
    validate(request)
    store.check_writable()
    probe = make_env(request.env, request.start)
    probe.reset(seed=0)
    features = schema.episode_features(probe.unwrapped.width, probe.unwrapped.height)
    seeds = request.seeds()
    with _staging(request, store) as (staged, journal):
        writer = V3Writer(staged, features, robot_type="minigrid", journal_dir=journal)
        resumed = writer.total_episodes
        _report_resume(request, writer, len(seeds))
        bar = QuietBar(
            total=len(seeds), initial=resumed, unit="ep", desc=request.dataset_name, disable=not progress
        )
        with (
            _interrupt_hint(request, writer, len(seeds)),
            episode_chunks(request, seeds[resumed:]) as chunks,
            bar,
        ):
            for chunk in chunks:
                writer.add(chunk)
                bar.update(len(chunk))
        info = writer.finalize()
        info = {**info, "layouts": len(set(version_layouts(staged))), "data_hash": writer.data_hash}
        make_manifest = _manifest_maker(request, seeds, info, writer.total_successes, resumed, command)
        before = store.versions(request.dataset_name)
        manifest = store.publish(staged, make_manifest, reuse=same_request)
        if manifest.version in before:  # the same request made the same bytes: nothing new published
            print(f"collect: {manifest.ref} already holds exactly this content; reusing it", file=sys.stderr)
        return manifest


def _manifest_maker(
    request: CollectRequest,
    seeds: list[int],
    info: dict,
    successes: int,
    resumed: int,
    command: Sequence[str] | None,
) -> Callable[[str], Manifest]:
    """The manifest of the collected version, given the version the store assigns it."""
    spec = get_task(request.env)
    expert_params = make_expert(request.expert, request.env, **request.expert_params).params()
    git_commit = _git_commit()
    extra = _extra(request) | ({"resumed_at_episode": resumed} if resumed else {})

    def make_manifest(version: str) -> Manifest:
        return Manifest(
            name=request.dataset_name,
            version=version,
            parent=request.parent,
            env=request.env,
            env_id=spec.env_id,
            start=request.start,
            expert=request.expert,
            expert_params=expert_params,
            seed=request.seed,
            episode_seeds=seeds,
            episodes=info["total_episodes"],
            frames=info["total_frames"],
            success_rate=successes / info["total_episodes"],
            mean_length=info["total_frames"] / info["total_episodes"],
            package_version=package_version(),
            git_commit=git_commit,
            created=datetime.now(UTC).isoformat(timespec="seconds"),
            command=list(command if command is not None else sys.argv),
            lerobot_codebase_version=schema.CODEBASE_VERSION,
            layouts=info["layouts"],
            data_hash=info["data_hash"],
            writer_format=WRITER_FORMAT,
            extra=extra,
        )

    return make_manifest
