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


@functools.cache
def _worker_setup(env_name: str, start: str, expert: str, params: str) -> tuple[EpisodeRecorder, Expert]:
    return EpisodeRecorder(make_env(env_name, start)), make_expert(expert, env_name, **json.loads(params))


def run_chunk(request: CollectRequest, seeds: Sequence[int]) -> EpisodeBatch:
    """The episodes of ``seeds``, in order, as one batch; the env and expert are made once per process."""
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
        results = pool.map(functools.partial(run_chunk, request), chunks)
        try:
            yield results
        except BaseException:
            pool.shutdown(wait=True, cancel_futures=True)
            raise
