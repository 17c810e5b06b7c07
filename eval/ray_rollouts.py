"""Rollouts as Ray tasks (``pomdp eval --ray``, and the evaluations inside ``pomdp a2d --ray``).

The seeds are cut into contiguous chunks; each task gets a copy of the agent (put in Ray's object store
once), runs :func:`~eval.rollout.rollout` on its chunk with the envs in its own process, and the records
come back in seed order. Episode ``i`` resets with ``seeds[i]`` and agents act from each env's own
history, so the records are those of the local path for the same seeds, whatever the chunks (the
batching invariance of :mod:`eval.rollout`). An agent whose randomness is one stream over a whole rollout
(rather than one per episode) would not be: such rollouts stay in the calling process.

A task whose worker or node is lost is run again by Ray on the same seeds (``MAX_RETRIES``); stopping
(Ctrl-C, SIGTERM) cancels the tasks still running.
"""

import math
from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

from eval.metrics import EpisodeRecord
from eval.rollout import ENVS_PER_WORKER, rollout
from pomdp_datasets.ray_session import cancelling, ray_session

if TYPE_CHECKING:
    from eval.agents import Agent

MAX_RETRIES = 5  # per task: how many lost workers or nodes a chunk survives
CHUNKS_PER_CPU = 2  # so that a slow chunk leaves no CPU idle at the end


def _run_chunk(agent, task: str, start: str, seeds: list[int], batch_size: int | None, recording: bool):
    """One task: ``rollout`` of ``seeds`` here; the records, and the agent's ``states`` when recording."""
    import torch

    torch.set_num_threads(1)  # one CPU per task: the policy's matrix products must not take the node's
    observer = agent.observe if recording else None
    records = rollout(agent, task, start, seeds, batch_size=batch_size, observer=observer)
    return records, (agent.states if recording else None)


def chunk_seeds(seeds: Sequence[int], cpus: int) -> list[list[int]]:
    """Contiguous chunks of ``seeds``: ``CHUNKS_PER_CPU`` per CPU, but none under ``ENVS_PER_WORKER``
    seeds (fewer, fuller lockstep batches) unless there are fewer seeds."""
    count = max(1, min(CHUNKS_PER_CPU * cpus, math.ceil(len(seeds) / ENVS_PER_WORKER)))
    size = math.ceil(len(seeds) / count)
    return [list(seeds[first : first + size]) for first in range(0, len(seeds), size)]


def ray_rollout(
    agent: "Agent",
    task: str,
    start: str,
    seeds: Sequence[int],
    address: str,
    workers: int = 1,
    batch_size: int | None = None,
    on_finished: Callable[[int], object] | None = None,
    recording: bool = False,
) -> list[EpisodeRecord]:
    """:func:`~eval.rollout.rollout`'s records for ``seeds``, run as Ray tasks (module docstring).

    Args:
        agent: The agent, already ``prepare``d for this task with ``full_state=True`` (each task steps its
            envs in its own process, so an expert may read them).
        task: Task name.
        start: Named start.
        seeds: Reset seeds, one episode each.
        address: A cluster's address, or :data:`~pomdp_datasets.ray_session.LOCAL` for a Ray of
            ``workers`` CPUs started (and stopped) here.
        workers: CPUs of a local Ray; a cluster's own CPUs count otherwise.
        batch_size: Envs per lockstep batch within a task (default ``ENVS_PER_WORKER``).
        on_finished: Called with the number of episodes of each chunk as it comes back.
        recording: The agent records what it observes (``observe`` as the observer, one entry per episode
            in its ``states``, as :class:`methods.a2d.mixture.LearnerRollouts` does): the chunks' states
            are appended to ``agent.states`` in seed order.

    Returns:
        One record per seed, in seed order.
    """
    seeds = [int(s) for s in seeds]
    finished = on_finished or (lambda count: None)
    with ray_session(address, workers) as ray:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        remote = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False)(_run_chunk)
        shared = ray.put(agent)
        chunks = chunk_seeds(seeds, cpus)
        refs = [remote.remote(shared, task, start, chunk, batch_size, recording) for chunk in chunks]
        records: list[EpisodeRecord] = []
        with cancelling(ray, refs):
            for ref, chunk in zip(refs, chunks, strict=True):
                chunk_records, states = ray.get(ref)
                records.extend(chunk_records)
                if recording:
                    agent.states.extend(states)
                finished(len(chunk))
    return records
