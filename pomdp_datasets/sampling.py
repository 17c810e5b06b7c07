"""Training batches gathered from :class:`~pomdp_datasets.loader.EpisodeTensors` by index arithmetic.

Every batch follows the contract in ``policies/common/batch.py``; no Python runs per sample. Two samplers:

- :class:`WindowSampler`: for each sampled frame, the last ``k`` frames of its episode ending there
  (``k=5`` is the frame stack, ``k=1`` a single frame), with one target, that frame's action. Windows
  equal ``LeRobotDataset`` items with ``delta_timestamps`` of ``[-(k-1)/fps, ..., 0]`` exactly, pad content
  included: before an episode's first frame LeRobot repeats that frame and flags it ``*_is_pad``.
- :class:`EpisodeSampler`: whole episodes, padded at the end to the longest in the batch, one target per
  step. Padded steps repeat the episode's last frame (what LeRobot's clamping gives for future deltas)
  and are flagged in ``observation.grid_is_pad`` and ``action_is_pad``.

With ``state=True`` a batch also holds the privileged ``observation.environment_state`` of every supervised
step (training's belief targets): of each window's last frame, (B, S), or of every episode step, (B, T, S).

With ``task_tokens``, a (num_tasks, L) table of token ids (row = task index: the policy's tokenization of
the dataset's tasks, MiniGrid's missions), a batch also holds ``observation.language.tokens`` (B, L), the
row of each item's task (a window's last frame, an episode's first): the mission reaches the learner by
one gather, never by decoding a string per item.

An epoch visits every item (frame, or episode) exactly once, in an order drawn from ``(seed, epoch)``
alone, so any epoch can be reproduced on its own, on any device. Iterating a sampler runs its next epoch.

Whole episodes are not cut into chunks with state carried between batches: episodes are bounded by the
environment's ``max_steps`` (a few hundred frames, far below memory limits), and the batch contract has no
way to hand a recurrent state from one batch to the next.
"""

from collections.abc import Iterator

import numpy as np
import torch
from torch import Tensor

from pomdp_datasets.loader import EpisodeTensors
from pomdp_datasets.schema import ACTION, DIRECTION, ENV_STATE, GRID

GRID_IS_PAD = f"{GRID}_is_pad"
DIRECTION_IS_PAD = f"{DIRECTION}_is_pad"
ACTION_IS_PAD = f"{ACTION}_is_pad"
TIMESTAMP = "timestamp"
TASK_TOKENS = "observation.language.tokens"  # lerobot.utils.constants.OBS_LANGUAGE_TOKENS


def epoch_generator(seed: int, epoch: int) -> torch.Generator:
    """A CPU generator seeded from ``(seed, epoch)`` through numpy's ``SeedSequence`` (well mixed)."""
    if seed < 0 or epoch < 0:
        raise ValueError(f"seed and epoch must be >= 0; got seed={seed!r}, epoch={epoch!r}")
    state = np.random.SeedSequence([seed, epoch]).generate_state(1, np.uint64)[0]
    return torch.Generator().manual_seed(int(state))


