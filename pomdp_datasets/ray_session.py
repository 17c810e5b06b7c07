"""Ray, the optional engine for work past one machine: imported only when asked for, and owned by the
command that asked.

``--ray ADDRESS`` joins a running cluster (``ray start --head`` prints its address; ``auto`` finds the one
on this machine); ``--ray`` alone starts a Ray of its own on this machine, with ``--workers`` CPUs, and
stops it when the command ends, so no raylet or GCS process outlives the command. A process that already
has Ray initialized (a test's cluster, a notebook) keeps its session: it is used, not shut down.

Nothing here changes the calling process for good. Ray 2.60 does, and each is undone: importing it
replaces ``sys.excepthook`` (put back at once); ``ray.init`` installs a SIGTERM handler that exits (put
back at once, so SIGTERM keeps stopping a command as Ctrl-C does, and again after ``shutdown``) and sets
``RAY_*`` variables in ``os.environ`` (token authentication of a local Ray: restored on exit). Its
logging is not configured (``configure_logging=False``), its warnings below ERROR are muted while the
session lasts (a local Ray says it enabled token authentication), there is no dashboard, and the
workers' logs stay off this process's stderr, where the progress bar is.
"""

import contextlib
import importlib.util
import logging
import os
import signal
import sys
from collections.abc import Iterator
from types import ModuleType

from pomdp_datasets.errors import BadInputError, PomdpError

LOCAL = "local"  # what ``--ray`` without an address stands for: a Ray started and stopped here
RAY_MISSING = "--ray needs the ray extra: pip install -e '.[ray]'"
_SIGNALS = (signal.SIGINT, signal.SIGTERM)


def check_ray(address: str | None) -> None:
    """That ``--ray ADDRESS`` can run here: the extra is installed and the address is one word.

    Raises:
        BadInputError: The ray extra is missing (:data:`RAY_MISSING`), or the address is empty or holds
            spaces.
    """
    if address is None:
        return
    if not address or address.split() != [address]:
        raise BadInputError(
            f"bad --ray {address!r}; give a cluster address (HOST:PORT or auto), or no "
            "value for a Ray on this machine"
        )
    if importlib.util.find_spec("ray") is None:
        raise BadInputError(RAY_MISSING)


def import_ray() -> ModuleType:
    """The ``ray`` module, or the one-line error saying how to install it."""
    hook = sys.excepthook
    try:
        import ray
    except ImportError:
        raise BadInputError(RAY_MISSING) from None
    finally:
        sys.excepthook = hook
    return ray


@contextlib.contextmanager
def ray_session(address: str, num_cpus: int | None) -> Iterator[ModuleType]:
    """``ray``, initialized on the cluster at ``address`` (or, for :data:`LOCAL`, on a Ray of
    ``num_cpus`` CPUs started here, None: all of this machine's) while inside; shut down on exit unless
    it was initialized before.

    Raises:
        BadInputError: The ray extra is missing.
        PomdpError: No cluster answers at ``address``.
    """
    ray = import_ray()
    if ray.is_initialized():
        yield ray
        return
    with _undone_after() as handlers, _quiet("ray"):
        options = {"include_dashboard": False, "configure_logging": False, "log_to_driver": False}
        try:
            if address == LOCAL:  # Ray's own "local": a new Ray here even where $RAY_ADDRESS names one
                ray.init(address="local", num_cpus=num_cpus, **options)
            else:
                ray.init(address=address, **options)
        except (ConnectionError, RuntimeError, ValueError) as err:
            what = (
                "could not start a Ray on this machine" if address == LOCAL else f"no Ray at --ray {address}"
            )
            raise PomdpError(f"{what}: {str(err).splitlines()[0]}") from None
        try:
            _restore_signals(handlers)
            yield ray
        finally:
            ray.shutdown()


@contextlib.contextmanager
def cancelling(ray: ModuleType, refs) -> Iterator[None]:
    """Every task of ``refs`` still running is cancelled (force: its worker is killed) when the block
    raises: Ctrl-C, SIGTERM or a failed task stops the cluster's work too."""
    try:
        yield
    except BaseException:
        for ref in refs:
            ray.cancel(ref, force=True)
        raise


@contextlib.contextmanager
def _undone_after() -> Iterator[dict]:
    """Put back what ``ray.init`` changes in this process: signal handlers (yielded, to put back early
    too) and ``RAY_*`` variables."""
    handlers = {signum: signal.getsignal(signum) for signum in _SIGNALS}
    environ = {key: value for key, value in os.environ.items() if key.startswith("RAY_")}
    try:
        yield handlers
    finally:
        _restore_signals(handlers)
        for key in [key for key in os.environ if key.startswith("RAY_")]:
            if key not in environ:
                del os.environ[key]
        os.environ.update(environ)


@contextlib.contextmanager
def _quiet(name: str) -> Iterator[None]:
    """Logger ``name``'s records below ERROR dropped while inside; its level as it was after."""
    logger = logging.getLogger(name)
    level = logger.level
    logger.setLevel(logging.ERROR)
    try:
        yield
    finally:
        logger.setLevel(level)


def _restore_signals(handlers: dict) -> None:
    for signum, handler in handlers.items():
        if handler is not None:
            signal.signal(signum, handler)
