"""The local versioned store: one folder per dataset, one immutable folder per version.

Layout::

    STORE/NAME/rN/{meta/, data/, manifest.json}   a published version (LeRobot ``root``)
    STORE/.staging/<id>/                          work in progress, never listed
    STORE/.staging/resume-<key>/                  work that a rerun may continue (``resumable_staging``)
    STORE/.locks/NAME.lock                        taken while a version number is allocated

Publishing writes into a staging folder, fsyncs it, verifies it against its manifest and renames it
into place under the dataset's lock, so a version is either complete or absent, and two writers never
get the same number.
"""

import contextlib
import fcntl
import os
import shutil
import socket
import stat
import tempfile
import uuid
from collections.abc import Callable, Iterator
from pathlib import Path

from pomdp_datasets.errors import BadInputError, InterruptedByUser, KeptForResume, PomdpError
from pomdp_datasets.integrity import check_no_links, manifest_problems, read_info
from pomdp_datasets.locks import LockHeld, exclusive
from pomdp_datasets.manifest import (
    MANIFEST_FILE,
    IntegrityError,
    Manifest,
    content_hash,
    fsync_dir,
    fsync_tree,
    hash_files,
    read_manifest,
)
from pomdp_datasets.processes import process_alive
from pomdp_datasets.refs import (
    DatasetRef,
    check_name,
    check_pulled_name,
    format_version,
    parse_ref,
    version_number,
)
from pomdp_datasets.tombstones import retired_numbers
from pomdp_datasets.verify import verify_folder

STORE_ENV = "POMDP_STORE"
STAGING = ".staging"
LOCKS = ".locks"
RESUMABLE_PREFIX = "resume-"


class StagingInUse(PomdpError):
    """Another writer holds the resumable staging folder asked for."""


def default_store_path() -> Path:
    """``$POMDP_STORE``, else ``$XDG_DATA_HOME/pomdp-il/datasets`` (``~/.local/share/...`` by default)."""
    if os.environ.get(STORE_ENV):
        return Path(os.environ[STORE_ENV]).expanduser()
    data_home = os.environ.get("XDG_DATA_HOME") or Path.home() / ".local" / "share"
    return Path(data_home) / "pomdp-il" / "datasets"


