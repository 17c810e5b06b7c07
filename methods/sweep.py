"""Runs of a sweep (one per seed, or per encoder and seed), one after another here or one Ray task each.

``run_all(fn, items, ray=...)`` is ``[fn(item) for item in items]``: without ``ray`` in this process, in
order; with it each call is a Ray task of ``threads`` CPUs and as many torch threads, on the
cluster at that address or on a local Ray (:data:`~pomdp_datasets.ray_session.LOCAL`) of ``cpus`` CPUs,
and the results come back in item order. The runs write their folders where they run: on a cluster of
several machines the store and the output folders must be at the same paths on every node (a shared
filesystem), and each node needs the package installed. A run whose node is lost is run again from the
start (``MAX_RETRIES``); a run that fails stops the sweep with its error; Ctrl-C and SIGTERM cancel the runs
still going (a sweep run again keeps the runs that finished, as without Ray).
"""

from collections.abc import Callable, Sequence
from pathlib import Path

from pomdp_datasets.cliutil import setup_process
from pomdp_datasets.errors import BadInputError, PomdpError
from pomdp_datasets.ray_session import LOCAL, cancelling, ray_session

MAX_RETRIES = 2  # a run is long: a lost node costs it again, a second loss too, then the sweep stops


RAY_HELP = (
    "run each seed's run as a Ray task: on the cluster at ADDRESS (HOST:PORT, or auto), or, with the flag "
    "alone, on a Ray started here on every core; the same results as without it (needs the ray extra)"
)


def add_ray_argument(parser) -> None:
    """``--ray [ADDRESS]`` for a command that runs several seeds."""
    parser.add_argument("--ray", nargs="?", const=LOCAL, default=None, metavar="ADDRESS", help=RAY_HELP)


def _run_here[T, R](fn: Callable[[T], R], item: T, needs: Sequence[str], threads: int) -> R:
    """One Ray task: the paths the run reads must be on this node too; then the run, as a command runs."""
    import platform

    missing = [path for path in needs if not Path(path).exists()]
    if missing:
        raise BadInputError(
            f"{missing[0]} is not on node {platform.node()}: a sweep on Ray reads the store and writes "
            "its runs at the same paths on every node, so put them on a filesystem they all share"
        )
    import torch

    setup_process()
    torch.set_num_threads(threads)  # the task's own CPUs, not the node's
    return fn(item)


def _result(session, ref):
    """A task's result; a run's own one-line error (bad input, an interrupt) as itself, not wrapped."""
    try:
        return session.get(ref)
    except session.exceptions.RayTaskError as err:
        if isinstance(err.cause, PomdpError):
            raise err.cause from None
        raise


def run_all[T, R](
    fn: Callable[[T], R],
    items: Sequence[T],
    ray: str | None = None,
    threads: int = 1,
    cpus: int | None = None,
    needs: Sequence[str] = (),
    on_result: Callable[[T, R], object] | None = None,
) -> list[R]:
    """``fn`` of every item (module docstring).

    Args:
        fn: One run; importable (a module-level function or a ``functools.partial`` of one).
        items: The runs' settings (picklable).
        ray: A cluster's address, :data:`~pomdp_datasets.ray_session.LOCAL`, or None (in this process).
        threads: CPUs each Ray task asks for (the torch threads ``fn`` runs on).
        cpus: CPUs of a local Ray (default: this machine's).
        needs: Paths every run reads (a store, an initial policy), checked on its node first.
        on_result: Called with each item and its result, in item order, as they come back.

    Returns:
        The results, in item order.
    """
    done = on_result or (lambda item, result: None)
    if ray is None:
        results = []
        for item in items:
            results.append(fn(item))
            done(item, results[-1])
        return results
    with ray_session(ray, cpus) as session:
        remote = session.remote(num_cpus=threads, max_retries=MAX_RETRIES, retry_exceptions=False)(_run_here)
        paths = [str(Path(path).resolve()) for path in needs]
        refs = [remote.remote(fn, item, paths, threads) for item in items]
        results = []
        with cancelling(session, refs):
            for item, ref in zip(items, refs, strict=True):
                results.append(_result(session, ref))
                done(item, results[-1])
    return results
