"""What makes a collection resumable: the key naming its staging (everything its bytes depend on), the
staging folder itself, and what a resumed run reports."""

import contextlib
import functools
import hashlib
import json
import sys
from collections.abc import Iterator
from importlib import metadata
from pathlib import Path

import numpy as np

from collect.request import CollectRequest
from pomdp_datasets.errors import BadInputError
from pomdp_datasets.manifest import package_version
from pomdp_datasets.store import LocalStore, StagingInUse
from pomdp_datasets.v3_writer import V3Writer

# What a collection's bytes come from: the environments and starts, the experts, the recording, the
# episode loop, the writer with its statistics and journal, and the libraries under them. Resuming needs
# all of it unchanged (``resume_key``); the rest of the code (the CLI, the Hub, the loader) may change.
BYTE_SOURCES = (
    "collect/envs",
    "collect/experts",
    "collect/full_state.py",
    "collect/recorder.py",
    "collect/request.py",
    "collect/episodes.py",
    "collect/ray_episodes.py",
    "collect/collector.py",
    "pomdp_datasets/env_state.py",
    "pomdp_datasets/episode.py",
    "pomdp_datasets/layouts.py",
    "pomdp_datasets/schema.py",
    "pomdp_datasets/seeds.py",
    "pomdp_datasets/stats.py",
    "pomdp_datasets/v3_writer.py",
    "pomdp_datasets/write_journal.py",
)
BYTE_LIBRARIES = ("numpy", "pyarrow", "datasets", "gymnasium", "minigrid")


def resume_key(request: CollectRequest) -> str:
    """What names a collection's resumable staging: everything its bytes depend on (the task, start,
    expert and parameters, seeds, shard, name, and this code), not what they do not (workers, ray,
    parent, extra, resume)."""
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
def staging(request: CollectRequest, store: LocalStore) -> Iterator[tuple[Path, Path | None]]:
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


def report_resume(request: CollectRequest, writer: V3Writer, episodes: int) -> None:
    """Say on stderr what a resumable writer took over (or that there was nothing to take over)."""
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
