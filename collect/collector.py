"""Run an expert in an environment and publish the episodes as a new dataset version.

The parts live beside this module: the request and its checks (:mod:`.request`), the episode loop in
worker processes (:mod:`.episodes`), what makes a run resumable (:mod:`.resume`) and the manifest
(:mod:`.provenance`); :func:`collect` puts them together.
"""

import contextlib
import shutil
import sys
from collections.abc import Iterator, Sequence
from pathlib import Path

from collect.envs import make_env
from collect.episodes import MAX_CHUNK, MIN_CHUNK, chunk_bounds, episode_chunks, run_episode
from collect.full_state import state_layout
from collect.provenance import manifest_maker
from collect.ray_episodes import ray_episode_chunks
from collect.request import CollectRequest, episode_seeds, validate
from collect.resume import report_resume, resume_key, staging
from collect.reuse import same_request
from pomdp_datasets import schema
from pomdp_datasets.cliutil import Terminated
from pomdp_datasets.errors import InterruptedByUser, KeptForResume, PomdpError, write_failure
from pomdp_datasets.layouts import version_layouts
from pomdp_datasets.manifest import Manifest
from pomdp_datasets.progress import QuietBar
from pomdp_datasets.store import LocalStore
from pomdp_datasets.v3_writer import V3Writer
from pomdp_datasets.write_journal import durable_episodes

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
    "task_features",
    "validate",
]


@contextlib.contextmanager
def _stop_hint(
    request: CollectRequest, store: LocalStore, journal: Path | None, episodes: int
) -> Iterator[None]:
    """Ctrl-C, SIGTERM or a failure (a full disk, a folder in the way) -> one line saying what was kept
    and how to go on; the durable batches stay for ``--resume`` (a :class:`KeptForResume` keeps them)."""
    try:
        yield
    except KeyboardInterrupt as err:
        how = "terminated" if isinstance(err, Terminated) else "interrupted"
        kept = durable_episodes(journal) if journal is not None else 0
        if kept == 0:
            if journal is not None:  # nothing worth resuming: leave no staging behind
                shutil.rmtree(journal.parent, ignore_errors=True)
            raise InterruptedByUser(
                f"{how}; nothing was stored for {request.dataset_name}. Run the same command again to "
                f"collect it: seed {request.seed} gives the same episodes and the same content hash"
            ) from None
        raise InterruptedByUser(
            f"{how} at episode {kept} of {episodes}; the episodes written so far are kept in staging. "
            f"Run the same command again with --resume to continue from episode {kept} (without "
            f"--resume it starts over): either way the content hash is that of an uninterrupted run"
        ) from None
    except (InterruptedByUser, KeptForResume):
        raise
    except Exception as err:  # noqa: BLE001 (any failure: what is durable stays, and one line says so)
        raise _failure(err, request, store, journal, episodes) from err


def _failure(
    err: Exception, request: CollectRequest, store: LocalStore, journal: Path | None, episodes: int
) -> PomdpError:
    """The one-line error for a collection that failed; a :class:`KeptForResume` where batches are kept."""
    if isinstance(err, OSError):
        what = write_failure(err, store.root, "the store")
    elif isinstance(err, PomdpError):
        what = str(err)
    else:
        what = f"{type(err).__name__}: {err}"
    kept = durable_episodes(journal) if journal is not None else 0
    if kept == 0:
        return PomdpError(f"{what}; nothing was stored for {request.dataset_name}: run the command again")
    goal = "publish them" if kept >= episodes else f"continue from episode {kept}"
    return KeptForResume(
        f"{what}; {kept} of {episodes} episodes are kept in staging: mend that, then run the same command "
        f"again with --resume to {goal}"
    )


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
        KeptForResume: A failure (a full disk, a folder in the way of the publish) after some episodes
            were made durable: they stay in staging, and the message says how to resume.
        PomdpError: A failure before any episode was durable (nothing is kept).
    """
    validate(request)
    store.check_writable()
    features = task_features(request.env, request.start)
    seeds = request.seeds()
    with staging(request, store) as (staged, journal), _stop_hint(request, store, journal, len(seeds)):
        info, successes, resumed = _write(request, staged, journal, features, seeds, progress)
        make_manifest = manifest_maker(request, seeds, info, successes, resumed, command)
        before = store.versions(request.dataset_name)
        manifest = store.publish(staged, make_manifest, reuse=same_request)
        if manifest.version in before:  # the same request made the same bytes: nothing new published
            print(f"collect: {manifest.ref} already holds exactly this content; reusing it", file=sys.stderr)
        return manifest


def task_features(task: str, start: str) -> dict[str, dict]:
    """The features of a task's episode datasets: the full state's layout, read from a reset (seed 0)."""
    probe = make_env(task, start)
    probe.reset(seed=0)
    layout = state_layout(probe.unwrapped)
    return schema.episode_features(layout.width, layout.height, layout.hidden)


def _write(
    request: CollectRequest,
    staged: Path,
    journal: Path | None,
    features: dict,
    seeds: list[int],
    progress: bool,
) -> tuple[dict, int, int]:
    """Run the episodes not yet durable and write them all; returns ``(info, successes, resumed at)``."""
    with V3Writer(staged, features, robot_type="minigrid", journal_dir=journal) as writer:
        resumed = writer.total_episodes
        report_resume(request, writer, len(seeds))
        bar = QuietBar(
            total=len(seeds), initial=resumed, unit="ep", desc=request.dataset_name, disable=not progress
        )
        engine = episode_chunks if request.ray is None else ray_episode_chunks
        with engine(request, seeds[resumed:]) as chunks, bar:
            for chunk in chunks:
                writer.add(chunk)
                bar.update(len(chunk))
        info = writer.finalize()
    info = {**info, "layouts": len(set(version_layouts(staged))), "data_hash": writer.data_hash}
    return info, writer.total_successes, resumed
