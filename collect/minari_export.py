"""Write a dataset version as a Minari dataset that ``minari.load_dataset`` opens.

The layout follows Minari's MiniGrid precedent (``D4RL/minigrid/fourrooms-v0``): observations are
``Dict(direction: Discrete(4), image: Box(0, 255, (7, 7, 3), uint8), mission: Text)``, MiniGrid's own
observation with its mission space (which Minari cannot serialize) as text; actions are ``Discrete(7)``.
Minari keeps T+1 observations per episode and we store T: the last one is recovered by replaying the
episode from its reset seed (:mod:`collect.replay`), every replayed view checked against the stored one.
The full state (``observation.environment_state``) is not exported.

Versions: ``NAME@rN`` becomes ``pomdp-il/NAME-vN`` (a ``.`` in the name becomes ``_``: Minari names take
letters, digits, ``-`` and ``_``). The Minari metadata's ``pomdp_il`` entry names the source ref and its
content hash, and the env spec is the gymnasium registration of the version's task and start, so
``recover_environment()`` makes the env the episodes ran in (our starts need ``pomdp-il`` installed: their
entry point is :class:`collect.envs.MemoryStartEnv`).
"""

import contextlib
import json
import os
import shutil
import uuid
from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

import gymnasium
from gymnasium import spaces

from collect.envs import get_task, make_env
from collect.replay import check_replayable, replay_episode
from pomdp_datasets.episode import Episode
from pomdp_datasets.errors import PomdpError, WriteFailed, write_failure
from pomdp_datasets.manifest import IntegrityError, Manifest, fsync_dir, fsync_tree
from pomdp_datasets.paths import check_output_folder
from pomdp_datasets.progress import bar as progress_bar
from pomdp_datasets.refs import version_number
from pomdp_datasets.v3_reader import read_episodes
from pomdp_datasets.verify import verify_folder

NAMESPACE = "pomdp-il"
INSTALL_HINT = "pip install 'pomdp-il[minari]'"
# Minari's Parquet storage (0.5.3+): pyarrow is ours already (its default, HDF5, needs h5py), and it is
# ~8x smaller than its Arrow IPC storage on these views.
DATA_FORMAT = "parquet"
NAMESPACE_METADATA = "namespace_metadata.json"  # what minari.namespace reads
NAMESPACE_DESCRIPTION = "Demonstrations on MiniGrid under partial observability, exported by pomdp-il."


@dataclass(frozen=True)
class MinariExport:
    """Where a version went.

    Attributes:
        dataset_id: The Minari id, ``pomdp-il/NAME-vN``.
        root: Minari's datasets folder it was written in (what ``MINARI_DATASETS_PATH`` must name).
        path: The dataset's own folder, ``root / dataset_id``.
        episodes: Episodes written.
        steps: Steps (actions) written; observations are ``steps + episodes``.
    """

    dataset_id: str
    root: Path
    path: Path
    episodes: int
    steps: int


def import_minari():
    """The ``minari`` module.

    Raises:
        PomdpError: It is not installed; the message says how to install it.
    """
    try:
        import minari
    except ImportError as err:
        raise PomdpError(f"exporting to Minari needs the minari package ({err}); {INSTALL_HINT}") from None
    return minari


def minari_dataset_id(manifest: Manifest) -> str:
    """``pomdp-il/NAME-vN`` for ``NAME@rN``."""
    return f"{NAMESPACE}/{manifest.name.replace('.', '_')}-v{version_number(manifest.version)}"


def datasets_root(out: Path | str | None = None) -> Path:
    """``out``, else Minari's own datasets folder (``$MINARI_DATASETS_PATH``, else ``~/.minari/datasets``)."""
    if out is not None:
        return Path(out).expanduser()
    from minari.storage import get_dataset_path

    return Path(get_dataset_path())


