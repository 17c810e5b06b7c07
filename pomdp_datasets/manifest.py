"""The manifest beside LeRobot's meta: lineage, parameters, counts, per-file sha256, content and data hash.

The content hash covers the dataset's files (``data/`` and ``meta/``), not the manifest itself, so the
same seed and parameters give the same hash whenever and wherever they are collected by the same writer
format. The data hash (:mod:`pomdp_datasets.data_hash`) covers the decoded values only, so it stays the
same across writer formats and encodings. The manifest hash covers the manifest's own fields (all but
itself, as canonical JSON), so an edited name, version, env, start or count is found like an edited file;
manifests written before it existed have none and load as before, their fields checked against the data
and the folder only (:mod:`pomdp_datasets.integrity`).
"""

import hashlib
import json
import os
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from importlib import metadata
from pathlib import Path

from pomdp_datasets.errors import PomdpError

MANIFEST_FILE = "manifest.json"
HASHED_FOLDERS = ("data", "meta")
MANIFEST_FORMAT = 1


class IntegrityError(PomdpError):
    """Stored files do not match their manifest."""


@dataclass
class Manifest:
    """What a dataset version is, where it came from, and the hashes that pin its bytes."""

    name: str
    version: str
    parent: str | None
    env: str
    env_id: str
    start: str
    expert: str
    expert_params: dict
    seed: int
    episode_seeds: list[int]
    episodes: int
    frames: int
    success_rate: float
    mean_length: float
    package_version: str
    git_commit: str | None
    created: str
    command: list[str]
    lerobot_codebase_version: str
    layouts: int | None = None
    files: dict[str, dict] = field(default_factory=dict)
    content_hash: str = ""
    data_hash: str = ""  # pomdp_datasets.data_hash; empty in manifests written before it existed
    writer_format: int | None = None  # the writer's encoding (v3_writer.WRITER_FORMAT); None: older
    extra: dict = field(default_factory=dict)
    format: int = MANIFEST_FORMAT
    manifest_hash: str = ""  # fields_hash of every other field; empty in manifests written before it

    @property
    def ref(self) -> str:
        return f"{self.name}@{self.version}"

    def identity(self) -> dict:
        """What a run records of the version it used: ref, content hash, env, start and counts."""
        return {
            "ref": self.ref,
            "content_hash": self.content_hash,
            "data_hash": self.data_hash,
            "env": self.env,
            "env_id": self.env_id,
            "start": self.start,
            "episodes": self.episodes,
            "frames": self.frames,
        }

    def to_json(self) -> str:
        return json.dumps(asdict(self), indent=2, sort_keys=False) + "\n"

    @classmethod
    def from_dict(cls, data: dict) -> "Manifest":
        known = {f for f in cls.__dataclass_fields__}
        return cls(**{k: v for k, v in data.items() if k in known})

    def write(self, folder: Path) -> None:
        write_file_synced(Path(folder) / MANIFEST_FILE, self.to_json().encode())

    def pin(self) -> None:
        """Set ``manifest_hash`` from the other fields, as they will read back from ``to_json``."""
        self.manifest_hash = fields_hash(json.loads(self.to_json()))


def fields_hash(data: dict) -> str:
    """``sha256:...`` of a manifest's JSON object without its ``manifest_hash``, in canonical form (keys
    sorted at every level, no spaces): the same fields give the same hash however the file is laid out."""
    body = {key: value for key, value in data.items() if key != "manifest_hash"}
    canonical = json.dumps(body, sort_keys=True, separators=(",", ":"), ensure_ascii=True)
    return "sha256:" + hashlib.sha256(canonical.encode()).hexdigest()


def package_version() -> str:
    """This package's installed version, as manifests and training runs record it."""
    try:
        return metadata.version("pomdp-il")
    except metadata.PackageNotFoundError:
        return "0+unknown"


def read_manifest(folder: Path) -> Manifest:
    """Read ``manifest.json`` from a dataset folder.

    Raises:
        IntegrityError: If it is missing or not valid JSON of the expected shape.
    """
    path = Path(folder) / MANIFEST_FILE
    try:
        data = json.loads(path.read_bytes())
        if not isinstance(data, dict):
            raise TypeError(f"a JSON {type(data).__name__}, not an object")
        return Manifest.from_dict(data)
    except FileNotFoundError as err:
        raise IntegrityError(f"missing manifest: {path}") from err
    except (OSError, ValueError, TypeError) as err:  # ValueError: bad JSON or UTF-8
        raise IntegrityError(f"unreadable manifest {path}: {getattr(err, 'strerror', None) or err}") from err


def sha256_file(path: Path, block: int = 1 << 20, on_read: Callable[[int], object] | None = None) -> str:
    """The file's sha256 in hex; ``on_read`` is called with the size of each block read (a bar's update)."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        while chunk := handle.read(block):
            digest.update(chunk)
            if on_read is not None:
                on_read(len(chunk))
    return digest.hexdigest()


def dataset_files(folder: Path) -> list[str]:
    """Relative POSIX paths of every hashed file in a dataset folder, sorted."""
    folder = Path(folder)
    paths = [p for name in HASHED_FOLDERS for p in (folder / name).rglob("*") if p.is_file()]
    return sorted(p.relative_to(folder).as_posix() for p in paths)


def folder_files(folder: Path) -> list[str]:
    """Relative POSIX paths of every file (or link) anywhere in a folder but its ``manifest.json``, sorted."""
    folder = Path(folder)
    paths = [p for p in folder.rglob("*") if not p.is_dir()]
    return sorted(rel for rel in (p.relative_to(folder).as_posix() for p in paths) if rel != MANIFEST_FILE)


def hash_files(folder: Path) -> dict[str, dict]:
    """``{relative path: {"sha256", "bytes"}}`` for every hashed file in ``folder``."""
    folder = Path(folder)
    return {
        rel: {"sha256": sha256_file(folder / rel), "bytes": (folder / rel).stat().st_size}
        for rel in dataset_files(folder)
    }


def content_hash(files: dict[str, dict]) -> str:
    """One sha256 over the sorted ``path sha256`` lines of ``files``."""
    lines = "".join(f"{path} {files[path]['sha256']}\n" for path in sorted(files))
    return "sha256:" + hashlib.sha256(lines.encode()).hexdigest()


def write_file_synced(path: Path, data: bytes) -> None:
    with open(path, "wb") as handle:
        handle.write(data)
        handle.flush()
        os.fsync(handle.fileno())


def fsync_tree(folder: Path) -> None:
    """fsync every file and folder under ``folder`` so a rename publishes durable bytes."""
    for dirpath, _, filenames in os.walk(folder):
        for name in filenames:
            with open(os.path.join(dirpath, name), "rb") as handle:
                os.fsync(handle.fileno())
        fsync_dir(Path(dirpath))


def fsync_dir(folder: Path) -> None:
    """fsync a folder: the names in it (a rename into it, a file made or removed) are durable."""
    fd = os.open(folder, os.O_RDONLY)
    try:
        os.fsync(fd)
    finally:
        os.close(fd)
