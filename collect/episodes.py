"""Run an expert's episodes across worker processes, in seed order, as batches for the writer."""

import contextlib
import functools
import json
import os
from collections.abc import Iterator, Sequence
from concurrent.futures import ProcessPoolExecutor

from collect.envs import make_env
from collect.experts import Expert, make_expert
from collect.recorder import EpisodeRecorder
from collect.request import CollectRequest
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.processes import watch_parent, worker_context

# Episodes per task sent to a worker: large enough that sending them costs nothing next to running them.
# Tasks shrink towards the end (to MIN_CHUNK) so that the workers finish at about the same time.
MAX_CHUNK = 64
MIN_CHUNK = 4


def chunk_bounds(episodes: int, workers: int) -> list[tuple[int, int]]:
    """Contiguous ``(first, end)`` task bounds covering ``episodes``: guided scheduling, each task a
    quarter of an even share of what is left, between ``MIN_CHUNK`` and ``MAX_CHUNK`` episodes."""
    bounds, first = [], 0
    while first < episodes:
        size = min(MAX_CHUNK, max(MIN_CHUNK, -(-(episodes - first) // (4 * workers))))
        bounds.append((first, min(episodes, first + size)))
        first += size
    return bounds


def run_episode(env: EpisodeRecorder, expert: Expert, seed: int) -> None:
    """Reset to ``seed`` and let the expert act until the episode ends; ``env`` keeps the recording."""
    env.reset(seed=seed)
    base = env.unwrapped  # the property walks the wrapper chain: once per episode, not per step
    expert.reset(base)
    done = False
    while not done:
        _, _, terminated, truncated, _ = env.step(expert.act(base))
        done = terminated or truncated


def _setup(env_name: str, start: str, expert: str, params: str) -> tuple[EpisodeRecorder, Expert]:
    return EpisodeRecorder(make_env(env_name, start)), make_expert(expert, env_name, **json.loads(params))


# In a worker process (a pool's or Ray's): one env and expert for all the chunks it runs.
_worker_setup = functools.cache(_setup)


def run_chunk(request: CollectRequest, seeds: Sequence[int]) -> EpisodeBatch:
    """In a worker process: the episodes of ``seeds``, in order, as one batch (the env and expert are
    made once per process)."""
    return _run_seeds(_worker_setup(*_setup_key(request)), seeds)


def _setup_key(request: CollectRequest) -> tuple[str, str, str, str]:
    # JSON as the cache key: expert parameters may be tables (an a2d reward), which do not hash.
    return request.env, request.start, request.expert, json.dumps(request.expert_params, sort_keys=True)


def _run_seeds(setup: tuple[EpisodeRecorder, Expert], seeds: Sequence[int]) -> EpisodeBatch:
    env, expert = setup
    for seed in seeds:
        run_episode(env, expert, seed)
    return env.pop_batch()


@contextlib.contextmanager
def episode_chunks(request: CollectRequest, seeds: Sequence[int]) -> Iterator[Iterator[EpisodeBatch]]:
    """Episodes for ``seeds``, in seed order, as chunks: in this process for one worker, else across
    ``request.workers`` processes.

    One worker runs here, between the writes, with an env and expert of this collection's own: a pool of
    one would write beside the episodes on another core, but it starts its worker from a fork server
    (below), whose imports (1-3 s, more on a busy machine) cost a 20,000-episode collection more than the
    overlap saves (``benchmarks/results/collect.md``). More workers start in a pool on entry, before
    the caller starts threads (a progress bar's monitor, so the bar is a :class:`QuietBar`), with
    :func:`~pomdp_datasets.processes.worker_context`: forked where this process is single-threaded, from
    a fork server where it is not (numpy's and pyarrow's threads, torch's).
    """
    chunks = [seeds[first:end] for first, end in chunk_bounds(len(seeds), request.workers)]
    if request.workers == 1:
        setup = _setup(*_setup_key(request))
        yield (_run_seeds(setup, chunk) for chunk in chunks)
        return
    with worker_pool_chunks(request, chunks) as results:
        yield results


@contextlib.contextmanager
def worker_pool_chunks(
    request: CollectRequest, chunks: list[Sequence[int]]
) -> Iterator[Iterator[EpisodeBatch]]:
    """The batches of ``chunks``, in order, from a pool of ``request.workers`` processes."""
    # Not multiprocessing.Pool: its worker-handler thread also waits on the result pipe, so while a large
    # result is being read it spins, costing the caller ~7 us of CPU per frame. The executor's one
    # manager thread waits on the pipe and reads it itself. It starts every worker up front.
    with ProcessPoolExecutor(
        request.workers, mp_context=worker_context(), initializer=watch_parent, initargs=(os.getpid(),)
    ) as pool:
        results = pool.map(functools.partial(run_chunk, request), chunks)
        try:
            yield results
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
