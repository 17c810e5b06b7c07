"""Run a collection's episodes as Ray tasks, in seed order, as batches for the writer (``collect --ray``).

The bytes do not depend on the engine: the seeds come from the request, each task runs a contiguous
chunk of them with the same :func:`~collect.episodes.run_chunk` the local workers run, and the chunks
come back in seed order however the cluster schedules them, so ``--ray`` gives the data hash of
``--workers N``. A task whose worker or node is lost is run again by Ray (``MAX_RETRIES``) on the same
seeds, and so is a finished chunk whose result was on a lost node (Ray rebuilds it from its lineage).

At most ``IN_FLIGHT_PER_CPU`` tasks per cluster CPU are submitted ahead of the one the writer waits
for: enough that no CPU idles while results are taken in order, and a bound on what waits in the
object store. Stopping (Ctrl-C, SIGTERM, a failed write) cancels every task still submitted.
"""

import contextlib
import functools
from collections import deque
from collections.abc import Iterator, Sequence

from collect.episodes import chunk_bounds, run_chunk
from collect.request import CollectRequest
from pomdp_datasets.episode import EpisodeBatch
from pomdp_datasets.ray_session import cancelling, ray_session

MAX_RETRIES = 5  # per task: how many lost workers or nodes a chunk survives
IN_FLIGHT_PER_CPU = 2


@contextlib.contextmanager
def ray_episode_chunks(request: CollectRequest, seeds: Sequence[int]) -> Iterator[Iterator[EpisodeBatch]]:
    """Episodes for ``seeds``, in seed order, as chunks, run as Ray tasks on ``request.ray``.

    A local Ray (``request.ray`` is :data:`~pomdp_datasets.ray_session.LOCAL`) gets ``request.workers``
    CPUs; on a cluster, every CPU it has counts.
    """
    with ray_session(request.ray, request.workers) as ray:
        cpus = max(1, int(ray.cluster_resources().get("CPU", 1)))
        task = ray.remote(num_cpus=1, max_retries=MAX_RETRIES, retry_exceptions=False)(run_chunk)
        chunks = [seeds[first:end] for first, end in chunk_bounds(len(seeds), cpus)]
        pending: deque = deque()
        with cancelling(ray, pending):  # the tasks not yet taken back
            yield _in_order(ray, functools.partial(task.remote, request), chunks, cpus, pending)


def _in_order(ray, submit, chunks: list, cpus: int, pending: deque) -> Iterator[EpisodeBatch]:
    """Each chunk's batch in order, keeping ``IN_FLIGHT_PER_CPU * cpus`` tasks submitted ahead."""
    upcoming = iter(chunks)
    for chunk in upcoming:
        pending.append(submit(chunk))
        if len(pending) >= IN_FLIGHT_PER_CPU * cpus:
            break
    while pending:
        batch = ray.get(pending[0])
        pending.popleft()
        for chunk in upcoming:
            pending.append(submit(chunk))
            break
        yield batch
