"""Checkpoints of a run: ``save_pretrained`` weights + ``training_state.pt``, and the final export.

Layout under the run's folder::

    checkpoints/epoch-0005/   config.json  model.safetensors  policy_*processor*.json  training_state.pt
    final/                    the same policy files + README.md (model card) + train_config.json

A checkpoint folder is written under a temporary name, synced and renamed into place, so a run killed
while saving never leaves a partial checkpoint for ``--resume`` to pick up; only then are the checkpoints
beyond ``keep_last`` deleted (:func:`prune_checkpoints`), oldest first, never the newest.
"""

import json
import pickle
import random
import shutil
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np
import torch
from lerobot.policies.factory import make_pre_post_processors
from safetensors import SafetensorError
from safetensors.torch import load_model

from policies.common.policy import PomdpPolicy
from pomdp_datasets.errors import PomdpError, WriteFailed, write_failure
from pomdp_datasets.manifest import fsync_dir, fsync_tree

CHECKPOINTS = "checkpoints"
FINAL = "final"
STATE_FILE = "training_state.pt"
WEIGHTS_FILE = "model.safetensors"
STATE_FORMAT = 1


@dataclass(frozen=True)
class Progress:
    """How far a run has come: after ``epoch`` epochs (0 = none), ``step`` optimizer steps in all."""

    epoch: int = 0
    step: int = 0
    samples: int = 0
    frames: int = 0
    wall_time: float = 0.0


def checkpoint_dir(out: Path, epoch: int) -> Path:
    """``OUT/checkpoints/epoch-XXXX``."""
    return Path(out) / CHECKPOINTS / f"epoch-{epoch:04d}"


def save_policy(policy: PomdpPolicy, folder: Path) -> None:
    """``save_pretrained`` plus the processor pipelines, as lerobot-train saves ``pretrained_model/``."""
    policy.save_pretrained(folder)
    preprocessor, postprocessor = make_pre_post_processors(policy.config, dataset_stats=None)
    preprocessor.save_pretrained(folder)
    postprocessor.save_pretrained(folder)


def _publish(staged: Path, target: Path) -> None:
    """Move a finished folder into place, replacing an older one of the same name."""
    if target.exists():
        old = target.with_name(f".{target.name}.old")
        shutil.rmtree(old, ignore_errors=True)
        target.rename(old)
        staged.rename(target)
        shutil.rmtree(old)
    else:
        staged.rename(target)


def _staging(target: Path) -> Path:
    """An empty temporary folder beside ``target``."""
    staged = target.with_name(f".{target.name}.tmp")
    shutil.rmtree(staged, ignore_errors=True)
    staged.parent.mkdir(parents=True, exist_ok=True)
    return staged


def _write_folder(target: Path, write: Callable[[Path], None]) -> None:
    """Write a folder under a temporary name, sync it and move it into place (replacing an older one).

    Raises:
        WriteFailed: If a write fails (a full disk: torch says only "unexpected pos"); the temporary
            folder is removed, and an older ``target`` is left as it was.
    """
    try:
        staged = _staging(target)
        write(staged)
        fsync_tree(staged)  # the bytes are on disk before the rename, and the rename before any pruning
    except (OSError, RuntimeError, SafetensorError) as err:
        shutil.rmtree(target.with_name(f".{target.name}.tmp"), ignore_errors=True)
        raise WriteFailed(write_failure(err, target)) from err
    _publish(staged, target)


def rng_state() -> dict:
    """Every global RNG a training step may draw from (dropout: torch's), in ``weights_only`` types."""
    np_state = np.random.get_state()
    state = {
        "torch": torch.get_rng_state(),
        "numpy": (np_state[0], torch.from_numpy(np_state[1].astype(np.int64)), *np_state[2:]),
        "python": random.getstate(),
    }
    if torch.cuda.is_available():
        state["cuda"] = torch.cuda.get_rng_state_all()
    return state


def set_rng_state(state: dict) -> None:
    """Inverse of :func:`rng_state`."""
    torch.set_rng_state(state["torch"])
    name, key, *rest = state["numpy"]
    np.random.set_state((name, key.numpy().astype(np.uint32), *rest))
    random.setstate(state["python"])
    if "cuda" in state and torch.cuda.is_available():
        torch.cuda.set_rng_state_all(state["cuda"])


def save_checkpoint(
    out: Path, policy: PomdpPolicy, optimizer: torch.optim.Optimizer, progress: Progress, run: dict
) -> Path:
    """Write ``checkpoints/epoch-XXXX/`` after ``progress.epoch`` epochs.

    Args:
        out: The run's folder.
        policy: The policy (weights and config).
        optimizer: Its optimizer (moments and step counts).
        progress: Where the run stands.
        run: The run description (``train_config.json``), kept beside the state to check a resume.

    Returns:
        The checkpoint folder.

    Raises:
        WriteFailed: If it cannot be written (a full disk); nothing of it is left.
    """
    target = checkpoint_dir(out, progress.epoch)
    state = {
        "format": STATE_FORMAT,
        "progress": asdict(progress),
        "optimizer": optimizer.state_dict(),
        "rng": rng_state(),
        "run": json.dumps(run),
    }

    def write(staged: Path) -> None:
        save_policy(policy, staged)
        torch.save(state, staged / STATE_FILE)

    _write_folder(target, write)
    fsync_dir(target.parent)
    return target


