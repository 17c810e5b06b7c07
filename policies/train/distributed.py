"""Data-parallel ``pomdp train`` through Hugging Face ``accelerate``, as ``lerobot-train`` runs.

Launched with more than one process (``accelerate launch --multi_gpu --num_processes N ...``; ``torchrun``
works too), each process builds the same policy and the same sampler, draws the same global batch of
every step and trains on its slice of it, ``items[rank::N]``; DDP averages the gradients. Each rank's loss
is scaled so that the average is the gradient of the global batch's summed loss over its count of
supervised steps, what one process computes, however unevenly the valid (non-pad) steps fall between the
slices. ``--batch-size`` therefore stays the global batch (lerobot-train's is per process), and an N-process
run follows the single-process loss curve to float rounding. One process, launched or not, runs the
plain single-process loop: no ``Accelerator`` is made and nothing changes.
"""

import os
from collections.abc import Iterator
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor

from pomdp_datasets.errors import BadInputError
from pomdp_datasets.sampling import ACTION_IS_PAD, EpisodeSampler, WindowSampler
from pomdp_datasets.schema import ACTION

# Where a launcher puts the number of processes: torchrun / accelerate's multi-process launcher, then
# the MPI flavours accelerate reads for its multi-CPU mode.
WORLD_SIZE_ENV = ("WORLD_SIZE", "PMI_SIZE", "OMPI_COMM_WORLD_SIZE", "MV2_COMM_WORLD_SIZE")


def batch_targets(batch: dict[str, Tensor]) -> int:
    """Supervised steps in a batch: one per window, or every non-pad step of whole episodes."""
    pad = batch.get(ACTION_IS_PAD)
    return batch[ACTION].shape[0] if pad is None else int((~pad).sum())


PER_TARGET = "belief_target_accuracy"  # forward's info: target name -> accuracy


@dataclass
class EpochStats:
    """Sums of one epoch over every rank's slices: each of ``forward``'s metrics weighted by its batch's
    supervised steps (``sums``: ``ce_loss``, ``accuracy``, and with the belief loss ``belief_loss``,
    ``belief_accuracy`` and ``belief_target_accuracy/<target>``)."""

    sums: dict[str, float] = field(default_factory=dict)
    targets: int = 0
    samples: int = 0

    def add(self, info: dict, weight: int) -> None:
        """Add one batch's ``forward`` info, weighted by its supervised steps."""
        for key, value in _flat(info).items():
            self.sums[key] = self.sums.get(key, 0.0) + value * weight

    def record(self) -> dict:
        """The epoch's means: ``loss`` (behaviour cloning's cross-entropy), ``accuracy``, and the belief's."""
        mean = {key: value / self.targets for key, value in self.sums.items()}
        record = {"loss": mean.pop("ce_loss"), "accuracy": mean.pop("accuracy")}
        per_target = {key.split("/", 1)[1]: mean.pop(key) for key in list(mean) if key.startswith(PER_TARGET)}
        record.update(mean)
        if per_target:
            record[PER_TARGET] = per_target
        return record


def _flat(info: dict) -> dict[str, float]:
    """``forward``'s info with the per-target dict spread into ``belief_target_accuracy/<name>`` keys."""
    flat = {key: value for key, value in info.items() if key != PER_TARGET}
    flat.update({f"{PER_TARGET}/{name}": value for name, value in info.get(PER_TARGET, {}).items()})
    return flat


def launched_processes() -> int:
    """How many processes the launcher started (1 when run plainly)."""
    from accelerate.utils import get_int_from_env

    return get_int_from_env(list(WORLD_SIZE_ENV), 1)


def make_accelerator(device: str):
    """An ``Accelerator`` when launched with more than one process, else None.

    Args:
        device: The run's ``--device``; ``cpu`` keeps every process on the CPU (gloo), anything else
            lets accelerate give each process its own accelerator (``cuda:LOCAL_RANK``).

    Returns:
        ``accelerate.Accelerator`` or None.

    Raises:
        BadInputError: ``accelerate launch --cpu --num_processes N`` (N > 1) without mpirun, which
            starts one process only, not the N asked for.
    """
    if launched_processes() <= 1:
        # accelerate's plain launcher sets MASTER_PORT only when asked for several processes or machines.
        if os.environ.get("ACCELERATE_USE_CPU", "").lower() in ("1", "true") and "MASTER_PORT" in os.environ:
            raise BadInputError(
                "accelerate launch --cpu started one process, not the several asked for (it runs more CPU "
                "processes only through mpirun); launch with --multi_gpu and pomdp train --device cpu instead"
            )
        return None
    from accelerate import Accelerator

    # No AMP and no compilation whatever the launcher's flags: the same float32 steps as one process.
    return Accelerator(cpu=torch.device(device).type == "cpu", mixed_precision="no", dynamo_backend="no")


