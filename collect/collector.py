"""Run an expert in an environment and publish the episodes as a new dataset version.

The parts live beside this module: the request and its checks (:mod:`.request`), the episode loop in
worker processes (:mod:`.episodes`), what makes a run resumable (:mod:`.resume`) and the manifest
(:mod:`.provenance`); :func:`collect` puts them together.
"""

import contextlib
import shutil
from collections.abc import Iterator, Sequence

from collect.envs import make_env
from collect.episodes import MAX_CHUNK, MIN_CHUNK, chunk_bounds, episode_chunks, run_episode
from collect.provenance import manifest_maker
from collect.request import CollectRequest, episode_seeds, validate
from collect.resume import report_resume, resume_key, staging
from pomdp_datasets import schema
from pomdp_datasets.cliutil import Terminated
from pomdp_datasets.errors import InterruptedByUser
from pomdp_datasets.layouts import version_layouts
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.progress import QuietBar
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import V3Writer

__all__ = [
    "MAX_CHUNK",
    "MIN_CHUNK",
    "CollectRequest",
    "chunk_bounds",
    "collect",
    "episode_chunks",
    "episode_seeds",
    "resume_key",
    "run_episode",
    "validate",
]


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
        The manifest of the new version.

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
    with staging(request, store) as (staged, journal):
        writer = V3Writer(staged, features, robot_type="minigrid", journal_dir=journal)
        resumed = writer.total_episodes
        report_resume(request, writer, len(seeds))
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
        make_manifest = manifest_maker(request, seeds, info, writer.total_successes, resumed, command)
        return store.publish(staged, make_manifest)