class _EpochSampler:
    """Shared epoch logic: a permutation of ``num_items`` cut into batches."""

    num_items: int
    # Batches gathered together, then split into views: each gather's fixed cost (a few microseconds
    # per op here, as much as a whole batch's copying) is paid once per block. Only for samplers whose
    # batches do not depend on their neighbours (not for episodes padded to their batch's longest).
    block_batches = 1

    def __init__(
        self,
        data: EpisodeTensors,
        batch_size: int,
        seed: int,
        shuffle: bool,
        drop_last: bool,
        state: bool,
        task_tokens: Tensor | None = None,
    ):
        if batch_size < 1:
            raise ValueError(f"batch_size must be >= 1; got {batch_size!r}")
        if seed < 0:
            raise ValueError(f"seed must be >= 0; got {seed!r}")
        if state and data.environment_state is None:
            raise ValueError(f"state=True needs the dataset's {ENV_STATE}, which it does not have")
        self.data = data
        self.batch_size = batch_size
        self.seed = seed
        self.shuffle = shuffle
        self.drop_last = drop_last
        self.state = state
        self.epoch = 0
        self.task_tokens = self._check_task_tokens(data, task_tokens)

    @staticmethod
    def _check_task_tokens(data: EpisodeTensors, table: Tensor | None) -> Tensor | None:
        if table is None:
            return None
        if data.task_index is None or table.dim() != 2 or table.shape[0] != len(data.tasks):
            raise ValueError(
                f"task_tokens must be (num_tasks, L) with one row per task of the data ({len(data.tasks)}); "
                f"got {tuple(table.shape)}"
            )
        return table.to(data.device)

    def _tokens(self, frames: Tensor) -> dict[str, Tensor]:
        """``{observation.language.tokens: (B, L)}`` of the tasks of frames (B,); {} without a table."""
        if self.task_tokens is None:
            return {}
        return {TASK_TOKENS: self.task_tokens.index_select(0, self.data.task_index.index_select(0, frames))}

    def __len__(self) -> int:
        """Batches per epoch."""
        if self.drop_last:
            return self.num_items // self.batch_size
        return -(-self.num_items // self.batch_size)

    def order(self, epoch: int) -> Tensor:
        """(num_items,) int64 on the data's device: the order items are visited in this epoch."""
        if self.shuffle:
            order = torch.randperm(self.num_items, generator=epoch_generator(self.seed, epoch))
        else:
            order = torch.arange(self.num_items)
        return order.to(self.data.device)

    def batches(self, epoch: int) -> Iterator[dict[str, Tensor]]:
        """The batches of one epoch, every item exactly once (the last batch may be short)."""
        order = self.order(epoch)[: len(self) * self.batch_size]
        if self.block_batches == 1:
            for items in order.split(self.batch_size):
                yield self.batch(items)
            return
        for block in order.split(self.batch_size * self.block_batches):
            parts = {key: value.split(self.batch_size) for key, value in self.batch(block).items()}
            for i in range(-(-block.shape[0] // self.batch_size)):
                yield {key: chunks[i] for key, chunks in parts.items()}

    def __iter__(self) -> Iterator[dict[str, Tensor]]:
        epoch = self.epoch
        self.epoch += 1
        return self.batches(epoch)

    def batch(self, items: Tensor) -> dict[str, Tensor]:
        raise NotImplementedError


class WindowSampler(_EpochSampler):
    """Windows of the last ``k`` frames ending at each frame; an epoch ends at every frame once.

    Args:
        data: The dataset in memory.
        k: Frames per window (5 = frame stack, 1 = single frame).
        batch_size: Windows per batch.
        seed: Seed of the epochs' shuffles.
        shuffle: Visit frames in a random order per epoch (else in index order).
        drop_last: Drop each epoch's last, short batch.
        state: Add the full state of each window's last frame.
        task_tokens: (num_tasks, L) token ids per task: add each window's (module docstring).
    """

    block_batches = 16

    def __init__(
        self,
        data: EpisodeTensors,
        k: int = 5,
        batch_size: int = 256,
        seed: int = 0,
        shuffle: bool = True,
        drop_last: bool = False,
        state: bool = False,
        task_tokens: Tensor | None = None,
    ):
        if k < 1:
            raise ValueError(f"k must be >= 1; got {k!r}")
        super().__init__(data, batch_size, seed, shuffle, drop_last, state, task_tokens)
        self.k = k
        self.num_items = data.num_frames
        # A window's frames come from its last frame's episode start, per batch: nothing is kept per frame
        # (the frames may be memory-mapped, and a table per frame would grow with the version).
        self._offsets = torch.arange(1 - k, 1, device=data.device)[None, :]  # (1, k)
        # index_select on (N, 147) rows is several times faster than advanced indexing on (N, 7, 7, 3).
        self._grid_rows = data.grid.view(data.num_frames, -1)
        self._window_shape = (k, *data.grid.shape[1:])
        self._action = data.action[:, None]  # (N, 1): gathers straight into the (B, 1) target
        self._timestamp = data.timestamp[:, None]

    def batch(self, items: Tensor) -> dict[str, Tensor]:
        """The windows ending at frames ``items``.

        Args:
            items: (B,) int64 frame indices, on the data's device.

        Returns:
            ``observation.grid`` (B, k, 7, 7, 3) uint8, ``observation.direction`` (B, k) int64,
            ``observation.grid_is_pad`` and ``observation.direction_is_pad`` (B, k) bool (True before the
            episode's first frame, whose content fills those steps), ``action`` (B, 1) int64 and
            ``timestamp`` (B, 1) float32 of the last frame, ``index`` (B,) the frames themselves; with
            ``state``, ``observation.environment_state`` (B, S) uint8 of the last frame; with
            ``task_tokens``, ``observation.language.tokens`` (B, L) of the last frame's task.
        """
        b = items.shape[0]
        data = self.data
        first = data.starts.index_select(0, data.episode_index.index_select(0, items))[:, None]  # (B, 1)
        query = items[:, None] + self._offsets  # (B, k)
        pad = query < first  # before the episode's first frame
        flat = torch.maximum(query, first).view(-1)  # (B * k,): LeRobot's clamp to that frame
        state = {ENV_STATE: data.environment_state.index_select(0, items)} if self.state else {}
        return {
            GRID: self._grid_rows.index_select(0, flat).view(b, *self._window_shape),
            GRID_IS_PAD: pad,
            DIRECTION: data.direction.index_select(0, flat).view(b, self.k),
            DIRECTION_IS_PAD: pad,
            ACTION: self._action.index_select(0, items),
            TIMESTAMP: self._timestamp.index_select(0, items),
            "index": items,
            **state,
            **self._tokens(items),
        }


class EpisodeSampler(_EpochSampler):
    """Whole episodes padded at the end to the batch's longest; an epoch ends at every episode once.

    Args:
        data: The dataset in memory.
        batch_size: Episodes per batch.
        seed: Seed of the epochs' shuffles.
        shuffle: Visit episodes in a random order per epoch (else in index order).
        drop_last: Drop each epoch's last, short batch.
        state: Add the full state of every step.
        task_tokens: (num_tasks, L) token ids per task: add each episode's (module docstring).
    """

    def __init__(
        self,
        data: EpisodeTensors,
        batch_size: int = 32,
        seed: int = 0,
        shuffle: bool = True,
        drop_last: bool = False,
        state: bool = False,
        task_tokens: Tensor | None = None,
    ):
        super().__init__(data, batch_size, seed, shuffle, drop_last, state, task_tokens)
        self.num_items = data.num_episodes
        self._grid_rows = data.grid.view(data.num_frames, -1)
        self._view_shape = tuple(data.grid.shape[1:])
        self._last_step = data.lengths - 1  # (E,)
        self._last_timestamp = data.timestamp.index_select(0, data.starts + self._last_step)[:, None]
        self._steps = torch.arange(int(data.lengths.max()), device=data.device)[None, :]  # (1, T_max)

    def batch(self, items: Tensor) -> dict[str, Tensor]:
        """The episodes ``items``, each from its step 0, padded at the end to the longest of them.

        Args:
            items: (B,) int64 episode indices, on the data's device.

        Returns:
            ``observation.grid`` (B, T, 7, 7, 3) uint8, ``observation.direction`` (B, T) int64, ``action``
            (B, T) int64, ``observation.grid_is_pad``, ``observation.direction_is_pad`` and
            ``action_is_pad`` (B, T) bool (True after the episode's last frame, whose content fills those
            steps), ``timestamp`` (B, 1) float32 of each episode's last frame, ``episode_index`` (B,); with
            ``state``, ``observation.environment_state`` (B, T, S) uint8, padded the same way; with
            ``task_tokens``, ``observation.language.tokens`` (B, L) of each episode's task.
        """
        data = self.data
        b = items.shape[0]
        last = self._last_step.index_select(0, items)[:, None]  # (B, 1)
        t = int(last.max()) + 1
        steps = self._steps[:, :t]  # (1, T)
        pad = steps > last  # (B, T)
        flat = (data.starts.index_select(0, items)[:, None] + torch.minimum(steps, last)).view(-1)
        state = {ENV_STATE: data.environment_state.index_select(0, flat).view(b, t, -1)} if self.state else {}
        return {
            GRID: self._grid_rows.index_select(0, flat).view(b, t, *self._view_shape),
            GRID_IS_PAD: pad,
            DIRECTION: data.direction.index_select(0, flat).view(b, t),
            DIRECTION_IS_PAD: pad,
            ACTION: data.action.index_select(0, flat).view(b, t),
            ACTION_IS_PAD: pad,
            TIMESTAMP: self._last_timestamp.index_select(0, items),
            "episode_index": items,
            **state,
            **self._tokens(data.starts.index_select(0, items)),
        }


__all__ = ["EpisodeSampler", "WindowSampler", "epoch_generator"]