class LocalStore:
    """A folder of versioned datasets.

    Args:
        root: The store folder; ``default_store_path()`` when None.
    """

    def __init__(self, root: Path | str | None = None):
        if root is not None and not str(root).strip():
            raise BadInputError("bad --store ''; give a folder, or leave --store out for the default store")
        self.root = Path(root).expanduser() if root is not None else default_store_path()

    def __repr__(self) -> str:
        return f"LocalStore({str(self.root)!r})"

    def check_writable(self) -> None:
        """Create the store if needed and prove a file can be written there.

        Raises:
            BadInputError: If the store path cannot be created or written, naming the path and why.
        """
        try:
            (self.root / STAGING).mkdir(parents=True, exist_ok=True)
            with tempfile.NamedTemporaryFile(dir=self.root / STAGING):
                pass
        except OSError as err:
            reason = err.strerror or str(err)
            raise BadInputError(f"store path {str(self.root)!r} cannot be written: {reason}") from err

    def names(self) -> list[str]:
        """Dataset names with at least one published version, sorted."""
        if not self.root.is_dir():
            return []
        return sorted(
            p.name for p in self.root.iterdir() if not p.name.startswith(".") and self.versions(p.name)
        )

    def versions(self, name: str) -> list[str]:
        """Published versions of ``name``, oldest first."""
        folder = self.root / name
        if not folder.is_dir():
            return []
        found = []
        for path in folder.iterdir():
            with contextlib.suppress(BadInputError):
                if (path / MANIFEST_FILE).is_file():
                    found.append((version_number(path.name), path.name))
        return [v for _, v in sorted(found)]

    def resolve(self, ref: DatasetRef | str) -> DatasetRef:
        """The exact ``NAME@rN`` a local reference means (``NAME`` alone = latest).

        Raises:
            BadInputError: If the reference is malformed, a Hub ref, or names nothing in this store.
        """
        ref = parse_ref(ref) if isinstance(ref, str) else ref
        if ref.hub:
            raise BadInputError(f"{ref} is a Hub ref; pull it first: pomdp datasets pull {ref}")
        versions = self.versions(ref.name)
        if not versions:
            raise BadInputError(
                f"no dataset {ref.name!r} in store {str(self.root)!r}; "
                f"datasets here: {', '.join(self.names()) or '(none)'}"
            )
        if ref.version is None:
            return DatasetRef(ref.name, versions[-1])
        if ref.version not in versions:
            raise BadInputError(
                f"no version {ref.version!r} of {ref.name!r}; versions: {', '.join(versions)}"
            )
        return ref

    def path(self, ref: DatasetRef | str) -> Path:
        """The folder of a published version: LeRobot's ``root`` for it.

        Raises:
            BadInputError: If the reference names nothing in this store.
            IntegrityError: If the folder, or anything in it, is a symbolic link: nothing outside the
                store folder is read (:func:`~pomdp_datasets.integrity.link_problem`).
        """
        ref = self.resolve(ref)
        folder = self.root / ref.name / str(ref.version)
        check_no_links(folder, str(ref), Path(os.path.realpath(self.root)) / ref.name / str(ref.version))
        return folder

    def manifest(self, ref: DatasetRef | str) -> Manifest:
        """The manifest of a published version, once its fields agree with their manifest hash, their
        folder and ``meta/info.json``'s counts (``pomdp datasets verify`` checks the files too).

        Raises:
            BadInputError: If the reference names nothing in this store.
            IntegrityError: If the manifest is missing, unreadable, or disagrees (every way is named).
        """
        ref = self.resolve(ref)
        folder = self.path(ref)
        manifest = read_manifest(folder)
        problems = manifest_problems(folder, manifest, read_info(folder), (ref.name, str(ref.version)))
        if problems:
            raise IntegrityError(
                f"refused: {ref}'s manifest cannot be trusted: {'; '.join(problems)}; "
                f"run pomdp datasets verify {ref}"
            )
        return manifest

    def verify(self, ref: DatasetRef | str, progress: bool = False) -> list[str]:
        """Problems found re-hashing a version against its manifest (empty when intact): every file that
        is missing, modified, unreadable, or anywhere in the version's folder without being listed.

        Args:
            ref: The version, ``NAME@rN`` or ``NAME`` (latest).
            progress: Show a bar of the hashing on stderr.

        Raises:
            BadInputError: If the reference names nothing in this store.
            IntegrityError: If the version's manifest is missing (its folder is there) or unreadable.
        """
        self._check_manifest_present(ref)
        exact = self.resolve(ref)
        return verify_folder(
            self.path(exact), ref=(exact.name, str(exact.version)), every_file=True, progress=progress
        )

    def _check_manifest_present(self, ref: DatasetRef | str) -> None:
        """A version folder without its manifest is not listed as a version: say so, not "no version"."""
        ref = parse_ref(ref) if isinstance(ref, str) else ref
        if ref.hub or ref.version is None:
            return
        folder = self.root / ref.name / ref.version
        if folder.is_dir() and not (folder / MANIFEST_FILE).is_file():
            raise IntegrityError(f"missing manifest: {folder / MANIFEST_FILE}")

    @contextlib.contextmanager
    def staging(self) -> Iterator[Path]:
        """A fresh folder on the store's filesystem to build a version in; removed unless published.

        The folder's name records this host and process, so the leftovers of a killed writer can be
        recognised and removed by the next one (``remove_stale_staging``).
        """
        self.check_writable()
        self.remove_stale_staging()
        folder = self.root / STAGING / f"{socket.gethostname()}.{os.getpid()}.{uuid.uuid4().hex}"
        folder.mkdir()
        try:
            yield folder
        finally:
            shutil.rmtree(folder, ignore_errors=True)

    def remove_stale_staging(self) -> list[str]:
        """Delete staging folders of writers on this host that no longer run; returns their names."""
        removed = []
        host = socket.gethostname()
        for folder in (self.root / STAGING).glob(f"{host}.*.*"):
            pid = folder.name[len(host) + 1 :].split(".", 1)[0]
            if pid.isdigit() and not process_alive(int(pid)):
                shutil.rmtree(folder, ignore_errors=True)
                removed.append(folder.name)
        return removed

    @contextlib.contextmanager
    def resumable_staging(self, key: str, resume: bool = False) -> Iterator[Path]:
        """A staging folder named after ``key`` that outlives an interrupted writer, so that a rerun of the
        same work can continue it.

        It is kept when the block is interrupted (Ctrl-C, SIGTERM: ``KeyboardInterrupt`` or
        ``InterruptedByUser``), fails with ``KeptForResume`` or the process is killed, and removed when
        the block ends otherwise (its version published, or an error). One process at a time holds a
        key: a POSIX record lock (``lockf``), which a killed holder releases at once and forked workers
        do not inherit (an ``flock`` would stay held by a killed writer's workers until they notice).

        Args:
            key: Names the work; the same key must mean the same bytes (e.g. a digest of a request).
            resume: Keep what an earlier writer of ``key`` left, for the caller to continue; without it
                that folder is emptied first (the work starts over).

        Raises:
            StagingInUse: If another process (or another block of this one) holds ``key``'s folder.
        """
        self.check_writable()
        self.remove_stale_staging()
        folder = self.root / STAGING / f"{RESUMABLE_PREFIX}{key}"
        # A leading dot: no dataset name can take this lock file (``check_name``).
        with self._exclusive(f".{RESUMABLE_PREFIX}{key}"):
            if not resume:
                shutil.rmtree(folder, ignore_errors=True)
            folder.mkdir(exist_ok=True)
            try:
                yield folder
            except (KeyboardInterrupt, InterruptedByUser, KeptForResume):
                raise
            except BaseException:
                shutil.rmtree(folder, ignore_errors=True)
                raise
            shutil.rmtree(folder, ignore_errors=True)

    @contextlib.contextmanager
    def _exclusive(self, name: str) -> Iterator[None]:
        """Hold ``.locks/NAME.lock`` without waiting (removed when let go), or raise ``StagingInUse``."""
        with contextlib.ExitStack() as stack:
            try:
                stack.enter_context(exclusive(self.root / LOCKS / f"{name}.lock"))
            except LockHeld as err:
                raise StagingInUse(str(err)) from None
            yield

    @contextlib.contextmanager
    def lock(self, name: str) -> Iterator[None]:
        """Hold the dataset's exclusive lock (blocks until the other writer is done)."""
        (self.root / LOCKS).mkdir(parents=True, exist_ok=True)
        with open(self.root / LOCKS / f"{name}.lock", "a") as handle:
            fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def publish(
        self,
        staged: Path,
        make_manifest: Callable[[str], Manifest],
        version: str | None = None,
        reuse: Callable[[Manifest, Manifest], bool] | None = None,
    ) -> Manifest:
        """Turn a staged folder into the next (or the given) version of a dataset, atomically.

        Args:
            staged: A folder from ``staging()`` holding ``meta/`` and ``data/``.
            make_manifest: Called with the allocated version; returns the manifest to store. Its
                ``files`` and ``content_hash`` are filled in here from the staged bytes; its
                ``data_hash`` is the writer's (or a pulled version's, checked when it was downloaded).
            version: Publish exactly this version (e.g. one pulled from the Hub); None = next free.
            reuse: ``reuse(latest, new)`` says whether the dataset's latest version, when it holds
                exactly the staged bytes (same content hash), was made by what made them (the same
                request); then nothing is published and its manifest is returned, so a rerun adds no
                identical version. None: always publish.

        Returns:
            The published manifest.

        Raises:
            PomdpError: If ``version`` is given and already published.
            IntegrityError: If the staged bytes do not verify.
        """
        files = hash_files(staged)
        probe = make_manifest(version or "r1")
        name = check_pulled_name(check_name(probe.name), _pulled_from(probe))
        with self.lock(name):
            existing = self.versions(name)
            if reuse is not None and version is None and existing:
                latest = read_manifest(self.root / name / existing[-1])
                if latest.content_hash == content_hash(files) and reuse(latest, probe):
                    return latest
            version = self._free_version(name, existing, version)
            manifest = _sealed(staged, make_manifest(version), files)
            self._move_in(staged, name, version)
        return manifest

    def _free_version(self, name: str, existing: list[str], version: str | None) -> str:
        """``version`` if it is free, else (None) the number past every published and deleted one."""
        if version is None:  # none is ever given twice
            taken = [version_number(v) for v in existing] + retired_numbers(self.root / name)
            return format_version(max(taken, default=0) + 1)
        if version in existing:
            raise PomdpError(f"{name}@{version} is already published; versions are immutable")
        return version

    def _move_in(self, staged: Path, name: str, version: str) -> None:
        """Rename the sealed staged folder to ``NAME/VERSION`` (atomic), durable and read-only."""
        target = self.root / name / version
        if os.path.lexists(target):  # not a version (no manifest), or it would have been counted
            raise PomdpError(
                f"{target} is in the way of {name}@{version}: it is not a published version (no "
                f"{MANIFEST_FILE}); move it out of the store"
            )
        target.parent.mkdir(parents=True, exist_ok=True)
        os.rename(staged, target)
        fsync_dir(target.parent)
        _make_read_only(target)