def export_minari(
    manifest: Manifest, folder: Path, out: Path | str | None = None, progress: bool = False
) -> MinariExport:
    """Write the version in ``folder`` as the Minari dataset ``pomdp-il/NAME-vN``, atomically.

    Args:
        manifest: The version's manifest.
        folder: The version's folder (LeRobot ``root``); checked against the manifest first.
        out: Minari's datasets folder to write in; :func:`datasets_root` when None.
        progress: Show a bar of the episodes replayed.

    Returns:
        Where the dataset went.

    Raises:
        PomdpError: minari is not installed, or the dataset is already exported there (nothing is
            overwritten).
        WriteFailed: A write failed (a full disk); nothing of the export is left.
        BadInputError: ``out`` is a file or cannot be written.
        IntegrityError: The version's files do not match its manifest.
        ReplayMismatch: A replayed episode differs from the stored one; nothing is written.
        BadInputError: Also for a version whose actions are labels, not the actions taken (``pomdp dagger``).
    """
    check_replayable(manifest)
    minari = import_minari()
    check_output_folder("--out", out)
    dataset_id = minari_dataset_id(manifest)
    root = datasets_root(out)
    target = root / dataset_id
    _refuse_existing(dataset_id, root, target)
    problems = verify_folder(folder, manifest)
    if problems:
        raise IntegrityError(f"{manifest.ref} does not match its manifest: {'; '.join(problems)}")
    episodes = read_episodes(folder, manifest.episode_seeds)
    made = [path for path in (root, target.parent) if not path.exists()]  # to remove again on failure
    staging = target.parent / f".export-{uuid.uuid4().hex}"
    try:
        staging.mkdir(parents=True)
        _write(minari, manifest, episodes, staging / "data", dataset_id, progress)
        fsync_tree(staging)
        _publish(staging, dataset_id, root, target)
        fsync_dir(target.parent)
        _ensure_namespace(target.parent)
    except OSError as err:
        raise WriteFailed(f"{write_failure(err, root)}; nothing of {dataset_id} was kept") from err
    finally:
        shutil.rmtree(staging, ignore_errors=True)
        for path in reversed(made if not target.exists() else []):
            with contextlib.suppress(OSError):
                path.rmdir()  # only if empty
    steps = sum(len(episode) for episode in episodes)
    return MinariExport(dataset_id, root, target, len(episodes), steps)


def _refuse_existing(dataset_id: str, root: Path, target: Path) -> None:
    if not target.exists():
        return
    try:
        source = json.loads((target / "data" / "metadata.json").read_text())["pomdp_il"]["ref"]
    except (OSError, ValueError, KeyError, TypeError):
        source = None
    exported_from = f" (exported from {source})" if source else ""
    raise PomdpError(
        f"Minari dataset {dataset_id} is already in {root}{exported_from}; an export is never "
        f"overwritten: delete {target} to write it again"
    )


def _publish(staging: Path, dataset_id: str, root: Path, target: Path) -> None:
    _refuse_existing(dataset_id, root, target)
    try:
        os.rename(staging, target)
    except OSError:
        _refuse_existing(dataset_id, root, target)  # another export got there first
        raise


def _write(minari, manifest: Manifest, episodes: list[Episode], data: Path, dataset_id: str, progress: bool):
    """Write and check the Minari dataset in the folder ``data`` (Minari's ``<id>/data``)."""
    from minari.dataset.minari_storage import MinariStorage

    gym_id = get_task(manifest.env).gym_id(manifest.start)
    env = make_env(manifest.env, manifest.start)
    storage = MinariStorage.new(
        data,
        observation_space=observation_space(env, episodes),
        action_space=env.action_space,
        env_spec=gymnasium.spec(gym_id),
        data_format=DATA_FORMAT,
        jpeg_encoding=False,  # the views are codes, not pixels: lossless, always
    )
    storage.update_metadata(_metadata(minari, manifest, dataset_id, gym_id))
    writer = _unsized_writer(storage)
    with progress_bar(len(episodes), "ep", f"export {manifest.ref}", progress) as replaying:
        writer.update_episodes(_buffers(env, manifest, episodes, replaying.update))
    storage.update_metadata({"dataset_size": storage.get_size()})
    written = minari.MinariDataset(data)
    steps = sum(len(episode) for episode in episodes)
    if written.total_episodes != len(episodes) or written.total_steps != steps:
        raise IntegrityError(
            f"the Minari dataset written for {manifest.ref} holds {written.total_episodes} episodes and "
            f"{written.total_steps} steps, not {len(episodes)} and {steps}"
        )