def complete_checkpoints(out: Path) -> list[Path]:
    """The complete checkpoint folders of a run, oldest first."""
    root = Path(out) / CHECKPOINTS
    return sorted(p for p in root.glob("epoch-[0-9][0-9][0-9][0-9]") if (p / STATE_FILE).is_file())


def latest_checkpoint(out: Path) -> Path | None:
    """The complete checkpoint of the latest epoch in ``out``, or None."""
    found = complete_checkpoints(out)
    return found[-1] if found else None


def prune_checkpoints(out: Path, keep_last: int) -> list[Path]:
    """Delete all but the newest ``keep_last`` (>= 1) complete checkpoints of a run, so the one
    ``--resume`` reads always stays; ``final/`` is not a checkpoint. Returns the deleted folders.

    Each goes out of the checkpoints' name pattern first (a rename), then is removed, so a run killed
    meanwhile leaves a hidden leftover, never a damaged checkpoint.
    """
    if keep_last < 1:
        raise ValueError(f"keep_last must be >= 1, not {keep_last!r}")
    old = complete_checkpoints(out)[:-keep_last]
    for folder in old:
        doomed = folder.with_name(f".{folder.name}.deleted")
        shutil.rmtree(doomed, ignore_errors=True)
        folder.rename(doomed)
        shutil.rmtree(doomed)
    return old


@dataclass(frozen=True)
class Checkpoint:
    """A checkpoint read from disk, not yet applied: its progress, run description and saved state."""

    folder: Path
    progress: Progress
    run: dict
    state: dict


def read_checkpoint(folder: Path) -> Checkpoint:
    """Read ``training_state.pt`` of a checkpoint folder.

    Raises:
        PomdpError: If it is unreadable (truncated, damaged) or of another format.
    """
    path = Path(folder) / STATE_FILE
    try:
        state = torch.load(path, weights_only=True)
    except (OSError, RuntimeError, EOFError, ValueError, pickle.UnpicklingError) as err:
        raise PomdpError(_damaged(Path(folder), STATE_FILE, err)) from err
    if not isinstance(state, dict) or state.get("format") != STATE_FORMAT:
        found = state.get("format") if isinstance(state, dict) else type(state).__name__
        raise PomdpError(f"{path} has format {found!r}, not {STATE_FORMAT}")
    try:
        return Checkpoint(Path(folder), Progress(**state["progress"]), json.loads(state["run"]), state)
    except (KeyError, TypeError, ValueError) as err:
        raise PomdpError(_damaged(Path(folder), STATE_FILE, err)) from err


def restore_checkpoint(checkpoint: Checkpoint, policy: PomdpPolicy, optimizer: torch.optim.Optimizer) -> None:
    """Put the checkpoint's weights, optimizer state and RNG states back.

    Raises:
        PomdpError: If the weights are damaged, or they or the optimizer state do not fit.
    """
    weights = str(checkpoint.folder / WEIGHTS_FILE)
    try:
        load_model(policy, weights, strict=True, device=str(policy.config.device))
        optimizer.load_state_dict(checkpoint.state["optimizer"])
        set_rng_state(checkpoint.state["rng"])
    except (OSError, SafetensorError) as err:
        raise PomdpError(_damaged(checkpoint.folder, WEIGHTS_FILE, err)) from err
    except (RuntimeError, KeyError, ValueError, TypeError) as err:
        raise PomdpError(f"cannot resume from {checkpoint.folder}: {err}") from err


def _damaged(folder: Path, name: str, err: BaseException) -> str:
    """One line for a damaged checkpoint file, naming the checkpoint an older one could resume from."""
    reason = str(err).splitlines()[0] if str(err).strip() else type(err).__name__
    line = f"cannot resume from {folder}: its {name} is damaged ({reason[:200]})"
    older = [p for p in complete_checkpoints(folder.parent.parent) if p.name < folder.name]
    if older:
        line += f"; delete {folder} to resume from {older[-1].name}"
    return line


def export_final(out: Path, policy: PomdpPolicy, run: dict, make_card: Callable[[dict], str]) -> Path:
    """Write ``final/``: the policy, ``train_config.json`` and ``README.md``.

    Args:
        out: The run's folder.
        policy: The trained policy.
        run: The run description, final metrics included.
        make_card: Renders the card from the saved ``config.json`` content.

    Returns:
        The ``final/`` folder.

    Raises:
        WriteFailed: If it cannot be written (a full disk); an older ``final/`` is left as it was.
    """
    target = Path(out) / FINAL

    def write(staged: Path) -> None:
        save_policy(policy, staged)
        (staged / "train_config.json").write_text(json.dumps(run, indent=2) + "\n")
        (staged / "README.md").write_text(make_card(json.loads((staged / "config.json").read_text())))

    _write_folder(target, write)
    return target