def process_device(accelerator) -> str:
    """This process's device as policy configs spell it: ``cpu`` (accelerate says ``cpu:0``) or ``cuda:I``."""
    device = accelerator.device
    return "cpu" if device.type == "cpu" else str(device)


def global_targets(sampler: WindowSampler | EpisodeSampler, items: Tensor) -> int:
    """Supervised steps of the global batch ``items``, known to every rank without communicating."""
    if isinstance(sampler, EpisodeSampler):
        return int(sampler.data.lengths.index_select(0, items).sum())
    return int(items.shape[0])


@dataclass(frozen=True)
class Shard:
    """One rank's part of a global batch.

    Attributes:
        batch: The rank's slice, ``items[rank::N]``, as the sampler gathers it.
        weight: The slice's supervised steps; 0 for a stand-in slice (see :func:`shard_batches`).
        targets: Supervised steps of the whole global batch.
        samples: Items (windows or episodes) of the whole global batch.
    """

    batch: dict[str, Tensor]
    weight: int
    targets: int
    samples: int


def shard_batches(
    sampler: WindowSampler | EpisodeSampler, epoch: int, rank: int, world: int
) -> Iterator[Shard]:
    """This rank's slices of epoch ``epoch``'s global batches: the batches ``sampler.batches(epoch)`` cuts.

    Only the slice is gathered, in blocks of ``sampler.block_batches`` as the sampler does. A rank left
    without an item (a global batch shorter than ``world``) still steps, since DDP's all-reduce needs
    every rank: it trains on the batch's first item with weight 0.

    Args:
        sampler: The run's sampler (its order comes from ``(seed, epoch)`` alone).
        epoch: The 0-based epoch.
        rank: This process's index.
        world: The number of processes.

    Yields:
        One :class:`Shard` per global batch.
    """
    size = sampler.batch_size
    order = sampler.order(epoch)[: len(sampler) * size]
    for block in order.split(size * sampler.block_batches):
        whole = block.split(size)
        slices = [items[rank::world] for items in whole]
        owned = [s.shape[0] > 0 for s in slices]
        slices = [s if own else items[:1] for s, own, items in zip(slices, owned, whole, strict=True)]
        if len(slices) == 1:
            parts = [sampler.batch(slices[0])]
        else:
            lengths = [s.shape[0] for s in slices]
            split = {key: value.split(lengths) for key, value in sampler.batch(torch.cat(slices)).items()}
            parts = [{key: chunks[i] for key, chunks in split.items()} for i in range(len(slices))]
        for items, part, own in zip(whole, parts, owned, strict=True):
            weight = batch_targets(part) if own else 0
            yield Shard(part, weight, global_targets(sampler, items), int(items.shape[0]))


def rank_seed(seed: int, epoch: int, rank: int) -> int:
    """The torch seed of one rank's epoch (dropout): distinct per rank, and restored by a resume."""
    return int(np.random.SeedSequence([seed, epoch, rank]).generate_state(1, np.uint64)[0] >> 1)


def run_epoch(accelerator, model, optimizer, sampler, epoch: int, params, clip: float, bar) -> EpochStats:
    """Train one epoch (1-based) on this rank's slices; returns the sums over all ranks.

    Args:
        accelerator: The run's ``Accelerator``.
        model: The prepared (DDP) policy.
        optimizer: The prepared optimizer.
        sampler: The run's sampler.
        epoch: The epoch, 1-based.
        params: The trained parameters (for clipping).
        clip: The gradient clipping norm; 0 = none.
        bar: The tqdm bar (disabled off the main process).

    Returns:
        The epoch's :class:`EpochStats`, the same on every rank.
    """
    rank, world = accelerator.process_index, accelerator.num_processes
    # Epochs start from a seed of their own, so a resumed run (at an epoch's start) draws the same dropout
    # masks on every rank as the run that was never stopped; the checkpoint keeps one rank's RNG only.
    torch.manual_seed(rank_seed(sampler.seed, epoch - 1, rank))
    stats = EpochStats()  # this rank's slices, until the reduction
    for shard in shard_batches(sampler, epoch - 1, rank, world):
        loss, info = model(shard.batch)
        optimizer.zero_grad(set_to_none=True)
        # DDP averages over ranks: world * weight / targets turns the slice's mean loss into its share of
        # the global batch's sum over the global count.
        accelerator.backward(loss * (world * shard.weight / shard.targets))
        if clip:
            accelerator.clip_grad_norm_(params, clip)
        optimizer.step()
        stats.add(info, shard.weight)
        stats.targets += shard.targets
        stats.samples += shard.samples
        bar.update(1)
    keys = sorted(stats.sums)  # the same metrics on every rank: the same config and batch keys
    local = torch.tensor([stats.sums[key] for key in keys], dtype=torch.float64)
    total = accelerator.reduce(local.to(accelerator.device), reduction="sum").tolist()
    stats.sums = dict(zip(keys, total, strict=True))
    return stats