def _sealed(staged: Path, manifest: Manifest, files: dict[str, dict]) -> Manifest:
    """``manifest`` with the staged files' hashes, pinned, written and fsynced beside them, verified.

    Raises:
        IntegrityError: If the staged bytes do not verify.
    """
    manifest.files = files
    manifest.content_hash = content_hash(files)
    manifest.pin()
    manifest.write(staged)
    fsync_tree(staged)
    # The bytes just hashed: decoding them again would cost a collection ~5% of its time.
    problems = verify_folder(staged, manifest, check_data=False)
    if problems:
        raise IntegrityError(f"staged {manifest.ref} does not verify: {'; '.join(problems)}")
    return manifest


def _pulled_from(manifest: Manifest) -> str | None:
    """The Hub repo a pulled version's manifest records as its origin (``extra["hub"]``), else None."""
    origin = manifest.extra.get("hub") if isinstance(manifest.extra, dict) else None
    return origin.get("repo_id") if isinstance(origin, dict) else None


def _make_read_only(folder: Path) -> None:
    """Published files are read-only: a version is immutable, and an accidental write should fail."""
    for dirpath, _, filenames in os.walk(folder):
        for filename in filenames:
            path = os.path.join(dirpath, filename)
            mode = os.stat(path).st_mode
            os.chmod(path, mode & ~(stat.S_IWUSR | stat.S_IWGRP | stat.S_IWOTH))


__all__ = ["STORE_ENV", "IntegrityError", "LocalStore", "PomdpError", "StagingInUse", "default_store_path"]