def _unsized_writer(storage):
    """``storage`` (Minari's Parquet storage) without its dataset-size walk after every episode.

    Minari re-measures the whole folder after each episode it writes, so E episodes cost O(E^2) file
    stats (2,000 Memory episodes: 274 s, 80% of it measuring); the size is measured once at the end.
    """
    from minari.dataset._storages.arrow_storage import ParquetStorage

    class UnsizedParquetStorage(ParquetStorage):
        def get_size(self) -> float:
            return 0.0

    return UnsizedParquetStorage(
        storage.data_path,
        storage.observation_space,
        storage.action_space,
        jpeg_encoding=storage.jpeg_encoding,
    )


def observation_space(env: gymnasium.Env, episodes: list[Episode]) -> spaces.Dict:
    """MiniGrid's observation space with its mission as text over the missions' characters."""
    missions = {episode.task for episode in episodes}
    mission = spaces.Text(
        max_length=max(len(text) for text in missions),
        charset="".join(sorted(set("".join(missions)))),
    )
    own = env.observation_space
    return spaces.Dict({"direction": own["direction"], "image": own["image"], "mission": mission})


def _buffers(
    env: gymnasium.Env, manifest: Manifest, episodes: list[Episode], on_episode: Callable[[int], object]
) -> Iterator:
    """One Minari ``EpisodeBuffer`` per episode, replayed as it is asked for."""
    from minari.data_collector import EpisodeBuffer

    for index, episode in enumerate(episodes):
        replayed = replay_episode(env, episode, f"{manifest.ref} episode {index} (seed {episode.seed})")
        yield EpisodeBuffer(
            id=index,
            seed=episode.seed,
            observations={
                "direction": replayed.direction,
                "image": replayed.image,
                "mission": replayed.mission,
            },
            actions=episode.action.astype(env.action_space.dtype),
            rewards=replayed.reward.tolist(),
            terminations=replayed.terminated.tolist(),
            truncations=replayed.truncated.tolist(),
        )
        on_episode(1)


def _metadata(minari, manifest: Manifest, dataset_id: str, gym_id: str) -> dict:
    """Minari's dataset metadata, with the source version under ``pomdp_il``."""
    custom_start = manifest.start != "default"
    return {
        "dataset_id": dataset_id,
        "minari_version": minari.__version__,
        "algorithm_name": f"pomdp-il {manifest.expert} expert",
        "author": {"pomdp-il"},
        "description": (
            f"{manifest.ref} of pomdp-il ({manifest.content_hash}): {manifest.episodes} episodes of "
            f"{manifest.env_id} from the {manifest.start!r} start by the full-state {manifest.expert!r} "
            "expert; the last observation of each episode recovered by replaying it from its reset seed."
        ),
        "requirements": ["minigrid>=3.2,<4", *(["pomdp-il"] if custom_start else [])],
        "pomdp_il": {
            **manifest.identity(),
            "name": manifest.name,
            "version": manifest.version,
            "gym_id": gym_id,
            "expert": manifest.expert,
            "expert_params": manifest.expert_params,
            "seed": manifest.seed,
            "package_version": manifest.package_version,
            "git_commit": manifest.git_commit,
        },
    }


def _ensure_namespace(folder: Path) -> None:
    """Minari's metadata file of the ``pomdp-il`` namespace, written once (atomically) if missing."""
    path = folder / NAMESPACE_METADATA
    if path.exists():
        return
    temporary = folder / f".{NAMESPACE_METADATA}.{uuid.uuid4().hex}"
    try:
        temporary.write_text(json.dumps({"description": NAMESPACE_DESCRIPTION}))
        os.replace(temporary, path)
    finally:
        temporary.unlink(missing_ok=True)
